//! `survey.toml`: parsed raw, checked for unknown keys (with a did-you-mean),
//! then validated once into [`Survey`]. Paths are relative to the file.
//!
//! ```toml
//! name = "A1 northbound"
//! block_length_m = 20.0
//! [axis]                      # optional
//! start = [350100.0, 4800200.0, 512.0]
//! end   = [350400.0, 4800300.0, 515.0]
//! [cloud]
//! files = ["mls/block-00.laz"]
//! [profile]
//! model = "ellipse"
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
//! ```

use crate::SurveyError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tunnelrecon_compare::m3c2::{M3c2Params, DEFAULT_CORE_SPACING_M};
use tunnelrecon_profile::{AxisHint, ProfileParams};

const ROOT_KEYS: &[&str] =
    &["name", "block_length_m", "axis", "cloud", "profile", "cameras", "images", "output", "compare"];
const AXIS_KEYS: &[&str] = &["start", "end"];
const CLOUD_KEYS: &[&str] = &["files"];
const PROFILE_KEYS: &[&str] =
    &["model", "slice_width_m", "sections_per_block", "sector_deg", "ransac_threshold_m", "inlier_sigmas", "seed"];
const CAMERA_KEYS: &[&str] = &[
    "pixels",
    "pixel_pitch_um",
    "focal_length_mm",
    "principal_point_px",
    "k1",
    "k2",
    "pixel_direction",
    "angle_model",
    "view_angle_deg",
    "bit_depth",
];
const IMAGE_KEYS: &[&str] = &["id", "file", "camera", "block", "line_step_m", "chainage_start_m", "targets"];
const OUTPUT_KEYS: &[&str] = &["format", "every", "frame", "ortho_resolution_m", "flatten_illumination"];
const COMPARE_KEYS: &[&str] = &["normal_radius_m", "cylinder_radius_m", "max_depth_m", "core_spacing_m"];

#[derive(Deserialize)]
struct RawSurvey {
    name: String,
    block_length_m: Option<f64>,
    axis: Option<RawAxis>,
    cloud: RawCloud,
    profile: Option<RawProfile>,
    cameras: Option<BTreeMap<String, RawCamera>>,
    images: Option<Vec<RawImage>>,
    output: Option<RawOutput>,
    compare: Option<RawCompare>,
}

#[derive(Deserialize)]
struct RawAxis {
    start: [f64; 3],
    end: [f64; 3],
}

#[derive(Deserialize)]
struct RawCloud {
    files: Vec<String>,
}

#[derive(Deserialize, Default)]
struct RawProfile {
    model: Option<String>,
    slice_width_m: Option<f64>,
    sections_per_block: Option<usize>,
    sector_deg: Option<[f64; 2]>,
    ransac_threshold_m: Option<f64>,
    inlier_sigmas: Option<f64>,
    seed: Option<u64>,
}

#[derive(Deserialize)]
struct RawCamera {
    pixels: u32,
    pixel_pitch_um: f64,
    focal_length_mm: f64,
    principal_point_px: Option<f64>,
    k1: Option<f64>,
    k2: Option<f64>,
    pixel_direction: Option<String>,
    angle_model: Option<String>,
    view_angle_deg: Option<f64>,
    bit_depth: Option<u8>,
}

#[derive(Deserialize)]
struct RawImage {
    id: String,
    file: String,
    camera: String,
    block: usize,
    line_step_m: f64,
    chainage_start_m: Option<f64>,
    targets: Option<String>,
}

#[derive(Deserialize, Default)]
struct RawOutput {
    format: Option<String>,
    every: Option<u32>,
    frame: Option<String>,
    ortho_resolution_m: Option<f64>,
    flatten_illumination: Option<bool>,
}

#[derive(Deserialize, Default)]
struct RawCompare {
    normal_radius_m: Option<f64>,
    cylinder_radius_m: Option<f64>,
    max_depth_m: Option<f64>,
    core_spacing_m: Option<f64>,
}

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
/// that read them).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Image {
    /// id
    pub id: String,
    /// the TIFF
    pub file: PathBuf,
    /// camera name (exists in [`Survey::cameras`])
    pub camera: String,
    /// block index
    pub block: usize,
    /// along-track step (m per scan line)
    pub line_step_m: f64,
    /// chainage of scan line 0, a starting value
    pub chainage_start_m: Option<f64>,
    /// targets CSV
    pub targets: Option<PathBuf>,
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
    /// cameras by name
    pub cameras: BTreeMap<String, Camera>,
    /// images
    pub images: Vec<Image>,
    /// output settings
    pub output: Output,
    /// the compare stage's settings
    pub compare: Compare,
}

/// The known key nearest to `key` by Levenshtein distance (`strsim`), if
/// near enough to be a typo; ties go to the alphabetically first.
fn suggest(key: &str, known: &[&str]) -> Option<String> {
    known
        .iter()
        .map(|k| (strsim::levenshtein(key, k), *k))
        .filter(|(d, k)| *d <= 3.max(k.len() / 3))
        .min()
        .map(|(_, k)| k.to_string())
}

/// Line of `key = ` after the header of `table` (1-based), best effort.
fn find_line(text: &str, header: Option<&str>, key: &str) -> Option<usize> {
    let mut in_table = header.is_none();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.starts_with('[') {
            in_table = header.is_some_and(|h| t.trim_start_matches('[').trim_end_matches(']').trim() == h);
            continue;
        }
        if in_table {
            let k = t.split('=').next().unwrap_or("").trim().trim_matches('"');
            if k == key && t.contains('=') {
                return Some(i + 1);
            }
        }
    }
    None
}

fn check_keys(path: &Path, text: &str, value: &toml::Table) -> Result<(), SurveyError> {
    let check = |t: &toml::Table, known: &[&str], table: &str, header: Option<&str>| -> Result<(), SurveyError> {
        for k in t.keys() {
            if !known.contains(&k.as_str()) {
                return Err(SurveyError::UnknownKey {
                    path: path.to_path_buf(),
                    line: find_line(text, header, k),
                    key: k.clone(),
                    table: table.to_string(),
                    suggestion: suggest(k, known),
                    expected: known.join(", "),
                });
            }
        }
        Ok(())
    };
    check(value, ROOT_KEYS, "the top level", None)?;
    for (name, keys) in [
        ("axis", AXIS_KEYS),
        ("cloud", CLOUD_KEYS),
        ("profile", PROFILE_KEYS),
        ("output", OUTPUT_KEYS),
        ("compare", COMPARE_KEYS),
    ] {
        if let Some(toml::Value::Table(t)) = value.get(name) {
            check(t, keys, &format!("[{name}]"), Some(name))?;
        }
    }
    if let Some(toml::Value::Table(cams)) = value.get("cameras") {
        for (cam, v) in cams {
            if let toml::Value::Table(t) = v {
                let h = format!("cameras.{cam}");
                check(t, CAMERA_KEYS, &format!("[{h}]"), Some(&h))?;
            }
        }
    }
    if let Some(toml::Value::Array(imgs)) = value.get("images") {
        for (i, v) in imgs.iter().enumerate() {
            if let toml::Value::Table(t) = v {
                check(t, IMAGE_KEYS, &format!("[[images]] #{}", i + 1), Some("[images]"))?;
            }
        }
    }
    Ok(())
}

impl Survey {
    /// Read, check and validate a survey.toml.
    ///
    /// # Errors
    /// Unreadable file, TOML syntax, unknown keys, wrong types, values out
    /// of range, missing cloud files, images naming unknown cameras.
    pub fn load(path: &Path) -> Result<Survey, SurveyError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| SurveyError::Read { path: path.to_path_buf(), source })?;
        Self::parse(path, &text)
    }

    /// Validate survey.toml text as if read from `path`.
    ///
    /// # Errors
    /// As [`Survey::load`].
    pub fn parse(path: &Path, text: &str) -> Result<Survey, SurveyError> {
        let syntax = |e: toml::de::Error| SurveyError::Syntax {
            path: path.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        };
        let table: toml::Table = toml::from_str(text).map_err(syntax)?;
        check_keys(path, text, &table)?;
        let raw: RawSurvey = toml::from_str(text).map_err(syntax)?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let val =
            |key: &str, message: String| SurveyError::Value { path: path.to_path_buf(), key: key.into(), message };
        let positive = |key: &str, v: f64| -> Result<f64, SurveyError> {
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(val(key, format!("{v} must be a positive number")))
            }
        };

        let mut profile = ProfileParams::default();
        if let Some(l) = raw.block_length_m {
            profile.block_length_m = positive("block_length_m", l)?;
        }
        if let Some(a) = &raw.axis {
            if a.start.iter().chain(&a.end).any(|v| !v.is_finite()) {
                return Err(val("axis", "start and end must be finite coordinates".into()));
            }
            let d =
                ((a.end[0] - a.start[0]).powi(2) + (a.end[1] - a.start[1]).powi(2) + (a.end[2] - a.start[2]).powi(2))
                    .sqrt();
            if d < 1.0 {
                return Err(val(
                    "axis.end",
                    format!("is {d:.3} m from axis.start; give two points at least a metre apart along the tunnel"),
                ));
            }
            profile.axis = Some(AxisHint { start: a.start, end: a.end });
        }
        let rp = raw.profile.unwrap_or_default();
        if let Some(m) = &rp.model {
            if m != "ellipse" {
                return Err(val(
                    "profile.model",
                    format!("{m:?} is not a profile model tunnelrecon fits yet; expected \"ellipse\""),
                ));
            }
        }
        if let Some(w) = rp.slice_width_m {
            profile.slice_width_m = positive("profile.slice_width_m", w)?;
            if w >= profile.block_length_m {
                return Err(val(
                    "profile.slice_width_m",
                    format!("{w} m must be shorter than the block ({} m)", profile.block_length_m),
                ));
            }
        }
        if let Some(n) = rp.sections_per_block {
            if n == 0 || n > 1000 {
                return Err(val("profile.sections_per_block", format!("{n} must be between 1 and 1000")));
            }
            profile.sections_per_block = n;
        }
        if let Some(s) = rp.sector_deg {
            if s.iter().any(|v| !v.is_finite()) {
                return Err(val("profile.sector_deg", "must be two finite angles in degrees".into()));
            }
            profile.robust.sector_deg = Some(s);
        }
        if let Some(t) = rp.ransac_threshold_m {
            profile.robust.ransac_threshold_m = positive("profile.ransac_threshold_m", t)?;
        }
        if let Some(s) = rp.inlier_sigmas {
            profile.robust.inlier_sigmas = positive("profile.inlier_sigmas", s)?;
        }
        if let Some(s) = rp.seed {
            profile.robust.seed = s;
        }

        if raw.cloud.files.is_empty() {
            return Err(val("cloud.files", "is empty; list at least one LAS/LAZ/E57/PLY/XYZ file".into()));
        }
        let mut cloud_files = Vec::new();
        for (i, f) in raw.cloud.files.iter().enumerate() {
            let p = dir.join(f);
            if !p.is_file() {
                return Err(val(
                    &format!("cloud.files[{i}]"),
                    format!("{} does not exist or is not a file", p.display()),
                ));
            }
            cloud_files.push(p);
        }

        let mut cameras = BTreeMap::new();
        for (name, c) in raw.cameras.unwrap_or_default() {
            let k = |s: &str| format!("cameras.{name}.{s}");
            if c.pixels < 2 {
                return Err(val(&k("pixels"), format!("{} must be at least 2", c.pixels)));
            }
            let pixel_direction = match c.pixel_direction.as_deref() {
                None | Some("ccw") => PixelDirection::Ccw,
                Some("cw") => PixelDirection::Cw,
                Some(o) => return Err(val(&k("pixel_direction"), format!("{o:?}; expected \"ccw\" or \"cw\""))),
            };
            let angle_model = match c.angle_model.as_deref() {
                None | Some("pinhole") => AngleModel::Pinhole,
                Some("linear") => AngleModel::Linear,
                Some(o) => return Err(val(&k("angle_model"), format!("{o:?}; expected \"pinhole\" or \"linear\""))),
            };
            if let Some(b) = c.bit_depth {
                if b != 8 && b != 16 {
                    return Err(val(&k("bit_depth"), format!("{b}; expected 8 or 16")));
                }
            }
            let cam = Camera {
                name: name.clone(),
                pixels: c.pixels,
                pixel_pitch_um: positive(&k("pixel_pitch_um"), c.pixel_pitch_um)?,
                focal_length_mm: positive(&k("focal_length_mm"), c.focal_length_mm)?,
                principal_point_px: c.principal_point_px.unwrap_or((c.pixels as f64 - 1.0) / 2.0),
                k1: c.k1.unwrap_or(0.0),
                k2: c.k2.unwrap_or(0.0),
                pixel_direction,
                angle_model,
                view_angle_deg: c.view_angle_deg.map(|v| positive(&k("view_angle_deg"), v)).transpose()?,
                bit_depth: c.bit_depth,
            };
            cameras.insert(name, cam);
        }
        let mut images = Vec::new();
        let mut ids = std::collections::BTreeSet::new();
        for (i, im) in raw.images.unwrap_or_default().into_iter().enumerate() {
            let k = |s: &str| format!("images[{i}].{s}");
            if !cameras.contains_key(&im.camera) {
                let known: Vec<&str> = cameras.keys().map(String::as_str).collect();
                return Err(val(
                    &k("camera"),
                    format!(
                        "camera {:?} has no [cameras.{}] section (known: {})",
                        im.camera,
                        im.camera,
                        if known.is_empty() { "none".into() } else { known.join(", ") }
                    ),
                ));
            }
            if !ids.insert(im.id.clone()) {
                return Err(val(&k("id"), format!("{:?} is used by two images; ids must be unique", im.id)));
            }
            if im.id.is_empty() || im.id.contains(['/', '\\']) {
                return Err(val(
                    &k("id"),
                    format!("{:?} must be a non-empty name without slashes (it names output files)", im.id),
                ));
            }
            images.push(Image {
                id: im.id,
                file: dir.join(&im.file),
                camera: im.camera,
                block: im.block,
                line_step_m: positive(&k("line_step_m"), im.line_step_m)?,
                chainage_start_m: im.chainage_start_m,
                targets: im.targets.map(|t| dir.join(t)),
            });
        }
        let ro = raw.output.unwrap_or_default();
        let format = match ro.format.as_deref() {
            None | Some("laz") => CloudFormat::Laz,
            Some("las") => CloudFormat::Las,
            Some("ply") => CloudFormat::Ply,
            Some("xyz") => CloudFormat::Xyz,
            Some("none") => CloudFormat::None,
            Some(o) => {
                return Err(val(
                    "output.format",
                    format!("{o:?}; expected \"laz\", \"las\", \"ply\", \"xyz\" or \"none\" (no clouds)"),
                ))
            }
        };
        let local_frame = match ro.frame.as_deref() {
            None | Some("world") => false,
            Some("local") => true,
            Some(o) => return Err(val("output.frame", format!("{o:?}; expected \"world\" or \"local\""))),
        };
        let every = ro.every.unwrap_or(1);
        if every == 0 {
            return Err(val("output.every", "0; expected 1 (every pixel) or more".into()));
        }
        let output = Output {
            format,
            every,
            local_frame,
            ortho_resolution_m: positive("output.ortho_resolution_m", ro.ortho_resolution_m.unwrap_or(0.001))?,
            flatten_illumination: ro.flatten_illumination.unwrap_or(false),
        };
        let rc = raw.compare.unwrap_or_default();
        let mut compare = Compare::default();
        if let Some(r) = rc.normal_radius_m {
            compare.m3c2.normal_radii_m = vec![positive("compare.normal_radius_m", r)?];
        }
        if let Some(r) = rc.cylinder_radius_m {
            compare.m3c2.cylinder_radius_m = positive("compare.cylinder_radius_m", r)?;
        }
        if let Some(d) = rc.max_depth_m {
            compare.m3c2.max_depth_m = positive("compare.max_depth_m", d)?;
        }
        if let Some(s) = rc.core_spacing_m {
            compare.core_spacing_m = positive("compare.core_spacing_m", s)?;
        }
        Ok(Survey {
            path: path.to_path_buf(),
            dir,
            name: raw.name,
            cloud_files,
            profile,
            cameras,
            images,
            output,
            compare,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn survey(extra: &str) -> Result<Survey, SurveyError> {
        let dir = std::env::temp_dir().join(format!("tr-survey-test-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("mls")).unwrap();
        std::fs::write(dir.join("mls/a.laz"), b"").unwrap();
        let text = format!("name = \"t\"\n[cloud]\nfiles = [\"mls/a.laz\"]\n{extra}");
        Survey::parse(&dir.join("survey.toml"), &text)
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
    fn suggestions_are_the_nearest_key_within_the_typo_limit() {
        assert_eq!(suggest("slice_widht_m", PROFILE_KEYS).as_deref(), Some("slice_width_m"));
        assert_eq!(suggest("fil", IMAGE_KEYS).as_deref(), Some("file"));
        assert_eq!(suggest("evry", OUTPUT_KEYS).as_deref(), Some("every"));
        // a tie at distance 1 goes to the alphabetically first
        assert_eq!(suggest("k3", CAMERA_KEYS).as_deref(), Some("k1"));
        // too far from every key: no guess (limit max(3, len/3))
        assert_eq!(suggest("colour_palette", OUTPUT_KEYS), None);
        assert_eq!(suggest("zzzz", AXIS_KEYS), None);
    }

    #[test]
    fn wrong_types_and_values_are_named() {
        let dir = std::env::temp_dir();
        let e = Survey::parse(&dir.join("s.toml"), "name = \"t\"\nblock_length_m = \"twenty\"\n[cloud]\nfiles = []\n")
            .unwrap_err();
        assert!(matches!(e, SurveyError::Syntax { .. }) && e.to_string().contains("block_length_m"), "{e}");
        let e = survey("[profile]\nslice_width_m = -1\n").unwrap_err();
        assert!(e.to_string().contains("profile.slice_width_m"), "{e}");
        let e = survey("[[images]]\nid = \"x\"\nfile = \"a.tif\"\ncamera = \"nope\"\nblock = 0\nline_step_m = 0.001\n")
            .unwrap_err();
        assert!(e.to_string().contains("images[0].camera") && e.to_string().contains("[cameras.nope]"), "{e}");
        let ok = survey("[profile]\nsections_per_block = 3\n[output]\nformat = \"ply\"\n").unwrap();
        assert_eq!(ok.profile.sections_per_block, 3);
        assert_eq!(ok.output.format, CloudFormat::Ply);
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
        let e = Survey::parse(&dir.join("s.toml"), "name = \"t\"\n").unwrap_err();
        assert!(e.to_string().contains("cloud"), "{e}");
    }
}
