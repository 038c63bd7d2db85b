//! `tunnelrecon view RUN`: the inspection workstation, a local web
//! application over one run folder.
//!
//! The server reads the run only through `tunnelrecon_rundir`'s typed
//! records and writes only RUN/annotations.geojson and RUN/view-cache/ (the
//! tile pyramid), both atomically. The app (HTML, ES modules, CSS) is
//! compiled into the binary: nothing is loaded from the network.
//!
//! - [`tiles`]: the developed orthophoto as 256 px PNG tiles, level `z`
//!   downsampled by `2^z`, built on demand from the tiled TIFF's own tiles
//!   (never the whole image) and cached.
//! - [`measure`]: clicked orthophoto pixels to world points, chainages, 3D
//!   lengths, crack widths and square checks, by `tunnelrecon_recon`'s
//!   measurement functions, with the calibration's uncertainty.
//! - [`annotations`]: the inspector's damage marks, and their CSV.
//! - [`cloud`]: the block's stitched cloud decimated for WebGL, and the
//!   LiDAR points of each section under its fit.
//! - [`server`]: the routes, the token, the request limits, the files under
//!   RUN (canonicalised; nothing outside it, no listings).
//!
//! docs/view.md documents every endpoint.

pub mod annotations;
mod app;
pub mod cloud;
pub mod measure;
pub mod run_info;
pub mod server;
pub mod tiles;

pub use server::{check_bind, router, serve, Options, ViewState};

use std::path::PathBuf;
use thiserror::Error;

/// What stops the viewer from starting; every variant is bad input.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ViewError {
    /// a run-folder record is missing, malformed or newer
    #[error(transparent)]
    RunDir(#[from] tunnelrecon_rundir::RunDirError),
    /// an orthophoto cannot be read
    #[error(transparent)]
    Raster(#[from] tunnelrecon_raster::RasterError),
    /// RUN is not a folder
    #[error("{path}: not a run folder ({problem})")]
    NotARun {
        /// the path given
        path: PathBuf,
        /// why
        problem: String,
    },
    /// a command-line option is wrong
    #[error("{option} {found}: {expected}")]
    CommandLine {
        /// the option
        option: &'static str,
        /// what was given
        found: String,
        /// what is needed
        expected: String,
    },
    /// the address cannot be bound
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// the address
        addr: String,
        /// why
        source: std::io::Error,
    },
}
