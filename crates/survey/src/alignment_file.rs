//! `[axis] file = "alignment.csv"`: the design alignment, one row per
//! centre-line point, `chainage_m,x,y,z` (world), chainage increasing.
//!
//! Every row is checked once, here, and a bad one is named by its line:
//! a value that is not a finite number, a chainage that does not increase,
//! a gap (the chainage advancing by more than 1 % + 1 cm beyond the 3-D
//! distance between the points, or the points farther apart than that:
//! rows missing or a wrong chainage; or a step over 50 m and ten times the
//! file's median step), a kink (the centre line turning by more than 5 deg
//! at a row, [`tunnelrecon_geometry::curved::MAX_TURN_DEG`]), a chainage
//! that drifts from the 3-D arc length along the rows (more than 5 mm +
//! 0.1 mm per m from the first row: a file stationed in plan on a grade).

use crate::csv::Table;
use crate::SurveyError;
use std::path::Path;
use tunnelrecon_geometry::curved::{CurvedAlignment, MAX_TURN_DEG};
use tunnelrecon_geometry::{GeometryError, P3};

/// What the header must say.
const EXPECTED: &str = "chainage_m,x,y,z";

/// How far a row's chainage may be from the first row's plus the 3-D arc
/// length to it: this (m) plus [`CHAINAGE_DRIFT_RATE`] times the distance.
const CHAINAGE_DRIFT_M: f64 = 0.005;
/// See [`CHAINAGE_DRIFT_M`] (m per m: 0.1 mm per m, 10 cm per km).
const CHAINAGE_DRIFT_RATE: f64 = 1e-4;

/// A step between rows longer than this and ten times the median is a gap (m).
const MAX_STEP_M: f64 = 50.0;

/// Read and check an alignment file: `(chainage_m, world point)` per row.
///
/// # Errors
/// [`SurveyError::Line`] naming the file and the line of the first bad row
/// (see the module docs), or the file cannot be read.
pub fn read_alignment(path: &Path) -> Result<Vec<(f64, P3)>, SurveyError> {
    let t = Table::read(path, &["chainage_m", "x", "y", "z"], &[], EXPECTED)?;
    let cols = ["chainage_m", "x", "y", "z"].map(|n| t.col(n).unwrap_or(0));
    let need = cols.iter().max().map_or(4, |m| m + 1);
    let mut rows: Vec<(usize, f64, P3)> = Vec::with_capacity(t.rows.len());
    for (line, fields) in &t.rows {
        t.check_len(*line, fields, need)?;
        let [c, x, y, z] = [0, 1, 2, 3].map(|k| t.num(*line, fields, cols[k], ["chainage_m", "x", "y", "z"][k]));
        let (c, p) = (c?, [x?, y?, z?]);
        if let Some(&(prev_line, prev_c, prev_p)) = rows.last() {
            if !(c > prev_c) {
                return Err(t.bad(
                    *line,
                    format!("chainage_m {c} does not increase (line {prev_line} has {prev_c})"),
                    "chainages increasing down the file",
                ));
            }
            let dist = (0..3).map(|k| (p[k] - prev_p[k]).powi(2)).sum::<f64>().sqrt();
            let step = c - prev_c;
            if (step - dist).abs() > 0.01 * step + 0.01 {
                return Err(t.bad(
                    *line,
                    format!(
                        "a gap: the chainage advances by {step:.3} m from line {prev_line} but the point is {dist:.3} m from its point"
                    ),
                    "consecutive rows whose chainage step is the distance between their points (within 1 % + 1 cm)",
                ));
            }
        }
        rows.push((*line, c, p));
    }
    if rows.len() < 2 {
        return Err(t.bad(
            t.header_line,
            format!("{} row(s)", rows.len()),
            "at least two rows of chainage_m,x,y,z along the tunnel",
        ));
    }
    let mut steps: Vec<f64> = rows.windows(2).map(|w| w[1].1 - w[0].1).collect();
    steps.sort_by(f64::total_cmp);
    let median = steps[steps.len() / 2];
    for w in rows.windows(2) {
        let step = w[1].1 - w[0].1;
        if step > MAX_STEP_M && step > 10.0 * median {
            return Err(t.bad(
                w[1].0,
                format!("a gap of {step:.1} m after line {} (the rows are {median:.1} m apart elsewhere)", w[0].0),
                "rows along the whole alignment, at most 50 m or ten times the usual step apart",
            ));
        }
    }
    let points: Vec<P3> = rows.iter().map(|r| r.2).collect();
    let curve = CurvedAlignment::new(&points, rows[0].1, 1.0).map_err(|e| match e {
        GeometryError::BadVertex { index, reason } => {
            t.bad(rows[index].0, reason, &format!("a smooth centre line (turning at most {MAX_TURN_DEG} deg at a row)"))
        }
        other => t.bad(t.header_line, other.to_string(), "a centre line along the tunnel"),
    })?;
    // the chainage downstream is the first row's plus the 3-D arc length: every row's own
    // must agree with it (a file stationed in plan on a grade, or steps each within the 1 %
    // above but drifting, would otherwise be read with chainages off by metres per km)
    for ((line, c, _), arc) in rows.iter().zip(curve.point_chainages_m()) {
        let tol = CHAINAGE_DRIFT_M + CHAINAGE_DRIFT_RATE * (c - rows[0].1);
        if (c - arc).abs() > tol {
            return Err(t.bad(
                *line,
                format!(
                    "chainage_m {c} but the 3-D arc length along the rows from line {} puts this point at {arc:.3} m",
                    rows[0].0
                ),
                &format!(
                    "chainages that are the 3-D arc length along the centre line (within {:.0} mm + {:.0} mm per km); a file stationed in plan needs its 3-D chainage",
                    CHAINAGE_DRIFT_M * 1e3,
                    CHAINAGE_DRIFT_RATE * 1e6
                ),
            ));
        }
    }
    Ok(rows.into_iter().map(|(_, c, p)| (c, p)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(name: &str, text: &str) -> Result<Vec<(f64, P3)>, SurveyError> {
        let p = std::env::temp_dir().join(format!("tr-align-{}-{name}.csv", std::process::id()));
        std::fs::write(&p, text).unwrap();
        let r = read_alignment(&p);
        let _ = std::fs::remove_file(&p);
        r
    }

    /// A curve of R = 300 m, a row every 2 m of arc, from chainage 1000 m.
    fn rows(n: usize) -> Vec<(f64, [f64; 3])> {
        (0..n)
            .map(|i| {
                let a = 2.0 * i as f64;
                let t = a / 300.0;
                (1000.0 + a, [350_000.0 + 300.0 * t.sin(), 4_800_000.0 + 300.0 * (1.0 - t.cos()), 500.0])
            })
            .collect()
    }

    fn text(rows: &[(f64, [f64; 3])]) -> String {
        let mut s = String::from("# a design alignment\nchainage_m,x,y,z\n");
        for (c, p) in rows {
            s.push_str(&format!("{c},{},{},{}\n", p[0], p[1], p[2]));
        }
        s
    }

    fn line_of(e: SurveyError) -> (usize, String) {
        match e {
            SurveyError::Line { line, found, .. } => (line, found),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_good_alignment_reads_and_every_bad_row_is_named_by_its_line() {
        let good = rows(30);
        let r = read("good", &text(&good)).unwrap();
        assert_eq!(r.len(), 30);
        assert_eq!(r[3].0, 1006.0);
        // data rows start at line 3 (a comment, the header); row i is line i + 3
        let mut bad = good.clone();
        bad[7].0 = bad[6].0;
        let (line, found) = line_of(read("repeat", &text(&bad)).unwrap_err());
        assert!(line == 10 && found.contains("does not increase"), "{line}: {found}");
        let mut bad = good.clone();
        bad[12].1[1] = f64::NAN;
        let (line, found) = line_of(read("nan", &text(&bad)).unwrap_err());
        assert!(line == 15 && found.contains("not finite"), "{line}: {found}");
        // rows 10..19 missing but the chainage kept: fine (a sparser stretch)
        let sparse: Vec<_> = good.iter().enumerate().filter(|(i, _)| !(10..20).contains(i)).map(|(_, r)| *r).collect();
        assert!(read("sparse", &text(&sparse)).is_ok());
        // a chainage that jumps by 5 m where the points are 2 m apart
        let mut bad = good.clone();
        for r in bad.iter_mut().skip(20) {
            r.0 += 5.0;
        }
        let (line, found) = line_of(read("jump", &text(&bad)).unwrap_err());
        assert!(line == 23 && found.contains("a gap"), "{line}: {found}");
        // a gap of 60 m in a file of 2 m steps
        let mut long = rows(60);
        long.drain(20..50);
        let (line, found) = line_of(read("gap", &text(&long)).unwrap_err());
        assert!(line == 23 && found.contains("a gap of 62.0 m"), "{line}: {found}");
        // a kink: the centre line turns by 10 deg at row 15
        let mut bad = good.clone();
        let turn = 10f64.to_radians();
        let (c15, p15) = bad[15];
        for r in bad.iter_mut().skip(16) {
            let d = [r.1[0] - p15[0], r.1[1] - p15[1]];
            let (s, c) = turn.sin_cos();
            r.1 = [p15[0] + c * d[0] - s * d[1], p15[1] + s * d[0] + c * d[1], r.1[2]];
            let _ = c15;
        }
        let (line, found) = line_of(read("kink", &text(&bad)).unwrap_err());
        assert!(line == 18 && found.contains("turns by"), "{line}: {found}");
        let (_, found) = line_of(read("one", &text(&good[..1])).unwrap_err());
        assert!(found.contains("1 row"), "{found}");
        let (line, found) = line_of(read("header", "chainage,x,y,z\n0,1,2,3\n").unwrap_err());
        assert!(line == 1 && found.contains("chainage_m"), "{line}: {found}");
    }

    #[test]
    fn a_chainage_that_drifts_from_the_3d_arc_length_is_named() {
        // a straight 4 % grade stationed in plan: every step is 0.08 % short of its 3-D
        // length (within the per-step 1 % + 1 cm), 0.48 m short after 600 m
        let plan: Vec<(f64, [f64; 3])> = (0..300)
            .map(|i| (2.0 * i as f64, [350_000.0 + 2.0 * i as f64, 4_800_000.0, 500.0 + 0.08 * i as f64]))
            .collect();
        let (line, found) = line_of(read("plan", &text(&plan)).unwrap_err());
        // off by 0.0008 d > 5 mm + 0.1 mm/m d from d = 7.1 m: the fifth row (d = 8 m), line 7
        assert!(line == 7 && found.contains("3-D arc length"), "{line}: {found}");
        // the same rows at their 3-D chainage read
        let k = (1.0f64 + 0.04 * 0.04).sqrt();
        let three_d: Vec<(f64, [f64; 3])> = plan.iter().map(|(c, p)| (c * k, *p)).collect();
        assert_eq!(read("3d", &text(&three_d)).unwrap().len(), 300);
    }
}
