#![no_main]
//! LAZ reader: header, the laszip VLR, chunk table, compressed points.
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(
    init: common::quiet_guarded_panics(),
    |data: &[u8]| {
        let p = common::as_file(data, "laz");
        let _ = tunnelrecon_cloud::read_all(&p);
    }
);
