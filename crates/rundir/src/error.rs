use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use thiserror::Error;

/// A stage of the pipeline that writes into the run folder (in
/// [`Stage::ALL`]'s order, the order of `tunnelrecon run`). Serialised as
/// its [`Stage::name`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum Stage {
    /// `tunnelrecon profile`: profile.json, sections.csv, blocks.csv
    Profile,
    /// `tunnelrecon calibrate`: sensors/<image>.json, calibration.csv
    Calibrate,
    /// `tunnelrecon reconstruct`: clouds/, with the seams of each block
    Reconstruct,
    /// `tunnelrecon ortho`: ortho/block-KK.tif and its sidecar
    Ortho,
    /// the compare step of `tunnelrecon run`: compare/block-KK.json
    Compare,
    /// `tunnelrecon cracks RUN`, and `run`'s optional stage (`[cracks]
    /// enabled`): cracks/cracks.csv, cracks.geojson, joints.csv, overlays
    Cracks,
    /// `tunnelrecon report`: report.html
    Report,
}

impl Stage {
    /// Every stage, in the order `tunnelrecon run` runs them.
    pub const ALL: [Stage; 7] = [
        Stage::Profile,
        Stage::Calibrate,
        Stage::Reconstruct,
        Stage::Ortho,
        Stage::Compare,
        Stage::Cracks,
        Stage::Report,
    ];

    /// The stage of that name (`"profile"`, ..., `"report"`).
    pub fn from_name(name: &str) -> Option<Stage> {
        Stage::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The stage's name, as the stage records and the messages say it.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Profile => "profile",
            Stage::Calibrate => "calibrate",
            Stage::Reconstruct => "reconstruct",
            Stage::Ortho => "ortho",
            Stage::Compare => "compare",
            Stage::Cracks => "cracks",
            Stage::Report => "report",
        }
    }

    /// Why its file is missing, in words.
    fn not_run(self) -> String {
        match self {
            Stage::Calibrate => "the calibrate stage has not run for this image into this folder".into(),
            Stage::Reconstruct => "the reconstruct stage has not run for the whole block into this folder".into(),
            s => format!("the {s} stage has not run into this folder"),
        }
    }

    /// The command that writes the stage's files.
    pub fn command(self) -> &'static str {
        match self {
            Stage::Profile => "tunnelrecon profile SURVEY.toml --out DIR",
            Stage::Calibrate => "tunnelrecon calibrate SURVEY.toml --out DIR",
            Stage::Reconstruct => "tunnelrecon reconstruct SURVEY.toml --out DIR",
            Stage::Ortho => "tunnelrecon ortho SURVEY.toml --out DIR",
            Stage::Compare => "tunnelrecon run SURVEY.toml --out DIR",
            Stage::Cracks => "tunnelrecon cracks DIR --out DIR/cracks",
            Stage::Report => "tunnelrecon report SURVEY.toml --out DIR",
        }
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Errors reading or writing the run folder. Each names the file; a program
/// can act on the variant (run the stage, show the known ids, report a bug).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RunDirError {
    /// The file a stage writes is not there: the stage has not run into this folder.
    #[error("{}: missing: {}; run `{}` first", path.display(), stage.not_run(), stage.command())]
    StageNotRun {
        /// the stage that writes the file
        stage: Stage,
        /// the missing file
        path: PathBuf,
    },
    /// The file is there but cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
    /// The file is not a record of the expected kind (or a newer schema).
    #[error("{}: not a {what} written by tunnelrecon: {source}", path.display())]
    Malformed {
        /// the file
        path: PathBuf,
        /// what it should hold (e.g. "profile.json", "sensor file")
        what: &'static str,
        /// the parser's message, with line and column
        source: serde_json::Error,
    },
    /// A record names a schema this version cannot read.
    #[error("{}: schema_version {found}, but this tunnelrecon reads up to {supported}; update tunnelrecon", path.display())]
    NewerSchema {
        /// the file
        path: PathBuf,
        /// its schema_version
        found: u32,
        /// the newest this build reads
        supported: u32,
    },
    /// A record that contradicts itself (e.g. a block's representative
    /// section that is not among the sections).
    #[error("{}: `{key}`: {problem}", path.display())]
    Inconsistent {
        /// the file
        path: PathBuf,
        /// the key (dotted path)
        key: String,
        /// what is wrong
        problem: String,
    },
    /// Writing a record failed.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// the file
        path: PathBuf,
        /// the cause
        source: std::io::Error,
    },
    /// An id (an image, a block) that the run folder does not hold.
    #[error("{what} {id:?} is not in the run; the run's {what}s: {}", if known.is_empty() { "none".to_string() } else { known.join(", ") })]
    NotInRun {
        /// what kind of thing ("image", "block")
        what: &'static str,
        /// the id asked for
        id: String,
        /// the ids the run holds
        known: Vec<String>,
    },
}
