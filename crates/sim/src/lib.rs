//! The digital twin: synthetic tunnel surveys with their ground truth.
//!
//! The simulator keeps its own truth surfaces and frame code, written apart
//! from `tunnelrecon-geometry`, so that end-to-end tests compare the
//! pipeline's outputs with values computed independently — never a function
//! with itself.
//!
//! # Modules
//! - [`tunnel`]: the true tunnel: a straight axis at any azimuth and slope
//!   at UTM-sized coordinates, an elliptical lining whose semi-axes drift a
//!   few millimetres along the tunnel.
//! - [`mls`]: a mobile-laser-scanning cloud of it: scan lines, noise, road,
//!   kerbs, a cable tray, lamps, signs and outliers.

pub mod mls;
pub mod tunnel;

pub use mls::{simulate_mls, MlsParams, PointKind};
pub use tunnel::{TrueSection, TrueTunnel};
