//! The run folder of tunnelrecon: where each stage writes, and the typed,
//! versioned records it writes there.
//!
//! The run folder is the pipeline's API: the later stages, the report, the
//! accuracy checks against the digital twin, a web viewer and a Python
//! package all read it. Before this crate, writers and readers agreed only
//! on string keys (`json!` on one side, `value["key"]` on the other); now
//! both sides use one struct per file, so a renamed field is a compile
//! error and a file from another version is a [`RunDirError`] naming it.
//!
//! ```text
//! DIR/profile.json                 ProfileRecord   (profile)
//! DIR/sections.csv, blocks.csv                     (profile)
//! DIR/sensors/<image>.json         SensorRecord    (calibrate)
//! DIR/calibration.csv                              (calibrate)
//! DIR/trajectory-correction.json TrajectoryCorrectionRecord (calibrate, optional)
//! DIR/clouds/<image>.EXT, block-KK.EXT             (reconstruct)
//! DIR/clouds/block-KK-seams.json   SeamsRecord     (reconstruct)
//! DIR/ortho/block-KK.tif, block-KK-preview.png     (ortho)
//! DIR/ortho/block-KK.json          OrthoRecord     (ortho)
//! DIR/compare/block-KK.json        CompareRecord   (run)
//! DIR/figures/, DIR/report.html                    (report)
//! DIR/.stages/<stage>.json         StageRecord     (run, every stage)
//! DIR/annotations.geojson         AnnotationsRecord (view: the inspector's marks)
//! DIR/view-cache/                                  (view: the tile pyramid)
//! OUT/polylines.geojson            MeasureRecord   (measure, its own folder)
//! OUT/change.json                  ChangeRecord    (change, its own folder)
//! ```
//!
//! # Example
//! ```
//! use tunnelrecon_rundir::{RunDir, RunDirError};
//! let run = RunDir::new("/nonexistent/run");
//! assert!(run.sensor_json("lw-cam01-b00").ends_with("sensors/lw-cam01-b00.json"));
//! // a stage that has not run is an error that names it, not a panic or a null
//! match run.load_profile() {
//!     Err(e @ RunDirError::StageNotRun { .. }) => assert!(e.to_string().contains("profile")),
//!     other => panic!("{other:?}"),
//! }
//! ```
//!
//! # Versions
//! Every record carries `schema_version` (now 1; 2 for the profile.json of
//! a curved axis, [`PROFILE_CURVE_SCHEMA_VERSION`]). Files written before the
//! field existed read as version 1 (`#[serde(default)]`); a file with a
//! newer version than this build reads is [`RunDirError::NewerSchema`].
//! Adding a key keeps the version; renaming, removing or changing the
//! meaning of one raises it.
//!
//! # Numbers
//! JSON has no NaN: a non-finite number is written as `null`, and the
//! records read such `null`s back as NaN where a number can be undefined
//! (see [`tunnelrecon_geometry::serde_f64`]).

mod annotations;
mod change;
mod compare;
mod correction;
mod cracks;
mod error;
mod measure;
mod ortho;
mod profile;
mod seams;
mod sensor;
mod stage;
pub mod swept;

pub use annotations::{AnnotationFeature, AnnotationGeometry, AnnotationProperties, AnnotationsRecord};
pub use change::{BlockChange, ChangeRecord, CracksChange, OrthoChange, SectionChangeRow};
pub use compare::{
    C2cRecord, C2cSettings, CompareRecord, CompareReportParams, CompareReportRecord, CompareReportTiming, M3c2Record,
    M3c2Settings,
};
pub use correction::TrajectoryCorrectionRecord;
pub use cracks::{CrackFeature, CrackProperties, CracksRecord};
pub use error::{RunDirError, Stage};
pub use measure::{LineString, MeasureRecord, PolylineFeature, PolylineProperties, SquareProperties, WidthProperties};
pub use ortho::{OrthoLining, OrthoRecord, OrthoSeam, OrthoSeamsAt};
pub use profile::{AxisRecord, ProfileRecord};
pub use seams::{SeamInterval, SeamRecord, SeamsAt, SeamsRecord};
pub use sensor::{
    GaRecord, JointTieRecord, MountRecord, PairTieRecord, SensorRecord, SensorResidual, TieRecord, TieResidualRecord,
};
pub use stage::StageRecord;
use tunnelrecon_recon::ortho_lofted::{LoftedOrthoGeometry, OrthoSurface};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The record layout version this build writes (but for a curved axis'
/// profile.json, [`PROFILE_CURVE_SCHEMA_VERSION`]).
pub const SCHEMA_VERSION: u32 = 1;

/// profile.json's version on a curved axis (`axis.model` `"curve"` or
/// `"file"`): its blocks' frames are chords and its sections' centres are
/// relative to the centre line, which a version-1 reader would take for one
/// straight axis; so such a reader refuses it.
pub const PROFILE_CURVE_SCHEMA_VERSION: u32 = 2;

/// sensors/<image>.json's version for a whole-run image (with `mount`): its
/// block-frame pose is only its pose at scan line 0, which a version-1
/// reader would take for the pose of every line; so such a reader refuses it.
pub const SENSOR_MOUNT_SCHEMA_VERSION: u32 = 2;

/// sensors/<image>.json's version for a whole-run image calibrated on the
/// trajectory corrected from the ties (`mount.trajectory_correction`): its
/// mounting holds on the corrected trajectory only, which a version-2
/// reader would pose on the uncorrected one; so such a reader refuses it.
pub const SENSOR_CORRECTED_SCHEMA_VERSION: u32 = 3;

/// `schema_version` of a file written before the field existed.
pub(crate) fn schema_v1() -> u32 {
    1
}

/// A run folder: the one owner of its layout.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    /// the folder (`--out DIR`)
    pub root: PathBuf,
}

impl RunDir {
    /// The run folder at `root` (nothing is read or created).
    pub fn new(root: impl Into<PathBuf>) -> Self {
        RunDir { root: root.into() }
    }

    /// DIR/profile.json
    pub fn profile_json(&self) -> PathBuf {
        self.root.join("profile.json")
    }
    /// DIR/sections.csv
    pub fn sections_csv(&self) -> PathBuf {
        self.root.join("sections.csv")
    }
    /// DIR/blocks.csv
    pub fn blocks_csv(&self) -> PathBuf {
        self.root.join("blocks.csv")
    }
    /// DIR/sensors
    pub fn sensors_dir(&self) -> PathBuf {
        self.root.join("sensors")
    }
    /// DIR/sensors/<image>.json
    pub fn sensor_json(&self, image: &str) -> PathBuf {
        self.sensors_dir().join(format!("{image}.json"))
    }
    /// DIR/calibration.csv
    pub fn calibration_csv(&self) -> PathBuf {
        self.root.join("calibration.csv")
    }
    /// DIR/ties.csv: the tie points of the images calibrated by ties (docs/ties.md)
    pub fn ties_csv(&self) -> PathBuf {
        self.root.join("ties.csv")
    }
    /// DIR/ties-pairs.csv: the image-to-image ties of the overlapping images (docs/ties.md)
    pub fn ties_pairs_csv(&self) -> PathBuf {
        self.root.join("ties-pairs.csv")
    }
    /// DIR/trajectory-correction.json: the trajectory's correction from the ties (docs/ties.md)
    pub fn trajectory_correction_json(&self) -> PathBuf {
        self.root.join("trajectory-correction.json")
    }
    /// The trajectory's correction at `path` (a sensor file's
    /// `mount.trajectory_correction`), checked.
    ///
    /// # Errors
    /// Missing, unreadable, malformed, newer, or inconsistent (the key named).
    pub fn load_trajectory_correction(path: &Path) -> Result<TrajectoryCorrectionRecord, RunDirError> {
        let r: TrajectoryCorrectionRecord = load(path, Some(Stage::Calibrate), "trajectory correction")?;
        r.validate(path)?;
        Ok(r)
    }
    /// Write the trajectory's correction (atomically).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn save_trajectory_correction(&self, record: &TrajectoryCorrectionRecord) -> Result<PathBuf, RunDirError> {
        save(&self.trajectory_correction_json(), record)
    }
    /// DIR/clouds
    pub fn clouds_dir(&self) -> PathBuf {
        self.root.join("clouds")
    }
    /// DIR/clouds/<image>.<ext>: an image's cloud
    pub fn image_cloud(&self, image: &str, ext: &str) -> PathBuf {
        self.clouds_dir().join(format!("{image}.{ext}"))
    }
    /// DIR/clouds/block-KK.<ext>: a block's stitched cloud
    pub fn block_cloud(&self, block: usize, ext: &str) -> PathBuf {
        self.clouds_dir().join(format!("block-{block:02}.{ext}"))
    }
    /// DIR/clouds/block-KK-seams.json
    pub fn seams_json(&self, block: usize) -> PathBuf {
        self.clouds_dir().join(format!("block-{block:02}-seams.json"))
    }
    /// DIR/ortho
    pub fn ortho_dir(&self) -> PathBuf {
        self.root.join("ortho")
    }
    /// DIR/ortho/block-KK.tif
    pub fn ortho_tif(&self, block: usize) -> PathBuf {
        self.ortho_dir().join(format!("block-{block:02}.tif"))
    }
    /// DIR/ortho/block-KK-preview.png
    pub fn ortho_preview(&self, block: usize) -> PathBuf {
        self.ortho_dir().join(format!("block-{block:02}-preview.png"))
    }
    /// DIR/ortho/block-KK.json, the orthophoto's sidecar
    pub fn ortho_json(&self, block: usize) -> PathBuf {
        self.ortho_dir().join(format!("block-{block:02}.json"))
    }
    /// DIR/deviation (the design model's developed deviation maps)
    pub fn deviation_dir(&self) -> PathBuf {
        self.root.join("deviation")
    }
    /// DIR/deviation/block-KK.tif (int16 mm)
    pub fn deviation_tif(&self, block: usize) -> PathBuf {
        self.deviation_dir().join(format!("block-{block:02}.tif"))
    }
    /// DIR/deviation/block-KK.png, its colour preview
    pub fn deviation_png(&self, block: usize) -> PathBuf {
        self.deviation_dir().join(format!("block-{block:02}.png"))
    }
    /// DIR/compare
    pub fn compare_dir(&self) -> PathBuf {
        self.root.join("compare")
    }
    /// DIR/compare/block-KK.json
    pub fn compare_json(&self, block: usize) -> PathBuf {
        self.compare_dir().join(format!("block-{block:02}.json"))
    }
    /// DIR/cracks, where `run`'s cracks stage writes (`[cracks] enabled`)
    /// and the report looks for crack maps
    pub fn cracks_dir(&self) -> PathBuf {
        self.root.join("cracks")
    }
    /// DIR/figures
    pub fn figures_dir(&self) -> PathBuf {
        self.root.join("figures")
    }
    /// DIR/report.html
    pub fn report_html(&self) -> PathBuf {
        self.root.join("report.html")
    }
    /// DIR/annotations.geojson, the viewer's annotations
    pub fn annotations_geojson(&self) -> PathBuf {
        self.root.join("annotations.geojson")
    }
    /// DIR/view-cache, the viewer's tile pyramid (safe to delete)
    pub fn view_cache_dir(&self) -> PathBuf {
        self.root.join("view-cache")
    }
    /// Read DIR/annotations.geojson; an empty collection when there is none.
    ///
    /// # Errors
    /// Unreadable, malformed, newer.
    pub fn load_annotations(&self) -> Result<AnnotationsRecord, RunDirError> {
        let path = self.annotations_geojson();
        if !path.exists() {
            return Ok(AnnotationsRecord::default());
        }
        load(&path, None, "annotations file")
    }
    /// Write DIR/annotations.geojson (pretty JSON, atomically).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn save_annotations(&self, record: &AnnotationsRecord) -> Result<PathBuf, RunDirError> {
        save(&self.annotations_geojson(), record)
    }
    /// DIR/.stages, the stage records of `run`
    pub fn stages_dir(&self) -> PathBuf {
        self.root.join(".stages")
    }

    /// The images calibrated into this folder (the sensors/*.json), sorted.
    pub fn sensor_ids(&self) -> Vec<String> {
        let mut ids: Vec<String> = std::fs::read_dir(self.sensors_dir())
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .filter_map(|e| e.file_name().to_str().and_then(|n| n.strip_suffix(".json")).map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        ids.sort();
        ids
    }

    /// Whether image `id` is calibrated into this folder.
    ///
    /// # Errors
    /// [`RunDirError::StageNotRun`] when no image is ([`Stage::Calibrate`]),
    /// [`RunDirError::NotInRun`] with the calibrated ids when others are.
    pub fn check_image(&self, id: &str) -> Result<(), RunDirError> {
        if self.sensor_json(id).is_file() {
            return Ok(());
        }
        let known = self.sensor_ids();
        if known.is_empty() {
            return Err(RunDirError::StageNotRun { stage: Stage::Calibrate, path: self.sensors_dir() });
        }
        Err(RunDirError::NotInRun { what: "image", id: id.to_string(), known })
    }

    /// Read DIR/profile.json.
    ///
    /// # Errors
    /// Missing ([`Stage::Profile`] not run), unreadable, malformed, newer.
    pub fn load_profile(&self) -> Result<ProfileRecord, RunDirError> {
        load_up_to(&self.profile_json(), Some(Stage::Profile), "profile.json", PROFILE_CURVE_SCHEMA_VERSION)
    }
    /// Write DIR/profile.json (pretty JSON, atomically).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn save_profile(&self, record: &ProfileRecord) -> Result<PathBuf, RunDirError> {
        save(&self.profile_json(), record)
    }

    /// Read DIR/sensors/<image>.json.
    ///
    /// # Errors
    /// Missing ([`Stage::Calibrate`] not run for the image), unreadable, malformed, newer.
    pub fn load_sensor(&self, image: &str) -> Result<SensorRecord, RunDirError> {
        load_up_to(&self.sensor_json(image), Some(Stage::Calibrate), "sensor file", SENSOR_CORRECTED_SCHEMA_VERSION)
    }
    /// Write DIR/sensors/<record.image>.json.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn save_sensor(&self, record: &SensorRecord) -> Result<PathBuf, RunDirError> {
        save(&self.sensor_json(&record.image), record)
    }

    /// Read DIR/clouds/block-KK-seams.json.
    ///
    /// # Errors
    /// Missing ([`Stage::Reconstruct`] not run for the whole block), unreadable, malformed, newer.
    pub fn load_seams(&self, block: usize) -> Result<SeamsRecord, RunDirError> {
        load(&self.seams_json(block), Some(Stage::Reconstruct), "seams record")
    }
    /// Write DIR/clouds/block-KK-seams.json for `record.block`.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn save_seams(&self, record: &SeamsRecord) -> Result<PathBuf, RunDirError> {
        save(&self.seams_json(record.block), record)
    }

    /// Read DIR/ortho/block-KK.json.
    ///
    /// # Errors
    /// Missing ([`Stage::Ortho`] not run for the block), unreadable, malformed, newer.
    pub fn load_ortho(&self, block: usize) -> Result<OrthoRecord, RunDirError> {
        load(&self.ortho_json(block), Some(Stage::Ortho), "orthophoto record")
    }
    /// Write DIR/ortho/block-KK.json for `record.block`.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn save_ortho(&self, record: &OrthoRecord) -> Result<PathBuf, RunDirError> {
        save(&self.ortho_json(record.block), record)
    }

    /// The geometry of block `block`'s orthophoto, pixel <-> world: the
    /// sidecar's profile swept along the axis, or (when the sidecar names a
    /// lofted lining) the lining lofted through profile.json's curves of
    /// the block.
    ///
    /// # Errors
    /// A missing or malformed sidecar; a lofted ortho whose profile.json is
    /// missing or has no usable curves for the block.
    pub fn ortho_surface(&self, block: usize) -> Result<OrthoSurface, RunDirError> {
        let rec = self.load_ortho(block)?;
        if rec.lining.is_none() {
            return Ok(OrthoSurface::Prismatic(Box::new(rec.geometry)));
        }
        let g = rec.geometry;
        if rec.lining.as_ref().is_some_and(|l| l.surface == swept::SURFACE) {
            return Ok(OrthoSurface::Swept(tunnelrecon_recon::ortho_swept::SweptOrthoGeometry {
                resolution_m: g.resolution_m,
                chainage_origin_m: g.chainage_origin_m,
                arc_origin_m: g.arc_origin_m,
                lining: std::sync::Arc::new(swept::SweptLining::of_run(&self.root)?),
            }));
        }
        let lining = self.load_profile()?.lofted(block, g.frame).map_err(|problem| RunDirError::Inconsistent {
            path: self.profile_json(),
            key: "lining".into(),
            problem: format!(
                "block {block}'s orthophoto is developed on its lofted lining, which cannot be built: {problem}"
            ),
        })?;
        Ok(OrthoSurface::Lofted(LoftedOrthoGeometry {
            resolution_m: g.resolution_m,
            chainage_origin_m: g.chainage_origin_m,
            arc_origin_m: g.arc_origin_m,
            lining: std::sync::Arc::new(lining),
        }))
    }

    /// Read DIR/compare/block-KK.json.
    ///
    /// # Errors
    /// Missing ([`Stage::Compare`] not run), unreadable, malformed, newer.
    pub fn load_compare(&self, block: usize) -> Result<CompareRecord, RunDirError> {
        load(&self.compare_json(block), Some(Stage::Compare), "comparison record")
    }
    /// Write DIR/compare/block-KK.json for `record.block`.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn save_compare(&self, record: &CompareRecord) -> Result<PathBuf, RunDirError> {
        save(&self.compare_json(record.block), record)
    }
}

/// Read any record (e.g. a [`MeasureRecord`], or the twin's truth.json) from
/// `path`; `what` names it in errors ("truth.json").
///
/// # Errors
/// Missing or unreadable ([`RunDirError::Read`]), malformed, newer.
pub fn read_json<T: DeserializeOwned>(path: &Path, what: &'static str) -> Result<T, RunDirError> {
    load(path, None, what)
}

/// Write any record to `path`: pretty JSON, atomically.
///
/// # Errors
/// The file cannot be written.
pub fn write_json<T: Serialize>(path: &Path, record: &T) -> Result<PathBuf, RunDirError> {
    save(path, record)
}

/// The version field alone, read before the record so a newer file is
/// reported as newer, not as malformed.
#[derive(Deserialize)]
struct Version {
    #[serde(default = "schema_v1")]
    schema_version: u32,
}

fn load<T: DeserializeOwned>(path: &Path, stage: Option<Stage>, what: &'static str) -> Result<T, RunDirError> {
    load_up_to(path, stage, what, SCHEMA_VERSION)
}

/// [`load`] of a record whose newest version is `newest`.
fn load_up_to<T: DeserializeOwned>(
    path: &Path,
    stage: Option<Stage>,
    what: &'static str,
    newest: u32,
) -> Result<T, RunDirError> {
    let text = std::fs::read_to_string(path).map_err(|source| match stage {
        Some(stage) if source.kind() == std::io::ErrorKind::NotFound => {
            RunDirError::StageNotRun { stage, path: path.to_path_buf() }
        }
        _ => RunDirError::Read { path: path.to_path_buf(), source },
    })?;
    if let Ok(v) = serde_json::from_str::<Version>(&text) {
        if v.schema_version > newest {
            return Err(RunDirError::NewerSchema {
                path: path.to_path_buf(),
                found: v.schema_version,
                supported: newest,
            });
        }
    }
    serde_json::from_str(&text).map_err(|source| RunDirError::Malformed { path: path.to_path_buf(), what, source })
}

fn save<T: Serialize>(path: &Path, record: &T) -> Result<PathBuf, RunDirError> {
    let text = serde_json::to_string_pretty(record).map_err(|e| RunDirError::Write {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
    })?;
    write_atomic(path, text.as_bytes()).map_err(|source| RunDirError::Write { path: path.to_path_buf(), source })?;
    Ok(path.to_path_buf())
}

/// Create the folder, then the one atomic write of `tunnelrecon_core`
/// (`.NAME.PID.tmp` beside the file, synced, renamed; the survey's
/// stale-temp cleanup knows the temporary name).
fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)?;
        }
    }
    tunnelrecon_core::write_atomic(path, bytes)
}
