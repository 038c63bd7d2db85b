//! `change` end to end on the twin: epoch A the small preset (seed 1),
//! epoch B its second epoch (`simulate --epoch-of`, seed 2) with known
//! changes and a known misregistration; the oracles of issue 17 against
//! truth/changes.json, and the bad inputs named (exit 2, nothing written).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, run, two_epochs};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use tunnelrecon_change::icp::rotation_angle;
use tunnelrecon_rundir::ChangeRecord;
use tunnelrecon_sim::epoch::{EpochTruth, TrueChange};

struct Epochs {
    _dir: tempfile::TempDir,
    root: PathBuf,
    sim_b: PathBuf,
    run_a: PathBuf,
    run_b: PathBuf,
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The two epochs, each with its profile stage run (once per test binary).
fn epochs() -> &'static Epochs {
    static E: OnceLock<Epochs> = OnceLock::new();
    E.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().to_path_buf();
        let (_, sim_b, run_a, run_b) = two_epochs(&root, "profile");
        Epochs { _dir: dir, root, sim_b, run_a, run_b }
    })
}

/// Nothing at `out`, and no temporary beside it.
fn nothing_written(out: &Path) {
    assert!(!out.exists(), "{} was written", out.display());
    let parent = out.parent().unwrap();
    let name = out.file_name().unwrap().to_str().unwrap();
    for e in std::fs::read_dir(parent).unwrap() {
        let n = e.unwrap().file_name().into_string().unwrap();
        assert!(!n.starts_with(&format!(".{name}.")), "a temporary was left: {n}");
    }
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// The region of `regions` that holds the change's centre (its sign).
fn region_at<'a>(
    regions: &'a [tunnelrecon_change::regions::Region],
    c: &TrueChange,
) -> Option<&'a tunnelrecon_change::regions::Region> {
    let sign = if c.amplitude_m > 0.0 { 1 } else { -1 };
    regions.iter().find(|r| {
        r.sign == sign
            && (r.chainage_range_m[0]..=r.chainage_range_m[1]).contains(&c.chainage_m)
            && (r.arc_range_m[0] - 0.05..=r.arc_range_m[1] + 0.05).contains(&c.arc_m)
    })
}

#[test]
fn change_recovers_the_twins_misregistration_convergence_and_changes() {
    let e = epochs();
    let out = e.root.join("change");
    let (code, stdout, err) = run(&["change", s(&e.run_a), s(&e.run_b), "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    println!("{stdout}");
    let r: ChangeRecord = tunnelrecon_rundir::read_json(&out.join("change.json"), "change.json").unwrap();
    let t: EpochTruth =
        serde_json::from_str(&std::fs::read_to_string(e.sim_b.join("truth/changes.json")).unwrap()).unwrap();
    let tun = &t.tunnel;
    let (axis, _, _) = tun.basis();

    // registration: B was moved by M; the registration composed with M is
    // the identity but for the translation along the axis, which a straight
    // prismatic tunnel does not fix (reported as unconstrained)
    let g = &r.registration;
    let m = &t.misregistration;
    let residual = mat_mul(&g.rotation, &m.rotation());
    let angle_deg = rotation_angle(&residual).to_degrees();
    let (across, along) = common::registration_residual(g, m, tun);
    let true_along: f64 = (0..3).map(|i| m.translation_m[i] * axis[i]).sum();
    println!(
        "registration: residual rotation {angle_deg:.5} deg, worst displacement across the axis {:.3} mm, along it {:.2} mm (the truth moved {:.2} mm along it at the pivot); registration error {:.2} mm, {} of {} patches changed",
        across * 1e3,
        along * 1e3,
        true_along * 1e3,
        g.registration_error_m * 1e3,
        g.n_changed_patches,
        g.n_patches
    );
    assert!(angle_deg < 0.002, "{angle_deg} deg");
    assert!(across < 0.001, "{} mm", across * 1e3);
    assert_eq!(g.unconstrained.len(), 1, "{:?}", g.unconstrained);
    let u = &g.unconstrained[0].direction;
    let cos: f64 = (0..3).map(|i| u[3 + i] * axis[i]).sum();
    assert!(cos.abs() > 0.99, "the unconstrained direction {u:?} is not the axis");
    assert!(r.warnings.iter().any(|w| w.contains("along the axis")), "{:?}", r.warnings);

    // convergence: the ovalisation's share of each section's slab (+-0.5 m)
    let ov = t.input.ovalisation.unwrap();
    let local: Vec<&TrueChange> = t.changes.iter().filter(|c| c.kind != "ovalisation").collect();
    let mut worst_ab = 0.0f64;
    let mut worst_point = 0.0f64;
    let mut checked = 0;
    for row in &r.sections {
        let (lo, hi) = ((row.chainage_m - 0.5).max(0.0), (row.chainage_m + 0.5).min(tun.length_m));
        let share = ((hi.min(ov.to_m) - lo.max(ov.from_m)).max(0.0)) / (hi - lo);
        // a section whose slab meets a bulge or a spall measures it, not the ovalisation
        if local.iter().any(|c| c.chainage_range_m[0] < hi && c.chainage_range_m[1] > lo) {
            continue;
        }
        checked += 1;
        let c = &row.change;
        let ea = (c.delta_a_held_m - share * ov.delta_a_m).abs();
        let eb = (c.delta_b_held_m - share * ov.delta_b_m).abs();
        worst_ab = worst_ab.max(ea).max(eb);
        // the worst point of the lining: 4 mm on a section wholly in the
        // ovalised block (the peak of |4 cos 2 theta| at the springline and
        // the crown), 0 wholly out of it
        if share == 0.0 || share == 1.0 {
            let truth = share * ov.delta_a_m.abs().max(ov.delta_b_m.abs());
            worst_point = worst_point.max((c.worst_change_m.abs() - truth).abs());
        }
        println!(
            "section {} {:5.1} m: da {:+.2} db {:+.2} mm (truth {:+.2} {:+.2}; free centre {:+.2} {:+.2}), worst {:+.2} mm",
            row.section,
            row.chainage_m,
            c.delta_a_held_m * 1e3,
            c.delta_b_held_m * 1e3,
            share * ov.delta_a_m * 1e3,
            share * ov.delta_b_m * 1e3,
            c.delta_a_m * 1e3,
            c.delta_b_m * 1e3,
            c.worst_change_m * 1e3
        );
    }
    println!(
        "convergence: {checked} sections, a and b within {:.2} mm, worst point within {:.2} mm",
        worst_ab * 1e3,
        worst_point * 1e3
    );
    assert!(checked >= 9, "{checked}");
    assert!(worst_ab < 0.001, "{} mm", worst_ab * 1e3);
    assert!(worst_point < 0.001, "{} mm", worst_point * 1e3);

    // the local changes at the local scale: found, footprint within 20 %
    let maps = |scale: &'static str| r.blocks.iter().filter(move |b| b.scale == scale);
    for c in &local {
        let block = maps("local")
            .find(|b| b.chainage0_m <= c.chainage_m && c.chainage_m <= b.chainage0_m + b.width as f64 * b.cell_m);
        let reg = region_at(&block.unwrap().regions, c).unwrap_or_else(|| panic!("{} not found", c.kind));
        let rel = reg.footprint_m2 / c.area_m2 - 1.0;
        println!(
            "{}: region of {:.3} m^2 (LoD contour), footprint {:.4} m^2 vs {:.4} m^2 true ({:+.1} %), max {:+.1} mm (true {:+.1})",
            c.kind,
            reg.area_m2,
            reg.footprint_m2,
            c.area_m2,
            rel * 100.0,
            reg.max_change_m * 1e3,
            c.amplitude_m * 1e3
        );
        assert!(rel.abs() < 0.2, "{}: {:+.1} %", c.kind, rel * 100.0);
        // the significant region (the LoD95 contour) covers the change and
        // reaches past its edge by at most two cells all round (perimeter of
        // a disc of the true area x 2 cells)
        let cell = block.unwrap().cell_m;
        let rim = 2.0 * (std::f64::consts::PI * c.area_m2).sqrt() * 2.0 * cell;
        assert!(
            reg.area_m2 >= 0.8 * c.area_m2 && reg.area_m2 <= c.area_m2 + rim && reg.area_m2 >= reg.footprint_m2,
            "{}: region {:.4} m^2 vs true {:.4} m^2 (+ rim {rim:.4})",
            c.kind,
            reg.area_m2,
            c.area_m2
        );
    }
    // the ovalisation at the broad scale: its regions' footprints together
    let ovr: Vec<_> = maps("broad")
        .flat_map(|b| b.regions.iter())
        .filter(|x| x.chainage_m > ov.from_m && x.chainage_m < ov.to_m && x.area_m2 > 1.0)
        .collect();
    let ovc = t.changes.iter().find(|c| c.kind == "ovalisation").unwrap();
    let fp: f64 = ovr.iter().map(|x| x.footprint_m2).sum();
    let rel = fp / ovc.area_m2 - 1.0;
    println!(
        "ovalisation: {} regions, footprint {fp:.1} m^2 vs {:.1} m^2 true ({:+.1} %)",
        ovr.len(),
        ovc.area_m2,
        rel * 100.0
    );
    assert!(ovr.len() >= 3, "the crown and the two walls: {}", ovr.len());
    assert!(rel.abs() < 0.2, "{:+.1} %", rel * 100.0);

    // false significant area: regions on the unchanged lining (block 0 away
    // from the bulge and the spall), at both scales
    for scale in ["local", "broad"] {
        let mut false_area = 0.0;
        let mut unchanged = 0.0;
        for b in maps(scale) {
            // chainage0_m is the first cell's centre
            let end = b.chainage0_m + (b.width as f64 - 0.5) * b.cell_m;
            if end > ov.from_m + 1e-6 {
                continue;
            }
            unchanged += b.area_with_data_m2;
            for x in &b.regions {
                let near = local.iter().any(|c| {
                    x.chainage_range_m[0] < c.chainage_range_m[1] + 0.2
                        && x.chainage_range_m[1] > c.chainage_range_m[0] - 0.2
                        && x.arc_range_m[0] < c.arc_range_m[1] + 0.2
                        && x.arc_range_m[1] > c.arc_range_m[0] - 0.2
                });
                if !near {
                    false_area += x.area_m2;
                }
            }
        }
        println!(
            "false significant area ({scale} scale): {false_area:.3} m^2 of {unchanged:.0} m^2 ({:.3} %)",
            100.0 * false_area / unchanged
        );
        assert!(unchanged > 300.0, "{scale}: {unchanged} m^2");
        assert!(false_area < 0.01 * unchanged, "{scale}");
    }

    // the files: the map as float32 mm with the record's size, the cloud of core points
    let b = maps("local").next().unwrap();
    let f = std::fs::File::open(out.join(&b.map_tif)).unwrap();
    let mut d = tiff::decoder::Decoder::new(f).unwrap();
    assert_eq!(d.dimensions().unwrap(), (b.width as u32, b.height as u32));
    let tiff::decoder::DecodingResult::F32(v) = d.read_image().unwrap() else { panic!("not float32") };
    let finite = v.iter().filter(|x| x.is_finite()).count();
    assert_eq!(finite, b.cells_with_data);
    let las = las::Reader::from_path(out.join(&b.m3c2)).unwrap();
    assert_eq!(las.header().number_of_points(), (b.width * b.height) as u64);
    assert!(out.join(&b.map_png).is_file() && out.join("convergence.csv").is_file());
}

/// A run folder (profile stage) of another tunnel's MLS cloud: epoch B's
/// tunnel changed by `edit`.
fn other_run(e: &Epochs, name: &str, edit: &dyn Fn(&mut tunnelrecon_sim::TrueTunnel)) -> PathBuf {
    other_run_to(e, name, 20.0, edit)
}

/// [`other_run`] with epoch B's MLS cloud ending at chainage `to_m`.
fn other_run_to(e: &Epochs, name: &str, to_m: f64, edit: &dyn Fn(&mut tunnelrecon_sim::TrueTunnel)) -> PathBuf {
    let t: EpochTruth =
        serde_json::from_str(&std::fs::read_to_string(e.sim_b.join("truth/changes.json")).unwrap()).unwrap();
    let mut other = t.tunnel.clone();
    edit(&mut other);
    let dir = e.root.join(format!("sim-{name}"));
    std::fs::create_dir_all(dir.join("cloud")).unwrap();
    let mut w = tunnelrecon_cloud::create(&dir.join("cloud/block-00.laz"), Default::default()).unwrap();
    let p = tunnelrecon_sim::MlsParams { to_m, line_spacing_m: 0.045, point_spacing_m: 0.04, ..Default::default() };
    tunnelrecon_sim::simulate_mls(&other, &p, |c: &tunnelrecon_cloud::PointChunk, _| w.write(c, &[])).unwrap();
    w.finish().unwrap();
    std::fs::write(dir.join("survey.toml"), "name = \"another tunnel\"\nblock_length_m = 20.0\n[cloud]\nfiles = [\"cloud/block-00.laz\"]\n[profile]\nslice_width_m = 0.1\nsections_per_block = 6\n").unwrap();
    let out = e.root.join(format!("run-{name}"));
    let (code, _, err) = run(&["-q", "profile", s(&dir.join("survey.toml")), "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    out
}

#[test]
fn change_of_two_tunnels_that_do_not_overlap_is_refused() {
    let e = epochs();
    // the same direction 200 m to the side: another tunnel
    let run_x = other_run(e, "aside", &|t| {
        let (_, right, _) = t.basis();
        for k in 0..3 {
            t.origin_world[k] += 200.0 * right[k];
        }
    });
    let out = e.root.join("change-aside");
    assert_bad(&["change", s(&e.run_a), s(&run_x), "--out", s(&out)], &["run-aside", "do not overlap", "same tunnel"]);
    nothing_written(&out);
}

#[test]
fn change_of_runs_in_different_frames_is_refused() {
    let e = epochs();
    // the same place, the axis turned 30 degrees: another frame (or tunnel)
    let run_x = other_run(e, "turned", &|t| t.azimuth_rad += 30f64.to_radians());
    let out = e.root.join("change-turned");
    assert_bad(
        &["change", s(&e.run_a), s(&run_x), "--out", s(&out)],
        &["run-turned", "deg from the reference", "coordinate frame"],
    );
    nothing_written(&out);
}

#[test]
fn change_of_runs_with_different_profile_models_is_refused() {
    let e = epochs();
    let toml = std::fs::read_to_string(e.sim_b.join("survey.toml")).unwrap();
    let measured = e.sim_b.join("survey-measured.toml");
    std::fs::write(&measured, toml.replace("model = \"ellipse\"", "model = \"measured\"")).unwrap();
    let run_m = e.root.join("run-measured");
    let (code, _, err) = run(&["-q", "profile", s(&measured), "--out", s(&run_m)]);
    assert_eq!(code, 0, "{err}");
    let out = e.root.join("change-models");
    assert_bad(&["change", s(&e.run_a), s(&run_m), "--out", s(&out)], &["run-measured", "\"measured\"", "\"ellipse\""]);
    nothing_written(&out);
}

#[test]
fn change_of_a_run_folder_without_its_profile_is_refused() {
    let e = epochs();
    let empty = e.root.join("run-empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = e.root.join("change-empty");
    assert_bad(&["change", s(&e.run_a), s(&empty), "--out", s(&out)], &["run-empty", "profile"]);
    nothing_written(&out);
    // DIR is replaced at the end: a run folder, or a folder that is not a change's, is refused
    assert_bad(&["change", s(&e.run_a), s(&e.run_b), "--out", s(&e.run_a)], &["run-a", "another folder"]);
    assert!(e.run_a.join("profile.json").is_file());
    assert_bad(&["change", s(&e.run_a), s(&e.run_b), "--out", s(&e.sim_b)], &["sim-b", "no change.json"]);
    assert!(e.sim_b.join("survey.toml").is_file());
}

#[test]
fn a_section_without_points_in_one_epoch_is_left_out_with_a_warning() {
    let e = epochs();
    // epoch B's cloud ends at 16 m: A's last section (18.3 m) has no B points
    let run_x = other_run_to(e, "short", 16.0, &|_| {});
    let out = e.root.join("change-short");
    let (code, _, err) = run(&["-q", "change", s(&e.run_a), s(&run_x), "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    let rec: ChangeRecord = serde_json::from_str(&std::fs::read_to_string(out.join("change.json")).unwrap()).unwrap();
    let pa: tunnelrecon_rundir::ProfileRecord =
        serde_json::from_str(&std::fs::read_to_string(e.run_a.join("profile.json")).unwrap()).unwrap();
    let gone: Vec<_> = pa.sections.iter().filter(|x| x.chainage_m > 16.5).collect();
    assert!(!gone.is_empty());
    for x in &gone {
        assert!(rec.sections.iter().all(|r| (r.block, r.section) != (x.block, x.section)));
        let named = format!("block {} section {} (chainage {:.2} m): no convergence", x.block, x.section, x.chainage_m);
        assert!(
            rec.warnings.iter().any(|w| w.contains(&named) && w.contains("compared section")),
            "{:?}",
            rec.warnings
        );
    }
    // the block B did not survey has no map, named
    for b in pa.blocks.iter().filter(|b| b.chainage_start_m > 16.0) {
        assert!(rec.blocks.iter().all(|x| x.block != b.block));
        let named = format!("block {} (chainage {:.2}", b.block, b.chainage_start_m);
        assert!(
            rec.warnings.iter().any(|w| w.contains(&named) && w.contains("epoch B has no lining points")),
            "{:?}",
            rec.warnings
        );
    }
    // the sections B covers are all there
    let kept = pa.sections.iter().filter(|x| x.chainage_m < 15.0).count();
    assert!(rec.sections.len() >= kept, "{} of {kept}", rec.sections.len());
    // a second change into the same folder replaces it, and leaves no temporary or old copy
    let (code, _, err) = run(&["-q", "change", s(&e.run_a), s(&run_x), "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(out.join("change.json").is_file());
    for d in std::fs::read_dir(&e.root).unwrap() {
        let n = d.unwrap().file_name().into_string().unwrap();
        assert!(!n.starts_with(".change-short."), "left beside the output: {n}");
    }
}
