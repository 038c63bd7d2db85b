//! .stages/<stage>.json: what a finished stage of `run` leaves, so that the
//! next `run` can tell whether the stage is up to date.

use crate::{load, save, schema_v1, RunDir, RunDirError, Stage, SCHEMA_VERSION};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// DIR/.stages/<stage>.json: the stage, the hash of the settings it ran
/// with and the outputs it wrote.
///
/// The settings hash is the survey's business (`survey::run_stage`
/// hashes the validated settings each stage reads); this record only
/// stores it. A record whose hash differs from the survey's, or one of
/// whose outputs is missing or older than an input, reruns its stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    /// record layout version (1; absent in files before it was written = 1)
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// the stage
    pub stage: Stage,
    /// the hash of the settings it ran with (16 hex digits)
    pub settings: String,
    /// its outputs, relative to the run folder (`/`-separated as written)
    pub outputs: Vec<String>,
    /// the tunnelrecon version that ran it
    pub tool_version: String,
}

impl StageRecord {
    /// The record of `stage` having written `outputs` (paths inside the run
    /// folder `run`; others are left out) with settings hash `settings`,
    /// by this tunnelrecon version.
    pub fn new(run: &RunDir, stage: Stage, settings: &str, outputs: &[PathBuf]) -> Self {
        StageRecord {
            schema_version: SCHEMA_VERSION,
            stage,
            settings: settings.to_string(),
            outputs: outputs
                .iter()
                .filter_map(|p| p.strip_prefix(&run.root).ok())
                .map(|p| p.to_string_lossy().into_owned())
                .collect(),
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }

    /// The recorded outputs as paths in `run`.
    pub fn output_paths(&self, run: &RunDir) -> Vec<PathBuf> {
        self.outputs.iter().map(|s| run.root.join(s)).collect()
    }
}

impl RunDir {
    /// DIR/.stages/<stage>.json
    pub fn stage_json(&self, stage: Stage) -> PathBuf {
        self.stages_dir().join(format!("{}.json", stage.name()))
    }

    /// Read DIR/.stages/<stage>.json.
    ///
    /// # Errors
    /// Missing (the stage has not finished a `run` into this folder),
    /// unreadable, malformed, newer.
    pub fn load_stage(&self, stage: Stage) -> Result<StageRecord, RunDirError> {
        load(&self.stage_json(stage), Some(stage), "stage record")
    }

    /// Write DIR/.stages/<record.stage>.json (pretty JSON, atomically).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn save_stage(&self, record: &StageRecord) -> Result<PathBuf, RunDirError> {
        save(&self.stage_json(record.stage), record)
    }

    /// Every stage record in DIR/.stages, in file-name order; files that
    /// are not readable stage records are left out (the report lists what
    /// it can).
    pub fn stage_records(&self) -> Vec<StageRecord> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(self.stages_dir())
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .map(|e| e.path())
                    .filter(|p| p.extension().is_some_and(|x| x == "json"))
                    .collect()
            })
            .unwrap_or_default();
        files.sort();
        files.iter().filter_map(|f| read_record(f)).collect()
    }
}

fn read_record(path: &Path) -> Option<StageRecord> {
    load(path, None, "stage record").ok()
}
