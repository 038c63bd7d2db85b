//! The key check: every table's keys against the keys it knows, before
//! serde sees the file (serde would ignore an unknown key silently). A typo
//! is refused with its line and the nearest known key.

use crate::SurveyError;
use std::path::Path;

pub(super) const ROOT_KEYS: &[&str] = &[
    "name",
    "block_length_m",
    "axis",
    "cloud",
    "profile",
    "cameras",
    "images",
    "output",
    "compare",
    "cracks",
    "trajectory",
    "calibration",
];
pub(super) const CALIBRATION_KEYS: &[&str] = &["mode", "pair_ties", "trajectory_correction"];
pub(super) const TRAJECTORY_KEYS: &[&str] = &["file"];
pub(super) const AXIS_KEYS: &[&str] = &["start", "end", "model", "file"];
pub(super) const CLOUD_KEYS: &[&str] = &["files"];
pub(super) const PROFILE_KEYS: &[&str] = &[
    "model",
    "section_spacing_m",
    "slice_width_m",
    "sections_per_block",
    "sector_deg",
    "ransac_threshold_m",
    "inlier_sigmas",
    "seed",
    "design",
];
pub(super) const DESIGN_KEYS: &[&str] = &["closed", "fit_rotation", "element"];
pub(super) const ELEMENT_KEYS: &[&str] = &["kind", "from_m", "to_m", "centre_m", "radius_m", "from_deg", "to_deg"];
pub(super) const CAMERA_KEYS: &[&str] = &[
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
pub(super) const IMAGE_KEYS: &[&str] = &[
    "id",
    "file",
    "camera",
    "block",
    "line_step_m",
    "chainage_start_m",
    "targets",
    "lines",
    "mount_lever_arm_m",
    "mount_boresight_deg",
    "mount_lever_arm_sd_m",
    "mount_boresight_sd_deg",
];
pub(super) const OUTPUT_KEYS: &[&str] = &["format", "every", "frame", "ortho_resolution_m", "flatten_illumination"];
pub(super) const CRACKS_KEYS: &[&str] = &["enabled", "high", "low"];
pub(super) const COMPARE_KEYS: &[&str] = &["normal_radius_m", "cylinder_radius_m", "max_depth_m", "core_spacing_m"];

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
pub(super) fn find_line(text: &str, header: Option<&str>, key: &str) -> Option<usize> {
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

/// Refuse the first key of any table of `value` that its table does not know.
pub(super) fn check_keys(path: &Path, text: &str, value: &toml::Table) -> Result<(), SurveyError> {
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
        ("cracks", CRACKS_KEYS),
        ("trajectory", TRAJECTORY_KEYS),
        ("calibration", CALIBRATION_KEYS),
    ] {
        if let Some(toml::Value::Table(t)) = value.get(name) {
            check(t, keys, &format!("[{name}]"), Some(name))?;
        }
    }
    let design = value.get("profile").and_then(|p| p.get("design"));
    if let Some(toml::Value::Table(d)) = design {
        check(d, DESIGN_KEYS, "[profile.design]", Some("profile.design"))?;
        if let Some(toml::Value::Array(els)) = d.get("element") {
            for (i, v) in els.iter().enumerate() {
                if let toml::Value::Table(t) = v {
                    check(
                        t,
                        ELEMENT_KEYS,
                        &format!("[[profile.design.element]] #{}", i + 1),
                        Some("[profile.design.element]"),
                    )?;
                }
            }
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
