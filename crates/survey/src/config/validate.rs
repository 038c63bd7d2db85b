//! Raw survey.toml -> [`Survey`]: every value checked once (ranges, known
//! cameras, existing cloud files), units converted, paths resolved against
//! the file's folder.

use super::raw::{RawDesign, RawSurvey};
use super::unknown_keys::{check_keys, find_line};
use super::{
    AngleModel, Calibration, CalibrationMode, Camera, CloudFormat, Compare, Cracks, Image, LiningModel, MountSd,
    Output, PixelDirection, Survey, TrajectoryInput, WholeRun, DEFAULT_SECTION_SPACING_M,
};
use crate::alignment_file::read_alignment;
use crate::trajectory_file::{read_lines_table, read_trajectory};
use crate::SurveyError;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use tunnelrecon_camera::trajectory::Mount;
use tunnelrecon_geometry::design::{DesignProfile, DesignTemplate, Element};
use tunnelrecon_profile::{AxisHint, AxisModel, ProfileParams};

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
        let val = |key: &str, found: String, expected: &str| SurveyError::Setting {
            path: path.to_path_buf(),
            key: key.into(),
            found,
            expected: expected.into(),
        };
        let positive = |key: &str, v: f64| -> Result<f64, SurveyError> {
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(val(key, format!("{v}"), "a positive number"))
            }
        };

        let mut profile = ProfileParams::default();
        if let Some(l) = raw.block_length_m {
            profile.block_length_m = positive("block_length_m", l)?;
        }
        if let Some(a) = &raw.axis {
            profile.axis_model = match (a.model.as_deref(), &a.file) {
                (None | Some("line"), None) => AxisModel::Line,
                (None | Some("curve"), Some(f)) => AxisModel::Alignment(read_alignment(&dir.join(f))?),
                (Some("curve"), None) => AxisModel::Curve,
                (Some("line"), Some(_)) => {
                    return Err(val(
                        "axis.file",
                        "a design alignment with model = \"line\"".into(),
                        "model = \"curve\" (or no model) with a file, or no file",
                    ))
                }
                (Some(m), _) => {
                    return Err(val(
                        "axis.model",
                        format!("{m:?}"),
                        "\"line\" (straight blocks, the default) or \"curve\"",
                    ))
                }
            };
            match (a.start, a.end, &a.file) {
                (None, None, _) => {}
                (Some(_), Some(_), Some(_)) => {
                    return Err(val(
                        "axis.file",
                        "a design alignment and start/end".into(),
                        "either the file (its first row is chainage's origin) or start and end",
                    ))
                }
                (Some(start), Some(end), None) => {
                    if start.iter().chain(&end).any(|v| !v.is_finite()) {
                        return Err(val(
                            "axis",
                            format!("start {start:?}, end {end:?}"),
                            "finite coordinates for start and end",
                        ));
                    }
                    let d = ((end[0] - start[0]).powi(2) + (end[1] - start[1]).powi(2) + (end[2] - start[2]).powi(2))
                        .sqrt();
                    if d < 1.0 {
                        return Err(val(
                            "axis.end",
                            format!("{d:.3} m from axis.start"),
                            "two points at least a metre apart along the tunnel",
                        ));
                    }
                    profile.axis = Some(AxisHint { start, end });
                }
                (start, _, _) => {
                    return Err(val(
                        if start.is_some() { "axis.end" } else { "axis.start" },
                        "missing".into(),
                        "both start and end (world points along the tunnel), or neither",
                    ))
                }
            }
        }
        let rp = raw.profile.unwrap_or_default();
        let spacing = match rp.section_spacing_m {
            Some(s) => {
                let s = positive("profile.section_spacing_m", s)?;
                if s > profile.block_length_m {
                    return Err(val(
                        "profile.section_spacing_m",
                        format!("{s} m, longer than a block ({} m)", profile.block_length_m),
                        "a spacing within the block; lining curves are usually 0.2-1 m apart",
                    ));
                }
                s
            }
            None => DEFAULT_SECTION_SPACING_M,
        };
        let lining = match rp.model.as_deref() {
            None | Some("ellipse") => LiningModel::Ellipse,
            Some("measured") => LiningModel::Measured { section_spacing_m: spacing },
            Some("design") => {
                let Some(d) = &rp.design else {
                    return Err(val(
                        "profile.design",
                        "is missing".into(),
                        "the design template that model = \"design\" needs ([profile.design] with [[profile.design.element]] tables, see docs/formats.md)",
                    ));
                };
                design_model(path, d, spacing)?
            }
            Some(m) => {
                return Err(val(
                    "profile.model",
                    format!("{m:?}, not a lining model tunnelrecon knows"),
                    "\"ellipse\" (the paper's, default), \"measured\" (the LiDAR lining itself) or \"design\" (the measured lining and its deviation from [profile.design])",
                ))
            }
        };
        if rp.design.is_some() && !matches!(lining, LiningModel::Design { .. }) {
            return Err(val(
                "profile.design",
                format!("the design model's template, with model = {:?}", rp.model.as_deref().unwrap_or("ellipse")),
                "model = \"design\" with the table, or no table",
            ));
        }
        if lining != LiningModel::Ellipse && !profile.axis_model.is_line() {
            return Err(val(
                "axis.model",
                format!(
                    "a curved axis with [profile] model = {:?} (its lining curves are straight per block)",
                    rp.model.as_deref().unwrap_or("ellipse")
                ),
                "[axis] model = \"line\" with the measured or design model; the curved axis with the ellipse model",
            ));
        }
        if rp.section_spacing_m.is_some() && lining == LiningModel::Ellipse {
            return Err(val(
                "profile.section_spacing_m",
                "the measured and design models' curve spacing, with the ellipse model (which uses sections_per_block)"
                    .into(),
                "model = \"measured\" or \"design\" with the key, or no key",
            ));
        }
        if let Some(w) = rp.slice_width_m {
            profile.slice_width_m = positive("profile.slice_width_m", w)?;
            if w >= profile.block_length_m {
                return Err(val(
                    "profile.slice_width_m",
                    format!("{w} m, not shorter than the block ({} m)", profile.block_length_m),
                    "a slice shorter than the block",
                ));
            }
        }
        if let Some(n) = rp.sections_per_block {
            if n == 0 || n > 1000 {
                return Err(val("profile.sections_per_block", format!("{n}"), "a count between 1 and 1000"));
            }
            profile.sections_per_block = n;
        }
        if let Some(s) = rp.sector_deg {
            if s.iter().any(|v| !v.is_finite()) {
                return Err(val("profile.sector_deg", format!("{s:?}"), "two finite angles in degrees"));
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
            return Err(val("cloud.files", "an empty list".into(), "at least one LAS/LAZ/E57/PLY/XYZ file"));
        }
        let mut cloud_files = Vec::new();
        for (i, f) in raw.cloud.files.iter().enumerate() {
            let p = dir.join(f);
            if !p.is_file() {
                return Err(SurveyError::NoSuchFile {
                    path: path.to_path_buf(),
                    key: format!("cloud.files[{i}]"),
                    what: "cloud file".into(),
                    file: p,
                });
            }
            cloud_files.push(p);
        }

        let mut cameras = BTreeMap::new();
        for (name, c) in raw.cameras.unwrap_or_default() {
            let k = |s: &str| format!("cameras.{name}.{s}");
            if c.pixels < 2 {
                return Err(val(&k("pixels"), format!("{}", c.pixels), "at least 2 pixels"));
            }
            let pixel_direction = match c.pixel_direction.as_deref() {
                None | Some("ccw") => PixelDirection::Ccw,
                Some("cw") => PixelDirection::Cw,
                Some(o) => return Err(val(&k("pixel_direction"), format!("{o:?}"), "\"ccw\" or \"cw\"")),
            };
            let angle_model = match c.angle_model.as_deref() {
                None | Some("pinhole") => AngleModel::Pinhole,
                Some("linear") => AngleModel::Linear,
                Some(o) => return Err(val(&k("angle_model"), format!("{o:?}"), "\"pinhole\" or \"linear\"")),
            };
            if let Some(b) = c.bit_depth {
                if b != 8 && b != 16 {
                    return Err(val(&k("bit_depth"), format!("{b}"), "8 or 16"));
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
                    format!("camera {:?}, which has no [cameras.{}] section", im.camera, im.camera),
                    &format!(
                        "a camera of survey.toml (known: {})",
                        if known.is_empty() { "none".into() } else { known.join(", ") }
                    ),
                ));
            }
            if !ids.insert(im.id.clone()) {
                return Err(val(&k("id"), format!("{:?}, used by two images", im.id), "a unique id per image"));
            }
            if im.id.is_empty() || im.id.contains(['/', '\\']) {
                return Err(val(
                    &k("id"),
                    format!("{:?}", im.id),
                    "a non-empty name without slashes (it names output files)",
                ));
            }
            let whole_run = match (&im.lines, im.block) {
                (None, Some(_)) => {
                    if let Some(key) = [
                        ("mount_lever_arm_m", im.mount_lever_arm_m.is_some()),
                        ("mount_boresight_deg", im.mount_boresight_deg.is_some()),
                        ("mount_lever_arm_sd_m", im.mount_lever_arm_sd_m.is_some()),
                        ("mount_boresight_sd_deg", im.mount_boresight_sd_deg.is_some()),
                    ]
                    .iter()
                    .find_map(|(key, set)| set.then_some(*key))
                    {
                        return Err(val(
                            &k(key),
                            "a mounting's starting value on an image of one block".into(),
                            "the key on a whole-run image (lines = \"lines/ID.csv\", no block), or no key",
                        ));
                    }
                    None
                }
                (None, None) => {
                    return Err(val(
                        &k("block"),
                        "missing (and no lines table)".into(),
                        "block = N (an image of one block) or lines = \"lines/ID.csv\" with [trajectory] (a whole-run image)",
                    ))
                }
                (Some(_), Some(_)) => {
                    return Err(val(
                        &k("lines"),
                        "a lines table on an image of one block".into(),
                        "either block (and line_step_m) or lines with [trajectory] (a whole-run image, no block)",
                    ))
                }
                (Some(lines), None) => {
                    if raw.trajectory.is_none() {
                        return Err(val(
                            &k("lines"),
                            "a whole-run image without [trajectory]".into(),
                            "[trajectory] file = \"trajectory.csv\" (long images without a trajectory are not built yet, docs/trajectory.md)",
                        ));
                    }
                    for (key, set) in [
                        ("line_step_m", im.line_step_m.is_some()),
                        ("chainage_start_m", im.chainage_start_m.is_some()),
                    ] {
                        if set {
                            return Err(val(
                                &k(key),
                                "a block image's key on a whole-run image".into(),
                                "no such key: the lines table and the trajectory give every scan line's pose",
                            ));
                        }
                    }
                    let mount_start = both_or_neither(
                        &val,
                        &k,
                        [("mount_lever_arm_m", im.mount_lever_arm_m), ("mount_boresight_deg", im.mount_boresight_deg)],
                        "the starting mounting",
                        (f64::is_finite, "three finite numbers"),
                    )?
                    .map(|(l, b)| Mount { lever_arm_m: l, boresight_deg: b });
                    let mount_sd = both_or_neither(
                        &val,
                        &k,
                        [
                            ("mount_lever_arm_sd_m", im.mount_lever_arm_sd_m),
                            ("mount_boresight_sd_deg", im.mount_boresight_sd_deg),
                        ],
                        "the a-priori mounting's standard deviations",
                        (|x| x.is_finite() && x > 0.0, "three finite numbers above 0"),
                    )?
                    .map(|(l, b)| MountSd { lever_arm_m: l, boresight_deg: b });
                    if mount_sd.is_some() && mount_start.is_none() {
                        return Err(val(
                            &k("mount_lever_arm_sd_m"),
                            "standard deviations without the mounting they belong to".into(),
                            "mount_lever_arm_m and mount_boresight_deg (the measured mounting) with them, or neither sd key",
                        ));
                    }
                    let p = dir.join(lines);
                    if !p.is_file() {
                        return Err(SurveyError::NoSuchFile {
                            path: path.to_path_buf(),
                            key: k("lines"),
                            what: format!("lines table of image {}", im.id),
                            file: p,
                        });
                    }
                    let table = read_lines_table(&p)?;
                    Some(WholeRun { lines: p, table, mount_start, mount_sd })
                }
            };
            let line_step_m = match (im.block, im.line_step_m) {
                (Some(_), Some(s)) => Some(positive(&k("line_step_m"), s)?),
                (Some(_), None) => {
                    return Err(val(&k("line_step_m"), "missing".into(), "the along-track step (m per scan line)"))
                }
                (None, _) => None,
            };
            images.push(Image {
                id: im.id,
                file: dir.join(&im.file),
                camera: im.camera,
                block: im.block,
                line_step_m,
                chainage_start_m: im.chainage_start_m,
                targets: im.targets.map(|t| dir.join(t)),
                whole_run,
            });
        }
        let trajectory = match &raw.trajectory {
            None => None,
            Some(t) => {
                if !images.iter().any(|i| i.whole_run.is_some()) {
                    return Err(val(
                        "trajectory",
                        "a trajectory without whole-run images".into(),
                        "[[images]] with lines = \"lines/ID.csv\" and no block, or no [trajectory]",
                    ));
                }
                let p = dir.join(&t.file);
                if !p.is_file() {
                    return Err(SurveyError::NoSuchFile {
                        path: path.to_path_buf(),
                        key: "trajectory.file".into(),
                        what: "trajectory".into(),
                        file: p,
                    });
                }
                let trajectory = Arc::new(read_trajectory(&p)?);
                Some(TrajectoryInput { file: p, trajectory })
            }
        };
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
                    format!("{o:?}"),
                    "\"laz\", \"las\", \"ply\", \"xyz\" or \"none\" (no clouds)",
                ))
            }
        };
        let local_frame = match ro.frame.as_deref() {
            None | Some("world") => false,
            Some("local") => true,
            Some(o) => return Err(val("output.frame", format!("{o:?}"), "\"world\" or \"local\"")),
        };
        let every = ro.every.unwrap_or(1);
        if every == 0 {
            return Err(val("output.every", "0".into(), "1 (every pixel) or more"));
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
        let rk = raw.cracks.unwrap_or_default();
        let d = tunnelrecon_cracks::Params::default();
        let cracks = Cracks {
            enabled: rk.enabled.unwrap_or(false),
            high: positive("cracks.high", rk.high.unwrap_or(d.high))?,
            low: positive("cracks.low", rk.low.unwrap_or(d.low))?,
        };
        if cracks.low > cracks.high {
            return Err(val(
                "cracks.low",
                format!("{} above `cracks.high` {}", cracks.low, cracks.high),
                "a growth threshold at most the seed threshold",
            ));
        }
        let (mode, pair_ties, trajectory_correction) =
            raw.calibration.map_or((None, None, None), |c| (c.mode, c.pair_ties, c.trajectory_correction));
        let calibration =
            Calibration { pair_ties, trajectory_correction, ..calibration(path, text, mode.as_deref(), &images)? };
        if trajectory_correction == Some(true) {
            let line = find_line(text, Some("calibration"), "trajectory_correction")
                .map_or(String::new(), |l| format!(" (line {l})"));
            let tied = images.iter().filter(|i| calibration.mode_of(i).uses_ties()).count();
            if trajectory.is_none() || tied == 0 {
                return Err(val(
                    "calibration.trajectory_correction",
                    format!(
                        "true{line} with {}",
                        if trajectory.is_none() { "no [trajectory]" } else { "no whole-run image calibrated by ties" }
                    ),
                    "whole-run images calibrated by ties (mode \"ties\" or \"targets+ties\") and [trajectory]: the correction is estimated from their ties; or no key",
                ));
            }
        }
        Ok(Survey {
            path: path.to_path_buf(),
            dir,
            name: raw.name,
            cloud_files,
            profile,
            lining,
            cameras,
            images,
            output,
            compare,
            cracks,
            trajectory,
            calibration,
        })
    }
}

/// What an image calibrated by ties without its a-priori mounting is told.
pub(crate) const MOUNT_NEEDED: &str = "the a-priori mounting, mount_lever_arm_m and mount_boresight_deg (a rig drawing's: the tie matching searches +/-160 mm about it); or a targets CSV and mode = \"targets\"";

/// `[calibration] mode` checked (its line named), and what it needs of the
/// images: ties calibrate whole-run images, from their a-priori mounting.
fn calibration(path: &Path, text: &str, mode: Option<&str>, images: &[Image]) -> Result<Calibration, SurveyError> {
    let val = |key: String, found: String, expected: &str| SurveyError::Setting {
        path: path.to_path_buf(),
        key,
        found,
        expected: expected.into(),
    };
    let line = find_line(text, Some("calibration"), "mode").map_or(String::new(), |l| format!(" (line {l})"));
    let mode = match mode {
        None => None,
        Some("targets") => Some(CalibrationMode::Targets),
        Some("ties") => Some(CalibrationMode::Ties),
        Some("targets+ties") => Some(CalibrationMode::TargetsAndTies),
        Some(m) => {
            return Err(val(
                "calibration.mode".into(),
                format!("{m:?}{line}"),
                "\"targets\", \"ties\" or \"targets+ties\" (docs/ties.md), or no key (each image what it has: targets where listed, else ties)",
            ))
        }
    };
    let c = Calibration { mode, pair_ties: None, trajectory_correction: None };
    for (k, im) in images.iter().enumerate() {
        if im.whole_run.is_none() {
            if let Some(m) = c.mode.filter(|m| m.uses_ties()) {
                return Err(val(
                        "calibration.mode".into(),
                        format!("{:?}{line} with image {} of one block (images[{k}].block)", m.name(), im.id),
                        "whole-run images (lines = \"lines/ID.csv\" and [trajectory]) for ties: the matching poses every scan line; or mode = \"targets\"",
                    ));
            }
            continue;
        }
        // an explicit tie mode needs the a-priori mounting now; an image
        // without targets (no mode) is told so by the calibrate stage, so
        // that the other stages still read the survey
        let Some(m) = c.mode.filter(|m| m.uses_ties()) else { continue };
        if im.whole_run.as_ref().is_some_and(|w| w.mount_start.is_none()) {
            return Err(val(
                format!("images[{k}].mount_lever_arm_m"),
                format!("missing, for calibration mode {:?}{line}", m.name()),
                MOUNT_NEEDED,
            ));
        }
    }
    Ok(c)
}

/// `[profile.design]` into the design model: each element parsed on its
/// own (a bad one is named by its number, from 1), then the template
/// checked by [`DesignProfile::new`] (gaps, radii, sweeps: named by element).
fn design_model(path: &Path, d: &RawDesign, section_spacing_m: f64) -> Result<LiningModel, SurveyError> {
    let tables = d.element.as_deref().unwrap_or_default();
    let mut element = Vec::with_capacity(tables.len());
    for (i, t) in tables.iter().enumerate() {
        let e = Element::deserialize(toml::Value::Table(t.clone())).map_err(|e| SurveyError::Setting {
            path: path.to_path_buf(),
            key: format!("profile.design.element[{}]", i + 1),
            found: format!("element {}: {}", i + 1, e.to_string().trim_end()),
            expected:
                "an element of kind = \"line\" (from_m, to_m) or kind = \"arc\" (centre_m, radius_m, from_deg, to_deg)"
                    .into(),
        })?;
        element.push(e);
    }
    let template = DesignTemplate { closed: d.closed.unwrap_or(true), element };
    let design =
        DesignProfile::new(template).map_err(|source| SurveyError::Design { path: path.to_path_buf(), source })?;
    Ok(LiningModel::Design { section_spacing_m, design, fit_rotation: d.fit_rotation.unwrap_or(false) })
}

/// The values of two keys of three numbers each.
type TriplePair = ([f64; 3], [f64; 3]);

/// Two keys of three numbers each given both or neither (`what` they are),
/// every number passing `valid.0` (`valid.1` says what it must be); `val`
/// makes the error of a key (`k` its full name).
fn both_or_neither(
    val: &dyn Fn(&str, String, &str) -> SurveyError,
    k: &dyn Fn(&str) -> String,
    keys: [(&str, Option<[f64; 3]>); 2],
    what: &str,
    valid: (fn(f64) -> bool, &str),
) -> Result<Option<TriplePair>, SurveyError> {
    let [(ka, a), (kb, b)] = keys;
    match (a, b) {
        (None, None) => Ok(None),
        (Some(a), Some(b)) => {
            for (key, v) in [(ka, a), (kb, b)] {
                if !v.iter().all(|x| valid.0(*x)) {
                    return Err(val(&k(key), format!("{v:?}"), valid.1));
                }
            }
            Ok(Some((a, b)))
        }
        (a, _) => Err(val(
            &k(if a.is_some() { kb } else { ka }),
            "missing".into(),
            &format!("both {ka} and {kb} ({what}), or neither"),
        )),
    }
}
