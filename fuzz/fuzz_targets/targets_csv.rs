#![no_main]
//! The targets CSV: id,image_row,image_col,x,y,z[,role].
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::as_file(data, "csv");
    let _ = tunnelrecon_survey::targets::read_targets(&p, 6144, 20000);
});
