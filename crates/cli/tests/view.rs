//! `tunnelrecon view` end to end on the small preset's run: the API, tiles
//! against the TIFF, clicked measurements against the `measure` command and
//! the twin's truth, annotations across a restart, and the security rules
//! (traversal, symlinks, body size, token, Host, the bind refusal).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{assert_bad, bin, run};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::OnceLock;
use tunnelrecon_rundir::{read_json, MeasureRecord, RunDir};
use tunnelrecon_sim::truth::Truth;

/// The small preset simulated and run once for the whole file.
fn small_run() -> &'static (PathBuf, PathBuf) {
    static RUN: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        let sim = dir.join("sim");
        let (code, _, err) = run(&["-q", "simulate", "--preset", "small", "--out", sim.to_str().unwrap()]);
        assert_eq!(code, 0, "{err}");
        let out = dir.join("run");
        let (code, _, err) =
            run(&["-q", "run", sim.join("survey.toml").to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(code, 0, "{err}");
        (sim, out)
    })
}

/// A running `tunnelrecon view`, stopped when dropped.
struct Server {
    child: Child,
    port: u16,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn serve(run_dir: &Path, extra: &[&str]) -> Server {
    let mut child = bin()
        .args(["-q", "view", run_dir.to_str().unwrap(), "--port", "0"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let port =
        line.trim().strip_prefix("http://127.0.0.1:").and_then(|r| r.split('/').next()).and_then(|p| p.parse().ok());
    Server { port: port.unwrap_or_else(|| panic!("no URL printed: {line:?}")), child }
}

/// One raw HTTP/1.1 request (the path sent as given, not normalised):
/// status, headers (lower-case names), body.
fn http(port: u16, method: &str, path: &str, headers: &[(&str, &str)], body: &[u8]) -> (u16, String, Vec<u8>) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    let mut req = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\n");
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        req += &format!("Host: 127.0.0.1:{port}\r\n");
    }
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("content-length")) {
        req += &format!("Content-Length: {}\r\n", body.len());
    }
    for (k, v) in headers {
        req += &format!("{k}: {v}\r\n");
    }
    req += "\r\n";
    s.write_all(req.as_bytes()).unwrap();
    let _ = s.write_all(body);
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let split = out.windows(4).position(|w| w == b"\r\n\r\n").expect("a response");
    let head = String::from_utf8_lossy(&out[..split]).to_ascii_lowercase();
    let status = head.split_whitespace().nth(1).unwrap().parse().unwrap();
    let mut body = out[split + 4..].to_vec();
    if head.contains("transfer-encoding: chunked") {
        body = unchunk(&body);
    }
    (status, head, body)
}

fn unchunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let eol = b.windows(2).position(|w| w == b"\r\n").unwrap();
        let n = usize::from_str_radix(std::str::from_utf8(&b[..eol]).unwrap().trim(), 16).unwrap();
        if n == 0 {
            return out;
        }
        out.extend_from_slice(&b[eol + 2..eol + 2 + n]);
        b = &b[eol + 4 + n..];
    }
}

fn get_json(port: u16, path: &str) -> Value {
    let (status, _, body) = http(port, "GET", path, &[], b"");
    assert_eq!(status, 200, "{path}: {}", String::from_utf8_lossy(&body));
    serde_json::from_slice(&body).unwrap()
}

fn post_json(port: u16, path: &str, v: &Value) -> (u16, Value) {
    let (status, _, body) = http(port, "POST", path, &[("Content-Type", "application/json")], v.to_string().as_bytes());
    (status, serde_json::from_slice(&body).unwrap_or(Value::Null))
}

fn decode_png(b: &[u8]) -> (u32, u32, Vec<u8>) {
    let mut r = png::Decoder::new(std::io::Cursor::new(b)).read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    (info.width, info.height, buf[..info.buffer_size()].to_vec())
}

/// Block 0's ortho as the viewer shows it, from the whole TIFF read at
/// once and stretched by hand as documented (0 outside and for no data).
fn shown(run_dir: &Path, o: &Value) -> impl Fn(u32, u32) -> u8 {
    let (lo, hi) = (o["display_stretch"][0].as_f64().unwrap(), o["display_stretch"][1].as_f64().unwrap());
    let tif = tunnelrecon_raster::read_tiff(&RunDir::new(run_dir).ortho_tif(0)).unwrap();
    move |r: u32, c: u32| -> u8 {
        if r >= tif.height || c >= tif.width || tif.get(r, c) == 0 {
            0
        } else {
            ((tif.get(r, c) as f64 - lo) / (hi - lo) * 254.0 + 1.0).clamp(1.0, 255.0) as u8
        }
    }
}

#[test]
fn the_run_and_its_tiles_against_the_tiff() {
    let (_, run_dir) = small_run();
    let s = serve(run_dir, &[]);
    let info = get_json(s.port, "/api/run");
    assert_eq!(info["name"], "simulated tunnel (small preset, seed 1)");
    assert_eq!(info["images"].as_array().unwrap().len(), 4);
    let b0 = &info["blocks"][0];
    let o = &b0["ortho"];
    let (w, h) = (o["width_px"].as_u64().unwrap() as u32, o["height_px"].as_u64().unwrap() as u32);
    assert_eq!(o["top_level"].as_u64().unwrap(), (w.max(h) as f64 / 256.0).log2().ceil() as u64);
    // the oracle: the whole TIFF read at once, stretched as documented
    let show = shown(run_dir, o);
    let (x, y) = (w / 256 / 2, h / 256 / 2);
    let (status, head, png) = http(s.port, "GET", &format!("/api/blocks/0/tiles/0/{x}/{y}.png"), &[], b"");
    assert_eq!(status, 200);
    assert!(head.contains("content-type: image/png"));
    let (tw, th, g) = decode_png(&png);
    assert_eq!((tw, th), (256, 256));
    for (r, c) in [(0u32, 0u32), (17, 200), (128, 128), (255, 3)] {
        assert_eq!(g[(r * 256 + c) as usize], show(y * 256 + r, x * 256 + c), "level 0 at ({r}, {c})");
    }
    // level 1: the mean of the 2 x 2 pixels with data under each pixel
    let (_, _, g1) =
        decode_png(&http(s.port, "GET", &format!("/api/blocks/0/tiles/1/{}/{}.png", x / 2, y / 2), &[], b"").2);
    for (r, c) in [(10u32, 20u32), (200, 100), (255, 255)] {
        let (r0, c0) = ((y / 2) * 512 + 2 * r, (x / 2) * 512 + 2 * c);
        let q = [show(r0, c0), show(r0, c0 + 1), show(r0 + 1, c0), show(r0 + 1, c0 + 1)];
        let n = q.iter().filter(|&&v| v > 0).count() as u32;
        let want = (q.iter().map(|&v| v as u32).sum::<u32>() + n / 2).checked_div(n).unwrap_or(0) as u8;
        assert_eq!(g1[(r * 256 + c) as usize], want, "level 1 at ({r}, {c})");
    }
    for bad in [
        "/api/blocks/0/tiles/0/9999/0.png",
        "/api/blocks/7/tiles/0/0/0.png",
        "/api/blocks/0/tiles/40/0/0.png",
        "/api/blocks/0/tiles/0/0/0.jpg",
    ] {
        assert_eq!(http(s.port, "GET", bad, &[], b"").0, 404, "{bad}");
    }
    assert!(RunDir::new(run_dir).view_cache_dir().is_dir(), "the pyramid is cached in RUN/view-cache");
    // the app and its modules are served, nothing else under /app
    let (status, _, page) = http(s.port, "GET", "/", &[], b"");
    assert!(status == 200 && String::from_utf8_lossy(&page).contains("/app/app.js"));
    assert_eq!(http(s.port, "GET", "/app/ortho.js", &[], b"").0, 200);
    assert_eq!(http(s.port, "GET", "/app/../Cargo.toml", &[], b"").0, 404);
    // the decimated cloud: 16 bytes a point, at most the budget
    let (status, _, cloud) = http(s.port, "GET", "/api/blocks/0/cloud?points=5000", &[], b"");
    assert_eq!(status, 200);
    assert!(cloud.len() % 16 == 0 && cloud.len() / 16 <= 5000 && cloud.len() / 16 > 4000, "{}", cloud.len());
    // a section's LiDAR points lie on its fit (within 5 rms)
    let sec = get_json(s.port, "/api/sections/2");
    let e = &sec["ellipse"];
    let f = |k: &str| e[k].as_f64().unwrap();
    let pts = sec["points_m"].as_array().unwrap();
    assert!(pts.len() > 100);
    let on = pts
        .iter()
        .filter(|p| {
            let (x, y) = (p[0].as_f64().unwrap() - f("x0_m"), p[1].as_f64().unwrap() - f("y0_m"));
            let (c, sn) = (f("phi_rad").cos(), f("phi_rad").sin());
            let (u, v) = ((c * x + sn * y) / f("a_m"), (-sn * x + c * y) / f("b_m"));
            ((u * u + v * v).sqrt() - 1.0).abs() * f("a_m") < 5.0 * f("rms_m")
        })
        .count();
    assert!(on as f64 > 0.5 * pts.len() as f64, "{on} of {} points on the fit", pts.len());
}

/// `tunnelrecon measure --ortho 0` on the same pixels: its polylines.geojson.
fn measure_cmd(run_dir: &Path, name: &str, pixels: &[[f64; 2]], square: bool) -> MeasureRecord {
    let dir = run_dir.parent().unwrap().join(format!("meas-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut csv = String::from("id,image_row,image_col,polyline\n");
    for (k, p) in pixels.iter().enumerate() {
        csv += &format!("p{k},{},{},{name}\n", p[0], p[1]);
    }
    std::fs::write(dir.join("pixels.csv"), csv).unwrap();
    let mut args = vec!["-q", "measure", "--run", run_dir.to_str().unwrap(), "--ortho", "0"];
    let (px, out) = (dir.join("pixels.csv"), dir.join("out"));
    args.extend(["--pixels", px.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    if square {
        args.extend(["--square", name]);
    }
    let (code, _, err) = run(&args);
    assert_eq!(code, 0, "{err}");
    read_json(&out.join("polylines.geojson"), "polylines.geojson").unwrap()
}

#[test]
fn clicked_measurements_equal_the_measure_command_and_the_truth() {
    let (sim, run_dir) = small_run();
    let s = serve(run_dir, &[]);
    let truth: Truth = read_json(&sim.join("truth/truth.json"), "truth.json").unwrap();
    let surface = RunDir::new(run_dir).ortho_surface(0).unwrap();
    let px = |w: [f64; 3]| {
        let (r, c) = surface.world_to_pixel(w).unwrap();
        [r, c]
    };
    // the 20 cm square at its true corners
    let corners: Vec<[f64; 2]> = truth.squares[0].corners_world.iter().map(|&w| px(w)).collect();
    let (status, m) = post_json(s.port, "/api/blocks/0/measure", &json!({"kind": "square", "pixels": corners}));
    assert_eq!(status, 200, "{m}");
    let cmd = measure_cmd(run_dir, "S", &corners, true);
    let sides = cmd.features[0].properties.square.as_ref().unwrap().sides_mm;
    let m_sq: Vec<f64> = (0..4).map(|k| m["square"][0][k].as_f64().unwrap() * 1e3).collect();
    for k in 0..4 {
        let got = m["square"][0][k].as_f64().unwrap() * 1e3;
        assert!((got - sides[k]).abs() < 1e-6, "side {k}: {got} vs measure's {}", sides[k]);
        assert!((got - 200.0).abs() < 2.0, "side {k}: {got} mm, the truth 200 mm");
    }
    for (k, p) in m["points"].as_array().unwrap().iter().enumerate() {
        for d in 0..3 {
            assert!((p["world"][d].as_f64().unwrap() - cmd.features[0].geometry.coordinates[k][d]).abs() < 1e-9);
        }
        assert!(p["sigma_m"].as_f64().unwrap() > 0.0 && p["image"].is_string(), "the calibration's uncertainty: {p}");
    }
    // along a row the developed ortho's columns are the chainage at 1 mm: 200 px = 200 mm in 3D
    let row = [[5000.0, 1000.0], [5000.0, 1200.0]];
    let (_, m) = post_json(s.port, "/api/blocks/0/measure", &json!({"kind": "length", "pixels": row}));
    assert!((m["length_m"].as_f64().unwrap() - 0.2).abs() < 1e-6, "{m}");
    assert!(
        (m["points"][1]["chainage_m"].as_f64().unwrap() - m["points"][0]["chainage_m"].as_f64().unwrap() - 0.2).abs()
            < 1e-9
    );
    // the 5 mm gauge bar as a crack: its centre line from end to end
    let bar = truth.gauge.bars.iter().find(|b| (b.width_mm - 5.0).abs() < 1e-6).unwrap();
    let cw = bar.corners_world;
    let mid = |a: [f64; 3], b: [f64; 3]| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])];
    let (p0, p1) = (px(mid(cw[0], cw[1])), px(mid(cw[2], cw[3])));
    let crack: Vec<[f64; 2]> =
        (1..6).map(|k| k as f64 / 6.0).map(|t| [p0[0] + t * (p1[0] - p0[0]), p0[1] + t * (p1[1] - p0[1])]).collect();
    let (status, m) = post_json(s.port, "/api/blocks/0/measure", &json!({"kind": "crack", "pixels": crack}));
    assert_eq!(status, 200, "{m}");
    let cmd = measure_cmd(run_dir, "G5", &crack, false);
    let want = &cmd.features[0].properties.widths.as_ref().unwrap().width_per_vertex_mm;
    let got: Vec<Option<f64>> =
        m["widths"]["vertices"].as_array().unwrap().iter().map(|v| v["width_m"].as_f64().map(|w| w * 1e3)).collect();
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        match (g, w) {
            (Some(g), Some(w)) => assert!((g - w).abs() < 1e-9, "width {g} vs measure's {w}"),
            (None, None) => {}
            _ => panic!("widths {got:?} vs measure's {want:?}"),
        }
    }
    let mean = m["widths"]["mean_m"].as_f64().expect("the bar's width") * 1e3;
    eprintln!("square sides {:?} mm; 5 mm gauge bar {mean:.3} mm", (0..4).map(|k| m_sq[k]).collect::<Vec<_>>());
    assert!((mean - 5.0).abs() < 1.0, "the 5 mm bar measures {mean} mm");
    // bad requests are named, not panics
    for (body, needle) in [
        (json!({"kind": "length", "pixels": [[1.0, 1.0]]}), "needs 2"),
        (json!({"kind": "square", "pixels": [[1, 1], [1, 2], [2, 2]]}), "4 corners"),
        (json!({"kind": "point", "pixels": [[-5.0, 1.0]]}), "outside"),
        (json!({"kind": "crack", "pixels": [[1, 1], [2, 2]], "contrast": 3.0}), "contrast"),
    ] {
        let (status, e) = post_json(s.port, "/api/blocks/0/measure", &body);
        assert_eq!(status, 422, "{body}");
        assert!(e["error"].as_str().unwrap().contains(needle), "{e}");
    }
    assert_eq!(post_json(s.port, "/api/blocks/0/measure", &json!({"kind": "area"})).0, 422);
}

/// Every file under `dir` but the viewer's own, relative, with its size.
fn listing(dir: &Path) -> Vec<(PathBuf, u64)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(dir).unwrap().to_path_buf();
            let name = rel.to_string_lossy().to_string();
            if name.starts_with("view-cache") || name.starts_with("link-") || name == "annotations.geojson" {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((rel, std::fs::metadata(&p).unwrap().len()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn annotations_survive_a_restart_and_export_as_csv() {
    let (_, run_dir) = small_run();
    let before = listing(run_dir);
    let id;
    {
        let s = serve(run_dir, &[]);
        let (status, f) = post_json(
            s.port,
            "/api/annotations",
            &json!({"block": 0, "shape": "line", "pixels": [[4000, 1000], [4100, 1100]], "class": "crack", "note": "wet, \"active\""}),
        );
        assert_eq!(status, 201, "{f}");
        id = f["id"].as_u64().unwrap();
        assert_eq!(f["geometry"]["type"], "LineString");
        assert_eq!(f["geometry"]["coordinates"].as_array().unwrap().len(), 2);
        let (status, e) = post_json(
            s.port,
            "/api/annotations",
            &json!({"block": 0, "shape": "point", "pixels": [[1, 1]], "class": ""}),
        );
        assert_eq!(status, 422, "{e}");
    }
    let s = serve(run_dir, &[]);
    let all = get_json(s.port, "/api/annotations");
    let f = all["features"].as_array().unwrap().iter().find(|f| f["id"].as_u64() == Some(id)).expect("reloaded");
    assert_eq!(f["properties"]["note"], "wet, \"active\"");
    let (status, head, csv) = http(s.port, "GET", "/api/annotations.csv", &[], b"");
    assert!(status == 200 && head.contains("text/csv"));
    let csv = String::from_utf8(csv).unwrap();
    assert!(
        csv.lines().any(|l| l.starts_with(&format!("{id},crack,\"wet, \"\"active\"\"\",0,LineString,2,"))),
        "{csv}"
    );
    assert_eq!(http(s.port, "DELETE", &format!("/api/annotations/{id}"), &[], b"").0, 204);
    assert_eq!(http(s.port, "DELETE", &format!("/api/annotations/{id}"), &[], b"").0, 404);
    let on_disk: Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("annotations.geojson")).unwrap()).unwrap();
    assert!(on_disk["features"].as_array().unwrap().iter().all(|f| f["id"].as_u64() != Some(id)));
    assert_eq!(listing(run_dir), before, "the viewer wrote nothing in RUN but annotations.geojson and view-cache/");
}

#[test]
fn only_files_under_run_small_bodies_tokens_and_local_hosts() {
    let (sim, run_dir) = small_run();
    let outside = sim.parent().unwrap().join("secret.txt");
    std::fs::write(&outside, "outside RUN").unwrap();
    let _ = std::fs::remove_file(run_dir.join("link-out.txt"));
    let _ = std::fs::remove_file(run_dir.join("link-in.json"));
    std::os::unix::fs::symlink(&outside, run_dir.join("link-out.txt")).unwrap();
    std::os::unix::fs::symlink(run_dir.join("profile.json"), run_dir.join("link-in.json")).unwrap();
    let s = serve(run_dir, &[]);
    assert_eq!(http(s.port, "GET", "/files/profile.json", &[], b"").0, 200);
    assert_eq!(http(s.port, "GET", "/files/link-in.json", &[], b"").0, 200, "a symlink inside RUN");
    for path in [
        "/files/../secret.txt",
        "/files/%2e%2e/secret.txt",
        "/files/%2E%2E%2Fsecret.txt",
        "/files/ortho/%2e%2e/%2e%2e/secret.txt",
        "/files/..%5csecret.txt",
        "/files//etc/passwd",
        "/files/%2fetc%2fpasswd",
        "/../secret.txt",
        "/files/link-out.txt",
        "/files/ortho",
        "/files/ortho/",
        "/files/",
        "/files/nonexistent.json",
    ] {
        let (status, _, body) = http(s.port, "GET", path, &[], b"");
        assert_eq!(status, 404, "{path}");
        assert!(!String::from_utf8_lossy(&body).contains("outside RUN"), "{path}");
    }
    // bodies beyond 1 MiB: 413, whether declared or sent
    let big = vec![b' '; 2 << 20];
    let (status, _, _) = http(s.port, "POST", "/api/annotations", &[("Content-Type", "application/json")], &big);
    assert_eq!(status, 413);
    let (status, _, _) = http(
        s.port,
        "POST",
        "/api/annotations",
        &[("Content-Type", "application/json"), ("Content-Length", "99999999")],
        b"{}",
    );
    assert_eq!(status, 413);
    // a page elsewhere cannot reach it through DNS rebinding
    let (status, _, _) = http(s.port, "GET", "/api/run", &[("Host", "evil.example")], b"");
    assert_eq!(status, 403);
    drop(s);
    // a token: every request needs it
    let token = "0123456789abcdef0123";
    let s = serve(run_dir, &["--token", token]);
    assert_eq!(http(s.port, "GET", "/api/run", &[], b"").0, 401);
    assert_eq!(http(s.port, "GET", "/", &[], b"").0, 401);
    assert_eq!(http(s.port, "GET", "/api/run?token=wrong-token-0123456", &[], b"").0, 401);
    assert_eq!(http(s.port, "GET", &format!("/api/run?token={token}"), &[], b"").0, 200);
    assert_eq!(
        http(s.port, "GET", "/api/blocks/0/tiles/0/0/0.png", &[("Authorization", &format!("Bearer {token}"))], b"").0,
        200
    );
    drop(s);
    // the network without a token, a short token, no run folder: exit 2, named
    let r = run_dir.to_str().unwrap();
    assert_bad(&["view", r, "--bind", "0.0.0.0"], &["--bind 0.0.0.0", "--token"]);
    assert_bad(&["view", r, "--bind", "0.0.0.0", "--token", "short"], &["--token"]);
    assert_bad(&["view", "/nonexistent/run"], &["/nonexistent/run"]);
    let empty = tempfile::tempdir().unwrap();
    assert_bad(&["view", empty.path().to_str().unwrap()], &["profile.json", "profile"]);
    assert_eq!(std::fs::read_to_string(&outside).unwrap(), "outside RUN", "nothing written outside RUN");
}

/// The ortho stage's overview (ortho/overview/block-00.tif): written by
/// `run`, used by the viewer for the levels from 4 up, whose tiles are the
/// whole TIFF's pixels mapped and halved (the oracle, by hand);
/// `--make-overviews` writes the same bytes again; a bad RUN is exit 2.
#[test]
fn the_overview_written_by_run_gives_the_coarse_tiles() {
    let (_, run_dir) = small_run();
    let ov = run_dir.join("ortho/overview/block-00.tif");
    let written = std::fs::read(&ov).expect("run writes ortho/overview/block-00.tif");
    let s = serve(run_dir, &[]);
    let info = get_json(s.port, "/api/run");
    let o = &info["blocks"][0]["ortho"];
    assert_eq!(o["overview_level"], 4);
    let top = o["top_level"].as_u64().unwrap() as u32;
    let show = shown(run_dir, o);
    fn level(show: &dyn Fn(u32, u32) -> u8, z: u32, r: u32, c: u32) -> u8 {
        if z == 0 {
            return show(r, c);
        }
        let q = [(0, 0), (0, 1), (1, 0), (1, 1)].map(|(dr, dc)| level(show, z - 1, 2 * r + dr, 2 * c + dc));
        let n = q.iter().filter(|&&v| v > 0).count() as u32;
        (q.iter().map(|&v| v as u32).sum::<u32>() + n / 2).checked_div(n).unwrap_or(0) as u8
    }
    for (z, x, y) in [(4u32, 0u32, 1u32), (4, 1, 3), (5, 0, 1), (top, 0, 0)] {
        let (_, _, g) = decode_png(&http(s.port, "GET", &format!("/api/blocks/0/tiles/{z}/{x}/{y}.png"), &[], b"").2);
        let mut with_data = 0;
        for (r, c) in [(0u32, 0u32), (17, 200), (128, 128), (255, 3), (40, 90), (200, 10)] {
            let want = level(&show, z, y * 256 + r, x * 256 + c);
            with_data += usize::from(want > 0);
            assert_eq!(g[(r * 256 + c) as usize], want, "level {z} tile ({x}, {y}) at ({r}, {c})");
        }
        assert!(with_data > 0, "level {z} tile ({x}, {y}): some data checked");
    }
    drop(s);
    let (code, out, err) = run(&["view", run_dir.to_str().unwrap(), "--make-overviews"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("block 0: ") && out.contains("block-00.tif"), "{out}");
    assert_eq!(std::fs::read(&ov).unwrap(), written, "the same bytes as the ortho stage's");
    let missing = run_dir.join("no-such-run");
    assert_bad(&["view", missing.to_str().unwrap(), "--make-overviews"], &["no-such-run"]);
}
