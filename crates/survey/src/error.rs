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
    /// A survey.toml value out of range, of a choice tunnelrecon does not
    /// know, missing where another key needs it, or in conflict with
    /// another key: fix `key` (or the key it conflicts with).
    #[error("{}: `{key}`: {found}; expected {expected}", path.display())]
    Setting {
        /// the survey
        path: PathBuf,
        /// the key (dotted path, e.g. `profile.slice_width_m`, `images[0].camera`)
        key: String,
        /// the value as found (or `missing`), with what makes it wrong
        found: String,
        /// what the key takes
        expected: String,
    },
    /// survey.toml's `[profile.design]` template is not a valid design
    /// profile (elements that do not meet, a radius that is not positive,
    /// ...): the cause names the element.
    #[error("{}: `profile.design`: {source}", path.display())]
    Design {
        /// the survey
        path: PathBuf,
        /// the cause (naming the element)
        source: tunnelrecon_geometry::GeometryError,
    },
    /// A file that survey.toml names is not there.
    #[error("{}: `{key}`: no such file: {} ({what})", path.display(), file.display())]
    NoSuchFile {
        /// the survey
        path: PathBuf,
        /// the key that names the file (`cloud.files[1]`, `images[0].file`)
        key: String,
        /// what the file is (`cloud file`, `image lw-cam01-b00`)
        what: String,
        /// the file, resolved against the survey's folder
        file: PathBuf,
    },
    /// An image that does not match its camera in survey.toml (its height
    /// is not the camera's pixel count, its bit depth not the camera's).
    #[error("{}: `{key}`: {found}; expected {expected}", image.display())]
    ImageMismatch {
        /// the image
        image: PathBuf,
        /// the camera key it contradicts (`cameras.<name>.pixels`)
        key: String,
        /// what the image holds
        found: String,
        /// what the camera says
        expected: String,
    },
    /// A line of an input CSV (targets, measure pixels) that is wrong: a
    /// header without a column, a value that is not a number, an id used
    /// twice, a pixel outside the image...
    #[error("{}: `line {line}`: {found}; expected {expected}", path.display())]
    Line {
        /// the CSV file
        path: PathBuf,
        /// the line (1-based)
        line: usize,
        /// what is there
        found: String,
        /// what should be
        expected: String,
    },
    /// A command-line option out of range, or naming something the input
    /// does not hold.
    #[error("`{option}`: {found}; expected {expected}")]
    CommandLine {
        /// the option (`--crack-contrast`)
        option: &'static str,
        /// the value given
        found: String,
        /// what it takes (with the known names, when it names one)
        expected: String,
    },
    /// A stage the survey's settings do not let run (clouds off, a lining
    /// model the stage does not support yet, no targets to calibrate on).
    #[error("{}: `{key}`: {found}: the {stage} stage needs {needs}", path.display())]
    StageNeeds {
        /// the survey
        path: PathBuf,
        /// the stage
        stage: tunnelrecon_rundir::Stage,
        /// the key that stops it
        key: String,
        /// its value (or `missing`)
        found: String,
        /// what the stage needs instead
        needs: String,
    },
    /// A stage name that `run` does not have.
    #[error("unknown stage {name:?}; expected one of {}", crate::run_stage::STAGES.join(", "))]
    UnknownStage {
        /// the name given
        name: String,
    },
    /// The settings of a stage cannot be serialised for their hash (a path
    /// in survey.toml that is not UTF-8).
    #[error("{}: cannot serialise the settings of the {stage} stage: {source}", path.display())]
    StageSettings {
        /// the survey
        path: PathBuf,
        /// the stage
        stage: tunnelrecon_rundir::Stage,
        /// the cause
        source: serde_json::Error,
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
    #[error("{}: `{key}`: {}", path.display(), raster_cause(path, source))]
    Image {
        /// the TIFF
        path: PathBuf,
        /// what it is (`image`, `ortho`)
        key: &'static str,
        /// the cause
        source: tunnelrecon_raster::RasterError,
    },
    /// A run folder without an orthophoto to look for cracks on.
    #[error("{}: no orthophoto in the run folder: run the ortho stage first (tunnelrecon ortho, or run)", path.display())]
    NoOrtho {
        /// the run's ortho folder
        path: PathBuf,
    },
    /// Crack detection refused its input.
    #[error("{}: {source}", path.display())]
    Cracks {
        /// the orthophoto
        path: PathBuf,
        /// the cause
        source: tunnelrecon_cracks::CrackError,
    },
    /// A record of the run folder is missing, malformed or inconsistent.
    #[error(transparent)]
    RunDir(#[from] tunnelrecon_rundir::RunDirError),
    /// two run folders that cannot be compared as epochs (different
    /// models or frames, a record without what `change` needs)
    #[error("{}: {problem}", path.display())]
    Epochs {
        /// the run folder (or its profile.json) at fault
        path: PathBuf,
        /// what is wrong and how to fix it
        problem: String,
    },
    /// the change analysis failed on the data
    #[error("{}: {source}", path.display())]
    Change {
        /// the compared run folder
        path: PathBuf,
        /// the cause
        source: tunnelrecon_change::ChangeError,
    },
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
    /// A whole-run image that its tie points could not calibrate
    /// (docs/ties.md): too weak a texture and no targets to fall back on,
    /// or the fallback's own calibration failing.
    #[error("{}: {message}", path.display())]
    Ties {
        /// the survey
        path: PathBuf,
        /// the image
        image: String,
        /// what was found, naming the image and its weak chainages
        message: String,
    },
    /// A calibration failed.
    #[error("image {image}: {source}")]
    Calibration {
        /// the image (and its targets file)
        image: String,
        /// the cause
        source: tunnelrecon_camera::CameraError,
    },
    /// A mounting (calibrated or survey.toml's starting values) that puts
    /// a whole-run image's sensor outside the lining.
    #[error("{}: image {image}: {what} puts the sensor outside the lining at chainage {chainage_m:.2} m (scan line {line}, {distance_m:.3} m outside block {block}'s profile): check the mounting, the lines table, the trajectory and the targets", path.display())]
    MountOutside {
        /// survey.toml
        path: PathBuf,
        /// the image
        image: String,
        /// which mounting ("the calibrated mounting", "the starting mounting (mount_*)")
        what: String,
        /// the chainage where the sensor is outside (m)
        chainage_m: f64,
        /// the scan line there
        line: u32,
        /// the block whose profile it is outside
        block: usize,
        /// how far outside (m)
        distance_m: f64,
    },
    /// A whole-run image where a stage that is not built for them needs it
    /// (docs/trajectory.md, "What is not built").
    #[error("{}: image {image} is a whole-run image (its pixels map through the trajectory and its mounting): {what}: not built for whole-run images yet (docs/trajectory.md)", file.display())]
    WholeRunNotBuilt {
        /// survey.toml or the image's sensor file
        file: PathBuf,
        /// the image
        image: String,
        /// what is not built
        what: String,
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

/// A raster error's text for a message that names `path` already: without
/// the file's name when it is the same file.
fn raster_cause(path: &std::path::Path, e: &tunnelrecon_raster::RasterError) -> String {
    if e.path() == path {
        e.detail()
    } else {
        e.to_string()
    }
}
