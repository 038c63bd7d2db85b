//! Point clouds for tunnelrecon: column chunks, readers for LAS/LAZ, E57,
//! PLY and ASCII XYZ/CSV, writers for LAS/LAZ (with Extra Bytes), PLY and
//! XYZ, a kd-tree, CloudCompare's Statistical Outlier Removal.
//!
//! Big clouds are never one `Vec<Point>`: readers fill a reusable
//! [`PointChunk`] (columns of f64 world coordinates) a chunk at a time, and
//! writers take chunks. Every writer writes to a temporary file beside the
//! target and renames it on [`CloudWriter::finish`], so an interrupted run
//! never leaves a half-written file under the final name.

mod chunk;
mod e57_io;
mod error;
pub mod kdtree;
mod las_io;
mod ply;
mod reader;
pub mod sor;
mod writer;
mod xyz;

pub use chunk::PointChunk;
pub use error::CloudError;
pub use reader::{open, read_all, CloudReader, Format, DEFAULT_CHUNK};
pub use writer::{create, CloudWriter, ExtraDim, ExtraType, WriteOptions};
