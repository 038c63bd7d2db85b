//! Where the features go: per image, eight circular targets (three
//! controls) spread over its view, and by image in turn longitudinal cracks
//! of the test widths, the square on its white plate, a crack across the
//! crown, or circumferential cracks with the thickness gauge; then one ring
//! joint and the springline's longitudinal joint.

use super::scenario::Scenario;
use crate::features::{CircleTarget, Crack, Features, Rect};
use crate::tunnel::{ArcTable, TrueTunnel};
use tunnelrecon_geometry::rng::Rng;

impl Scenario {
    pub(super) fn place_features(&mut self, rng: &mut Rng) {
        let table = self.tunnel.arc_table();
        let mut f = Features::default();
        let widths_mm = [0.5, 1.0, 1.6, 2.0, 3.0, 5.0];
        let images = self.images.clone();
        for (n, im) in images.iter().enumerate() {
            let (s0, s1) = self.sigma_range(&table, im);
            let (c_lo, c_hi) = (im.chainage_start_m, im.chainage_start_m + im.lines as f64 * im.line_step_m);
            let span = s1 - s0;
            let clen = c_hi - c_lo;
            // eight circular targets: three controls spread over the view, five checks
            for (j, frac) in [0.1, 0.5, 0.9, 0.25, 0.38, 0.62, 0.75, 0.95].iter().enumerate() {
                let id = format!("T{:02}{}", n, j);
                let sigma = s0 + span * frac;
                let c = c_lo + clen * (0.15 + 0.7 * ((j * 3 + 1) % 8) as f64 / 7.0);
                f.targets.push(CircleTarget { id: id.clone(), centre: [sigma, c], radius_m: 0.03 });
                self.target_roles.push((id, im.id.clone(), j < 3));
            }
            match n % 4 {
                // longitudinal cracks (along the tunnel) of the test widths
                0 => {
                    for (j, w) in widths_mm.iter().enumerate() {
                        let sigma = s0 + span * (0.2 + 0.1 * j as f64);
                        let c = c_lo + clen * 0.3;
                        let poly: Vec<[f64; 2]> =
                            (0..=20).map(|q| [sigma + 0.004 * (q as f64 * 0.7).sin(), c + 0.03 * q as f64]).collect();
                        f.cracks.push(Crack { id: format!("L{}-{}", n, j), polyline: poly, width_m: w * 1e-3 });
                    }
                }
                // the square target on a white plate
                1 => {
                    let sc = s0 + span * 0.55;
                    let cc = c_lo + clen * 0.5;
                    f.plates.push(Rect { sigma0_m: sc - 0.15, sigma1_m: sc + 0.15, c0_m: cc - 0.15, c1_m: cc + 0.15 });
                    f.marks.push(Rect { sigma0_m: sc - 0.1, sigma1_m: sc + 0.1, c0_m: cc - 0.1, c1_m: cc + 0.1 });
                }
                // a crack across the crown, 0.3 mm
                2 => {
                    let poly: Vec<[f64; 2]> = (0..=30)
                        .map(|q| {
                            [
                                s0 + span * (0.1 + 0.8 * q as f64 / 30.0),
                                c_lo + clen * 0.6 + 0.02 * (q as f64 * 0.5).sin() + 0.01 * q as f64,
                            ]
                        })
                        .collect();
                    f.cracks.push(Crack { id: format!("X{n}"), polyline: poly, width_m: 0.0003 });
                }
                // circumferential cracks and the thickness gauge
                _ => {
                    for (j, w) in widths_mm.iter().enumerate() {
                        let sigma = s0 + span * 0.2;
                        let c = c_lo + clen * (0.2 + 0.08 * j as f64);
                        let poly: Vec<[f64; 2]> =
                            (0..=20).map(|q| [sigma + 0.025 * q as f64, c + 0.003 * (q as f64 * 0.9).sin()]).collect();
                        f.cracks.push(Crack { id: format!("C{}-{}", n, j), polyline: poly, width_m: w * 1e-3 });
                    }
                    let gs = s0 + span * 0.75;
                    let gc = c_lo + clen * 0.45;
                    // a white card with 25 mm of margin around the bars
                    f.plates.push(Rect {
                        sigma0_m: gs - 0.025,
                        sigma1_m: gs + 0.245,
                        c0_m: gc - 0.025,
                        c1_m: gc + 0.075,
                    });
                    let mut s = gs;
                    for w in GAUGE_BARS_MM {
                        f.marks.push(Rect { sigma0_m: s, sigma1_m: s + w * 1e-3, c0_m: gc, c1_m: gc + 0.05 });
                        s += w * 1e-3 + 0.015;
                    }
                }
            }
        }
        // a ring joint in the middle of the images, a longitudinal joint at the springline
        let c_mid = images[0].chainage_start_m + 0.5 * images[0].lines as f64 * images[0].line_step_m;
        f.ring_joints.push((c_mid + 0.35 + rng.uniform(0.0, 0.1), 0.005));
        f.longitudinal_joints.push((table_sigma_of_height(&self.tunnel, &table, 2.0), 0.004));
        self.features = f;
    }
}

/// Widths of the thickness gauge's bars (mm), as the paper's Fig. 15.
pub const GAUGE_BARS_MM: [f64; 10] = [0.1, 0.2, 0.3, 0.5, 0.8, 1.0, 1.6, 2.0, 3.0, 5.0];

fn table_sigma_of_height(t: &TrueTunnel, table: &ArcTable, y: f64) -> f64 {
    t.cast(table, 0.0, [0.0, y], [1.0, 0.0]).map_or(0.0, |h| h.sigma_m)
}
