#![no_main]
//! E57 reader past the page checksums: the input is the file's logical
//! content, paged with each page's CRC-32C by `paging::paged`, so the
//! mutations reach the XML and the binary sections instead of failing the
//! checksum of the page they touch (`cloud_e57` feeds raw files, checksums
//! included).
use libfuzzer_sys::fuzz_target;
mod common;
mod paging;

fuzz_target!(
    init: common::quiet_guarded_panics(),
    |data: &[u8]| {
        let p = common::as_file(&paging::paged(data), "e57");
        let _ = tunnelrecon_cloud::read_all(&p);
    }
);
