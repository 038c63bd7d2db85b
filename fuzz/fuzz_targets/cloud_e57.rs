#![no_main]
//! E57 reader (wrapping the e57 crate): pages, CRC, XML, binary sections.
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(
    init: common::quiet_guarded_panics(),
    |data: &[u8]| {
        let p = common::as_file(data, "e57");
        let _ = tunnelrecon_cloud::read_all(&p);
    }
);
