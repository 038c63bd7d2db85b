//! Point clouds for tunnelrecon: column chunks, readers for LAS/LAZ, E57,
//! PLY and ASCII XYZ/CSV, writers for LAS/LAZ (with Extra Bytes), PLY and
//! XYZ, a kd-tree, CloudCompare's Statistical Outlier Removal.
//!
//! Big clouds are never one `Vec<Point>`: readers fill a reusable
//! [`PointChunk`] (columns of f64 world coordinates) a chunk at a time, and
//! writers take chunks. Every writer writes to a temporary file beside the
//! target and renames it on [`CloudWriter::finish`], so an interrupted run
//! never leaves a half-written file under the final name.
//!
//! # Example
//! ```
//! use tunnelrecon_cloud::{create, read_all, PointChunk, WriteOptions};
//! let dir = std::env::temp_dir().join(format!("tr-cloud-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let path = dir.join("two.laz");
//! let mut chunk = PointChunk::default();
//! chunk.push([351_000.123_4, 4_812_000.5, 512.25], 1000);
//! chunk.push([351_001.0, 4_812_001.0, 513.0], 2000);
//! let mut w = create(&path, WriteOptions::default()).unwrap();
//! w.write(&chunk, &[]).unwrap();
//! assert_eq!(w.finish().unwrap(), 2);
//! // read back: LAS stores 0.1 mm integers about an offset
//! let back = read_all(&path).unwrap();
//! assert_eq!(back.len(), 2);
//! assert!((back.point(0)[0] - 351_000.123_4).abs() < 1e-6 && back.intensity[1] == 2000);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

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
