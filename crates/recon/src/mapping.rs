//! Every pixel of an image to 3D, fast.
//!
//! The profile is the block's (one per block), so sensor pixel `i` sees the
//! same section point `(x_i, y_i)` on every scan line; only the chainage
//! `c(k) = c0 + step k` changes. A pixel's world point is therefore
//! `A_k + W_i` with `W_i = right x_i + up y_i` per row and
//! `A_k = origin + axis (c(k) - c_origin)` per column: three additions per
//! pixel once the rows are cast. World coordinates are formed relative to
//! the frame origin and added last, in f64.

use crate::{ReconError, Sensor};
use rayon::prelude::*;
use tunnelrecon_cloud::PointChunk;
use tunnelrecon_geometry::{Profile, P3};

/// The per-row and per-column terms of an image's mapping.
pub struct ImageMapping {
    /// section point of every sensor pixel (block frame, m)
    pub section: Vec<[f64; 2]>,
    /// arc coordinate of every sensor pixel along the profile (m),
    /// counter-clockwise from the profile's bottom (see [`arc_of`])
    pub arc_m: Vec<f64>,
    /// footprint of every sensor pixel along the profile (m)
    pub footprint_m: Vec<f64>,
    row_world: Vec<P3>,
    origin: P3,
    axis: P3,
    c_origin: f64,
    c0: f64,
    step: f64,
    /// pixels
    pub pixels: u32,
}

impl ImageMapping {
    /// Cast every sensor pixel of `s` onto its profile.
    ///
    /// # Errors
    /// A pixel whose ray misses the profile (named).
    pub fn new(s: &Sensor) -> Result<Self, ReconError> {
        let n = s.camera.pixels;
        let edges: Vec<[f64; 2]> =
            (0..=n).into_par_iter().map(|e| s.section_of_pixel(e as f64 - 0.5)).collect::<Result<_, _>>()?;
        let section: Vec<[f64; 2]> =
            (0..n).into_par_iter().map(|i| s.section_of_pixel(i as f64)).collect::<Result<_, _>>()?;
        let e = s.profile;
        let arc_m: Vec<f64> = section.par_iter().map(|p| arc_of(&e, *p)).collect();
        let footprint_m: Vec<f64> =
            (0..n as usize).map(|i| (edges[i + 1][0] - edges[i][0]).hypot(edges[i + 1][1] - edges[i][1])).collect();
        let f = &s.frame;
        let row_world: Vec<P3> =
            section.iter().map(|p| [0, 1, 2].map(|k| f.right[k] * p[0] + f.up[k] * p[1])).collect();
        Ok(ImageMapping {
            section,
            arc_m,
            footprint_m,
            row_world,
            origin: f.origin_world,
            axis: f.axis,
            c_origin: f.chainage_at_origin_m,
            c0: s.chainage_start_m,
            step: s.line_step_m,
            pixels: n,
        })
    }

    /// World point of pixel (row `i`, column `k`).
    pub fn world(&self, i: u32, k: u32) -> P3 {
        let dc = self.c0 + self.step * k as f64 - self.c_origin;
        let w = self.row_world[i as usize];
        [
            self.origin[0] + self.axis[0] * dc + w[0],
            self.origin[1] + self.axis[1] * dc + w[1],
            self.origin[2] + self.axis[2] * dc + w[2],
        ]
    }

    /// Local `(x, c, y)` of pixel (row `i`, column `k`).
    pub fn local(&self, i: u32, k: u32) -> P3 {
        let p = self.section[i as usize];
        [p[0], self.c0 + self.step * k as f64, p[1]]
    }

    /// Map scan lines `k0..k1` — every `every`-th row and line, the rows
    /// where `keep(i)` — into `chunk` (cleared first), one scan line after
    /// another, with intensities from `intensity(i, k)` and the `image_row`
    /// and `image_col` columns.
    #[allow(clippy::too_many_arguments)]
    pub fn fill(
        &self,
        k0: u32,
        k1: u32,
        every: u32,
        keep: &(dyn Fn(u32) -> bool + Sync),
        local: bool,
        intensity: &(dyn Fn(u32, u32) -> u16 + Sync),
        chunk: &mut PointChunk,
        rows: &mut Vec<f64>,
        cols: &mut Vec<f64>,
    ) {
        let every = every.max(1);
        let kept: Vec<u32> = (0..self.pixels).step_by(every as usize).filter(|&i| keep(i)).collect();
        let first = k0.div_ceil(every) * every;
        let lines: Vec<u32> = (first..k1).step_by(every as usize).collect();
        let n = kept.len() * lines.len();
        chunk.x.resize(n, 0.0);
        chunk.y.resize(n, 0.0);
        chunk.z.resize(n, 0.0);
        chunk.intensity.resize(n, 0);
        rows.resize(n, 0.0);
        cols.resize(n, 0.0);
        let m = kept.len().max(1);
        chunk
            .x
            .par_chunks_mut(m)
            .zip(chunk.y.par_chunks_mut(m))
            .zip(chunk.z.par_chunks_mut(m))
            .zip(chunk.intensity.par_chunks_mut(m))
            .zip(rows.par_chunks_mut(m))
            .zip(cols.par_chunks_mut(m))
            .zip(lines.par_iter())
            .for_each(|((((((x, y), z), it), r), c), &k)| {
                for (q, &i) in kept.iter().enumerate() {
                    let p = if local { self.local(i, k) } else { self.world(i, k) };
                    x[q] = p[0];
                    y[q] = p[1];
                    z[q] = p[2];
                    it[q] = intensity(i, k);
                    r[q] = i as f64;
                    c[q] = k as f64;
                }
            });
    }
}

/// Arc coordinate of a point of the profile: arc length counter-clockwise
/// from the profile's bottom (ellipse parameter -pi/2), so the visible
/// lining — right wall, crown, left wall — is one increasing range.
pub fn arc_of(e: &tunnelrecon_geometry::Ellipse, p: [f64; 2]) -> f64 {
    let mut u = e.param_of(p);
    let bottom = -std::f64::consts::FRAC_PI_2;
    if u < bottom {
        u += 2.0 * std::f64::consts::PI;
    }
    e.arc_length(bottom, u)
}

/// The profile point at arc coordinate `s` (the inverse of [`arc_of`]).
pub fn point_at_arc(e: &tunnelrecon_geometry::Ellipse, s: f64) -> [f64; 2] {
    e.point_at(e.param_at_arc(-std::f64::consts::FRAC_PI_2, s))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use tunnelrecon_camera::{Direction, Intrinsics, Pose};
    use tunnelrecon_geometry::{BlockFrame, Ellipse};

    pub(crate) fn sensor(x: f64, y: f64, theta_deg: f64, direction: Direction) -> Sensor {
        Sensor {
            image: "t".into(),
            camera: Intrinsics { k1: 0.01, ..Intrinsics::pinhole(768, 56.0, 35.0, direction) },
            pose: Pose { x_s_m: x, y_s_m: y, theta_rad: theta_deg.to_radians() },
            chainage_start_m: 3.0,
            line_step_m: 0.002,
            profile: Ellipse::new(0.02, -0.01, 5.113, 5.168, -0.001).unwrap(),
            frame: BlockFrame::new([350_100.0, 4_800_200.0, 512.0], [0.8, 0.6, 0.02], 0.0).unwrap(),
        }
    }

    #[test]
    fn fast_mapping_equals_the_per_pixel_ray_cast() {
        for d in [Direction::Ccw, Direction::Cw] {
            let s = sensor(-1.5, 1.0, 159.0, d);
            let m = ImageMapping::new(&s).unwrap();
            for (i, k) in [(0u32, 0u32), (255, 17), (767, 999), (100, 5000)] {
                let fast = m.world(i, k);
                let slow = s.pixel_to_world(i as f64, k as f64).unwrap();
                for q in 0..3 {
                    assert!((fast[q] - slow[q]).abs() < 1e-9, "{d:?} ({i}, {k}): {fast:?} vs {slow:?}");
                }
                let l = m.local(i, k);
                let back = s.frame.local_to_world(l);
                assert!((0..3).all(|q| (back[q] - slow[q]).abs() < 1e-9));
            }
            // arc coordinates are monotone along the sensor line
            let inc = m.arc_m[1] > m.arc_m[0];
            assert!(m.arc_m.windows(2).all(|w| (w[1] > w[0]) == inc));
            // the inverse: section point -> pixel
            let p = m.section[300];
            assert!((s.pixel_of_section(p).unwrap() - 300.0).abs() < 1e-6);
        }
    }

    #[test]
    fn fill_covers_every_kept_pixel_once() {
        let s = sensor(1.7, 0.6, 32.0, Direction::Ccw);
        let m = ImageMapping::new(&s).unwrap();
        let (mut c, mut r, mut k) = (PointChunk::default(), Vec::new(), Vec::new());
        m.fill(10, 30, 4, &|i| i % 8 == 0, false, &|i, k| (i + k) as u16, &mut c, &mut r, &mut k);
        // rows 0, 8, ..., 760 (multiples of 4 and of 8) and lines 12, 16, ..., 28
        assert_eq!(c.len(), 96 * 5);
        assert_eq!((r[0], k[0], r[95], k[95], k[96]), (0.0, 12.0, 760.0, 12.0, 16.0));
        assert_eq!(c.intensity[1], 8 + 12);
        let w = m.world(760, 28);
        assert_eq!(c.point(c.len() - 1), w);
    }
}

#[cfg(test)]
mod arc_tests {
    use super::*;
    #[test]
    fn arc_and_point_are_inverse_over_the_whole_lining() {
        let e = tunnelrecon_geometry::Ellipse::new(0.02, -0.01, 5.113, 5.168, -0.001).unwrap();
        let total = e.arc_length(0.0, 2.0 * std::f64::consts::PI);
        let mut s = 0.01;
        while s < total - 0.01 {
            let p = point_at_arc(&e, s);
            let back = arc_of(&e, p);
            assert!((back - s).abs() < 1e-6, "arc {s} -> {p:?} -> {back}");
            s += 0.173;
        }
    }
}
