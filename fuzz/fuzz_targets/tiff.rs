#![no_main]
//! TIFF header handling (the tiff crate wrapped): size, bit depth, layout, then the data.
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

/// The input as a file with the extension the reader dispatches on (the
/// readers take paths; /dev/shm keeps it in memory).
fn as_file(data: &[u8], ext: &str) -> PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() { PathBuf::from("/dev/shm") } else { std::env::temp_dir() };
    let p = dir.join(format!("tunnelrecon-fuzz-{}.{ext}", std::process::id()));
    std::fs::write(&p, data).expect("temp file");
    p
}

fuzz_target!(|data: &[u8]| {
    let p = as_file(data, "tif");
    if tunnelrecon_raster::tiff_info(&p).is_ok() { let _ = tunnelrecon_raster::read_tiff(&p); }
});
