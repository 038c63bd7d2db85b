//! `run`'s cracks stage end to end on the twin (small preset, `[cracks]
//! enabled`): the painted cracks of truth.json found on block 0's
//! orthophoto, placed and measured in 3D against their true world
//! polylines, shown in the report, not found again on a rerun; `cracks
//! RUN`'s bad inputs named (exit 2, nothing written). The stage and the
//! command are one function (`survey::cracks_stage::run`).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run, simulated_run};
use tunnelrecon_rundir::CracksRecord;
use tunnelrecon_sim::truth::Truth;

fn s(p: &std::path::Path) -> &str {
    p.to_str().unwrap()
}

/// Distance of `p` to the polyline `poly` (m).
fn to_polyline(p: [f64; 3], poly: &[[f64; 3]]) -> f64 {
    poly.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let ab: Vec<f64> = (0..3).map(|k| b[k] - a[k]).collect();
            let l2: f64 = ab.iter().map(|v| v * v).sum();
            let u =
                if l2 == 0.0 { 0.0 } else { ((0..3).map(|k| ab[k] * (p[k] - a[k])).sum::<f64>() / l2).clamp(0.0, 1.0) };
            (0..3).map(|k| (p[k] - a[k] - u * ab[k]).powi(2)).sum::<f64>().sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn cracks_finds_the_painted_cracks_on_the_lining_in_3d() {
    let tmp = tempfile::tempdir().unwrap();
    let (sim, out) = simulated_run(tmp.path());
    let survey = sim.join("survey.toml");
    let cr = tmp.path().join("cracks");
    let text = std::fs::read_to_string(&survey).unwrap();
    assert!(!text.contains("[cracks]"));
    // no clouds: the ortho and the comparison only
    let text = text.replace("format = \"laz\"", "format = \"none\"");
    let bad = text.clone() + "\n[cracks]\nenabled = true\nhigh = 0.02\n";
    std::fs::write(&survey, &bad).unwrap();
    assert_bad(&["run", s(&survey), "--out", s(&out)], &["cracks.low", "cracks.high"]);
    std::fs::write(&survey, text + "\n[cracks]\nenabled = true\n").unwrap();
    // before the ortho stage: named, nothing written
    assert_bad(&["cracks", s(&out), "--out", s(&cr)], &["no orthophoto", "ortho stage"]);
    assert!(!cr.exists());
    for stage in ["calibrate", "ortho"] {
        let (code, _, err) = run(&["-q", stage, s(&survey), "--out", s(&out)]);
        assert_eq!(code, 0, "{err}");
    }
    assert_bad(&["cracks", s(&out), "--block", "7", "--out", s(&cr)], &["--block", "block 7", "profile.json"]);
    assert_bad(&["cracks", s(&out), "--high", "0.01", "--out", s(&cr)], &["--low", "--high"]);
    assert!(!cr.exists());
    let (code, stdout, err) = run(&["run", s(&survey), "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.lines().any(|l| l.starts_with("cracks") && l.ends_with(" s")), "{stdout}");
    let cr = out.join("cracks");
    let rec: CracksRecord = serde_json::from_str(&std::fs::read_to_string(cr.join("cracks.geojson")).unwrap()).unwrap();
    let csv = std::fs::read_to_string(cr.join("cracks.csv")).unwrap();
    assert!(csv.starts_with("crack,block,length_m,width_mean_mm,width_max_mm,confidence\n"));
    assert_eq!(csv.lines().count(), rec.features.len() + 1);
    assert!(cr.join("joints.csv").is_file() && cr.join("overlay-block-00.png").is_file());
    // the report: the table, the map, a figure of each of the longest three
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("5. Cracks found") && html.contains("overlay-block-00.png"), "no crack section");
    let figures = (0..3).filter(|i| cr.join(format!("crack-{i:04}.png")).is_file()).count();
    assert_eq!(figures, 3.min(rec.features.len()));
    assert_eq!(html.matches(": width along it</text>").count(), figures, "one width figure per close-up");
    // resumable: nothing to find again
    let (code, stdout, err) = run(&["run", s(&survey), "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.lines().any(|l| l.starts_with("cracks") && l.contains("up to date")), "{stdout}");
    let truth: Truth = serde_json::from_str(&std::fs::read_to_string(sim.join("truth/truth.json")).unwrap()).unwrap();
    let ortho: tunnelrecon_rundir::OrthoRecord =
        serde_json::from_str(&std::fs::read_to_string(out.join("ortho/block-00.json")).unwrap()).unwrap();
    let pixel_mm = ortho.geometry.resolution_m * 1e3;
    // every painted crack at least a pixel of the ortho wide is found: a
    // crack on it (median distance of its vertices <= 10 mm: the images'
    // calibration), its 3D length within 1 % of the true one
    let mut checked = 0;
    for t in truth.cracks.iter().filter(|t| t.width_mm >= pixel_mm) {
        let on: Vec<_> = rec
            .features
            .iter()
            .filter(|f| {
                median(f.geometry.coordinates.iter().map(|p| to_polyline(*p, &t.polyline_world)).collect()) <= 0.010
            })
            .collect();
        let longest = on.iter().map(|f| f.properties.length_m).fold(0.0, f64::max);
        assert!(
            (longest - t.length_3d_m).abs() <= 0.01 * t.length_3d_m,
            "crack {} ({} mm wide, {:.4} m): found {:.4} m",
            t.id,
            t.width_mm,
            t.length_3d_m,
            longest
        );
        checked += 1;
    }
    assert!(checked >= 10, "{checked} cracks checked");
    // the gauge card's bars are no cracks
    for b in &truth.gauge.bars {
        let mut rect = b.corners_world.to_vec();
        rect.push(b.corners_world[0]);
        for f in &rec.features {
            let d = median(f.geometry.coordinates.iter().map(|p| to_polyline(*p, &rect)).collect());
            assert!(d > 0.005, "crack {} lies on the gauge's {} mm bar", f.properties.crack, b.width_mm);
        }
    }
    // and what is found long is a painted crack (the joints are apart)
    for f in rec.features.iter().filter(|f| f.properties.length_m >= 0.1) {
        let d = |poly: &[[f64; 3]]| median(f.geometry.coordinates.iter().map(|p| to_polyline(*p, poly)).collect());
        assert!(
            truth.cracks.iter().any(|t| d(&t.polyline_world) <= 0.010),
            "crack {} ({:.3} m at chainage {:?}) is on no painted crack",
            f.properties.crack,
            f.properties.length_m,
            f.properties.chainage_m
        );
    }
    // an ortho cut short: named once, with what is wrong, nothing written
    let tif = out.join("ortho/block-00.tif");
    let b = std::fs::read(&tif).unwrap();
    std::fs::write(&tif, &b[..b.len() / 2]).unwrap();
    let again = tmp.path().join("cracks-again");
    let err = assert_bad(&["cracks", s(&out), "--out", s(&again)], &["block-00.tif", "`ortho`"]);
    assert_eq!(err.matches("block-00.tif").count(), 1, "the file named once: {err}");
    assert!(!again.exists());
}
