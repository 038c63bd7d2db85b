#![no_main]
//! E57 reader past the page checksums: the input is the file's logical
//! content, cut into 1020-byte pages each given its CRC-32C (big-endian, as
//! E57 stores it), so the mutations reach the XML and the binary sections
//! instead of failing the checksum of the page they touch (`cloud_e57` feeds
//! raw files, checksums included).
use libfuzzer_sys::fuzz_target;
mod common;

/// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), bitwise.
fn crc32c(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0x82F6_3B78 } else { crc >> 1 };
        }
    }
    !crc
}

fuzz_target!(
    init: common::quiet_guarded_panics(),
    |data: &[u8]| {
        let mut file = Vec::with_capacity(data.len() / 1020 * 1024 + 1024);
        for page in data.chunks(1020) {
            let mut p = [0u8; 1020];
            p[..page.len()].copy_from_slice(page);
            file.extend_from_slice(&p);
            file.extend_from_slice(&crc32c(&p).to_be_bytes());
        }
        let p = common::as_file(&file, "e57");
        let _ = tunnelrecon_cloud::read_all(&p);
    }
);
