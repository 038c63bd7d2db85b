//! Cloud comparison: CloudCompare's cloud-to-cloud distance (C2C), M3C2
//! (Lague, Brodu & Leroux 2013) with normals oriented toward the tunnel
//! axis, and the statistics of the distances with a Gaussian mixture (the
//! paper's Fig. 11, 12).
//!
//! # Example
//! ```
//! use tunnelrecon_compare::c2c::{c2c, C2cParams, LocalModel};
//! // a reference plane z = 0 sampled every 10 cm, a compared point 3 cm above it
//! let reference: Vec<[f64; 3]> =
//!     (0..100).map(|q| [(q % 10) as f64 * 0.1, (q / 10) as f64 * 0.1, 0.0]).collect();
//! let compared = [[0.43, 0.47, 0.03]];
//! // the nearest point is sqrt(0.03^2 + 0.03^2 + 0.03^2) away ...
//! let nn = c2c(&reference, &compared, &C2cParams::default()).unwrap();
//! assert!((nn[0] - 0.03 * 3f64.sqrt()).abs() < 1e-12);
//! // ... the local plane of 6 neighbours says 3 cm, as CloudCompare's "least squares plane"
//! let plane = C2cParams { model: LocalModel::Plane { k: 6 }, ..C2cParams::default() };
//! assert!((c2c(&reference, &compared, &plane).unwrap()[0] - 0.03).abs() < 1e-9);
//! ```

pub mod c2c;
mod error;
pub mod m3c2;
pub mod mixture;
pub mod summary;

pub use error::CompareError;
