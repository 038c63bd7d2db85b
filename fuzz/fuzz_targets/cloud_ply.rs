#![no_main]
//! PLY reader: the header (formats, elements, properties) and the body.
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(
    init: common::quiet_guarded_panics(),
    |data: &[u8]| {
        let p = common::as_file(data, "ply");
        let _ = tunnelrecon_cloud::read_all(&p);
    }
);
