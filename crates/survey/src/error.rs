use std::path::PathBuf;
use thiserror::Error;

/// Errors of the survey layer. All are the user's to fix (bad input, exit
/// code 2), and each names the file and the key or line.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SurveyError {
    /// survey.toml cannot be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
    /// survey.toml is not valid TOML or a value has the wrong type.
    #[error("{}: {message}", path.display())]
    Syntax {
        /// the file
        path: PathBuf,
        /// the parser's message (with line and column)
        message: String,
    },
    /// A key that survey.toml does not know.
    #[error("{}{}: unknown key `{key}` in {table}{}; expected one of: {expected}", path.display(), line.map(|l| format!(", line {l}")).unwrap_or_default(), suggestion.as_ref().map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default())]
    UnknownKey {
        /// the file
        path: PathBuf,
        /// the line, when found
        line: Option<usize>,
        /// the key
        key: String,
        /// where (e.g. `[profile]`)
        table: String,
        /// the closest known key
        suggestion: Option<String>,
        /// the known keys
        expected: String,
    },
    /// A value is out of range, missing or inconsistent.
    #[error("{}: `{key}`: {message}", path.display())]
    Value {
        /// the file
        path: PathBuf,
        /// the key (dotted path)
        key: String,
        /// what is wrong and what is expected
        message: String,
    },
    /// An id on the command line (`--image`) that survey.toml does not have.
    #[error("{}: `{key}`: {what} {id:?} is not in survey.toml ({what}s: {})", path.display(), known.join(", "))]
    NotInSurvey {
        /// the survey
        path: PathBuf,
        /// the option or key that named it
        key: String,
        /// what kind of thing ("image")
        what: &'static str,
        /// the id asked for
        id: String,
        /// the survey's ids
        known: Vec<String>,
    },
    /// An image's block that the profile stage did not fit.
    #[error("{}: `{key}`: block {block} is not in profile.json (blocks 0..{n_blocks})", path.display())]
    BlockNotInProfile {
        /// the survey
        path: PathBuf,
        /// the key (`images.<id>.block`)
        key: String,
        /// the block asked for
        block: usize,
        /// blocks in profile.json
        n_blocks: usize,
    },
    /// An image's block none of whose sections the profile stage could fit
    /// (profile.json `failed_blocks[]`).
    #[error("{}: `{key}`: block {block} has no usable section in profile.json ({reason}); fix the cloud there or leave the image out", path.display())]
    BlockNotFitted {
        /// the survey
        path: PathBuf,
        /// the key (`images.<id>.block`)
        key: String,
        /// the block asked for
        block: usize,
        /// why (the block's first failed section)
        reason: String,
    },
    /// The measured lining of a block cannot carry its images (no curve,
    /// or curves that cannot be interpolated).
    #[error("{}: block {block}: the measured lining cannot be used: {message}", path.display())]
    Lining {
        /// profile.json
        path: PathBuf,
        /// the block
        block: usize,
        /// what is wrong and what to do
        message: String,
    },
    /// A pixel whose ray meets no lining.
    #[error("{}: `line {line}`: pixel {id} (row {row}, col {col}) sees no lining (its ray misses the profile)", path.display())]
    PixelMisses {
        /// the pixel file
        path: PathBuf,
        /// its line
        line: usize,
        /// the pixel's id
        id: String,
        /// its row
        row: f64,
        /// its column
        col: f64,
    },
    /// An image (or orthophoto) the run refers to cannot be read.
    #[error("{}: `{key}`: {source}", path.display())]
    Image {
        /// the TIFF
        path: PathBuf,
        /// what it is (`image`, `ortho`)
        key: &'static str,
        /// the cause
        source: tunnelrecon_raster::RasterError,
    },
    /// A record of the run folder is missing, malformed or inconsistent.
    #[error(transparent)]
    RunDir(#[from] tunnelrecon_rundir::RunDirError),
    /// Writing an output failed.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
    /// A cloud could not be read or written.
    #[error(transparent)]
    Cloud(#[from] tunnelrecon_cloud::CloudError),
    /// An image could not be read.
    #[error(transparent)]
    Raster(#[from] tunnelrecon_raster::RasterError),
    /// A calibration failed.
    #[error("image {image}: {source}")]
    Calibration {
        /// the image (and its targets file)
        image: String,
        /// the cause
        source: tunnelrecon_camera::CameraError,
    },
    /// The reconstruction failed.
    #[error(transparent)]
    Recon(#[from] tunnelrecon_recon::ReconError),
    /// A comparison failed (an empty cloud, a parameter out of range).
    #[error("{} against {}: {source}", compared.display(), reference.display())]
    Compare {
        /// the reference cloud
        reference: PathBuf,
        /// the compared cloud (or the run's reconstruction of a block)
        compared: PathBuf,
        /// the cause
        source: tunnelrecon_compare::CompareError,
    },
    /// No M3C2 core point has points of both clouds in its cylinder.
    #[error("no core point has points of both clouds in its cylinder (radius {cylinder_radius_m} m, depth {max_depth_m} m): the clouds do not overlap there, or the radii are too small")]
    NoOverlap {
        /// the cylinder radius (m)
        cylinder_radius_m: f64,
        /// the cylinder's half-length (m)
        max_depth_m: f64,
    },
    /// A line or cross-section cannot be fitted to a file's points.
    #[error("{}: {source}", path.display())]
    Fit {
        /// the points file
        path: PathBuf,
        /// the cause
        source: tunnelrecon_geometry::GeometryError,
    },
    /// The points of a 3D cross-section lie in a horizontal plane, so no
    /// vertical section plane can be found.
    #[error("{}: the points lie in a horizontal plane; give x,y columns instead", path.display())]
    HorizontalSection {
        /// the points file
        path: PathBuf,
    },
    /// The profile stage failed.
    #[error("{}: {source}", survey.display())]
    Profile {
        /// the survey
        survey: PathBuf,
        /// the cause
        source: tunnelrecon_profile::ProfileError,
    },
}
