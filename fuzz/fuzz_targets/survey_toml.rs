#![no_main]
//! survey.toml: TOML syntax, known keys, types, ranges, paths.
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::as_file(data, "toml");
    let _ = tunnelrecon_survey::Survey::load(&p);
});
