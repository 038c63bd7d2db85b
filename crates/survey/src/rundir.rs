//! Reading what earlier stages wrote into the run folder.

use crate::SurveyError;
use serde::Deserialize;
use std::path::Path;
use tunnelrecon_geometry::{BlockFrame, Ellipse, Profile, SensorFrame};

#[derive(Deserialize)]
struct RawFrame {
    origin_world: [f64; 3],
    axis: [f64; 3],
    right: [f64; 3],
    up: [f64; 3],
    chainage_at_origin_m: f64,
}

#[derive(Deserialize)]
struct RawBlock {
    block: usize,
    frame: RawFrame,
    representative_section: usize,
    #[serde(default)]
    lining_floor_y_m: Option<f64>,
}

#[derive(Deserialize)]
struct RawSection {
    block: usize,
    section: usize,
    a_m: f64,
    b_m: f64,
    phi_rad: f64,
    x0_m: f64,
    y0_m: f64,
}

#[derive(Deserialize)]
struct RawProfile {
    blocks: Vec<RawBlock>,
    sections: Vec<RawSection>,
}

/// A block as the later stages need it: its frame and representative
/// ellipse (in the block frame's section coordinates).
#[derive(Debug, Clone, Copy)]
pub struct BlockGeometry {
    /// block index
    pub block: usize,
    /// the block frame
    pub frame: BlockFrame,
    /// the representative ellipse
    pub ellipse: Ellipse,
    /// the lining's lowest height (block frame y, m), when the profile found it
    pub lining_floor_y_m: Option<f64>,
}

impl BlockGeometry {
    /// The arc range of the representative ellipse above the lining's
    /// floor (arc coordinates of [`tunnelrecon_geometry::Profile`]:
    /// counter-clockwise from the invert, so the range runs over the crown),
    /// `None` when the floor is unknown or misses the ellipse.
    pub fn lining_arc_m(&self) -> Option<(f64, f64)> {
        self.ellipse.arcs_above(self.lining_floor_y_m?)
    }

    /// The sensor frame: block section coordinates about the representative centre.
    pub fn sensor_frame(&self) -> SensorFrame {
        SensorFrame::centred_on(self.ellipse.centre())
    }

    /// The ellipse centred at the origin: the profile in sensor
    /// coordinates (relative to the representative centre, as SPEC.md).
    pub fn centred(&self) -> Ellipse {
        Ellipse { x0_m: 0.0, y0_m: 0.0, ..self.ellipse }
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
/// The file is missing (the profile stage has not run) or malformed.
pub fn load_blocks(run_dir: &Path) -> Result<Vec<BlockGeometry>, SurveyError> {
    let path = run_dir.join("profile.json");
    let text = std::fs::read_to_string(&path).map_err(|_| SurveyError::Value {
        path: path.clone(),
        key: "profile.json".into(),
        message: "missing: the profile stage has not run into this folder; run `tunnelrecon profile SURVEY.toml --out DIR` first".into(),
    })?;
    let raw: RawProfile = serde_json::from_str(&text).map_err(|e| SurveyError::Syntax {
        path: path.clone(),
        message: format!("not a profile.json written by tunnelrecon: {e}"),
    })?;
    raw.blocks
        .iter()
        .map(|b| {
            let s =
                raw.sections.iter().find(|s| s.block == b.block && s.section == b.representative_section).ok_or_else(
                    || SurveyError::Value {
                        path: path.clone(),
                        key: format!("blocks[{}].representative_section", b.block),
                        message: "names a section that is not in sections[]".into(),
                    },
                )?;
            Ok(BlockGeometry {
                block: b.block,
                frame: BlockFrame {
                    origin_world: b.frame.origin_world,
                    axis: b.frame.axis,
                    right: b.frame.right,
                    up: b.frame.up,
                    chainage_at_origin_m: b.frame.chainage_at_origin_m,
                },
                ellipse: Ellipse { x0_m: s.x0_m, y0_m: s.y0_m, a_m: s.a_m, b_m: s.b_m, phi_rad: s.phi_rad },
                lining_floor_y_m: b.lining_floor_y_m,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tunnelrecon_geometry::Profile;

    #[test]
    fn lining_arc_ends_on_the_floor_and_holds_the_crown() {
        let ellipse = Ellipse::new(0.02, -0.3, 5.113, 5.168, 0.01).unwrap();
        let g = BlockGeometry {
            block: 0,
            frame: BlockFrame::new([350_000.0, 4_800_000.0, 500.0], [0.8, 0.6, 0.0], 0.0).unwrap(),
            ellipse,
            lining_floor_y_m: Some(-1.9),
        };
        let (lo, hi) = g.lining_arc_m().unwrap();
        for s in [lo, hi] {
            assert!((ellipse.point_at_arc(s).0[1] + 1.9).abs() < 1e-9, "the range ends at the floor");
        }
        let crown = ellipse.arc_of([0.02, -0.3 + 5.168]);
        assert!(lo < crown && crown < hi);
        // a floor below the ellipse, or none: no range
        assert!(BlockGeometry { lining_floor_y_m: Some(-9.0), ..g }.lining_arc_m().is_none());
        assert!(BlockGeometry { lining_floor_y_m: None, ..g }.lining_arc_m().is_none());
    }
}
