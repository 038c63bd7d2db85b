#![no_main]
//! LAS reader: header, VLRs (extra bytes), points; never a panic, an error or a cloud.
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(
    init: common::quiet_guarded_panics(),
    |data: &[u8]| {
        let p = common::as_file(data, "las");
        let _ = tunnelrecon_cloud::read_all(&p);
    }
);
