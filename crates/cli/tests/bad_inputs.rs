//! The bad-input suite (issue 8): one test per bad input, run against the
//! binary. Each must exit with code 2 (1 is for internal errors), print one
//! message naming the file and the line or key, never panic, and leave no
//! output behind (no final file, no temporary one).

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tunnelrecon"))
}

/// A simulated small survey, made once and shared (read-only) by the tests.
fn fixture() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // under target/ (CARGO_TARGET_TMPDIR), one folder reused by every run
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("bad-inputs");
        let _ = std::fs::remove_dir_all(&dir);
        let sim = dir.join("sim");
        let o = bin().args(["-q", "simulate", "--preset", "small", "--out", sim.to_str().unwrap()]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let run = dir.join("run");
        for stage in ["profile", "calibrate"] {
            let o = bin()
                .args(["-q", stage, sim.join("survey.toml").to_str().unwrap(), "--out", run.to_str().unwrap()])
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        }
        dir
    })
}

/// A scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("bad-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run; expect exit 2, one `error:` line holding every needle, no panic, and
/// `absent` (the output) not created, no temporary file under `dir`.
fn expect_bad(args: &[&str], needles: &[&str], absent: &Path, dir: &Path) {
    let o = bin().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: expected exit 2, got {:?}: {err}", o.status.code());
    assert!(!err.contains("panicked") && !err.contains("internal error"), "{err}");
    assert_eq!(err.lines().filter(|l| l.starts_with("error:")).count(), 1, "one message: {err}");
    for n in needles {
        assert!(err.contains(n), "the message lacks {n:?}: {err}");
    }
    assert!(!absent.exists(), "{} was written", absent.display());
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                assert!(!p.to_string_lossy().ends_with(".tmp"), "left behind: {}", p.display());
            }
        }
    }
}

/// `sor` on a bad cloud file: it reads the file whole, like every stage.
fn bad_cloud(test: &str, name: &str, bytes: &[u8], needles: &[&str]) {
    let d = scratch(test);
    let f = d.join(name);
    std::fs::write(&f, bytes).unwrap();
    let out = d.join("out.las");
    let mut n = vec![name];
    n.extend_from_slice(needles);
    expect_bad(&["sor", f.to_str().unwrap(), out.to_str().unwrap()], &n, &out, &d);
}

fn sample_las() -> Vec<u8> {
    // a small valid LAS written by tunnelrecon itself
    static B: OnceLock<Vec<u8>> = OnceLock::new();
    B.get_or_init(|| {
        let d = scratch("sample");
        let xyz = d.join("s.xyz");
        let mut s = String::new();
        for i in 0..2000 {
            s.push_str(&format!(
                "{} {} {}\n",
                350_000.0 + (i % 50) as f64 * 0.01,
                4_800_000.0 + (i / 50) as f64 * 0.01,
                500.0 + (i % 7) as f64 * 0.001
            ));
        }
        std::fs::write(&xyz, s).unwrap();
        for ext in ["las", "laz", "ply"] {
            let o = bin()
                .args([
                    "-q",
                    "sor",
                    xyz.to_str().unwrap(),
                    d.join(format!("s.{ext}")).to_str().unwrap(),
                    "--k",
                    "6",
                    "--sigma",
                    "50",
                ])
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        }
        std::fs::read(d.join("s.las")).unwrap()
    })
    .clone()
}

fn sample(ext: &str) -> Vec<u8> {
    let _ = sample_las();
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("bad-sample");
    std::fs::read(d.join(format!("s.{ext}"))).unwrap()
}

// --- point clouds -----------------------------------------------------------

#[test]
fn cloud_missing_file() {
    let d = scratch("missing");
    let out = d.join("out.las");
    expect_bad(&["sor", d.join("nope.laz").to_str().unwrap(), out.to_str().unwrap()], &["nope.laz"], &out, &d);
}

#[test]
fn cloud_is_a_directory() {
    let d = scratch("dir");
    std::fs::create_dir_all(d.join("folder.las")).unwrap();
    let out = d.join("out.las");
    expect_bad(&["sor", d.join("folder.las").to_str().unwrap(), out.to_str().unwrap()], &["folder.las"], &out, &d);
}

#[test]
fn las_empty() {
    bad_cloud("las-empty", "empty.las", b"", &[]);
}

#[test]
fn las_truncated() {
    let b = sample("las");
    bad_cloud("las-trunc", "cut.las", &b[..b.len() / 2], &[]);
}

#[test]
fn las_bad_signature() {
    let mut b = sample("las");
    b[..4].copy_from_slice(b"LASX");
    bad_cloud("las-sig", "sig.las", &b, &[]);
}

#[test]
fn las_header_counts_more_points_than_the_file_holds() {
    let mut b = sample("las");
    // LAS 1.4: the 64-bit point count at offset 247; legacy count at 107
    let n = u64::from_le_bytes(b[247..255].try_into().unwrap());
    b[247..255].copy_from_slice(&(n * 10).to_le_bytes());
    b[107..111].copy_from_slice(&((n * 10) as u32).to_le_bytes());
    bad_cloud("las-count", "count.las", &b, &[]);
}

#[test]
fn laz_truncated() {
    let b = sample("laz");
    bad_cloud("laz-trunc", "cut.laz", &b[..b.len() * 2 / 3], &[]);
}

#[test]
fn laz_corrupted_data() {
    let mut b = sample("laz");
    let n = b.len();
    for x in &mut b[n / 2..n / 2 + 64] {
        *x ^= 0x5a;
    }
    bad_cloud("laz-corrupt", "corrupt.laz", &b, &[]);
}

#[test]
fn laz_header_only() {
    let b = sample("laz");
    bad_cloud("laz-header", "header.laz", &b[..375], &[]);
}

#[test]
fn ply_empty() {
    bad_cloud("ply-empty", "empty.ply", b"", &[]);
}

#[test]
fn ply_header_without_end() {
    bad_cloud(
        "ply-noend",
        "noend.ply",
        b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n1 2 3\n",
        &[],
    );
}

#[test]
fn ply_truncated_binary_body() {
    let b = sample("ply");
    bad_cloud("ply-trunc", "cut.ply", &b[..b.len() - 100], &[]);
}

#[test]
fn ply_fewer_vertices_than_declared() {
    bad_cloud(
        "ply-count",
        "count.ply",
        b"ply\nformat ascii 1.0\nelement vertex 5\nproperty double x\nproperty double y\nproperty double z\nend_header\n1 2 3\n4 5 6\n",
        &[],
    );
}

#[test]
fn ply_nan_coordinate() {
    bad_cloud(
        "ply-nan",
        "nan.ply",
        b"ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nend_header\n1 2 3\nnan 5 6\n",
        &["finite"],
    );
}

#[test]
fn xyz_not_numbers() {
    bad_cloud("xyz-text", "text.xyz", b"350000 4800000 500\n350001 abc 500\n", &["line 2"]);
}

#[test]
fn xyz_nan_coordinate() {
    bad_cloud("xyz-nan", "nan.xyz", b"350000 4800000 500\n350001 nan 500\n", &["line 2", "non-finite"]);
}

#[test]
fn xyz_infinite_coordinate() {
    bad_cloud("xyz-inf", "inf.xyz", b"350000 4800000 500\n350001 4800000 inf\n", &["line 2", "non-finite"]);
}

#[test]
fn xyz_empty() {
    bad_cloud("xyz-empty", "empty.xyz", b"# only a comment\n", &["no points"]);
}

#[test]
fn e57_garbage() {
    bad_cloud("e57-garbage", "garbage.e57", &[0x41u8; 5000], &[]);
}

#[test]
fn e57_empty() {
    bad_cloud("e57-empty", "empty.e57", b"", &[]);
}

// --- survey.toml --------------------------------------------------------------

/// The fixture's survey.toml with `edit` applied, written beside the fixture's
/// files (so relative paths still resolve), and `profile` or `calibrate` on it.
fn bad_survey(test: &str, stage: &str, edit: &dyn Fn(&str) -> String, needles: &[&str]) {
    let fx = fixture();
    let text = std::fs::read_to_string(fx.join("sim/survey.toml")).unwrap();
    let name = format!("bad-{test}.toml");
    let path = fx.join("sim").join(&name);
    std::fs::write(&path, edit(&text)).unwrap();
    let d = scratch(test);
    let out = d.join("run");
    // survey.toml's own errors name it; a later stage's name the culprit file
    let mut n = if stage == "profile" || needles.is_empty() { vec![name.as_str()] } else { vec![] };
    n.extend_from_slice(needles);
    if stage == "profile" {
        expect_bad(&[stage, path.to_str().unwrap(), "--out", out.to_str().unwrap()], &n, &out, &d);
    } else {
        // a later stage: the run folder holds the profile already
        std::fs::create_dir_all(&out).unwrap();
        std::fs::copy(fx.join("run/profile.json"), out.join("profile.json")).unwrap();
        expect_bad(&[stage, path.to_str().unwrap(), "--out", out.to_str().unwrap()], &n, &out.join("sensors"), &d);
        assert!(!out.join("calibration.csv").exists(), "calibration.csv was written");
    }
}

#[test]
fn toml_unknown_key_has_a_suggestion_and_line() {
    bad_survey(
        "key",
        "profile",
        &|t| t.replace("sections_per_block", "sections_per_blok"),
        &["sections_per_blok", "did you mean `sections_per_block`", "line "],
    );
}

#[test]
fn toml_wrong_type() {
    bad_survey(
        "type",
        "profile",
        &|t| t.replace("sections_per_block = 6", "sections_per_block = \"six\""),
        &["sections_per_block"],
    );
}

#[test]
fn toml_syntax_error_names_the_line() {
    bad_survey("syntax", "profile", &|t| t.replacen("[profile]", "[profile", 1), &["line "]);
}

#[test]
fn toml_missing_cloud_section() {
    bad_survey(
        "nocloud",
        "profile",
        &|t| t.replace("[cloud]\nfiles = [\"cloud/block-00.laz\", \"cloud/block-01.laz\"]", ""),
        &["cloud"],
    );
}

#[test]
fn toml_cloud_path_does_not_exist() {
    bad_survey("nofile", "profile", &|t| t.replace("cloud/block-01.laz", "cloud/block-99.laz"), &["block-99.laz"]);
}

#[test]
fn toml_image_names_an_unknown_camera() {
    bad_survey("camera", "calibrate", &|t| t.replacen("camera = \"cam01\"", "camera = \"cam09\"", 1), &["cam09"]);
}

#[test]
fn toml_negative_line_step() {
    bad_survey(
        "step",
        "calibrate",
        &|t| t.replacen("line_step_m = 0.002", "line_step_m = -0.002", 1),
        &["line_step_m"],
    );
}

#[test]
fn toml_image_file_does_not_exist() {
    bad_survey(
        "noimage",
        "calibrate",
        &|t| t.replacen("images/lw-cam01-b00.tif", "images/gone.tif", 1),
        &["bad-noimage.toml", "images[0].file", "gone.tif", "no such file"],
    );
}

// --- targets -------------------------------------------------------------------

/// The fixture's survey with the first image's targets replaced by `csv`.
fn bad_targets(test: &str, csv: &dyn Fn(&str) -> String, needles: &[&str]) {
    let fx = fixture();
    let orig = std::fs::read_to_string(fx.join("sim/targets/lw-cam01-b00.csv")).unwrap();
    let tname = format!("targets/bad-{test}.csv");
    std::fs::write(fx.join("sim").join(&tname), csv(&orig)).unwrap();
    let short = format!("bad-{test}.csv");
    bad_survey(
        test,
        "calibrate",
        &|t| t.replacen("targets/lw-cam01-b00.csv", &tname, 1),
        &[&[short.as_str()], needles].concat(),
    );
}

#[test]
fn targets_missing_column() {
    bad_targets(
        "t-col",
        &|c| c.replacen("id,image_row,image_col,x,y,z,role", "id,image_row,image_col,x,y,role", 1),
        &["lacks the column `z`"],
    );
}

#[test]
fn targets_duplicate_id() {
    bad_targets(
        "t-dup",
        &|c| {
            let l: Vec<&str> = c.lines().collect();
            format!("{}\n{}\n{}\n", c.trim_end(), l[1], "")
        },
        &["line 10", "twice"],
    );
}

#[test]
fn targets_pixel_outside_the_image() {
    bad_targets(
        "t-out",
        &|c| format!("{}Z9,99999,10,350000,4800000,500,check\n", c),
        &["line 10", "outside the image"],
    );
}

#[test]
fn targets_fewer_than_the_unknowns() {
    bad_targets(
        "t-few",
        &|c| c.lines().take(2).collect::<Vec<_>>().join("\n") + "\n",
        &["lw-cam01-b00", "1 control targets, at least 3"],
    );
}

// --- images ----------------------------------------------------------------------

#[test]
fn image_not_a_tiff() {
    let fx = fixture();
    std::fs::write(fx.join("sim/images/bad-text.tif"), b"this is not a TIFF").unwrap();
    bad_survey(
        "img-text",
        "calibrate",
        &|t| t.replacen("images/lw-cam01-b00.tif", "images/bad-text.tif", 1),
        &["bad-text.tif"],
    );
}

#[test]
fn image_truncated() {
    let fx = fixture();
    let b = std::fs::read(fx.join("sim/images/lw-cam01-b00.tif")).unwrap();
    std::fs::write(fx.join("sim/images/bad-cut.tif"), &b[..b.len() / 3]).unwrap();
    bad_survey(
        "img-cut",
        "calibrate",
        &|t| t.replacen("images/lw-cam01-b00.tif", "images/bad-cut.tif", 1),
        &["bad-cut.tif", "TIFF"],
    );
}

#[test]
fn image_of_the_wrong_height() {
    // the 2048-pixel camera given a 16-row TIFF
    let fx = fixture();
    let d = scratch("img-height");
    let p = fx.join("sim/images/bad-height.tif");
    let f = std::fs::File::create(&p).unwrap();
    tiff::encoder::TiffEncoder::new(f)
        .unwrap()
        .write_image::<tiff::encoder::colortype::Gray16>(3000, 16, &vec![1000u16; 16 * 3000])
        .unwrap();
    let _ = d;
    bad_survey(
        "img-height",
        "calibrate",
        &|t| t.replacen("images/lw-cam01-b00.tif", "images/bad-height.tif", 1),
        &["bad-height.tif", "2048"],
    );
}

#[test]
fn image_of_the_wrong_bit_depth() {
    // cam01 writes 16-bit images; survey.toml says 8
    bad_survey(
        "img-bits",
        "calibrate",
        &|t| t.replacen("bit_depth = 16", "bit_depth = 8", 1),
        &["lw-cam01-b00.tif", "cameras.cam01.bit_depth", "16 bits per sample, the camera says 8"],
    );
}

// --- outputs ---------------------------------------------------------------------

#[test]
fn output_folder_not_writable() {
    let fx = fixture();
    let d = scratch("unwritable");
    let out = PathBuf::from("/proc/tunnelrecon-cannot-write-here");
    expect_bad(
        &["profile", fx.join("sim/survey.toml").to_str().unwrap(), "--out", out.to_str().unwrap()],
        &["/proc/tunnelrecon-cannot-write-here"],
        &out,
        &d,
    );
}

#[test]
fn disk_full_while_writing_a_cloud() {
    // a 2 MB tmpfs (root can mount one; elsewhere this test says so and checks nothing)
    let d = scratch("full");
    let mnt = d.join("tiny");
    std::fs::create_dir_all(&mnt).unwrap();
    let ok = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=2m", "tmpfs", mnt.to_str().unwrap()])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!("SKIPPED: cannot mount a tmpfs here (not root?)");
        return;
    }
    let fx = fixture();
    // 341 k points as uncompressed LAS: ~12 MB into 2 MB
    let out = mnt.join("clean.las");
    let r = std::panic::catch_unwind(|| {
        expect_bad(
            &["sor", fx.join("sim/cloud/block-00.laz").to_str().unwrap(), out.to_str().unwrap()],
            &["clean.las"],
            &out,
            &mnt,
        );
    });
    let _ = Command::new("umount").arg(&mnt).status();
    if let Err(e) = r {
        std::panic::resume_unwind(e);
    }
}

#[test]
fn simulate_with_a_profile_spacing_of_zero() {
    let d = scratch("sim-spacing");
    let out = d.join("sim");
    expect_bad(
        &["simulate", "--scanner", "profile", "--profile-spacing-m", "0", "--out", out.to_str().unwrap()],
        &["--profile-spacing-m", "positive"],
        &out,
        &d,
    );
}

#[test]
fn demo_with_a_model_it_does_not_know() {
    let d = scratch("demo-model");
    let out = d.join("demo");
    expect_bad(&["demo", "--model", "egg", "--out", out.to_str().unwrap()], &["egg", "--model"], &out, &d);
}
