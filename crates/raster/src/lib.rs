//! Grayscale rasters for tunnelrecon: line-scan images and orthophotos.
//!
//! - [`TiledTiffWriter`]: a streaming writer of tiled, uncompressed,
//!   single-band 8- or 16-bit TIFF (BigTIFF when the file would pass 4 GiB).
//!   Tiles can be written in any order, so an image rendered scan line by
//!   scan line (column by column) streams in bands of one tile width, in
//!   memory bounded by the band.
//! - [`read_tiff`]: reading through the `tiff` crate, with the checks a
//!   survey needs (one band, 8 or 16 bit, the expected height).
//! - [`TiffWindows`]: windows of a tiled TIFF, decoding only the tiles
//!   they touch (the viewer's tiles, measurements on a large orthophoto).
//! - [`write_overview`]: an orthophoto's coarse display level (1/16 per
//!   side, 8 bit) made ahead by the ortho stage for the viewer, with the
//!   pyramid arithmetic both share ([`display_u8`], [`mean_of_data`]).
//!
//! # Example
//! ```
//! use tunnelrecon_raster::{read_tiff, BitDepth, TiledTiffWriter};
//! let dir = std::env::temp_dir().join(format!("tr-raster-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("ramp.tif");
//! // a 32 x 16 image in two 16-pixel tiles, any order
//! let mut w = TiledTiffWriter::create(&path, 32, 16, 16, BitDepth::U16, "ramp").unwrap();
//! for tx in [1u32, 0] {
//!     let tile: Vec<u16> = (0..256u16).map(|q| (tx as u16) * 100 + q % 16).collect();
//!     w.write_tile_u16(tx, 0, &tile).unwrap();
//! }
//! w.finish().unwrap();
//! let r = read_tiff(&path).unwrap();
//! assert_eq!((r.width, r.height, r.bits), (32, 16, 16));
//! assert_eq!((r.get(3, 5), r.get(3, 21)), (5, 105));
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

mod error;
mod overview;
mod read;
mod window;
mod write;

pub use write::{write_png_gray8, write_png_rgb8};

pub use error::RasterError;
pub use overview::{
    display_stretch, display_u8, halve, matching_overview, mean_of_data, overview_path, tiff_description,
    write_overview, OverviewMeta, OVERVIEW_LEVEL,
};
pub use read::{read_tiff, read_tiff_i16, tiff_info, Raster, TiffInfo};
pub use window::TiffWindows;
pub use write::{BitDepth, TiledTiffWriter};
