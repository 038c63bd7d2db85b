//! The vehicle's files (docs/trajectory.md): `[trajectory] file`
//! (`time_s,x,y,z,roll_deg,pitch_deg,heading_deg`) and an image's lines
//! table (`line,time_s` or `line,chainage_m`, sparse rows, linear between).
//! Every row is checked once, here, and a bad one is named by its file and
//! line: a value that is not a finite number, times, lines or chainages
//! that do not increase; a trajectory that does not cover an image's lines
//! is named by the image, the line and its time.

use crate::calibrate_stage::image_size;
use crate::csv::Table;
use crate::{Image, Survey, SurveyError};
use std::path::Path;
use std::sync::Arc;
use tunnelrecon_camera::trajectory::{LineTable, Mount, MountedPoses, Trajectory, TrajectoryError, TrajectoryRow};

const TRAJECTORY_COLUMNS: [&str; 7] = ["time_s", "x", "y", "z", "roll_deg", "pitch_deg", "heading_deg"];

/// Read and check a trajectory file.
///
/// # Errors
/// [`SurveyError::Line`] naming the file and the line of the first bad row,
/// or the file cannot be read.
pub fn read_trajectory(path: &Path) -> Result<Trajectory, SurveyError> {
    let expected = TRAJECTORY_COLUMNS.join(",");
    let t = Table::read(path, &TRAJECTORY_COLUMNS, &[], &expected)?;
    let cols = TRAJECTORY_COLUMNS.map(|n| t.col(n).unwrap_or(0));
    let need = cols.iter().max().map_or(7, |m| m + 1);
    let mut rows: Vec<TrajectoryRow> = Vec::with_capacity(t.rows.len());
    let mut prev: Option<(usize, f64)> = None;
    for (line, fields) in &t.rows {
        t.check_len(*line, fields, need)?;
        let mut v = [0.0; 7];
        for (k, name) in TRAJECTORY_COLUMNS.iter().enumerate() {
            v[k] = t.num(*line, fields, cols[k], name)?;
        }
        if let Some((pl, pt)) = prev {
            if !(v[0] > pt) {
                return Err(t.bad(
                    *line,
                    format!("time_s {} does not increase (line {pl} has {pt})", v[0]),
                    "times increasing down the file",
                ));
            }
        }
        prev = Some((*line, v[0]));
        rows.push(TrajectoryRow {
            time_s: v[0],
            position: [v[1], v[2], v[3]],
            roll_deg: v[4],
            pitch_deg: v[5],
            heading_deg: v[6],
        });
    }
    Trajectory::new(rows).map_err(|e| t.bad(t.header_line, e.to_string(), "at least two rows"))
}

/// Trajectory `t` with its body positions moved by correction `c` at each
/// row's time (`c` is linear between knots 0.5 s apart, the rows 5 ms
/// apart: the trajectory's own linear interpolation between rows then
/// follows it); `path` names the correction in an error.
///
/// # Errors
/// A correction that makes the rows unusable (not finite).
pub fn corrected_trajectory(
    t: &Trajectory,
    c: &tunnelrecon_rundir::TrajectoryCorrectionRecord,
    path: &Path,
) -> Result<Trajectory, SurveyError> {
    let c = tunnelrecon_ties::TrajectoryCorrection {
        t0_s: c.t0_s,
        knot_s: c.knot_s,
        knots: c.knots_m.clone(),
        sd_m: c.knots_sd_m.clone(),
    };
    let rows: Vec<TrajectoryRow> = t
        .rows()
        .iter()
        .map(|r| {
            let d = c.at(r.time_s);
            TrajectoryRow { position: [0, 1, 2].map(|q| r.position[q] + d[q]), ..*r }
        })
        .collect();
    Trajectory::new(rows).map_err(|e| {
        SurveyError::RunDir(tunnelrecon_rundir::RunDirError::Inconsistent {
            path: path.to_path_buf(),
            key: "knots_m".into(),
            problem: format!("the corrected trajectory: {e}"),
        })
    })
}

/// Read and check an image's lines table.
///
/// # Errors
/// [`SurveyError::Line`] naming the file and line: a header with neither or
/// both of `time_s` and `chainage_m`, a bad number, lines or values that do
/// not increase, fewer than two rows.
pub fn read_lines_table(path: &Path) -> Result<LineTable, SurveyError> {
    let expected = "line,time_s (the line clock) or line,chainage_m (the odometer)";
    let t = Table::read(path, &["line"], &["time_s", "chainage_m"], expected)?;
    let (what, col) = match (t.col("time_s"), t.col("chainage_m")) {
        (Some(c), None) => ("time_s", c),
        (None, Some(c)) => ("chainage_m", c),
        _ => {
            return Err(t.bad(
                t.header_line,
                "the header has both or neither of time_s and chainage_m".into(),
                expected,
            ))
        }
    };
    let lc = t.col("line").unwrap_or(0);
    let need = lc.max(col) + 1;
    let mut rows: Vec<(f64, f64)> = Vec::with_capacity(t.rows.len());
    let mut prev: Option<usize> = None;
    for (line, fields) in &t.rows {
        t.check_len(*line, fields, need)?;
        let (k, v) = (t.num(*line, fields, lc, "line")?, t.num(*line, fields, col, what)?);
        if let (Some(pl), Some(&(pk, pv))) = (prev, rows.last()) {
            if !(k > pk) {
                return Err(t.bad(
                    *line,
                    format!("line {k} does not increase (line {pl} has {pk})"),
                    "scan lines increasing down the file",
                ));
            }
            if !(v > pv) {
                return Err(t.bad(
                    *line,
                    format!("{what} {v} does not increase (line {pl} has {pv})"),
                    &format!("{what} increasing down the file"),
                ));
            }
        }
        prev = Some(*line);
        rows.push((k, v));
    }
    LineTable::new(rows, what).map_err(|e| t.bad(t.header_line, e.to_string(), "at least two rows"))
}

/// The per-line poses of image `image` (`lines` scan lines) from the
/// trajectory and its `line,time_s` table (read from `table_path`).
///
/// # Errors
/// [`SurveyError::Setting`] on `key` (the image's `lines`): a table of
/// chainages (a trajectory needs the line clock), a table that does not
/// cover the image's lines, a trajectory that does not cover their times —
/// naming the image, the line and its time.
pub fn whole_run_poses(
    survey: &Path,
    key: &str,
    image: &str,
    trajectory: Arc<Trajectory>,
    table: LineTable,
    mount: Mount,
    lines: u32,
) -> Result<MountedPoses, SurveyError> {
    let bad = |found: String, expected: &str| SurveyError::Setting {
        path: survey.to_path_buf(),
        key: key.to_string(),
        found,
        expected: expected.to_string(),
    };
    if table.what() != "time_s" {
        return Err(bad(
            format!("image {image}: a line,{} table", table.what()),
            "a line,time_s table (the line clock) with [trajectory]: the trajectory is in time",
        ));
    }
    MountedPoses::new(trajectory, table, mount, lines).map_err(|e| match e {
        TrajectoryError::NotCovered { .. } => {
            bad(format!("image {image}: {e}"), "a lines table and a trajectory that cover every scan line of the image")
        }
        other => bad(format!("image {image}: {other}"), "a valid lines table"),
    })
}

/// The per-line poses of whole-run image `im` of `survey` at `mount`: its
/// lines table and `[trajectory]`, over the image's scan lines (its TIFF's
/// width).
///
/// # Errors
/// Not a whole-run image, or no `[trajectory]` (named by key); the TIFF
/// cannot be read or does not fit its camera; the lines table or the
/// trajectory does not cover the image's lines (named by image, line and
/// time, [`whole_run_poses`]).
pub fn image_poses(survey: &Survey, im: &Image, mount: Mount) -> Result<MountedPoses, SurveyError> {
    let k = survey.images.iter().position(|i| i.id == im.id).unwrap_or(0);
    let (Some(w), Some(t)) = (&im.whole_run, &survey.trajectory) else {
        return Err(SurveyError::Setting {
            path: survey.path.clone(),
            key: format!("images[{k}].lines"),
            found: format!("image {}: no lines table or no [trajectory]", im.id),
            expected: "a whole-run image: lines = \"lines/ID.csv\" and [trajectory] file".into(),
        });
    };
    let lines = image_size(survey, im)?.width;
    whole_run_poses(
        &survey.path,
        &format!("images[{k}].lines"),
        &im.id,
        t.trajectory.clone(),
        w.table.clone(),
        mount,
        lines,
    )
}

/// Check every whole-run image of `survey` before a stage writes anything:
/// its TIFF fits its camera, its lines table and the trajectory cover its
/// scan lines.
///
/// # Errors
/// As [`image_poses`], for the first image that fails.
pub fn check_whole_run(survey: &Survey) -> Result<(), SurveyError> {
    for im in survey.images.iter().filter(|i| i.whole_run.is_some()) {
        let start = im.whole_run.as_ref().and_then(|w| w.mount_start);
        image_poses(survey, im, start.unwrap_or(ZERO_MOUNT))?;
    }
    Ok(())
}

/// The mounting at the body origin looking right (a placeholder the
/// calibration replaces with its own start).
pub const ZERO_MOUNT: Mount = Mount { lever_arm_m: [0.0; 3], boresight_deg: [0.0; 3] };

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_checked_and_named() {
        let tmp = tempfile::tempdir().unwrap();
        let file = |name: &str, text: &str| {
            let p = tmp.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let h = "time_s,x,y,z,roll_deg,pitch_deg,heading_deg\n";
        let ok = read_trajectory(&file("ok.csv", &format!("{h}0.0,1,2,3,0,0,90\n0.005,1.1,2,3,0,0,90\n"))).unwrap();
        assert_eq!(ok.span(), (0.0, 0.005));
        let e = read_trajectory(&file("dup.csv", &format!("{h}0.0,1,2,3,0,0,90\n0.0,1.1,2,3,0,0,90\n"))).unwrap_err();
        assert!(e.to_string().contains("line 3`: time_s 0 does not increase (line 2 has 0)"), "{e}");
        let e = read_trajectory(&file("nan.csv", &format!("{h}0.0,1,2,nan,0,0,90\n"))).unwrap_err();
        assert!(e.to_string().contains("line 2`: z \"nan\" is not finite"), "{e}");
        let e = read_lines_table(&file("l1.csv", "line,chainage_m\n0,10.0\n100,10.5\n200,10.4\n")).unwrap_err();
        assert!(e.to_string().contains("line 4`: chainage_m 10.4 does not increase (line 3 has 10.5)"), "{e}");
        let e = read_lines_table(&file("l2.csv", "line,time_s\n0,1.0\n0,1.5\n")).unwrap_err();
        assert!(e.to_string().contains("line 3`: line 0 does not increase"), "{e}");
        let e = read_lines_table(&file("l3.csv", "line,time_s,chainage_m\n0,1,2\n")).unwrap_err();
        assert!(e.to_string().contains("both or neither"), "{e}");
        // a trajectory that ends before the image's last line: the image, the line and its time
        let table = read_lines_table(&file("l4.csv", "line,time_s\n0,0.0\n1000,0.01\n")).unwrap();
        let m = Mount { lever_arm_m: [0.0; 3], boresight_deg: [0.0; 3] };
        let e =
            whole_run_poses(Path::new("s.toml"), "images[0].lines", "lw", Arc::new(ok), table, m, 1001).unwrap_err();
        assert!(e.to_string().contains("image lw: line 1000 at time 0.010000 s is outside the trajectory"), "{e}");
    }
}
