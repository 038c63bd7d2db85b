#![no_main]
//! The measure pixel file: id,image_row,image_col[,polyline].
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
    let p = as_file(data, "csv");
    let _ = tunnelrecon_survey::measure_stage::read_pixels(&p, 6144, 20000);
});
