//! The records read the files today's (pre-record) code wrote, and write
//! them back with every value unchanged.
//!
//! tests/data holds a run folder written by the `json!` writers (the demo,
//! small preset, seed 1; arrays cut short): run/ the pipeline's outputs
//! (ga-lc-cam01-b00.json from `calibrate --compare-ga`), sim/ the twin's
//! truth.json.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;
use std::path::{Path, PathBuf};
use tunnelrecon_camera::{AngleModel, Direction, TargetRole};
use tunnelrecon_rundir::*;
use tunnelrecon_sim::Truth;

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

fn old_run() -> RunDir {
    RunDir::new(data().join("run"))
}

fn value_of(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Every key of `old` is in `new` with the same value (new keys allowed).
fn assert_superset(old: &Value, new: &Value, at: &str) {
    match (old, new) {
        (Value::Object(o), Value::Object(n)) => {
            for (k, v) in o {
                let nv = n.get(k).unwrap_or_else(|| panic!("{at}.{k}: missing in the new record"));
                assert_superset(v, nv, &format!("{at}.{k}"));
            }
        }
        (Value::Array(o), Value::Array(n)) => {
            assert_eq!(o.len(), n.len(), "{at}: array length");
            for (i, (a, b)) in o.iter().zip(n).enumerate() {
                assert_superset(a, b, &format!("{at}[{i}]"));
            }
        }
        (Value::Number(a), Value::Number(b)) => {
            assert_eq!(a.is_f64(), b.is_f64(), "{at}: integer vs float");
            if a.is_f64() {
                // serde_json's default float parser (the one every reader of
                // the run folder has always used) may land 1 ulp off the
                // shortest decimal it reads; the writers print what they hold
                let (x, y) = (a.as_f64().unwrap(), b.as_f64().unwrap());
                assert!((x - y).abs() <= 2.0 * f64::EPSILON * x.abs().max(y.abs()), "{at}: {x} vs {y}");
            } else {
                assert_eq!(a, b, "{at}: integer");
            }
        }
        _ => assert_eq!(old, new, "{at}"),
    }
}

/// Load an old file as `T`, write it with the record, read it back: the
/// written file holds every old value, and reads back to the same record.
fn round_trip<T: Serialize + DeserializeOwned>(old_file: &Path, what: &'static str) -> T {
    let rec: T = read_json(old_file, what).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x").join("record.json");
    write_json(&p, &rec).unwrap();
    let written = value_of(&p);
    assert_superset(&value_of(old_file), &written, what);
    assert_eq!(written["schema_version"], 1, "{what}: schema_version written");
    let again: T = read_json(&p, what).unwrap();
    assert_eq!(serde_json::to_value(&again).unwrap(), written, "{what}: save -> load -> same record");
    rec
}

#[test]
fn old_profile_json_reads_and_writes_back_unchanged() {
    let rec: ProfileRecord = round_trip(&old_run().profile_json(), "profile.json");
    assert_eq!(rec.schema_version, 1, "a file without schema_version is version 1");
    assert_eq!(rec.model, "ellipse");
    assert_eq!(rec.blocks.len(), 2);
    assert!(rec.blocks.iter().all(|b| b.lining_floor_y_m.is_some()));
    let (frame, e) = rec.block_geometry(0).unwrap();
    let old = value_of(&old_run().profile_json());
    assert_eq!(frame.origin_world[0], old["blocks"][0]["frame"]["origin_world"][0].as_f64().unwrap());
    let rep = rec.blocks[0].representative_section;
    let s = old["sections"].as_array().unwrap().iter().find(|s| s["block"] == 0 && s["section"] == rep).unwrap();
    assert_eq!(e.as_ellipse().unwrap().a_m, s["a_m"].as_f64().unwrap());
    assert!(rec.block_geometry(7).is_none());
    // through the run folder too
    assert_eq!(old_run().load_profile().unwrap().sections.len(), rec.sections.len());
}

#[test]
fn a_curved_axis_is_version_2_with_its_polyline_and_a_straight_one_keeps_version_1() {
    let mut rec: ProfileRecord = read_json(&old_run().profile_json(), "profile.json").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::new(dir.path());
    run.save_profile(&rec).unwrap();
    let v = value_of(&run.profile_json());
    assert!(v["axis"].get("model").is_none() && v["axis"].get("polyline_world").is_none());
    // the straight axis keeps its keys where version 1 wrote them
    assert_eq!(v["axis"]["origin_world"], value_of(&old_run().profile_json())["axis"]["origin_world"]);
    assert!(!run.load_profile().unwrap().axis.is_curved());
    rec.schema_version = tunnelrecon_rundir::PROFILE_CURVE_SCHEMA_VERSION;
    rec.axis.model = Some("curve".into());
    rec.axis.polyline_world = vec![[0.0, 350_100.0, 4_800_200.0, 512.0], [0.987654321, 350_100.6, 4_800_200.8, 512.02]];
    run.save_profile(&rec).unwrap();
    let v = value_of(&run.profile_json());
    assert_eq!(v["schema_version"], 2);
    assert_eq!(v["axis"]["model"], "curve");
    assert_eq!(v["axis"]["polyline_world"][1][0], 0.987654321);
    let back = run.load_profile().unwrap();
    assert_eq!(back.axis.polyline_world, rec.axis.polyline_world);
    assert_eq!(back.axis.frame.origin_world, rec.axis.frame.origin_world);
    // a version 3 is refused by name
    let mut v = v;
    v["schema_version"] = 3.into();
    std::fs::write(run.profile_json(), v.to_string()).unwrap();
    let e = run.load_profile().unwrap_err();
    assert!(matches!(e, RunDirError::NewerSchema { found: 3, supported: 2, .. }), "{e:?}");
}

#[test]
fn failed_sections_and_blocks_are_written_only_when_there_are_some() {
    let mut rec: ProfileRecord = read_json(&old_run().profile_json(), "profile.json").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("profile.json");
    write_json(&p, &rec).unwrap();
    let v = value_of(&p);
    for key in ["failed_sections", "failed_blocks", "warnings"] {
        assert!(v.get(key).is_none(), "{key}: absent when empty, so the paper's profile.json is unchanged");
    }
    let reason = "block 2, section 0 (chainage 40.000 m): the slice holds 0 points, at least 30 are needed".to_string();
    rec.failed_sections.push(tunnelrecon_profile::FailedSection {
        block: 2,
        section: 0,
        chainage_m: 40.0,
        reason: reason.clone(),
    });
    rec.failed_blocks.push(tunnelrecon_profile::FailedBlock {
        block: 2,
        chainage_start_m: 40.0,
        chainage_end_m: 60.0,
        reason: reason.clone(),
    });
    write_json(&p, &rec).unwrap();
    let v = value_of(&p);
    assert_eq!(v["failed_sections"][0]["reason"], reason.as_str());
    assert_eq!(v["failed_sections"][0]["chainage_m"], 40.0);
    assert_eq!(v["failed_blocks"][0]["block"], 2);
    let back: ProfileRecord = read_json(&p, "profile.json").unwrap();
    assert_eq!(back.failed_block(2).map(|b| b.reason.as_str()), Some(reason.as_str()));
    assert!(back.failed_block(0).is_none() && back.block_geometry(2).is_none());
}

#[test]
fn old_sensor_files_read_and_write_back_unchanged() {
    for id in ["lc-cam01-b00", "rw-cam02-b00", "ga-lc-cam01-b00"] {
        let rec: SensorRecord = round_trip(&old_run().sensor_json(id), "sensor file");
        let cw = id.contains("cam02");
        assert_eq!(rec.intrinsics.direction, if cw { Direction::Cw } else { Direction::Ccw }, "{id}");
        assert_eq!(rec.intrinsics.model, AngleModel::Pinhole);
        assert!(rec.residuals.iter().any(|r| r.role == TargetRole::Control));
        assert_eq!(rec.ga.is_some(), id.starts_with("ga-"), "{id}: the ga block");
        // the old file has no `model` key: its profile is the ellipse, same numbers
        let old = value_of(&old_run().sensor_json(id));
        assert!(old["profile"].get("model").is_none(), "{id}: the fixture predates the key");
        let e = rec.profile.as_ellipse().unwrap();
        assert_eq!(e.b_m, old["profile"]["b_m"].as_f64().unwrap());
        assert_eq!(serde_json::to_value(&rec.profile).unwrap()["model"], "ellipse");
    }
    let rec = old_run().load_sensor("ga-lc-cam01-b00").unwrap();
    let ga = rec.ga.unwrap();
    assert_eq!(ga.evaluations, 160_800);
    assert!(ga.method.contains("genetic algorithm"));
    assert_eq!(rec.image_file, PathBuf::from("/tmp/rundir-old/sim/images/lc-cam01-b00.tif"));
    assert_eq!(old_run().sensor_ids(), vec!["ga-lc-cam01-b00", "lc-cam01-b00", "rw-cam02-b00"]);
}

#[test]
fn a_linear_clockwise_sensor_round_trips() {
    let mut rec = old_run().load_sensor("lc-cam01-b00").unwrap();
    rec.intrinsics.direction = Direction::Cw;
    rec.intrinsics.model = AngleModel::Linear { view_rad: 1.1 };
    rec.linear_model_gap_m = f64::NAN;
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::new(dir.path());
    run.save_sensor(&rec).unwrap();
    let text = std::fs::read_to_string(run.sensor_json("lc-cam01-b00")).unwrap();
    assert!(text.contains("\"direction\": \"cw\"") && text.contains("\"kind\": \"linear\""), "{text}");
    let back = run.load_sensor("lc-cam01-b00").unwrap();
    assert!(back.linear_model_gap_m.is_nan(), "NaN is written as null and read back as NaN");
    assert_eq!(SensorRecord { linear_model_gap_m: 0.0, ..back }, SensorRecord { linear_model_gap_m: 0.0, ..rec });
}

#[test]
fn old_seams_ortho_and_compare_records_read_and_write_back_unchanged() {
    let seams: SeamsRecord = round_trip(&old_run().seams_json(0), "seams record");
    assert_eq!(seams.intervals.len(), seams.seams.len() + 1);
    assert_eq!(seams.seams[0].below, seams.intervals[0].image);
    let ortho: OrthoRecord = round_trip(&old_run().ortho_json(0), "orthophoto record");
    assert_eq!((ortho.width_px, ortho.height_px, ortho.geometry.resolution_m), (6005, 15225, 0.001));
    // the sidecar still reads as the recon crate's OrthoGeometry alone
    let g: tunnelrecon_recon::ortho::OrthoGeometry = read_json(&old_run().ortho_json(0), "orthophoto").unwrap();
    assert_eq!(g.arc_origin_m, ortho.geometry.arc_origin_m);
    assert_eq!(g.frame, ortho.geometry.frame);
    let old = value_of(&old_run().ortho_json(0));
    assert!(old["profile"].get("model").is_none(), "the fixture predates the `model` key");
    assert_eq!(g.profile.as_ellipse().unwrap().phi_rad, old["profile"]["phi_rad"].as_f64().unwrap());
    assert_eq!(g.profile, ortho.geometry.profile);
    let cmp: CompareRecord = round_trip(&old_run().compare_json(0), "comparison record");
    assert_eq!(cmp.m3c2.summary.n_no_data, 1);
    assert_eq!(cmp.c2c.summary.mixture.as_ref().unwrap().components.len(), 3);
    assert_eq!(cmp.m3c2.params.cylinder_radius_m, 0.05);
}

#[test]
fn old_measure_geojson_reads_and_writes_back_unchanged() {
    let rec: MeasureRecord = round_trip(&data().join("run/measure/polylines.geojson"), "polylines.geojson");
    assert_eq!(rec.kind, "FeatureCollection");
    let crack = &rec.features[0].properties;
    let w = crack.widths.as_ref().expect("a crack has widths");
    assert!(w.width_per_vertex_mm.contains(&None), "a vertex without a width is null");
    assert!(crack.square.is_none());
    let square = &rec.features[1].properties;
    assert!(square.widths.is_none() && square.square.is_some());
    assert_eq!(rec.features[0].geometry.coordinates.len(), w.width_per_vertex_mm.len());
}

#[test]
fn old_truth_json_reads_and_writes_back_unchanged() {
    let t: Truth = round_trip(&data().join("sim/truth/truth.json"), "truth.json");
    assert_eq!((t.preset.as_str(), t.seed), ("small", 1));
    assert!(matches!(t.tunnel.shape, tunnelrecon_sim::Shape::Ellipse { .. }));
    assert_eq!(t.sensors["lc-cam01-b00"].intrinsics.pixels, 2048);
    assert_eq!(t.squares[0].side_m, 0.2);
}

#[test]
fn an_empty_comparison_summary_round_trips_its_nans() {
    let mut rec: CompareRecord = read_json(&old_run().compare_json(0), "comparison record").unwrap();
    rec.c2c.summary = tunnelrecon_compare::summary::summarize(&[f64::NAN, f64::NAN], 60);
    rec.block = 3;
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::new(dir.path());
    assert_eq!(run.save_compare(&rec).unwrap(), dir.path().join("compare/block-03.json"));
    let back = run.load_compare(3).unwrap();
    assert_eq!(back.c2c.summary.n_no_data, 2);
    assert!(back.c2c.summary.mean_m.is_nan() && back.c2c.summary.p95_abs_m.is_nan());
    assert_eq!(back.m3c2.summary.median_m, rec.m3c2.summary.median_m);
}

#[test]
fn a_missing_record_names_the_stage_to_run() {
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::new(dir.path());
    let cases: Vec<(RunDirError, &str)> = vec![
        (run.load_profile().unwrap_err(), "tunnelrecon profile SURVEY.toml --out DIR"),
        (run.load_sensor("a").unwrap_err(), "calibrate stage has not run"),
        (run.load_seams(0).unwrap_err(), "tunnelrecon reconstruct"),
        (run.load_ortho(0).unwrap_err(), "ortho stage has not run"),
        (run.load_compare(0).unwrap_err(), "tunnelrecon run"),
    ];
    for (e, needle) in cases {
        assert!(matches!(e, RunDirError::StageNotRun { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.contains(needle) && msg.contains(&dir.path().display().to_string()), "{msg}");
    }
    match run.load_profile().unwrap_err() {
        RunDirError::StageNotRun { stage, path } => {
            assert_eq!(stage, Stage::Profile);
            assert_eq!(path, run.profile_json());
        }
        e => panic!("{e:?}"),
    }
    // a file outside a stage is a read error
    assert!(matches!(read_json::<Truth>(&dir.path().join("no.json"), "truth.json"), Err(RunDirError::Read { .. })));
}

#[test]
fn an_image_not_in_the_run_lists_the_runs_images() {
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::new(dir.path());
    assert!(matches!(run.check_image("x"), Err(RunDirError::StageNotRun { stage: Stage::Calibrate, .. })));
    run.save_sensor(&old_run().load_sensor("rw-cam02-b00").unwrap()).unwrap();
    run.check_image("rw-cam02-b00").unwrap();
    let e = run.check_image("nope-b00").unwrap_err();
    assert!(matches!(&e, RunDirError::NotInRun { what: "image", known, .. } if known == &["rw-cam02-b00"]));
    assert_eq!(e.to_string(), "image \"nope-b00\" is not in the run; the run's images: rw-cam02-b00");
}

#[test]
fn a_malformed_or_newer_record_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::new(dir.path());
    std::fs::write(run.profile_json(), "{\"blocks\": 3}").unwrap();
    let e = run.load_profile().unwrap_err();
    assert!(matches!(e, RunDirError::Malformed { what: "profile.json", .. }), "{e:?}");
    assert!(e.to_string().contains("not a profile.json written by tunnelrecon"), "{e}");
    let mut v = value_of(&old_run().seams_json(0));
    v["schema_version"] = 2.into();
    std::fs::create_dir_all(run.clouds_dir()).unwrap();
    std::fs::write(run.seams_json(0), v.to_string()).unwrap();
    let e = run.load_seams(0).unwrap_err();
    assert!(matches!(e, RunDirError::NewerSchema { found: 2, supported: 1, .. }), "{e:?}");
    // an unknown direction is an error, not a silent default
    let mut v = value_of(&old_run().sensor_json("lc-cam01-b00"));
    v["intrinsics"]["direction"] = "sideways".into();
    std::fs::create_dir_all(run.sensors_dir()).unwrap();
    std::fs::write(run.sensor_json("s"), v.to_string()).unwrap();
    let e = run.load_sensor("s").unwrap_err();
    assert!(matches!(e, RunDirError::Malformed { what: "sensor file", .. }), "{e:?}");
    assert!(e.to_string().contains("sideways"), "{e}");
    // so is an unknown angle model, or a linear one without its view angle
    for model in [serde_json::json!({"kind": "fisheye"}), serde_json::json!({"kind": "linear"})] {
        let mut v = value_of(&old_run().sensor_json("lc-cam01-b00"));
        v["intrinsics"]["model"] = model.clone();
        std::fs::write(run.sensor_json("s"), v.to_string()).unwrap();
        let e = run.load_sensor("s").unwrap_err();
        assert!(matches!(e, RunDirError::Malformed { .. }), "{model}: {e:?}");
    }
    let mut v = value_of(&old_run().sensor_json("lc-cam01-b00"));
    v["intrinsics"]["model"] = serde_json::json!({"kind": "linear", "view_rad": 1.25});
    std::fs::write(run.sensor_json("s"), v.to_string()).unwrap();
    assert_eq!(run.load_sensor("s").unwrap().intrinsics.model, AngleModel::Linear { view_rad: 1.25 });
}

#[test]
fn the_layout_names_every_file() {
    let run = RunDir::new("/r");
    assert_eq!(run.sensor_json("a"), Path::new("/r/sensors/a.json"));
    assert_eq!(run.seams_json(3), Path::new("/r/clouds/block-03-seams.json"));
    assert_eq!(run.block_cloud(3, "laz"), Path::new("/r/clouds/block-03.laz"));
    assert_eq!(run.image_cloud("a", "ply"), Path::new("/r/clouds/a.ply"));
    assert_eq!(run.ortho_json(12), Path::new("/r/ortho/block-12.json"));
    assert_eq!(run.ortho_tif(1), Path::new("/r/ortho/block-01.tif"));
    assert_eq!(run.ortho_preview(1), Path::new("/r/ortho/block-01-preview.png"));
    assert_eq!(run.compare_json(0), Path::new("/r/compare/block-00.json"));
    assert_eq!(run.calibration_csv(), Path::new("/r/calibration.csv"));
    assert_eq!(run.stages_dir(), Path::new("/r/.stages"));
}

#[test]
fn a_block_frame_reads_back_bit_for_bit() {
    // the frame of the masonry demo's block 0: serde_json's default float
    // parser read right[2] back one ulp off (-4.336808689942019e-19), so the
    // sensor's frame no longer equalled the lining's and the pixel mapping
    // fell back to its per-pixel 3-D cast (`float_roundtrip` fixes it)
    let mut rec = old_run().load_sensor("lc-cam01-b00").unwrap();
    rec.frame.right = [0.8942109748584098, -0.4476457666981474, -4.336808689942018e-19];
    rec.frame.axis = [0.44763416537997824, 0.8941878002261416, -0.007199438263095223];
    rec.frame.origin_world = [350178.44286138675, 4800502.471957181, 513.0793369165892];
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::new(dir.path());
    run.save_sensor(&rec).unwrap();
    let back = run.load_sensor("lc-cam01-b00").unwrap();
    for (a, b) in [(back.frame.right, rec.frame.right), (back.frame.axis, rec.frame.axis)]
        .into_iter()
        .chain([(back.frame.origin_world, rec.frame.origin_world)])
    {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
}

/// `.stages/<stage>.json` as survey's `run` wrote it before the record
/// moved here (no `schema_version`): it reads, writes back with every value,
/// and the report's listing skips what is not a stage record.
#[test]
fn stage_records_read_the_files_run_wrote_and_list_in_name_order() {
    let dir = tempfile::tempdir().unwrap();
    let run = RunDir::new(dir.path());
    assert!(matches!(run.load_stage(Stage::Ortho), Err(RunDirError::StageNotRun { stage: Stage::Ortho, .. })));
    let old = r#"{
  "stage": "calibrate",
  "settings": "8c7b0a1e2f3d4c5b",
  "outputs": [
    "sensors/lw-cam01-b00.json",
    "calibration.csv"
  ],
  "tool_version": "0.1.0"
}"#;
    std::fs::create_dir_all(run.stages_dir()).unwrap();
    std::fs::write(run.stage_json(Stage::Calibrate), old).unwrap();
    let rec = run.load_stage(Stage::Calibrate).unwrap();
    assert_eq!(rec.schema_version, 1);
    assert_eq!(rec.stage, Stage::Calibrate);
    assert_eq!(rec.settings, "8c7b0a1e2f3d4c5b");
    assert_eq!(
        rec.output_paths(&run),
        [dir.path().join("sensors/lw-cam01-b00.json"), dir.path().join("calibration.csv")]
    );
    run.save_stage(&rec).unwrap();
    assert_superset(&serde_json::from_str(old).unwrap(), &value_of(&run.stage_json(Stage::Calibrate)), "stage");
    // a new record: outputs inside the folder, relative; others left out
    let new = StageRecord::new(
        &run,
        Stage::Profile,
        "00ff",
        &[dir.path().join("profile.json"), PathBuf::from("/elsewhere/x.csv")],
    );
    assert_eq!((new.stage, new.outputs.clone()), (Stage::Profile, vec!["profile.json".to_string()]));
    assert_eq!(run.save_stage(&new).unwrap(), dir.path().join(".stages/profile.json"));
    std::fs::write(run.stages_dir().join("notes.json"), "{\"stage\": \"lunch\"}").unwrap();
    std::fs::write(run.stages_dir().join("readme.txt"), "not json").unwrap();
    let listed: Vec<Stage> = run.stage_records().iter().map(|r| r.stage).collect();
    assert_eq!(listed, [Stage::Calibrate, Stage::Profile]);
    // a newer layout is refused by name
    std::fs::write(run.stage_json(Stage::Report), old.replace("{\n", "{\n  \"schema_version\": 9,\n")).unwrap();
    assert!(matches!(run.load_stage(Stage::Report), Err(RunDirError::NewerSchema { found: 9, .. })));
    // every stage's name reads back as the stage
    for s in Stage::ALL {
        assert_eq!(Stage::from_name(s.name()), Some(s));
        assert_eq!(serde_json::to_string(&s).unwrap(), format!("\"{}\"", s.name()));
    }
    assert_eq!(Stage::from_name("stitch"), None);
}
