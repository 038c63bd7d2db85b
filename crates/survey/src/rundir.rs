//! What the later stages need of profile.json, read through the run
//! folder's typed record ([`tunnelrecon_rundir::ProfileRecord`]).

use crate::SurveyError;
use std::path::Path;
use std::sync::Arc;
use tunnelrecon_geometry::{BlockFrame, Lofted, Profile, ProfileModel, SensorFrame};
use tunnelrecon_rundir::RunDir;

/// A block as the later stages need it: its frame and representative
/// profile (in the block frame's section coordinates), and with the
/// measured model its lofted lining.
#[derive(Debug, Clone)]
pub struct BlockGeometry {
    /// block index
    pub block: usize,
    /// the block frame
    pub frame: BlockFrame,
    /// the representative profile (the measured model: the lofted lining's
    /// section at the block's middle)
    pub profile: ProfileModel,
    /// the lining's lowest height (block frame y, m), when the profile found it
    pub lining_floor_y_m: Option<f64>,
    /// the measured model's lining through the block's curves: `Ok` with the
    /// surface, `Err` with why the block has none; `None` for the ellipse
    pub lining: Option<Result<Arc<Lofted>, String>>,
}

impl BlockGeometry {
    /// The arc range of the representative profile above the lining's
    /// floor (arc coordinates of [`tunnelrecon_geometry::Profile`]:
    /// counter-clockwise from the invert, so the range runs over the crown),
    /// `None` when the floor is unknown or misses the profile.
    pub fn lining_arc_m(&self) -> Option<(f64, f64)> {
        self.profile.arcs_above(self.lining_floor_y_m?)
    }

    /// The measured lining, when the model is measured (`Ok(None)` for the ellipse).
    ///
    /// # Errors
    /// The model is measured but the block has no usable lining (named).
    pub fn measured(&self, profile_json: &Path) -> Result<Option<&Arc<Lofted>>, SurveyError> {
        match &self.lining {
            None => Ok(None),
            Some(Ok(l)) => Ok(Some(l)),
            Some(Err(message)) => Err(SurveyError::Lining {
                path: profile_json.to_path_buf(),
                block: self.block,
                message: message.clone(),
            }),
        }
    }

    /// The sensor frame: block section coordinates about the representative centre.
    pub fn sensor_frame(&self) -> SensorFrame {
        SensorFrame::centred_on(self.profile.centre())
    }

    /// The profile in sensor coordinates (relative to the representative
    /// centre, as SPEC.md): the ellipse's centre becomes exactly zero.
    pub fn centred(&self) -> ProfileModel {
        self.sensor_frame().profile_in_sensor(&self.profile)
    }
    /// World point to sensor section coordinates `(x, y)` and chainage.
    pub fn to_sensor(&self, w: [f64; 3]) -> ([f64; 2], f64) {
        let l = self.frame.block_from_world(w);
        (self.sensor_frame().sensor_from_block([l[0], l[2]]), l[1])
    }
    /// Sensor section coordinates and chainage to world.
    pub fn to_world(&self, p: [f64; 2], c: f64) -> [f64; 3] {
        let q = self.sensor_frame().block_from_sensor(p);
        self.frame.world_from_block([q[0], c, q[1]])
    }
}

/// Load `DIR/profile.json` into block geometries.
///
/// # Errors
/// The file is missing (the profile stage has not run), malformed, or names
/// a representative section it does not hold.
pub fn load_blocks(run_dir: &Path) -> Result<Vec<BlockGeometry>, SurveyError> {
    let run = RunDir::new(run_dir);
    let record = run.load_profile()?;
    if record.axis.is_curved() {
        tracing::warn!(
            "{}: a curved axis; this stage sweeps each block's profile along its chord frame, off the centre line by up to L^2/8R at the block's middle (docs/profile.md)",
            run.profile_json().display()
        );
    }
    let measured = record.has_lining_curves();
    Ok(record
        .block_geometries(&run.profile_json())?
        .into_iter()
        .map(|(b, frame, profile)| {
            let lining = measured.then(|| record.lofted(b.block, frame).map(Arc::new));
            let profile = match &lining {
                Some(Ok(l)) => ProfileModel::Measured(l.section_at(0.5 * (b.chainage_start_m + b.chainage_end_m))),
                _ => profile,
            };
            BlockGeometry { block: b.block, frame, profile, lining_floor_y_m: b.lining_floor_y_m, lining }
        })
        .collect())
}

/// The blocks of `DIR/profile.json` without a usable section: `(block,
/// reason)`.
///
/// # Errors
/// The file is missing or malformed.
pub fn load_failed_blocks(run_dir: &Path) -> Result<Vec<(usize, String)>, SurveyError> {
    let record = RunDir::new(run_dir).load_profile()?;
    Ok(record.failed_blocks.into_iter().map(|b| (b.block, b.reason)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tunnelrecon_geometry::Ellipse;

    #[test]
    fn lining_arc_ends_on_the_floor_and_holds_the_crown() {
        let ellipse = Ellipse::new(0.02, -0.3, 5.113, 5.168, 0.01).unwrap();
        let g = BlockGeometry {
            block: 0,
            frame: BlockFrame::new([350_000.0, 4_800_000.0, 500.0], [0.8, 0.6, 0.0], 0.0).unwrap(),
            profile: ellipse.into(),
            lining_floor_y_m: Some(-1.9),
            lining: None,
        };
        let (lo, hi) = g.lining_arc_m().unwrap();
        for s in [lo, hi] {
            assert!((ellipse.point_at_arc(s).0[1] + 1.9).abs() < 1e-9, "the range ends at the floor");
        }
        let crown = ellipse.arc_of([0.02, -0.3 + 5.168]);
        assert!(lo < crown && crown < hi);
        // a floor below the profile, or none: no range
        assert!(BlockGeometry { lining_floor_y_m: Some(-9.0), ..g.clone() }.lining_arc_m().is_none());
        assert!(BlockGeometry { lining_floor_y_m: None, ..g.clone() }.lining_arc_m().is_none());
        // the profile in sensor coordinates is the ellipse at exactly zero
        assert_eq!(g.centred().as_ellipse(), Some(&Ellipse { x0_m: 0.0, y0_m: 0.0, ..ellipse }));
    }
}
