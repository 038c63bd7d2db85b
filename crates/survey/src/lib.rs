//! The survey: `survey.toml`, checked once into types that cannot be wrong,
//! the output folder, and the stages that read and write it.
//!
//! This is the only crate that knows every stage.

pub mod alignment_file;
pub mod calibrate_mount_stage;
pub mod calibrate_stage;
pub mod change_stage;
pub mod compare_files;
pub mod compare_stage;
pub mod config;
mod correction_stage;
pub mod cracks_stage;
mod csv;
mod error;
pub mod fit_section;
pub mod mapping;
pub mod measure_stage;
pub mod output;
mod pairs_stage;
pub mod profile_stage;
pub mod recon_stage;
pub mod report_stage;
pub mod run_stage;
pub mod rundir;
pub mod sor_file;
pub mod targets;
pub mod ties_stage;
pub mod trajectory_file;
pub mod whole_run;
pub mod whole_run_measure;
pub mod whole_run_ortho;
pub mod whole_run_stage;

pub use compare_files::compare_files;
pub use config::{Camera, Image, LiningModel, Output, Survey, DEFAULT_SECTION_SPACING_M};
pub use error::SurveyError;
pub use fit_section::fit_section_file;
/// Crack detection on an image (`detect-cracks`): the cracks crate, through the glue so
/// that `cli` depends on the glue and the twin only.
pub use tunnelrecon_cracks as cracks;
/// The run folder's layout and typed records, for the callers of the stages.
pub use tunnelrecon_rundir as records;

/// Whether `e` is bad input (the user's to fix, exit code 2): an error of
/// this crate or of a library it calls whose errors all name a file, key
/// or value. Callers walk an error's chain with it.
pub fn is_bad_input(e: &(dyn std::error::Error + 'static)) -> bool {
    e.is::<SurveyError>()
        || e.is::<tunnelrecon_cloud::CloudError>()
        || e.is::<tunnelrecon_profile::ProfileError>()
        || e.is::<tunnelrecon_geometry::GeometryError>()
        || e.is::<tunnelrecon_rundir::RunDirError>()
}

/// The one line an error prints as (without `error: `): its chain of
/// messages joined by `: `, a message already in the line left out (a
/// raster error's too when the line names its file and holds what it says).
/// The binary prints it; the Python package raises it.
pub fn error_line(e: &(dyn std::error::Error + 'static)) -> String {
    let mut line = String::new();
    let mut next = Some(e);
    while let Some(c) = next {
        let m = c.to_string();
        let said = c
            .downcast_ref::<tunnelrecon_raster::RasterError>()
            .is_some_and(|r| line.contains(&r.path().display().to_string()) && line.contains(&r.detail()));
        if !line.contains(&m) && !said {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&m);
        }
        next = c.source();
    }
    line
}

/// Whether any error of `e`'s chain is bad input ([`is_bad_input`]).
pub fn chain_is_bad_input(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut next = Some(e);
    while let Some(c) = next {
        if is_bad_input(c) {
            return true;
        }
        next = c.source();
    }
    false
}

/// Whether this thread is inside a guarded call of a decoder whose panic
/// is reported as bad input (for a panic hook that stays quiet then).
pub use tunnelrecon_core::guard::in_guarded_call;

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Outer(std::io::Error);
    impl std::fmt::Display for Outer {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "reading a.laz")
        }
    }
    impl std::error::Error for Outer {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.0)
        }
    }

    #[test]
    fn an_errors_line_is_its_chain_without_repeats_and_bad_input_is_found_in_it() {
        let e = Outer(std::io::Error::other("truncated"));
        assert_eq!(error_line(&e), "reading a.laz: truncated");
        // a source already in the line is not repeated
        let e = Outer(std::io::Error::other("reading a.laz"));
        assert_eq!(error_line(&e), "reading a.laz");
        assert!(!chain_is_bad_input(&e));
        let bad = SurveyError::UnknownStage { name: "x".into() };
        assert!(chain_is_bad_input(&bad) && error_line(&bad).contains("unknown stage \"x\""));
    }

    #[test]
    fn an_unreadable_ortho_names_its_file_once() {
        let path = std::path::PathBuf::from("/run/ortho/block-00.tif");
        let source = tunnelrecon_raster::RasterError::Unsupported { path: path.clone(), message: "not a TIFF".into() };
        let e = SurveyError::Image { path, key: "ortho", source };
        assert_eq!(error_line(&e), "/run/ortho/block-00.tif: `ortho`: not a TIFF");
        // another file's error is kept whole
        let source =
            tunnelrecon_raster::RasterError::Unsupported { path: "b.tif".into(), message: "not a TIFF".into() };
        let e = SurveyError::Image { path: "a.tif".into(), key: "image", source };
        assert_eq!(error_line(&e), "a.tif: `image`: b.tif: not a TIFF");
    }
}
