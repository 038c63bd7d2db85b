//! E57 paging: logical content cut into 1020-byte pages, each followed by
//! its CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), big-endian as
//! E57 stores it. Shared by the `cloud_e57_pages` target and the corpus test
//! (crates/cloud/tests/fuzz_corpus.rs includes this file).

/// The E57 file whose logical content is `data`.
pub fn paged(data: &[u8]) -> Vec<u8> {
    let crc32c = |d: &[u8]| {
        let mut crc = !0u32;
        for &b in d {
            crc ^= b as u32;
            for _ in 0..8 {
                crc = if crc & 1 == 1 { (crc >> 1) ^ 0x82F6_3B78 } else { crc >> 1 };
            }
        }
        !crc
    };
    let mut file = Vec::with_capacity(data.len() / 1020 * 1024 + 1024);
    for page in data.chunks(1020) {
        let mut p = [0u8; 1020];
        p[..page.len()].copy_from_slice(page);
        file.extend_from_slice(&p);
        file.extend_from_slice(&crc32c(&p).to_be_bytes());
    }
    file
}
