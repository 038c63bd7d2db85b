use thiserror::Error;

/// Errors of the camera model and the calibration; each says what to fix.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum CameraError {
    /// Fewer targets than unknowns.
    #[error("{n} control targets, at least {min} are needed for the {unknowns}")]
    TooFewTargets {
        /// control targets given
        n: usize,
        /// needed
        min: usize,
        /// what they determine
        unknowns: &'static str,
    },
    /// A pixel's ray does not meet the profile in front of the sensor.
    #[error("the ray of pixel {pixel:.2} misses the profile (sensor outside the profile, or a wrong pose)")]
    RayMisses {
        /// the pixel
        pixel: f64,
    },
    /// The sensor is not inside the profile.
    #[error("the sensor at ({x_m:.3}, {y_m:.3}) m is not inside the profile: {hint}")]
    SensorOutside {
        /// x (m)
        x_m: f64,
        /// y (m)
        y_m: f64,
        /// what to check
        hint: &'static str,
    },
    /// A target is too far from the profile or from its ray.
    #[error("target {id}: {what} is {distance_m:.3} m, above the threshold {threshold_m:.3} m: check its world coordinates and pixel")]
    TargetOff {
        /// target id
        id: String,
        /// which distance
        what: &'static str,
        /// the distance (m)
        distance_m: f64,
        /// the threshold (m)
        threshold_m: f64,
    },
    /// The profiles of the targets' sections are not one per target.
    #[error("{sections} section profiles for {targets} targets: give one per target")]
    SectionsMismatch {
        /// profiles given
        sections: usize,
        /// targets given
        targets: usize,
    },
    /// Invalid intrinsics.
    #[error("invalid camera: {0}")]
    Intrinsics(String),
}
