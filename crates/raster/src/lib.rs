//! Grayscale rasters for tunnelrecon: line-scan images and orthophotos.
//!
//! - [`TiledTiffWriter`]: a streaming writer of tiled, uncompressed,
//!   single-band 8- or 16-bit TIFF (BigTIFF when the file would pass 4 GiB).
//!   Tiles can be written in any order, so an image rendered scan line by
//!   scan line (column by column) streams in bands of one tile width, in
//!   memory bounded by the band.
//! - [`read_tiff`]: reading through the `tiff` crate, with the checks a
//!   survey needs (one band, 8 or 16 bit, the expected height).

mod error;
mod read;
mod write;

pub use write::write_png_gray8;

pub use error::RasterError;
pub use read::{read_tiff, tiff_info, Raster, TiffInfo};
pub use write::{BitDepth, TiledTiffWriter};
