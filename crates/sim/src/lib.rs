//! The digital twin: synthetic tunnel surveys with their ground truth.
//!
//! The simulator keeps its own truth surfaces and frame code, written apart
//! from `tunnelrecon-geometry`, so that end-to-end tests compare the
//! pipeline's outputs with values computed independently — never a function
//! with itself.
//!
//! # Modules
//! - [`tunnel`]: the true tunnel: a straight axis at any azimuth and slope
//!   at UTM-sized coordinates, or the curved centre line of [`centre_line`]
//!   (a horizontal and a vertical curve, sections normal to it), an elliptical or horseshoe lining whose size drifts a
//!   few millimetres along the tunnel, or one of the design-like linings of
//!   [`linings`] (polycentric arches, a design with known over- and
//!   under-break, a masonry lining that changes along the chainage), built of
//!   the exact lines and arcs of [`chain`].
//! - [`mls`]: a mobile-laser-scanning cloud of it: scan lines, noise, road,
//!   kerbs, a cable tray, lamps, signs and outliers.
//! - [`profile_scan`]: a profile-scanner cloud (planar profiles every 0.5 m,
//!   integer millimetres), and [`clutter`]: catenary wires, a cable bundle,
//!   lamps and a portal with terrain, for either cloud.
//! - [`camera`]: the line-scan camera model of SPEC.md, the simulator's own.
//! - [`texture`], [`features`]: the concrete, joints, cracks, targets, the
//!   square and the thickness gauge, in surface coordinates.
//! - [`render`]: line-scan images ray-cast into the true lining.
//! - [`survey`]: the presets and the survey folder with its truth.
//! - [`epoch`]: a second epoch of a survey, with known changes and a known
//!   misregistration (`simulate --epoch-of`); [`epoch_images`]: its
//!   images, another pass over the wall with its image changes.

pub mod camera;
pub mod centre_line;
pub mod chain;
pub mod clutter;
pub mod epoch;
pub mod epoch_images;
pub mod features;
pub mod linings;
pub mod mls;
pub mod profile_scan;
pub mod render;
pub mod survey;
pub mod texture;
pub mod truth;
pub mod tunnel;
pub mod vehicle;

pub use camera::{TrueCamera, TruePose};
pub use mls::{simulate_mls, MlsParams, PointKind};
pub use survey::{simulate, Lining, Preset, Scenario, SimError, SimProgress, SimSummary};
pub use truth::{ImageDescription, Truth};
pub use tunnel::{SectionStep, Shape, TrueSection, TrueTunnel};
