#![no_main]
//! TIFF header handling (the tiff crate wrapped): size, bit depth, layout, then the data.
use libfuzzer_sys::fuzz_target;
mod common;

fuzz_target!(
    init: common::quiet_guarded_panics(),
    |data: &[u8]| {
        let p = common::as_file(data, "tif");
        if tunnelrecon_raster::tiff_info(&p).is_ok() {
            let _ = tunnelrecon_raster::read_tiff(&p);
        }
    }
);
