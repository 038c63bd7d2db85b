//! The detector against the synthetic truth (`synth`): recall, precision,
//! length and width errors on seeded scenes (docs/cracks.md has the table).
//! Seeds 1-3 were used while developing; the asserted ones are 11-16,
//! held out.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_cracks::synth::{render, score, Scene, Scores};
use tunnelrecon_cracks::{detect, Params};

fn run(sc: &Scene) -> Scores {
    let t = render(sc);
    let d = detect(&t.image, sc.pixel_mm, &Params::default()).unwrap();
    let s = score(&t, &d, 2.0, 1.0);
    println!(
        "seed {} px {} mm joints {} stain {} ring {}: recall {:.3} precision {:.3} length {:+.4} width median {:.3} p90 {:.3} mm (n {}) crack-on-joint {:.0} px; {} cracks {} joints {} rings",
        sc.seed,
        sc.pixel_mm,
        sc.joints,
        sc.stain,
        sc.ring,
        s.recall,
        s.precision,
        s.length_error,
        s.width_err_median_mm,
        s.width_err_p90_mm,
        s.width_n,
        s.crack_on_joint_px,
        d.cracks.len(),
        d.joints.len(),
        d.rings_dropped
    );
    s
}

fn scenes(seeds: std::ops::RangeInclusive<u64>) -> Vec<Scene> {
    let mut out = Vec::new();
    for seed in seeds {
        let mut sc = Scene::new(seed);
        // pixel sizes of the twin's orthos: 0.1 to 0.3 mm/px
        sc.pixel_mm = [0.1, 0.2, 0.3][seed as usize % 3];
        sc.psf_px = [0.45, 0.55, 0.65][seed as usize % 3];
        match seed % 4 {
            0 => {}
            1 => sc.joints = 2,
            2 => sc.stain = true,
            _ => sc.ring = true,
        }
        out.push(sc);
    }
    out
}

/// Recall along the true centreline (cracks >= 1 px wide, 2 px tolerance),
/// precision by length, length error, on every held-out scene. The bounds
/// are what this slice reaches with a margin, not the goals
/// (recall >= 0.9, precision >= 0.9, length <= 2 %): docs/cracks.md has
/// the measured table and the gap.
#[test]
fn held_out_scenes_meet_recall_precision_and_length() {
    for sc in scenes(11..=16) {
        let s = run(&sc);
        assert!(s.recall >= 0.85, "seed {}: recall {:.3}", sc.seed, s.recall);
        assert!(s.precision >= 0.8, "seed {}: precision {:.3}", sc.seed, s.precision);
        assert!(s.length_error.abs() <= 0.05, "seed {}: length error {:+.4}", sc.seed, s.length_error);
        // no joint length counted as crack
        assert!(s.crack_on_joint_px <= 60.0, "seed {}: {} px of crack on joints", sc.seed, s.crack_on_joint_px);
    }
}

/// Widths by the area model against the rendered truth, from 1.5 px wide.
#[test]
fn held_out_widths_within_goal() {
    let mut med = Vec::new();
    for sc in scenes(11..=16) {
        let s = run(&sc);
        assert!(s.width_n > 100, "seed {}: {} widths compared", sc.seed, s.width_n);
        assert!(s.width_err_median_mm <= 0.15, "seed {}: median width error {:.3} mm", sc.seed, s.width_err_median_mm);
        assert!(s.width_err_p90_mm <= 0.6, "seed {}: p90 width error {:.3} mm", sc.seed, s.width_err_p90_mm);
        med.push(s.width_err_median_mm);
    }
    let mean = med.iter().sum::<f64>() / med.len() as f64;
    assert!(mean <= 0.08, "mean of the medians {mean:.3} mm");
}

/// Joints are reported as joints: each drawn joint found, none as a crack.
#[test]
fn straight_joints_are_joints_not_cracks() {
    for seed in [21u64, 22] {
        let mut sc = Scene::new(seed);
        sc.joints = 2;
        let t = render(&sc);
        let d = detect(&t.image, sc.pixel_mm, &Params::default()).unwrap();
        let s = score(&t, &d, 2.0, 1.0);
        let joint_len: f64 = d.joints.iter().map(|j| j.length_px).sum();
        // two joints across a 768 px image, minus the gaps where cracks cross
        assert!(joint_len >= 0.8 * 2.0 * 768.0, "seed {seed}: joints {joint_len:.0} px");
        assert!(s.crack_on_joint_px <= 40.0, "seed {seed}: {:.0} px of crack on the joints", s.crack_on_joint_px);
    }
}

/// The oracle itself: a detection equal to the truth scores 1, 1, 0 and
/// no width error; one with nothing scores recall 0.
#[test]
fn score_of_the_truth_is_perfect() {
    let sc = Scene::new(7);
    let t = render(&sc);
    let cracks = t
        .cracks
        .iter()
        .map(|c| tunnelrecon_cracks::Line {
            points: c.points.clone(),
            length_px: 0.0,
            widths_mm: c.widths_mm.clone(),
            width_mean_mm: f64::NAN,
            width_max_mm: f64::NAN,
            confidence: 1.0,
        })
        .collect();
    let n = sc.size;
    let d = tunnelrecon_cracks::Detection {
        width: n,
        height: n,
        pixel_mm: sc.pixel_mm,
        cracks,
        joints: vec![],
        rings_dropped: 0,
        gauge_bars_dropped: 0,
        mask: vec![0; n * n],
    };
    let s = score(&t, &d, 2.0, 1.0);
    assert!((s.recall - 1.0).abs() < 1e-9 && (s.precision - 1.0).abs() < 1e-9);
    assert!(s.length_error.abs() < 1e-9, "{}", s.length_error);
    assert!(s.width_err_p90_mm < 1e-9);
    let empty = tunnelrecon_cracks::Detection { cracks: vec![], ..d };
    assert_eq!(score(&t, &empty, 2.0, 1.0).recall, 0.0);
}
