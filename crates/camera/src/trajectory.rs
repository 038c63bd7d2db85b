//! The vehicle's trajectory and a camera's mounting on it: the sensor pose
//! of every scan line as body pose x mounting (SPEC.md, "Images longer than
//! a block, and the vehicle's motion").
//!
//! # Conventions
//! - World: the cloud's CRS (e.g. UTM E, N, up).
//! - Body frame (the INS's): x forward, y left, z up. Attitude: heading
//!   clockwise from grid north, roll positive right side down, pitch
//!   positive nose up: `world <- body = Rz(90 deg - heading) Ry(-pitch) Rx(roll)`.
//! - Mounting: `body <- camera = (lever_arm_m, C0 Rz(theta) Ry(phi) Rx(omega))`,
//!   `boresight_deg = [theta, phi, omega]`, `C0` the camera of
//!   [`crate::line_poses`] looking right in the section (camera x = body -y,
//!   camera y = body z, camera z = body -x). `theta` is the optical axis
//!   angle in the scan plane (today's `theta` of a camera fixed in the
//!   section), `phi` turns the optical axis out of the scan plane (toward
//!   camera z, backward), `omega` twists the sensor line about the optical axis.
//!
//! # Interpolation
//! Position linear in time, attitude by slerp between the two rows around
//! the time (at 200 Hz and 60 km/h the rows are 83 mm apart: the chord of a
//! 300 m curve is 3 um off the arc). A line's time comes from its image's
//! lines table ([`LineTable`]), linear between its rows.

use crate::line_poses::LinePoses;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::Arc;
use thiserror::Error;

/// Errors of a trajectory, a lines table or a mounting; each names the row
/// (1-based, after the header) or the line and time.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// Times or lines or chainages that do not increase.
    #[error("row {row}: {what} {value} does not increase (the previous row's is {previous})")]
    NotIncreasing {
        /// the row, 1-based after the header
        row: usize,
        /// which column
        what: &'static str,
        /// its value
        value: f64,
        /// the previous row's
        previous: f64,
    },
    /// A value that is not a finite number.
    #[error("row {row}: {what} is not a finite number")]
    NotFinite {
        /// the row, 1-based after the header
        row: usize,
        /// which column
        what: &'static str,
    },
    /// Too few rows.
    #[error("{rows} rows: at least 2 are needed")]
    TooFewRows {
        /// rows given
        rows: usize,
    },
    /// A line outside the lines table, or a time outside the trajectory.
    #[error("line {line} at time {time_s:.6} s is outside the {what} ({from:.6} .. {to:.6})")]
    NotCovered {
        /// the scan line
        line: f64,
        /// its time (s; NaN when the lines table does not cover it)
        time_s: f64,
        /// what does not cover it
        what: &'static str,
        /// its first value
        from: f64,
        /// its last value
        to: f64,
    },
}

/// One INS row: `time_s,x,y,z,roll_deg,pitch_deg,heading_deg`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRow {
    /// time (s)
    pub time_s: f64,
    /// body origin (world)
    pub position: [f64; 3],
    /// roll (deg, right side down positive)
    pub roll_deg: f64,
    /// pitch (deg, nose up positive)
    pub pitch_deg: f64,
    /// heading (deg, clockwise from grid north)
    pub heading_deg: f64,
}

/// `world <- body` of an attitude (the module's conventions).
pub fn world_from_body(roll_deg: f64, pitch_deg: f64, heading_deg: f64) -> UnitQuaternion<f64> {
    let z = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), (90.0 - heading_deg).to_radians());
    let y = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -pitch_deg.to_radians());
    let x = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll_deg.to_radians());
    z * y * x
}

/// The body's path: rows strictly increasing in time.
#[derive(Debug, Clone)]
pub struct Trajectory {
    rows: Vec<TrajectoryRow>,
    attitude: Vec<UnitQuaternion<f64>>,
}

impl Trajectory {
    /// A trajectory from its rows.
    ///
    /// # Errors
    /// Fewer than two rows, a value that is not finite, times that do not
    /// strictly increase (named row, 1-based).
    pub fn new(rows: Vec<TrajectoryRow>) -> Result<Trajectory, TrajectoryError> {
        if rows.len() < 2 {
            return Err(TrajectoryError::TooFewRows { rows: rows.len() });
        }
        for (n, r) in rows.iter().enumerate() {
            let vals = [
                ("time_s", r.time_s),
                ("x", r.position[0]),
                ("y", r.position[1]),
                ("z", r.position[2]),
                ("roll_deg", r.roll_deg),
                ("pitch_deg", r.pitch_deg),
                ("heading_deg", r.heading_deg),
            ];
            if let Some((what, _)) = vals.iter().find(|v| !v.1.is_finite()) {
                return Err(TrajectoryError::NotFinite { row: n + 1, what });
            }
            if n > 0 && !(r.time_s > rows[n - 1].time_s) {
                return Err(TrajectoryError::NotIncreasing {
                    row: n + 1,
                    what: "time_s",
                    value: r.time_s,
                    previous: rows[n - 1].time_s,
                });
            }
        }
        let attitude = rows.iter().map(|r| world_from_body(r.roll_deg, r.pitch_deg, r.heading_deg)).collect();
        Ok(Trajectory { rows, attitude })
    }

    /// The first and last time (s).
    pub fn span(&self) -> (f64, f64) {
        (self.rows[0].time_s, self.rows[self.rows.len() - 1].time_s)
    }

    /// The rows.
    pub fn rows(&self) -> &[TrajectoryRow] {
        &self.rows
    }

    /// `world <- body` at time `t`; `None` outside the rows' times.
    pub fn body_at(&self, t: f64) -> Option<Isometry3<f64>> {
        let (t0, t1) = self.span();
        if !(t >= t0 && t <= t1) {
            return None;
        }
        let j = self.rows.partition_point(|r| r.time_s <= t).clamp(1, self.rows.len() - 1);
        let (a, b) = (&self.rows[j - 1], &self.rows[j]);
        let f = (t - a.time_s) / (b.time_s - a.time_s);
        let p = Vector3::from(a.position) + (Vector3::from(b.position) - Vector3::from(a.position)) * f;
        let q = self.attitude[j - 1].slerp(&self.attitude[j], f);
        Some(Isometry3::from_parts(Translation3::from(p), q))
    }
}

/// An image's lines table: `line,time_s` (or `line,chainage_m`), sparse rows,
/// linear between them; lines and values strictly increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct LineTable {
    rows: Vec<(f64, f64)>,
    /// the value's column name (for messages)
    what: &'static str,
}

impl LineTable {
    /// A table of `(line, value)` rows; `what` names the value column
    /// (`"time_s"` or `"chainage_m"`).
    ///
    /// # Errors
    /// Fewer than two rows, a value that is not finite, lines or values that
    /// do not strictly increase (named row).
    pub fn new(rows: Vec<(f64, f64)>, what: &'static str) -> Result<LineTable, TrajectoryError> {
        if rows.len() < 2 {
            return Err(TrajectoryError::TooFewRows { rows: rows.len() });
        }
        for (n, r) in rows.iter().enumerate() {
            if !r.0.is_finite() {
                return Err(TrajectoryError::NotFinite { row: n + 1, what: "line" });
            }
            if !r.1.is_finite() {
                return Err(TrajectoryError::NotFinite { row: n + 1, what });
            }
            if n > 0 {
                let p = rows[n - 1];
                if !(r.0 > p.0) {
                    return Err(TrajectoryError::NotIncreasing { row: n + 1, what: "line", value: r.0, previous: p.0 });
                }
                if !(r.1 > p.1) {
                    return Err(TrajectoryError::NotIncreasing { row: n + 1, what, value: r.1, previous: p.1 });
                }
            }
        }
        Ok(LineTable { rows, what })
    }

    /// The lines the table covers.
    pub fn lines(&self) -> Range<f64> {
        self.rows[0].0..self.rows[self.rows.len() - 1].0
    }

    /// The value at (fractional) line `k`, linear between rows.
    ///
    /// # Errors
    /// A line outside the table's.
    pub fn value_at(&self, k: f64) -> Result<f64, TrajectoryError> {
        let r = &self.rows;
        let (l0, l1) = (r[0].0, r[r.len() - 1].0);
        if !(k >= l0 && k <= l1) {
            return Err(TrajectoryError::NotCovered {
                line: k,
                time_s: f64::NAN,
                what: "lines table",
                from: l0,
                to: l1,
            });
        }
        Ok(self.interpolate(k))
    }

    fn interpolate(&self, k: f64) -> f64 {
        let r = &self.rows;
        let j = r.partition_point(|x| x.0 <= k).clamp(1, r.len() - 1);
        let (a, b) = (r[j - 1], r[j]);
        a.1 + (b.1 - a.1) * (k - a.0) / (b.0 - a.0)
    }

    /// The value column's name.
    pub fn what(&self) -> &'static str {
        self.what
    }
}

/// A camera's mounting on the body (the module's conventions).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mount {
    /// the projection centre in the body frame (m)
    pub lever_arm_m: [f64; 3],
    /// `[theta, phi, omega]` (deg)
    pub boresight_deg: [f64; 3],
}

/// The camera of [`crate::line_poses`] looking right, in body axes (columns).
fn c0() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[-Vector3::y(), Vector3::z(), -Vector3::x()]))
}

impl Mount {
    /// `body <- camera`.
    pub fn body_from_camera(&self) -> Isometry3<f64> {
        let [t, p, o] = self.boresight_deg.map(f64::to_radians);
        let r = c0()
            * Rotation3::from_axis_angle(&Vector3::z_axis(), t)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), p)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), o);
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.lever_arm_m)),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }

    /// The mounting of a `body <- camera` rotation and lever arm (the
    /// inverse of [`Mount::body_from_camera`]; `phi` within +/-90 deg).
    pub fn from_body_from_camera(lever_arm_m: [f64; 3], r: &Rotation3<f64>) -> Mount {
        let m = c0().inverse() * r;
        let m = m.matrix();
        let phi = (-m[(2, 0)]).clamp(-1.0, 1.0).asin();
        let theta = m[(1, 0)].atan2(m[(0, 0)]);
        let omega = m[(2, 1)].atan2(m[(2, 2)]);
        Mount { lever_arm_m, boresight_deg: [theta, phi, omega].map(f64::to_degrees) }
    }
}

/// The poses of a whole-run image: body pose (trajectory at the line's
/// time) x mounting.
#[derive(Debug, Clone)]
pub struct MountedPoses {
    /// the body's path
    pub trajectory: Arc<Trajectory>,
    /// the image's `line,time_s` table
    pub times: LineTable,
    /// the camera's mounting
    pub mount: Mount,
    body_from_camera: Isometry3<f64>,
    lines: Range<f64>,
}

impl MountedPoses {
    /// The poses of an image of `lines` scan lines.
    ///
    /// # Errors
    /// A lines table whose values are not times, a table that does not
    /// cover the image's lines, a trajectory that does not cover their
    /// times (the first line outside, with its time).
    pub fn new(
        trajectory: Arc<Trajectory>,
        times: LineTable,
        mount: Mount,
        lines: u32,
    ) -> Result<MountedPoses, TrajectoryError> {
        let last = (lines.max(1) - 1) as f64;
        for k in [0.0, last] {
            times.value_at(k)?;
        }
        let (t0, t1) = trajectory.span();
        // the table's rows and the image's ends: between rows the time is linear
        let mut probe: Vec<f64> = times.rows.iter().map(|r| r.0).filter(|&k| (0.0..=last).contains(&k)).collect();
        probe.extend([0.0, last]);
        probe.sort_by(f64::total_cmp);
        for k in probe {
            let t = times.interpolate(k);
            if !(t >= t0 && t <= t1) {
                return Err(TrajectoryError::NotCovered { line: k, time_s: t, what: "trajectory", from: t0, to: t1 });
            }
        }
        Ok(MountedPoses {
            body_from_camera: mount.body_from_camera(),
            trajectory,
            times,
            mount,
            lines: 0.0..lines as f64,
        })
    }

    /// The same poses with another mounting (the calibration's trials).
    pub fn with_mount(&self, mount: Mount) -> MountedPoses {
        MountedPoses { mount, body_from_camera: mount.body_from_camera(), ..self.clone() }
    }

    /// The time of (fractional) line `k` (clamped to the table).
    pub fn time_of_line(&self, k: f64) -> f64 {
        let r = self.times.lines();
        self.times.interpolate(k.clamp(r.start, r.end))
    }

    /// `world <- body` at line `k` (clamped to the trajectory).
    pub fn body_at_line(&self, k: f64) -> Isometry3<f64> {
        let (t0, t1) = self.trajectory.span();
        let t = self.time_of_line(k).clamp(t0, t1);
        self.trajectory.body_at(t).unwrap_or_else(Isometry3::identity)
    }
}

impl LinePoses for MountedPoses {
    fn lines(&self) -> Range<f64> {
        self.lines.clone()
    }
    fn world_from_camera(&self, line: f64) -> Isometry3<f64> {
        self.body_at_line(line) * self.body_from_camera
    }
    fn smooth(&self) -> bool {
        true
    }
    /// The lines table's rows and the trajectory's rows (their times as
    /// lines, linear between the table's rows) within the image's lines:
    /// between two, position and time are linear and the attitude one slerp.
    fn knots(&self) -> Vec<f64> {
        let rows = self.trajectory.rows();
        let mut k: Vec<f64> = Vec::new();
        for w in self.times.rows.windows(2) {
            let ((la, ta), (lb, tb)) = (w[0], w[1]);
            k.push(la);
            let from = rows.partition_point(|r| r.time_s <= ta);
            let to = rows.partition_point(|r| r.time_s < tb);
            k.extend(rows[from..to.max(from)].iter().map(|r| la + (r.time_s - ta) * (lb - la) / (tb - ta)));
        }
        if let Some(last) = self.times.rows.last() {
            k.push(last.0);
        }
        k.retain(|x| self.lines.contains(x));
        k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attitude_conventions() {
        // heading 90 (east), level: forward is east, left is north
        let q = world_from_body(0.0, 0.0, 90.0);
        assert!((q * Vector3::x() - Vector3::x()).norm() < 1e-12);
        assert!((q * Vector3::y() - Vector3::y()).norm() < 1e-12);
        // heading 0 (north): forward north
        assert!((world_from_body(0.0, 0.0, 0.0) * Vector3::x() - Vector3::y()).norm() < 1e-12);
        // pitch up: the nose rises
        assert!((world_from_body(0.0, 10.0, 0.0) * Vector3::x()).z > 0.17);
        // roll positive: the right side (-y) goes down
        assert!((world_from_body(10.0, 0.0, 0.0) * -Vector3::y()).z < -0.17);
    }

    #[test]
    fn a_mount_round_trips_and_zero_is_the_camera_looking_right() {
        let m = Mount { lever_arm_m: [0.8, 1.5, 2.0], boresight_deg: [151.3, 0.4, -0.7] };
        let iso = m.body_from_camera();
        let back = Mount::from_body_from_camera(m.lever_arm_m, &iso.rotation.to_rotation_matrix());
        for q in 0..3 {
            assert!((back.boresight_deg[q] - m.boresight_deg[q]).abs() < 1e-9, "{back:?}");
        }
        let zero = Mount { lever_arm_m: [0.0; 3], boresight_deg: [0.0; 3] }.body_from_camera();
        assert!((zero.rotation * Vector3::x() + Vector3::y()).norm() < 1e-12);
        // theta 90: the optical axis up
        let up = Mount { lever_arm_m: [0.0; 3], boresight_deg: [90.0, 0.0, 0.0] }.body_from_camera();
        assert!((up.rotation * Vector3::x() - Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn the_knots_are_the_rows_of_the_table_and_of_the_trajectory() {
        // oracle: between two knots the pose is linear in the line (its midpoint is the
        // mean of its ends' positions), across one it is not
        let row = |t: f64| TrajectoryRow {
            time_s: t,
            position: [t * t, 0.0, 0.0],
            roll_deg: 0.0,
            pitch_deg: 0.0,
            heading_deg: 0.0,
        };
        let tr = Arc::new(Trajectory::new((0..=10).map(|j| row(j as f64 * 0.1)).collect()).unwrap());
        let lt = LineTable::new(vec![(0.0, 0.05), (40.0, 0.45), (100.0, 0.95)], "time_s").unwrap();
        let m = Mount { lever_arm_m: [0.0; 3], boresight_deg: [0.0; 3] };
        let p = MountedPoses::new(tr, lt, m, 100).unwrap();
        let k = p.knots();
        // table rows 0 and 40 (100 is past the image's lines), the trajectory's rows at
        // 0.1 .. 0.9 s: lines 5, 15, 25, 35 (0.1 s every 10 lines) and 46 .. 94 (every 12 lines)
        let want = [0.0, 5.0, 15.0, 25.0, 35.0, 40.0, 46.0, 58.0, 70.0, 82.0, 94.0];
        assert_eq!(k.len(), want.len(), "{k:?}");
        assert!(k.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-9), "{k:?}");
        let x = |l: f64| p.body_at_line(l).translation.vector.x;
        for w in k.windows(2) {
            let (a, b) = (w[0], w[1]);
            assert!((x(0.5 * (a + b)) - 0.5 * (x(a) + x(b))).abs() < 1e-12, "{a} .. {b}");
        }
        assert!((x(10.0) - 0.5 * (x(0.0) + x(20.0))).abs() > 1e-4, "a knot in between");
    }

    #[test]
    fn bad_rows_are_named() {
        let row =
            |t: f64| TrajectoryRow { time_s: t, position: [0.0; 3], roll_deg: 0.0, pitch_deg: 0.0, heading_deg: 0.0 };
        let e = Trajectory::new(vec![row(0.0), row(0.1), row(0.1)]).unwrap_err();
        assert!(matches!(e, TrajectoryError::NotIncreasing { row: 3, .. }), "{e}");
        let e = LineTable::new(vec![(0.0, 1.0), (100.0, 2.0), (200.0, 1.5)], "chainage_m").unwrap_err();
        assert!(e.to_string().contains("row 3: chainage_m 1.5 does not increase"), "{e}");
        let tr = Arc::new(Trajectory::new(vec![row(0.0), row(1.0)]).unwrap());
        let lt = LineTable::new(vec![(0.0, 0.5), (1000.0, 1.5)], "time_s").unwrap();
        let m = Mount { lever_arm_m: [0.0; 3], boresight_deg: [0.0; 3] };
        let e = MountedPoses::new(tr, lt, m, 1001).unwrap_err();
        assert!(e.to_string().contains("line 1000 at time 1.500000 s is outside the trajectory"), "{e}");
    }
}
