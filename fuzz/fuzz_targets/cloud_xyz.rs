#![no_main]
//! XYZ/CSV reader: numbers per line, comments, headers.
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(
    init: common::quiet_guarded_panics(),
    |data: &[u8]| {
        let p = common::as_file(data, "xyz");
        let _ = tunnelrecon_cloud::read_all(&p);
    }
);
