//! Cloud comparison: CloudCompare's cloud-to-cloud distance (C2C), M3C2
//! (Lague, Brodu & Leroux 2013) with normals oriented toward the tunnel
//! axis, and the statistics of the distances with a Gaussian mixture (the
//! paper's Fig. 11, 12).

pub mod c2c;
mod error;
pub mod m3c2;
pub mod mixture;
pub mod summary;

pub use error::CompareError;
