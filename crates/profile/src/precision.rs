//! The coordinate resolution of a cloud file, and the single-precision check.
//!
//! Why: common tools write E57 or PLY coordinates as 32-bit floats. At map
//! magnitudes such a float steps by 31 mm at E 351 000 and by 0.5 m at
//! N 4 812 000: the lining is sampled on a coarse grid and a section's
//! robust fit oscillates, with a message that blames the fit. The profile
//! stage reads the resolution from the data, before any fit, and says what
//! is wrong and how to fix it.
//!
//! # Algorithm
//! Per axis, the resolution of a sample (the first [`SAMPLE_POINTS`] points
//! of a file) is the smallest non-zero difference between its sorted
//! distinct values. It is a storage limit when single precision explains it:
//! at most twice the spacing of 32-bit floats at the sample's largest
//! magnitude on that axis. (Planar profiles laid exactly along an axis also
//! step coarsely, by their spacing; that is where the data are, not how they
//! are stored, and is not flagged.) A storage limit coarser than
//! [`PRECISION_ERROR_M`] (10 mm: a few such steps across a 0.1 m slice leave
//! no lining to fit at the paper's 2-3 mm accuracy) is an error; one coarser
//! than [`PRECISION_WARN_M`] (1.5 mm) a warning. Integer-millimetre data
//! step by 1 mm and pass silently.

use crate::ProfileError;
use tunnelrecon_cloud::PointChunk;

/// Points of each file whose coordinates the check reads (the first ones).
pub const SAMPLE_POINTS: usize = 65_536;
/// A storage resolution coarser than this is refused (m).
pub const PRECISION_ERROR_M: f64 = 0.010;
/// A storage resolution coarser than this is warned about (m).
pub const PRECISION_WARN_M: f64 = 0.0015;

/// The resolution of one axis of a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisResolution {
    /// the axis: `'x'`, `'y'` or `'z'`
    pub axis: char,
    /// the smallest non-zero step between distinct values (m); `None`
    /// with fewer than two distinct values
    pub step_m: Option<f64>,
    /// the largest magnitude of the axis' values (m)
    pub magnitude_m: f64,
    /// whether the step is what 32-bit floats store at that magnitude (or
    /// finer): a storage limit, not the data's layout
    pub single_precision: bool,
}

/// The spacing of 32-bit floats at `magnitude_m` (m).
fn f32_spacing_m(magnitude_m: f64) -> f64 {
    let f = magnitude_m.abs() as f32;
    if !f.is_finite() {
        return f64::INFINITY;
    }
    (f32::from_bits(f.to_bits() + 1) as f64) - f as f64
}

/// The resolution of one axis' values (see the module docs).
pub fn axis_resolution(axis: char, values: &[f64]) -> AxisResolution {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    let step_m = v.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0).min_by(f64::total_cmp);
    let magnitude_m = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let single_precision = step_m.is_some_and(|s| s <= 2.0 * f32_spacing_m(magnitude_m));
    AxisResolution { axis, step_m, magnitude_m, single_precision }
}

/// Check the sample of the file `name` (see the module docs).
///
/// # Returns
/// The warnings (one per axis whose resolution allows a fit but is coarser
/// than millimetres), each naming the file and the axis.
///
/// # Errors
/// [`ProfileError::Precision`] for the first axis too coarse to fit.
pub fn check_sample(name: &str, sample: &PointChunk) -> Result<Vec<String>, ProfileError> {
    let mut warnings = Vec::new();
    for (axis, values) in [('x', &sample.x), ('y', &sample.y), ('z', &sample.z)] {
        let r = axis_resolution(axis, values);
        let Some(step_m) = r.step_m.filter(|_| r.single_precision) else { continue };
        if step_m > PRECISION_ERROR_M {
            return Err(ProfileError::Precision {
                file: name.to_string(),
                axis,
                step_mm: step_m * 1e3,
                magnitude_m: r.magnitude_m,
            });
        }
        if step_m > PRECISION_WARN_M {
            warnings.push(format!(
                "{name}: the {axis} coordinates step by {:.1} mm (values up to {:.0} m): single precision at this magnitude; \
                 the fit copes, but re-export in double precision or with a local offset for millimetre accuracy",
                step_m * 1e3,
                r.magnitude_m
            ));
        }
    }
    Ok(warnings)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk(points: impl Iterator<Item = [f64; 3]>) -> PointChunk {
        let mut c = PointChunk::default();
        for p in points {
            c.push(p, 0);
        }
        c
    }

    /// Points on a 10 m x 10 m wall of a tunnel heading north-east, about
    /// `(e0, n0, 500)`, with `round` applied to every coordinate.
    fn wall(e0: f64, n0: f64, round: impl Fn(f64) -> f64) -> PointChunk {
        chunk((0..20_000).map(|k| {
            let (s, t) = ((k % 200) as f64 * 0.0503, (k / 200) as f64 * 0.1007);
            [round(e0 + 0.8 * s + 0.6 * t), round(n0 - 0.6 * s + 0.8 * t), round(500.0 + 0.3 * t + 0.0107 * s)]
        }))
    }

    #[test]
    fn f32_spacing_is_the_float_step_at_the_magnitude() {
        // 351 000 lies in [2^18, 2^19): step 2^(18-23) = 1/32 m
        assert_eq!(f32_spacing_m(351_000.0), 0.031_25);
        // 4 812 000 lies in [2^22, 2^23): step 0.5 m
        assert_eq!(f32_spacing_m(4_812_000.0), 0.5);
    }

    #[test]
    fn single_precision_at_map_magnitudes_is_refused_naming_file_axis_and_fix() {
        let c = wall(351_000.0, 4_812_000.0, |v| v as f32 as f64);
        let e = check_sample("scan.ply", &c).unwrap_err();
        let r = axis_resolution('x', &c.x);
        assert_eq!((r.step_m, r.single_precision), (Some(0.031_25), true));
        assert_eq!(axis_resolution('y', &c.y).step_m, Some(0.5));
        assert_eq!(
            e.to_string(),
            "scan.ply: the x coordinates step by 31.2 mm (values up to 351014 m): they are stored in single \
             precision, too coarse to fit a lining (steps above 10 mm are refused); re-export in double precision \
             or with a local offset"
        );
    }

    #[test]
    fn single_precision_at_local_coordinates_is_a_warning_naming_file_and_axes() {
        // E 40 000 lies in [2^15, 2^16): f32 steps by 2^-8 m = 3.9 mm
        let c = wall(40_000.0, 50_000.0, |v| v as f32 as f64);
        let w = check_sample("local.e57", &c).unwrap();
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].starts_with("local.e57: the x coordinates step by 3.9 mm"), "{w:?}");
        assert!(w[1].starts_with("local.e57: the y coordinates step by 3.9 mm"), "{w:?}");
        // z about 500 m steps by 61 um in f32: no warning for it
        assert!(axis_resolution('z', &c.z).step_m.unwrap() < 1e-4);
    }

    #[test]
    fn integer_millimetres_and_doubles_pass_silently() {
        let mm = wall(351_000.0, 4_812_000.0, |v| (v * 1e3).round() / 1e3);
        let r = axis_resolution('x', &mm.x);
        assert!((r.step_m.unwrap() - 0.001).abs() < 1e-6, "{r:?}");
        assert_eq!(check_sample("mm.xyz", &mm).unwrap(), Vec::<String>::new());
        let exact = wall(351_000.0, 4_812_000.0, |v| v);
        assert_eq!(check_sample("f64.las", &exact).unwrap(), Vec::<String>::new());
    }

    #[test]
    fn planar_profiles_along_an_axis_are_the_layout_not_the_storage() {
        // profiles every 0.5 m exactly along x at local coordinates: x steps
        // by 0.5 m, far coarser than any float at 20 m
        let c = chunk((0..8000).map(|k| [(k / 400) as f64 * 0.5, (k % 400) as f64 * 0.025, 1.0]));
        let r = axis_resolution('x', &c.x);
        assert_eq!((r.step_m, r.single_precision), (Some(0.5), false));
        assert_eq!(check_sample("profiles.xyz", &c).unwrap(), Vec::<String>::new());
        // one distinct value: no resolution
        assert_eq!(axis_resolution('z', &c.z).step_m, None);
    }
}
