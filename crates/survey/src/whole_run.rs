//! A whole-run image's pixels on the run's lining (docs/trajectory.md):
//! every scan line posed by the trajectory and the calibrated mounting
//! (sensors/<image>.json `mount`), every pixel's ray cast into the lining
//! of profile.json swept along its **centre line** — the curved axis's
//! `polyline_world`, or the blocks' straight axes end to end — not along
//! the blocks' chords (which are up to `L^2 / 8R` off the lining, 0.17 m
//! at R = 300 m).
//!
//! The lining ([`SweptLining`], in `tunnelrecon_rundir::swept`, where the
//! developed orthos of whole-run images are read back too): the blocks'
//! profiles blended along the centre line, a ray cast by fixed point on
//! the chainage as the twin's renderer does.
//!
//! The inverse ([`WholeRunImage::pixel_of`], `recon::inverse`): a lining
//! point's scan line (the line whose camera plane holds it) and sensor
//! pixel.

use crate::trajectory_file::{read_lines_table, read_trajectory};
use crate::SurveyError;
use std::path::Path;
use std::sync::Arc;
use tunnelrecon_camera::trajectory::MountedPoses;
use tunnelrecon_camera::{Intrinsics, LinePoses};
use tunnelrecon_geometry::lining::LiningSurface;
use tunnelrecon_geometry::{ProfileModel, P3};
use tunnelrecon_recon::mapping::cast_pixel;
use tunnelrecon_recon::ImageMapping;
use tunnelrecon_rundir::RunDir;

pub use tunnelrecon_rundir::swept::SweptLining;

/// A calibrated whole-run image of a run folder: its camera, its per-line
/// poses (trajectory x calibrated mounting) and the run's swept lining.
pub struct WholeRunImage {
    /// the image's id
    pub id: String,
    /// the camera
    pub camera: Intrinsics,
    /// every scan line's pose
    pub poses: MountedPoses,
    /// the lining
    pub lining: Arc<SweptLining>,
}

impl WholeRunImage {
    /// Image `id` of `run_dir` (sensors/<id>.json with `mount`, its lines
    /// table and trajectory files, profile.json).
    ///
    /// # Errors
    /// Not calibrated, not a whole-run image, its files gone or changed so
    /// that they no longer cover the image's lines, no lining.
    pub fn load(run_dir: &Path, id: &str, lining: Arc<SweptLining>) -> Result<WholeRunImage, SurveyError> {
        let run = RunDir::new(run_dir);
        run.check_image(id)?;
        let r = run.load_sensor(id)?;
        let file = run.sensor_json(id);
        let Some(m) = &r.mount else {
            return Err(SurveyError::Setting {
                path: file,
                key: "mount".into(),
                found: format!("image {id}: an image of one block"),
                expected: "a whole-run image's sensor file (calibrated with its lines table and [trajectory])".into(),
            });
        };
        let mut trajectory = read_trajectory(&m.trajectory_file)?;
        // the mounting was calibrated on the trajectory corrected from the ties
        if let Some(c) = &m.trajectory_correction {
            let record = RunDir::load_trajectory_correction(c)?;
            trajectory = crate::trajectory_file::corrected_trajectory(&trajectory, &record, c)?;
        }
        let trajectory = Arc::new(trajectory);
        let table = read_lines_table(&m.lines_file)?;
        let poses = crate::trajectory_file::whole_run_poses(
            &file,
            "mount.lines_file",
            id,
            trajectory,
            table,
            m.mount(),
            m.lines,
        )?;
        Ok(WholeRunImage { id: id.to_string(), camera: r.intrinsics, poses, lining })
    }

    /// Every pixel's mapping (the keyed form: key lines at the
    /// trajectory's rows, each cast in 2-D in the lining's tangent prism,
    /// every other line interpolated; `recon::mapping`).
    ///
    /// # Errors
    /// A pixel of the first line whose ray misses the lining (named).
    pub fn mapping(&self) -> Result<ImageMapping, SurveyError> {
        let poses: Arc<dyn LinePoses> = Arc::new(self.poses.clone());
        Ok(ImageMapping::from_parts(&self.id, &self.camera, poses, self.lining.clone())?)
    }

    /// The world point of fractional pixel `[row, col]` (row = sensor
    /// pixel, col = scan line), `None` where its ray misses the lining.
    pub fn world_of(&self, row: f64, col: f64) -> Option<P3> {
        cast_pixel(&self.camera, &self.poses, self.lining.as_ref(), row, col).map(|h| h.point_world)
    }

    /// The sensor pixel `(row, col)` (fractional: row the sensor pixel,
    /// col the scan line) that sees world point `w` on the lining, from a
    /// first guess of its scan line (`recon::inverse`); `None` outside the
    /// image's `lines` or its pixels, or hidden (where the lining's
    /// section there is not an ellipse, the ray is cast).
    pub fn pixel_of(&self, w: P3, lines: u32, guess: f64) -> Option<(f64, f64)> {
        let c = self.lining.surface_from_world(w).map_or(f64::NAN, |s| s.chainage_m);
        let convex = c.is_finite() && matches!(self.lining.profile_at(c).as_ref(), ProfileModel::Ellipse(_));
        let occluder: Option<&dyn LiningSurface> = if convex { None } else { Some(self.lining.as_ref()) };
        let (i, k) = tunnelrecon_recon::inverse::pixel_of_world(&self.camera, &self.poses, lines, occluder, w, guess)?;
        Some((i, k))
    }
}
