//! What every tunnelrecon crate that touches files shares, and nothing else.
//!
//! These used to live in four copies (the atomic write) or in the
//! `geometry` crate (the panic guard), which made the "knows nothing of
//! files" crate a dependency of the raster and cloud I/O. They sit here,
//! below every other crate, with no dependencies of their own.
//!
//! # Modules
//! - [`atomic`]: write a file under a hidden temporary name beside it, sync,
//!   rename into place; and remove the temporaries a killed process left.
//! - [`guard`]: call a decoder that may panic on corrupt input and get `None`
//!   instead, with a process-wide flag so a panic hook can stay quiet.

pub mod atomic;
pub mod guard;

pub use atomic::{remove_stale_temps, temp_path_for, write_atomic, AtomicFile, TempPath};
