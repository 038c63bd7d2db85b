#![no_main]
//! The measure pixel file: id,image_row,image_col[,polyline].
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::as_file(data, "csv");
    let _ = tunnelrecon_survey::measure_stage::read_pixels(&p, 6144, 20000);
});
