//! `survey.toml`: parsed raw, checked for unknown keys (with a did-you-mean),
//! then validated once into [`Survey`]. Paths are relative to the file.
//!
//! ```toml
//! name = "A1 northbound"
//! block_length_m = 20.0
//! [axis]                      # optional
//! start = [350100.0, 4800200.0, 512.0]
//! end   = [350400.0, 4800300.0, 515.0]
//! # model = "curve"          # line (straight blocks, the default) | curve (a smooth
//! #                          # 3-D centre line through the section centres)
//! # file = "alignment.csv"   # or the design alignment: chainage_m,x,y,z (instead
//! #                          # of start/end), see alignment_file
//! [cloud]
//! files = ["mls/block-00.laz"]
//! [profile]
//! model = "ellipse"          # ellipse (the paper's) | measured (the LiDAR lining itself)
//!                            # | design (measured, and its deviation from [profile.design])
//! # section_spacing_m = 0.5  # measured/design: one lining curve every 0.5 m
//! # [profile.design]         # model = "design": the template, see geometry::design
//! # fit_rotation = false     # fit the template's rotation too (default: offset only)
//! # [[profile.design.element]]
//! # kind = "arc"             # or "line" with from_m, to_m
//! # centre_m = [0.0, 0.0]
//! # radius_m = 5.0
//! # from_deg = 0.0
//! # to_deg = 180.0
//! slice_width_m = 0.1
//! sections_per_block = 6
//! [cameras.cam01]
//! pixels = 6144
//! pixel_pitch_um = 7.0
//! focal_length_mm = 35.0
//! pixel_direction = "ccw"
//! [[images]]
//! id = "lw-cam01-b00"
//! file = "images/lw-cam01-b00.tif"
//! camera = "cam01"
//! block = 0
//! line_step_m = 0.001
//! chainage_start_m = 0.0
//! targets = "targets/lw-cam01-b00.csv"
//! [output]
//! format = "laz"          # laz | las | ply | xyz | none (no clouds: ortho and compare only)
//! every = 1
//! frame = "world"
//! ortho_resolution_m = 0.001
//! [compare]               # optional: the run's comparison with the MLS cloud (M3C2 radii)
//! normal_radius_m = 0.1
//! cylinder_radius_m = 0.05
//! max_depth_m = 0.3
//! core_spacing_m = 0.1
//! [cracks]                # optional: `run` also finds cracks on the orthos (DIR/cracks)
//! enabled = true
//! high = 0.08
//! low = 0.035
//! ```
//!
//! Split as las-rs keeps `raw/` apart from its validated types:
//! `raw` holds the serde structs as the file spells them, `unknown_keys`
//! refuses a key no table knows (with its line and a did-you-mean), and
//! `validate` turns the raw structs into a [`Survey`] that cannot be wrong.

mod raw;
mod unknown_keys;
mod validate;
pub(crate) use validate::MOUNT_NEEDED;

use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use tunnelrecon_camera::calibrate::mount::{MountParams, MountPrior};
use tunnelrecon_camera::trajectory::{LineTable, Mount, Trajectory};
use tunnelrecon_compare::m3c2::{M3c2Params, DEFAULT_CORE_SPACING_M};
use tunnelrecon_profile::ProfileParams;

/// Direction in which the ray angle grows along the sensor line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum PixelDirection {
    /// counter-clockwise (the default: beta grows with the pixel index)
    Ccw,
    /// clockwise
    Cw,
}

/// Pixel-to-angle model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum AngleModel {
    /// 1D pinhole with radial distortion (the default)
    Pinhole,
    /// the paper's linear model
    Linear,
}

/// A line-scan camera, validated.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Camera {
    /// name (the `[cameras.NAME]` table)
    pub name: String,
    /// pixels on the line
    pub pixels: u32,
    /// pixel pitch (um)
    pub pixel_pitch_um: f64,
    /// focal length (mm)
    pub focal_length_mm: f64,
    /// principal point (px), default (n-1)/2
    pub principal_point_px: f64,
    /// radial distortion
    pub k1: f64,
    /// radial distortion
    pub k2: f64,
    /// pixel direction
    pub pixel_direction: PixelDirection,
    /// angle model
    pub angle_model: AngleModel,
    /// view angle for the linear model (deg); default from the pinhole geometry
    pub view_angle_deg: Option<f64>,
    /// expected bit depth of the images, if stated
    pub bit_depth: Option<u8>,
}

/// An image of the survey, validated (its files are checked by the stages
/// that read them). Either an image of one block (`block` and
/// `line_step_m`, the paper's) or a whole-run image (`whole_run`: its lines
/// table, the poses from `[trajectory]`), never both.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Image {
    /// id
    pub id: String,
    /// the TIFF
    pub file: PathBuf,
    /// camera name (exists in [`Survey::cameras`])
    pub camera: String,
    /// block index (an image of one block); `None` for a whole-run image
    pub block: Option<usize>,
    /// along-track step (m per scan line; an image of one block)
    pub line_step_m: Option<f64>,
    /// chainage of scan line 0, a starting value
    pub chainage_start_m: Option<f64>,
    /// targets CSV
    pub targets: Option<PathBuf>,
    /// a whole-run image: its lines table and mounting's starting values
    /// (absent for an image of one block, so that its settings hash is
    /// today's)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub whole_run: Option<WholeRun>,
}

/// What a whole-run image has instead of a block (docs/trajectory.md).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WholeRun {
    /// the `lines = "lines/ID.csv"` table (`line,time_s`)
    pub lines: PathBuf,
    /// the table, read and checked (rows increasing)
    #[serde(skip)]
    pub table: LineTable,
    /// `mount_lever_arm_m` / `mount_boresight_deg`: the calibration's
    /// starting values (else its own plane-and-resection start)
    pub mount_start: Option<Mount>,
    /// `mount_lever_arm_sd_m` / `mount_boresight_sd_deg`: the starting
    /// values' standard deviations, making them an a-priori mounting of the
    /// adjustment (absent: not serialized, the settings hash is today's)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mount_sd: Option<MountSd>,
}

/// The standard deviations of a measured mounting (docs/trajectory.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MountSd {
    /// of the lever arm, per axis (m)
    pub lever_arm_m: [f64; 3],
    /// of the boresight, per angle (deg)
    pub boresight_deg: [f64; 3],
}

impl WholeRun {
    /// The calibration's parameters: the defaults, with the a-priori
    /// mounting when survey.toml gives its standard deviations.
    pub fn mount_params(&self) -> MountParams {
        let prior = self.mount_start.zip(self.mount_sd).map(|(mount, sd)| MountPrior {
            mount,
            lever_arm_sd_m: sd.lever_arm_m,
            boresight_sd_deg: sd.boresight_deg,
        });
        MountParams { prior, ..MountParams::default() }
    }
}

/// `[trajectory]`: the vehicle's INS output, read and checked.
#[derive(Debug, Clone)]
pub struct TrajectoryInput {
    /// the file (`[trajectory] file`, resolved)
    pub file: PathBuf,
    /// its rows
    pub trajectory: Arc<Trajectory>,
}

/// Cloud output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum CloudFormat {
    /// LAZ (default)
    Laz,
    /// LAS
    Las,
    /// binary PLY
    Ply,
    /// ASCII
    Xyz,
    /// no clouds: `run` makes the orthophotos and the comparison only
    None,
}

impl CloudFormat {
    /// File extension.
    pub fn ext(self) -> &'static str {
        match self {
            CloudFormat::Laz => "laz",
            CloudFormat::Las => "las",
            CloudFormat::Ply => "ply",
            CloudFormat::Xyz => "xyz",
            CloudFormat::None => "",
        }
    }
}

/// The `[output]` table, validated.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Output {
    /// cloud format
    pub format: CloudFormat,
    /// keep pixels whose row and column are multiples of this
    pub every: u32,
    /// world (default) or local (x, c, y) coordinates
    pub local_frame: bool,
    /// orthophoto resolution (m/px)
    pub ortho_resolution_m: f64,
    /// flatten intensity per row against the illumination fall-off
    pub flatten_illumination: bool,
}

/// The `[compare]` table, validated: the M3C2 of `run`'s compare stage.
#[derive(Debug, Clone, PartialEq)]
pub struct Compare {
    /// M3C2 parameters; their orientation is set per block (toward its
    /// axis), and one normal radius, `normal_radius_m` (default
    /// [`M3c2Params::default`])
    pub m3c2: M3c2Params,
    /// spacing of the core points on the reconstruction (m), default
    /// [`DEFAULT_CORE_SPACING_M`]
    pub core_spacing_m: f64,
}

impl Default for Compare {
    fn default() -> Self {
        Compare { m3c2: M3c2Params::default(), core_spacing_m: DEFAULT_CORE_SPACING_M }
    }
}

/// The `[cracks]` table, validated: `run`'s optional cracks stage (the
/// detector of `tunnelrecon cracks` on every block's ortho, into DIR/cracks).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cracks {
    /// whether `run` finds cracks (default false: the stage is skipped)
    pub enabled: bool,
    /// hysteresis seed threshold on the ridge response (`cracks --high`)
    pub high: f64,
    /// hysteresis growth threshold (`cracks --low`)
    pub low: f64,
}

impl Default for Cracks {
    fn default() -> Self {
        let d = tunnelrecon_cracks::Params::default();
        Cracks { enabled: false, high: d.high, low: d.low }
    }
}

/// `[profile] section_spacing_m` when not given: a lining curve every 0.5 m
/// (SPEC.md, "Lining models"; a profile scanner's usual spacing).
pub const DEFAULT_SECTION_SPACING_M: f64 = 0.5;

/// The lining model that carries the pixels (`[profile] model`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "model", rename_all = "lowercase")]
pub enum LiningModel {
    /// the paper's: one ellipse per block, its representative section (default)
    Ellipse,
    /// the LiDAR lining itself: a measured curve every `section_spacing_m`,
    /// interpolated between curves along the chainage
    Measured {
        /// distance between lining curves along the chainage (m)
        section_spacing_m: f64,
    },
    /// the measured lining carries the pixels (as [`LiningModel::Measured`]);
    /// on every curve the design template is placed at its best fit and the
    /// lining's deviation from it measured (`[profile.design]`)
    Design {
        /// distance between lining curves, so between deviation sections (m)
        section_spacing_m: f64,
        /// the checked template, unplaced (its own frame)
        design: tunnelrecon_geometry::design::DesignProfile,
        /// fit the template's rotation as well as its offset
        /// (`[profile.design] fit_rotation`, default `false`)
        fit_rotation: bool,
    },
}

impl LiningModel {
    /// Whether the pixels ride on the measured lining's curves (the
    /// measured and the design models).
    pub fn uses_lining_curves(&self) -> bool {
        !matches!(self, LiningModel::Ellipse)
    }
}

/// `[calibration] mode`: what a whole-run image's mounting is calibrated
/// from (docs/ties.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum CalibrationMode {
    /// its targets alone (`calibrate_mount`, docs/trajectory.md)
    #[serde(rename = "targets")]
    Targets,
    /// image-to-cloud tie points on the MLS intensity alone, from the
    /// a-priori mounting; too weak a texture is an error naming the image
    #[serde(rename = "ties")]
    Ties,
    /// ties and targets in one adjustment; too weak a texture falls back
    /// to the targets alone, with a warning naming the image
    #[serde(rename = "targets+ties")]
    TargetsAndTies,
}

impl CalibrationMode {
    /// The name survey.toml spells.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationMode::Targets => "targets",
            CalibrationMode::Ties => "ties",
            CalibrationMode::TargetsAndTies => "targets+ties",
        }
    }
    /// Whether the image is matched against the cloud.
    pub fn uses_ties(self) -> bool {
        self != CalibrationMode::Targets
    }
}

/// The `[calibration]` table, validated.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Calibration {
    /// `mode`; `None`: what each image has (targets where it lists a
    /// targets CSV, else ties)
    pub mode: Option<CalibrationMode>,
    /// `pair_ties`: whether the whole-run images calibrated by ties whose
    /// linings overlap are matched to each other and adjusted jointly
    /// (docs/ties.md, "Part 2"); `None`: yes
    pub pair_ties: Option<bool>,
    /// `trajectory_correction`: whether the calibrate stage estimates a
    /// smooth correction of the body's position from the ties of every
    /// image calibrated by ties, with their mountings (docs/ties.md, "A
    /// smooth correction of the trajectory"); `None`: no
    pub trajectory_correction: Option<bool>,
}

impl Calibration {
    /// Whether overlapping images calibrated by ties are tied to each other.
    pub fn uses_pair_ties(&self) -> bool {
        self.pair_ties != Some(false)
    }
    /// Whether the trajectory is corrected from the ties.
    pub fn corrects_trajectory(&self) -> bool {
        self.trajectory_correction == Some(true)
    }
}

impl Calibration {
    /// The mode of `im` ([`Survey::calibration_mode`]).
    pub fn mode_of(&self, im: &Image) -> CalibrationMode {
        match (self.mode, &im.whole_run, &im.targets) {
            (_, None, _) => CalibrationMode::Targets,
            (Some(m), Some(_), _) => m,
            (None, Some(_), Some(_)) => CalibrationMode::Targets,
            (None, Some(_), None) => CalibrationMode::Ties,
        }
    }
}

/// A validated survey.
#[derive(Debug, Clone)]
pub struct Survey {
    /// the survey.toml file
    pub path: PathBuf,
    /// its folder (paths are relative to it)
    pub dir: PathBuf,
    /// survey name
    pub name: String,
    /// cloud files, resolved and existing
    pub cloud_files: Vec<PathBuf>,
    /// profile parameters (block length, slices, robust fit, axis)
    pub profile: ProfileParams,
    /// the lining model that carries the pixels (`[profile] model`)
    pub lining: LiningModel,
    /// cameras by name
    pub cameras: BTreeMap<String, Camera>,
    /// images
    pub images: Vec<Image>,
    /// output settings
    pub output: Output,
    /// the compare stage's settings
    pub compare: Compare,
    /// the optional cracks stage's settings
    pub cracks: Cracks,
    /// `[trajectory]`, with whole-run images
    pub trajectory: Option<TrajectoryInput>,
    /// `[calibration]`: what the whole-run images' mountings are calibrated from
    pub calibration: Calibration,
}

impl Survey {
    /// The images of one block (not the whole-run ones).
    pub fn block_images(&self) -> impl Iterator<Item = &Image> {
        self.images.iter().filter(|i| i.block.is_some())
    }
    /// The calibration mode of `im`: `[calibration] mode`, else what the
    /// image has (a targets CSV: targets; none: ties); an image of one
    /// block is calibrated from its targets.
    pub fn calibration_mode(&self, im: &Image) -> CalibrationMode {
        self.calibration.mode_of(im)
    }
    /// Whether any image is calibrated with ties.
    pub fn uses_ties(&self) -> bool {
        self.images.iter().any(|i| self.calibration_mode(i).uses_ties())
    }
    /// Whether any image is a whole-run image.
    pub fn has_whole_run_images(&self) -> bool {
        self.images.iter().any(|i| i.whole_run.is_some())
    }
    /// Refuse a stage (`what`) that is not built for whole-run images, when
    /// the survey has one (before anything is written).
    ///
    /// # Errors
    /// [`crate::SurveyError::WholeRunNotBuilt`] naming survey.toml and the first whole-run image.
    pub fn refuse_whole_run(&self, what: &str) -> Result<(), crate::SurveyError> {
        match self.images.iter().find(|i| i.whole_run.is_some()) {
            Some(im) => Err(crate::SurveyError::WholeRunNotBuilt {
                file: self.path.clone(),
                image: im.id.clone(),
                what: what.to_string(),
            }),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SurveyError;

    /// survey.toml in `dir` (with its cloud file) parsed, `extra` appended.
    fn survey_in(dir: &std::path::Path, extra: &str) -> Result<Survey, SurveyError> {
        std::fs::create_dir_all(dir.join("mls")).unwrap();
        std::fs::write(dir.join("mls/a.laz"), b"").unwrap();
        let text = format!("name = \"t\"\n[cloud]\nfiles = [\"mls/a.laz\"]\n{extra}");
        Survey::parse(&dir.join("survey.toml"), &text)
    }

    /// The same in a folder of its own, removed after the parse.
    fn survey(extra: &str) -> Result<Survey, SurveyError> {
        survey_in(tempfile::tempdir().unwrap().path(), extra)
    }

    #[test]
    fn the_axis_model_and_its_file_are_checked() {
        use tunnelrecon_profile::AxisModel;
        assert_eq!(survey("").unwrap().profile.axis_model, AxisModel::Line);
        assert_eq!(survey("[axis]\nmodel = \"line\"\n").unwrap().profile.axis_model, AxisModel::Line);
        assert_eq!(survey("[axis]\nmodel = \"curve\"\n").unwrap().profile.axis_model, AxisModel::Curve);
        let key = |e: SurveyError| match e {
            SurveyError::Setting { key, .. } => key,
            other => panic!("{other:?}"),
        };
        assert_eq!(key(survey("[axis]\nmodel = \"spline\"\n").unwrap_err()), "axis.model");
        assert_eq!(key(survey("[axis]\nstart = [0.0, 0.0, 0.0]\n").unwrap_err()), "axis.end");
        let e = survey("[axis]\nmodel = \"curve\"\n[profile]\nmodel = \"measured\"\n").unwrap_err();
        assert!(e.to_string().contains("straight per block"), "{e}");
        // the file, relative to survey.toml; a bad row is named by its line
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let survey = |extra: &str| survey_in(dir, extra);
        std::fs::write(dir.join("alignment.csv"), "chainage_m,x,y,z\n0,0,0,0\n10,10,0,0.1\n20,20,0,0.2\n").unwrap();
        match survey("[axis]\nfile = \"alignment.csv\"\n").unwrap().profile.axis_model {
            AxisModel::Alignment(rows) => assert_eq!(rows[2], (20.0, [20.0, 0.0, 0.2])),
            other => panic!("{other:?}"),
        }
        let e = survey("[axis]\nfile = \"alignment.csv\"\nmodel = \"line\"\n").unwrap_err();
        assert_eq!(key(e), "axis.file");
        std::fs::write(dir.join("alignment.csv"), "chainage_m,x,y,z\n0,0,0,0\n10,10,0,0.1\n5,20,0,0.2\n").unwrap();
        let e = survey("[axis]\nfile = \"alignment.csv\"\n").unwrap_err();
        assert!(matches!(e, SurveyError::Line { line: 4, .. }) && e.to_string().contains("alignment.csv"), "{e}");
    }

    /// The test folder with a trajectory (`traj.csv`) and a lines table
    /// (`l.csv`) for whole-run images; the camera `c` of such an image.
    fn whole_run_files() -> (tempfile::TempDir, &'static str) {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let h = "time_s,x,y,z,roll_deg,pitch_deg,heading_deg\n";
        std::fs::write(dir.join("traj.csv"), format!("{h}0.0,1,2,3,0,0,90\n1.0,2,2,3,0,0,90\n")).unwrap();
        std::fs::write(dir.join("l.csv"), "line,time_s\n0,0.1\n100,0.2\n").unwrap();
        (tmp, "[cameras.c]\npixels = 512\npixel_pitch_um = 84.0\nfocal_length_mm = 35.0\n")
    }

    #[test]
    fn whole_run_images_are_read_and_their_keys_checked() {
        let (tmp, cam) = whole_run_files();
        let dir = tmp.path();
        let survey = |extra: &str| survey_in(dir, extra);
        let img = |extra: &str| format!("{cam}[[images]]\nid = \"a\"\nfile = \"a.tif\"\ncamera = \"c\"\n{extra}");
        let ok = survey(&format!("[trajectory]\nfile = \"traj.csv\"\n{}", img("lines = \"l.csv\"\n"))).unwrap();
        let im = &ok.images[0];
        let w = im.whole_run.as_ref().unwrap();
        assert_eq!((im.block, im.line_step_m, w.mount_start), (None, None, None));
        assert_eq!(w.table.lines(), 0.0..100.0);
        assert_eq!(ok.trajectory.as_ref().unwrap().trajectory.span(), (0.0, 1.0));
        let m = survey(&format!(
            "[trajectory]\nfile = \"traj.csv\"\n{}",
            img("lines = \"l.csv\"\nmount_lever_arm_m = [0.8, 1.5, 2.0]\nmount_boresight_deg = [159.0, 0.0, 0.0]\n")
        ))
        .unwrap();
        assert_eq!(m.images[0].whole_run.as_ref().unwrap().mount_start.unwrap().lever_arm_m, [0.8, 1.5, 2.0]);
        let key = |text: String| match survey(&text).unwrap_err() {
            SurveyError::Setting { key, .. } => key,
            other => panic!("{other:?}"),
        };
        let t = "[trajectory]\nfile = \"traj.csv\"\n";
        assert_eq!(key(img("lines = \"l.csv\"\n")), "images[0].lines", "no [trajectory]");
        assert_eq!(key(format!("{t}{}", img("lines = \"l.csv\"\nblock = 0\n"))), "images[0].lines");
        assert_eq!(key(format!("{t}{}", img("lines = \"l.csv\"\nline_step_m = 0.005\n"))), "images[0].line_step_m");
        assert_eq!(
            key(format!("{t}{}", img("lines = \"l.csv\"\nmount_lever_arm_m = [0.0, 0.0, 0.0]\n"))),
            "images[0].mount_boresight_deg"
        );
        assert_eq!(
            key(img("block = 0\nline_step_m = 0.005\nmount_lever_arm_m = [0.0, 0.0, 0.0]\n")),
            "images[0].mount_lever_arm_m"
        );
        assert_eq!(key(img("")), "images[0].block");
        assert_eq!(key(format!("{t}{}", img("block = 0\nline_step_m = 0.005\n"))), "trajectory");
        // a bad row is named by its file and line
        std::fs::write(dir.join("l2.csv"), "line,time_s\n0,0.1\n100,0.05\n").unwrap();
        let e = survey(&format!("{t}{}", img("lines = \"l2.csv\"\n"))).unwrap_err();
        assert!(matches!(e, SurveyError::Line { line: 3, .. }) && e.to_string().contains("l2.csv"), "{e}");
        let e = survey(&format!("[trajectory]\nfile = \"nope.csv\"\n{}", img("lines = \"l.csv\"\n"))).unwrap_err();
        assert!(matches!(&e, SurveyError::NoSuchFile { key, .. } if key == "trajectory.file"), "{e:?}");
        let e = survey("[trajectory]\nfiel = \"t.csv\"\n").unwrap_err().to_string();
        assert!(e.contains("did you mean `file`"), "{e}");

        // [calibration] mode: each image what it has without the key
        let mount = "mount_lever_arm_m = [0.8, 1.5, 2.0]\nmount_boresight_deg = [159.0, 0.0, 0.0]\n";
        assert_eq!((ok.calibration.mode, ok.calibration_mode(&ok.images[0])), (None, CalibrationMode::Ties));
        let tg = survey(&format!("{t}{}", img("lines = \"l.csv\"\ntargets = \"t.csv\"\n"))).unwrap();
        assert_eq!(tg.calibration_mode(&tg.images[0]), CalibrationMode::Targets);
        let both = survey(&format!(
            "[calibration]\nmode = \"targets+ties\"\n{t}{}",
            img(&format!("lines = \"l.csv\"\ntargets = \"t.csv\"\n{mount}"))
        ))
        .unwrap();
        assert_eq!(both.calibration_mode(&both.images[0]), CalibrationMode::TargetsAndTies);
        // a bad mode named with its line; ties on an image of one block; ties without the mounting
        let e = survey(&format!("[calibration]\nmode = \"tie\"\n{t}{}", img("lines = \"l.csv\"\n"))).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("`calibration.mode`: \"tie\" (line 5)") && m.contains("\"targets+ties\""), "{m}");
        let block = img("block = 0\nline_step_m = 0.005\n");
        let e = survey(&format!("[calibration]\nmode = \"ties\"\n{block}")).unwrap_err().to_string();
        assert!(e.contains("calibration.mode") && e.contains("image a of one block"), "{e}");
        assert_eq!(
            key(format!("[calibration]\nmode = \"ties\"\n{t}{}", img("lines = \"l.csv\"\n"))),
            "images[0].mount_lever_arm_m"
        );
        // mode = "targets" on an image of one block is the default's
        assert!(survey(&format!("[calibration]\nmode = \"targets\"\n{block}")).is_ok());
    }

    #[test]
    fn the_a_priori_mountings_sds_are_read_and_checked() {
        let (tmp, cam) = whole_run_files();
        let survey = |extra: &str| survey_in(tmp.path(), extra);
        let t = "[trajectory]\nfile = \"traj.csv\"\n";
        let img = |extra: &str| format!("{t}{cam}[[images]]\nid = \"a\"\nfile = \"a.tif\"\ncamera = \"c\"\n{extra}");
        let mount = "lines = \"l.csv\"\nmount_lever_arm_m = [0.8, 1.5, 2.0]\nmount_boresight_deg = [159.0, 0.0, 0.0]\n";
        let sd = "mount_lever_arm_sd_m = [0.003, 0.003, 0.005]\nmount_boresight_sd_deg = [0.5, 0.5, 0.5]\n";
        let ok = survey(&img(&format!("{mount}{sd}"))).unwrap();
        let w = ok.images[0].whole_run.as_ref().unwrap();
        assert_eq!(w.mount_sd, Some(MountSd { lever_arm_m: [0.003, 0.003, 0.005], boresight_deg: [0.5; 3] }));
        let prior = w.mount_params().prior.unwrap();
        assert_eq!((prior.mount, prior.lever_arm_sd_m), (w.mount_start.unwrap(), [0.003, 0.003, 0.005]));
        // without the sd keys: no prior, and the settings as today's (no `mount_sd` serialized)
        let plain = survey(&img(mount)).unwrap();
        let pw = plain.images[0].whole_run.as_ref().unwrap();
        assert_eq!((pw.mount_sd, pw.mount_params().prior), (None, None));
        assert!(!serde_json::to_string(pw).unwrap().contains("mount_sd"));
        let refused = |text: String| match survey(&text).unwrap_err() {
            // a Setting error: the CLI's exit 2
            e @ SurveyError::Setting { .. } => e.to_string(),
            other => panic!("{other:?}"),
        };
        for (extra, key, says) in [
            ("mount_lever_arm_sd_m = [0.003, 0.003, 0.003]\n", "images[0].mount_boresight_sd_deg", "missing"),
            ("mount_boresight_sd_deg = [0.5, 0.5, 0.5]\n", "images[0].mount_lever_arm_sd_m", "missing"),
            (
                "mount_lever_arm_sd_m = [0.003, 0.0, 0.003]\nmount_boresight_sd_deg = [0.5, 0.5, 0.5]\n",
                "images[0].mount_lever_arm_sd_m",
                "above 0",
            ),
            (
                "mount_lever_arm_sd_m = [0.003, 0.003, 0.003]\nmount_boresight_sd_deg = [0.5, -0.5, 0.5]\n",
                "images[0].mount_boresight_sd_deg",
                "above 0",
            ),
        ] {
            let m = refused(img(&format!("{mount}{extra}")));
            assert!(m.contains(key) && m.contains(says), "{m}");
        }
        // the sds without the mounting they belong to; on an image of one block
        let m = refused(img(&format!("lines = \"l.csv\"\n{sd}")));
        assert!(m.contains("images[0].mount_lever_arm_sd_m") && m.contains("the mounting they belong to"), "{m}");
        let block = format!(
            "{cam}[[images]]\nid = \"a\"\nfile = \"a.tif\"\ncamera = \"c\"\nblock = 0\nline_step_m = 0.005\n{sd}"
        );
        let m = refused(block);
        assert!(m.contains("images[0].mount_lever_arm_sd_m") && m.contains("one block"), "{m}");
    }

    #[test]
    fn unknown_key_has_line_and_suggestion() {
        let e = survey("[profile]\nslice_widht_m = 0.1\n").unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("line 5") && m.contains("slice_widht_m") && m.contains("did you mean `slice_width_m`"),
            "{m}"
        );
        let e = survey("[cameras.cam01]\npixels = 6144\npixel_pitch_um = 7.0\nfocal_lenght_mm = 35.0\n").unwrap_err();
        assert!(e.to_string().contains("focal_length_mm"), "{e}");
        let e = survey("[outptu]\nformat = \"laz\"\n").unwrap_err();
        assert!(e.to_string().contains("did you mean `output`"), "{e}");
    }

    #[test]
    fn wrong_types_and_values_are_named() {
        let dir = std::env::temp_dir();
        let e = Survey::parse(&dir.join("s.toml"), "name = \"t\"\nblock_length_m = \"twenty\"\n[cloud]\nfiles = []\n")
            .unwrap_err();
        assert!(matches!(e, SurveyError::Syntax { .. }) && e.to_string().contains("block_length_m"), "{e}");
        let e = survey("[profile]\nslice_width_m = -1\n").unwrap_err();
        assert!(e.to_string().contains("profile.slice_width_m"), "{e}");
        // a program can act on the key, the value and what is expected
        match &e {
            SurveyError::Setting { key, found, expected, .. } => {
                assert_eq!(
                    (key.as_str(), found.as_str(), expected.as_str()),
                    ("profile.slice_width_m", "-1", "a positive number")
                )
            }
            other => panic!("{other:?}"),
        }
        let e = survey("[output]\nformat = \"tif\"\n").unwrap_err();
        assert!(
            matches!(&e, SurveyError::Setting { key, found, .. } if key == "output.format" && found == "\"tif\""),
            "{e:?}"
        );
        assert!(
            e.to_string().ends_with(
                "`output.format`: \"tif\"; expected \"laz\", \"las\", \"ply\", \"xyz\" or \"none\" (no clouds)"
            ),
            "{e}"
        );
        let e = survey("[[images]]\nid = \"x\"\nfile = \"a.tif\"\ncamera = \"nope\"\nblock = 0\nline_step_m = 0.001\n")
            .unwrap_err();
        assert!(e.to_string().contains("images[0].camera") && e.to_string().contains("[cameras.nope]"), "{e}");
        let ok = survey("[profile]\nsections_per_block = 3\n[output]\nformat = \"ply\"\n").unwrap();
        assert_eq!(ok.profile.sections_per_block, 3);
        assert_eq!(ok.output.format, CloudFormat::Ply);
    }

    #[test]
    fn the_lining_model_and_its_spacing() {
        assert_eq!(survey("").unwrap().lining, LiningModel::Ellipse);
        assert_eq!(
            survey("[profile]\nmodel = \"measured\"\n").unwrap().lining,
            LiningModel::Measured { section_spacing_m: DEFAULT_SECTION_SPACING_M }
        );
        let m = survey("[profile]\nmodel = \"measured\"\nsection_spacing_m = 0.25\n").unwrap();
        assert_eq!(m.lining, LiningModel::Measured { section_spacing_m: 0.25 });
        let e = survey("[profile]\nmodel = \"egg\"\n").unwrap_err().to_string();
        assert!(e.contains("profile.model") && e.contains("\"measured\""), "{e}");
        let e = survey("[profile]\nsection_spacing_m = 0.5\n").unwrap_err().to_string();
        assert!(e.contains("profile.section_spacing_m") && e.contains("model = \"measured\""), "{e}");
        let e = survey("[profile]\nmodel = \"measured\"\nsection_spacing_m = 0\n").unwrap_err().to_string();
        assert!(e.contains("profile.section_spacing_m") && e.contains("positive"), "{e}");
    }

    #[test]
    fn the_design_template_is_checked_at_load_naming_the_element() {
        let arc = |c: [f64; 2], r: f64, a: f64, b: f64| {
            format!("[[profile.design.element]]\nkind = \"arc\"\ncentre_m = [{:?}, {:?}]\nradius_m = {r:?}\nfrom_deg = {a:?}\nto_deg = {b:?}\n", c[0], c[1])
        };
        let horseshoe = |crown_y: f64| {
            format!(
                "[profile]\nmodel = \"design\"\n[profile.design]\nclosed = false\n{}{}{}",
                arc([-1.0, 0.0], 6.0, -30.0, 0.0),
                arc([0.0, crown_y], 5.0, 0.0, 180.0),
                arc([1.0, 0.0], 6.0, 180.0, 210.0)
            )
        };
        let ok = survey(&horseshoe(0.0)).unwrap();
        let LiningModel::Design { section_spacing_m, design, fit_rotation } = &ok.lining else {
            panic!("{:?}", ok.lining)
        };
        assert_eq!((*section_spacing_m, *fit_rotation, design.template().element.len()), (0.5, false, 3));
        // the crown 12 mm too high: it does not meet the right wall
        let e = survey(&horseshoe(0.012)).unwrap_err();
        assert!(matches!(e, SurveyError::Design { .. }), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("profile.design") && e.contains("element 2 (arc) does not meet element 1"), "{e}");
        let e = survey("[profile]\nmodel = \"design\"\n[[profile.design.element]]\nkind = \"arc\"\nradius_m = 1.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("profile.design.element[1]") && e.contains("centre_m"), "{e}");
        let e = survey("[profile]\nmodel = \"design\"\n").unwrap_err().to_string();
        assert!(e.contains("profile.design") && e.contains("is missing"), "{e}");
        let e = survey(&horseshoe(0.0).replace("model = \"design\"", "model = \"measured\"")).unwrap_err().to_string();
        assert!(e.contains("profile.design") && e.contains("model = \"design\""), "{e}");
        let e =
            survey(&horseshoe(0.0).replace("radius_m = 5.0", "radius_m = 5.0\nradius = 1")).unwrap_err().to_string();
        assert!(e.contains("radius") && e.contains("did you mean `radius_m`"), "{e}");
    }

    #[test]
    fn the_cracks_table_is_optional_off_by_default_and_checked() {
        assert_eq!(survey("").unwrap().cracks, Cracks::default());
        assert!(!Cracks::default().enabled);
        let on = survey("[cracks]\nenabled = true\nhigh = 0.1\n").unwrap().cracks;
        assert_eq!((on.enabled, on.high, on.low), (true, 0.1, Cracks::default().low));
        let e = survey("[cracks]\nhigh = 0.02\n").unwrap_err().to_string();
        assert!(e.contains("`cracks.low`") && e.contains("above `cracks.high` 0.02"), "{e}");
        let e = survey("[cracks]\nlow = -1\n").unwrap_err().to_string();
        assert!(e.contains("`cracks.low`") && e.contains("a positive number"), "{e}");
        let e = survey("[cracks]\nenable = true\n").unwrap_err().to_string();
        assert!(e.contains("[cracks]") && e.contains("did you mean `enabled`"), "{e}");
    }

    #[test]
    fn the_compare_table_is_optional_checked_and_defaults_to_m3c2s() {
        let none = survey("").unwrap();
        assert_eq!(none.compare, Compare::default());
        assert_eq!(none.compare.m3c2.normal_radii_m, vec![0.1]);
        assert_eq!((none.compare.m3c2.cylinder_radius_m, none.compare.m3c2.max_depth_m), (0.05, 0.3));
        assert_eq!(none.compare.core_spacing_m, 0.1);
        let set = survey("[compare]\nnormal_radius_m = 0.2\nmax_depth_m = 0.5\n").unwrap();
        assert_eq!(set.compare.m3c2.normal_radii_m, vec![0.2]);
        assert_eq!((set.compare.m3c2.cylinder_radius_m, set.compare.m3c2.max_depth_m), (0.05, 0.5));
        let e = survey("[compare]\ncylinder_radius = 0.05\n").unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("line 5") && m.contains("[compare]") && m.contains("did you mean `cylinder_radius_m`"),
            "{m}"
        );
        let e = survey("[compare]\ncore_spacing_m = 0\n").unwrap_err();
        assert!(e.to_string().contains("compare.core_spacing_m"), "{e}");
    }

    #[test]
    fn missing_cloud_file_is_named() {
        let dir = std::env::temp_dir();
        let e = Survey::parse(&dir.join("s.toml"), "name = \"t\"\n[cloud]\nfiles = [\"nope.laz\"]\n").unwrap_err();
        assert!(e.to_string().contains("cloud.files[0]") && e.to_string().contains("nope.laz"), "{e}");
        assert!(
            matches!(&e, SurveyError::NoSuchFile { key, file, .. } if key == "cloud.files[0]" && *file == dir.join("nope.laz")),
            "{e:?}"
        );
        let e = Survey::parse(&dir.join("s.toml"), "name = \"t\"\n").unwrap_err();
        assert!(e.to_string().contains("cloud"), "{e}");
    }
}
