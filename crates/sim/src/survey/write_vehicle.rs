//! The vehicle survey's folder (`simulate --preset curve[-small] --vehicle`):
//! the curve preset's cloud, two whole-run images with their lines tables,
//! the INS trajectory, the targets in groups, survey.toml in SPEC.md's
//! "Images longer than a block" form, and the truth of every pose.
//!
//! ```text
//! DIR/trajectory.csv            time_s,x,y,z,roll_deg,pitch_deg,heading_deg (INS, noisy, 200 Hz)
//! DIR/lines/<id>.csv            line,time_s (sparse, linear between)
//! DIR/images/<id>.tif           one image per camera over the whole run
//! DIR/targets/<id>.csv          as the block surveys'
//! DIR/truth/truth.json          `vehicle`: the mountings, the motion; check pixels along the run
//! DIR/truth/trajectory.csv      the true body trajectory at the INS times
//! DIR/truth/poses/<id>.csv      line,time_s,x,y,z,ax,ay,az,nx,ny,nz: every line's true
//!                               projection centre, optical axis and scan-plane normal (camera z)
//! ```

use super::write_survey::{
    camera_toml, picked_target, survey_toml_head, write_clouds, write_file, write_truth, SURVEY_TOML_OUTPUT,
};
use super::{SimError, SimProgress, SimSummary};
use crate::render::write_lines_tiff;
use crate::truth::{
    CheckPixel, Gauge, ImageDescription, SurveyErrors, TrueTarget, Truth, TruthFrame, VehicleImageTruth, VehicleTruth,
    TRUTH_SCHEMA_VERSION,
};
use crate::vehicle::VehicleRun;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;
use tunnelrecon_geometry::rng::Rng;
use tunnelrecon_raster::BitDepth;

/// Write the vehicle survey folder and its truth; `images = false` leaves
/// the TIFFs out (the calibration tests need only targets and trajectory).
///
/// # Errors
/// Any file that cannot be written.
pub fn simulate_vehicle(
    run: &VehicleRun,
    out: &Path,
    images: bool,
    progress: &(dyn Fn(SimProgress) + Sync),
) -> Result<SimSummary, SimError> {
    let s = &run.scenario;
    s.tunnel.shape.validate().map_err(|reason| SimError::Lining { reason })?;
    let table = s.tunnel.arc_table();
    let (cloud_files, cloud_points) = write_clouds(s, out, progress)?;
    if images {
        for im in &run.images {
            let params = run.render_params(im);
            let depth = params.bit_depth;
            let path = out.join(format!("images/{}.tif", im.id));
            let desc = serde_json::to_string(&ImageDescription {
                camera: im.camera_name.clone(),
                layout: "columns are scan lines, rows are sensor pixels".into(),
                lines: im.lines,
                pixels: im.camera.pixels,
                tunnelrecon_image: im.id.clone(),
            })
            .map_err(|e| SimError::Io { path: path.clone(), source: std::io::Error::other(e) })?;
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(|source| SimError::Io { path: path.clone(), source })?;
            }
            let line = |k: u32| run.render_line(&table, im, &params, k);
            write_lines_tiff(&path, im.lines, im.camera.pixels, depth, &desc, &line, &|lines| {
                progress(SimProgress::Image { id: im.id.clone(), lines, total: im.lines })
            })?;
        }
    }
    // lines tables
    for im in &run.images {
        let mut csv = String::from("line,time_s\n");
        for (k, t) in &im.table {
            let _ = writeln!(csv, "{k},{t:.6}");
        }
        write_file(&out.join(format!("lines/{}.csv", im.id)), csv.as_bytes())?;
    }
    // the trajectory: 1 s before the first line to 1 s after the last
    let t_from = run.images.iter().map(|im| im.table[0].1).fold(f64::INFINITY, f64::min) - 1.0;
    let t_to = run.images.iter().map(|im| im.table[im.table.len() - 1].1).fold(f64::NEG_INFINITY, f64::max) + 1.0;
    let ins = run.ins_rows(t_from, t_to, s.seed);
    let head = "time_s,x,y,z,roll_deg,pitch_deg,heading_deg\n";
    let (mut noisy, mut truth_csv) = (String::from(head), String::from(head));
    for r in &ins {
        let _ = writeln!(noisy, "{:.6},{:.4},{:.4},{:.4},{:.6},{:.6},{:.6}", r[0], r[1], r[2], r[3], r[4], r[5], r[6]);
        let b = run.body_at(r[0]);
        let p = b.pose.position;
        let _ = writeln!(
            truth_csv,
            "{:.6},{:.6},{:.6},{:.6},{:.8},{:.8},{:.8}",
            r[0], p[0], p[1], p[2], b.roll_deg, b.pitch_deg, b.heading_deg
        );
    }
    write_file(&out.join("trajectory.csv"), noisy.as_bytes())?;
    write_file(&out.join("truth/trajectory.csv"), truth_csv.as_bytes())?;
    // every line's true pose
    for im in &run.images {
        let mut csv = String::from("line,time_s,x,y,z,ax,ay,az,nx,ny,nz\n");
        for k in 0..im.lines {
            let p = run.camera_at(im, k as f64);
            let r = p.rotation;
            let _ = writeln!(
                csv,
                "{k},{:.6},{:.5},{:.5},{:.5},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}",
                im.time_of_line(k as f64),
                p.position[0],
                p.position[1],
                p.position[2],
                r[0][0],
                r[1][0],
                r[2][0],
                r[0][2],
                r[1][2],
                r[2][2]
            );
        }
        write_file(&out.join(format!("truth/poses/{}.csv", im.id)), csv.as_bytes())?;
    }
    let (targets, csvs) = vehicle_targets(run, &table);
    for (id, csv) in &csvs {
        write_file(&out.join(format!("targets/{id}.csv")), csv.as_bytes())?;
    }
    // survey.toml
    let mut t = survey_toml_head(
        &format!(
            "# simulated by tunnelrecon simulate --preset {} --vehicle --seed {}; the truth is in truth/truth.json",
            s.name, s.seed
        ),
        &format!("simulated vehicle run ({} preset, seed {})", s.name, s.seed),
        s.block_length_m,
        true,
        &cloud_files,
    );
    let _ = writeln!(t, "[trajectory]\nfile = \"trajectory.csv\"\n");
    // each camera once (the overlapping neighbour shares lw-cam01's)
    for (n, im) in run.images.iter().enumerate() {
        if run.images[..n].iter().any(|o| o.camera_name == im.camera_name) {
            continue;
        }
        let depth = s.cameras.iter().find(|x| x.0 == im.camera_name).map_or(BitDepth::U16, |x| x.2);
        let _ = writeln!(t, "{}", camera_toml(&im.camera_name, &im.camera, depth));
    }
    for im in &run.images {
        let _ = writeln!(
            t,
            "[[images]]\nid = \"{0}\"\nfile = \"images/{0}.tif\"\ncamera = \"{1}\"\nlines = \"lines/{0}.csv\"\ntargets = \"targets/{0}.csv\"\n",
            im.id, im.camera_name
        );
    }
    t.push_str(SURVEY_TOML_OUTPUT);
    write_file(&out.join("survey.toml"), t.as_bytes())?;
    // truth
    let truth = vehicle_truth(run, &table, targets);
    write_truth(out, &truth)?;
    Ok(SimSummary {
        survey: out.join("survey.toml"),
        cloud_points,
        images: run.images.iter().map(|i| i.id.clone()).collect(),
        targets: truth.targets.len(),
    })
}

/// The targets as the crew picked them (pixel and world noise, seeded), and
/// each image's targets CSV (`id,image_row,image_col,x,y,z,role`), by image id.
pub fn vehicle_targets(run: &VehicleRun, table: &crate::tunnel::ArcTable) -> (Vec<TrueTarget>, Vec<(String, String)>) {
    let s = &run.scenario;
    let mut rng = Rng::derive(s.seed, 0x7a5a);
    let mut targets = Vec::new();
    let mut csvs = Vec::new();
    for im in &run.images {
        let mut csv = String::from("id,image_row,image_col,x,y,z,role\n");
        for tg in &s.features.targets {
            let Some((_, img, control)) = run.roles.iter().find(|r| r.0 == tg.id) else { continue };
            if img != &im.id {
                continue;
            }
            let (p, _) = s.tunnel.lining_at_sigma(table, tg.centre[1], tg.centre[0]);
            let w = s.tunnel.to_world(p[0], tg.centre[1], p[1]);
            let Some((i, k)) = run.pixel_of_world(im, w) else { continue };
            targets.push(picked_target(s, &mut rng, &mut csv, tg, &im.id, *control, (i, k), w));
        }
        csvs.push((im.id.clone(), csv));
    }
    (targets, csvs)
}

/// The truth: the tunnel, the mountings and motion, the targets and a grid
/// of check pixels along each image (9 rows x 41 columns).
pub fn vehicle_truth(run: &VehicleRun, table: &crate::tunnel::ArcTable, targets: Vec<TrueTarget>) -> Truth {
    let s = &run.scenario;
    let t = &s.tunnel;
    let (axis, right, up) = t.basis();
    let mut checks = Vec::new();
    for im in &run.images {
        for a in 0..9 {
            for b in 0..41 {
                let i = (im.camera.pixels - 1) as f64 * (0.05 + 0.9 * a as f64 / 8.0);
                let k = (im.lines - 1) as f64 * (0.01 + 0.98 * b as f64 / 40.0);
                if let Some(h) = run.hit_of_pixel(table, im, i, k) {
                    checks.push(CheckPixel { image: im.id.clone(), image_row: i, image_col: k, world: h.world });
                }
            }
        }
    }
    let images = run
        .images
        .iter()
        .map(|im| {
            (
                im.id.clone(),
                VehicleImageTruth {
                    camera: im.camera_name.clone(),
                    intrinsics: im.camera,
                    mount: im.mount,
                    lines: im.lines,
                    poses_file: format!("truth/poses/{}.csv", im.id),
                },
            )
        })
        .collect::<BTreeMap<_, _>>();
    Truth {
        schema_version: TRUTH_SCHEMA_VERSION,
        preset: s.name.to_string(),
        seed: s.seed,
        conventions: "section coordinates (x right, y up) relative to the true lining centre on the true axis; chainage from tunnel.origin_world; sigma: arc length ccw along the mean profile from its bottom (the invert); vehicle: body x forward, y left, z up, world <- body = Rz(90 deg - heading) Ry(-pitch) Rx(roll); body <- camera = (lever_arm_m, C0 Rz(theta) Ry(phi) Rx(omega)), boresight_deg = [theta, phi, omega], C0: camera x = body -y, y = body z, z = body -x".into(),
        tunnel: t.clone(),
        frame: TruthFrame { origin_world: t.origin_world, axis, right, up, chainage_at_origin_m: 0.0 },
        block_length_m: s.block_length_m,
        sections: (0..=(t.length_m * 2.0) as usize).map(|k| t.section(k as f64 * 0.5)).collect(),
        sensors: BTreeMap::new(),
        targets,
        check_pixels: checks,
        cracks: Vec::new(),
        squares: super::write_survey::true_squares(s, table),
        gauge: Gauge { bars: Vec::new() },
        ring_joints: s.features.ring_joints.clone(),
        longitudinal_joints: Vec::new(),
        lining: None,
        centre_line: t.curve.map(|_| super::write_survey::centre_line(t)),
        survey_errors: SurveyErrors {
            chainage_start_m: 0.0,
            line_step_relative: 0.0,
            pick_noise_px: s.pick_noise_px,
            target_noise_m: s.target_noise_m,
        },
        vehicle: Some(VehicleTruth {
            params: run.params,
            images,
            trajectory_file: "truth/trajectory.csv".into(),
            groups_m: run.groups_m.clone(),
        }),
        epoch: None,
    }
}
