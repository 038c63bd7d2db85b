use crate::exit::BadInput;
use crate::progress::simulate_with_bar;
use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_sim::clutter::Clutter;
use tunnelrecon_sim::survey::Scanner;
use tunnelrecon_sim::{Lining, Preset, Scenario};

/// Simulate a complete survey with its ground truth (the digital twin)
///
/// Writes DIR/survey.toml, DIR/cloud/*.laz (MLS cloud with noise, road,
/// kerbs, a cable tray, lamps, a sign and outliers), DIR/images/*.tif
/// (line-scan images ray-cast from the true geometry: concrete texture,
/// joints, cracks of known width, a 20 cm square, a thickness gauge,
/// circular targets), DIR/targets/*.csv (picked with noise) and
/// DIR/truth/truth.json.
///
/// Real linings: --lining polycentric3 (a railway horseshoe, 3 centres and an
/// invert), polycentric5, design (the 5-centre design placed with +80 mm of
/// over-break over 2 m and -30 mm of under-break over 3 m), masonry (crown
/// rising 0.5 m over 50 m, bulges, a niche, a lay-by). --scanner profile
/// writes planar profiles every 0.5 m (4400 points, whole millimetres)
/// instead of the dense MLS; --clutter and --portal add what real clouds
/// hold. truth.json then gains a `lining` key and `tunnel.lining`.
///
/// Curved tunnels: --preset curve (200 m, ten blocks) or curve-small (60 m):
/// a horizontal curve of R = 300 m and a crest vertical curve, sections
/// normal to the centre line; truth.json gains `tunnel.curve` and
/// `centre_line`, and truth/centre_line.csv is the true centre line as an
/// `[axis] file` (chainage_m,x,y,z, chainage the 3-D arc length).
///
/// --vehicle (with --preset curve or curve-small): the survey vehicle's run
/// instead of the block images: speed 40 km/h +/-20 %, sway +/-50 mm, roll and
/// pitch +/-0.3 deg; DIR/trajectory.csv (its INS at 200 Hz: 5 mm, 0.005 deg of
/// noise), two cameras each imaging the whole run (DIR/images/<id>.tif with
/// DIR/lines/<id>.csv, `line,time_s`), targets in four groups (every 50 m on
/// curve, 15 m on curve-small), and truth of every pose (truth.json `vehicle`,
/// truth/poses/<id>.csv, truth/trajectory.csv; docs/trajectory.md). Its
/// survey.toml uses `[trajectory]` and `lines`: `run` takes it.
/// --laser-texture [uniform] (with --vehicle): the cloud's intensity carries
/// the lining's texture (docs/ties.md), for `[calibration] mode = "ties"`.
///
/// --epoch-of SIM_DIR writes the second epoch of the survey in SIM_DIR (its
/// truth/truth.json): the same tunnel scanned again (another seed, scan lines
/// 7 % closer) with known changes — ovalisation +4/-4 mm over the second
/// block, a 10 mm bulge over 1 m x 1 m, a spall 20 mm deep and 0.3 m across
/// — and the whole cloud moved by a few cm and 0.05 deg; and its images: the
/// same wall seen by another pass (the rig 3 cm right and 1.5 cm lower,
/// each camera jittered, the scan 5 cm earlier, 0.8x the exposure, other
/// noise, the targets picked and surveyed again in the moved frame) with
/// the crack L0-4 80 mm longer and 0.4 mm wider, a new crack N1, the spall
/// seen and a new stain: DIR/cloud/*.laz, DIR/images/*.tif,
/// DIR/targets/*.csv, DIR/survey.toml (a whole survey: `run` takes it),
/// DIR/truth/truth.json (with `epoch`: the image changes) and
/// DIR/truth/changes.json (docs/change.md, docs/simulator.md). --preset and
/// --lining are SIM_DIR's then.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon simulate --preset small --out sim/\n  tunnelrecon simulate --preset paper --seed 7 --out paper/ --lining horseshoe\n  tunnelrecon simulate --lining masonry --scanner profile --clutter catenary,cables,lamps --portal --out masonry/\n  tunnelrecon simulate --lining design --out design/\n  tunnelrecon simulate --preset curve-small --out curve/\n  tunnelrecon simulate --preset curve-small --vehicle --out vehicle/     # whole-run images, trajectory.csv\n  tunnelrecon simulate --preset curve-small --vehicle --laser-texture --out ties/     # the laser sees the lining's texture: calibrate without targets\n  tunnelrecon simulate --preset curve-small --vehicle --laser-texture --overlap-neighbour --out pairs/     # and a third image overlapping lw-cam01: image-to-image ties\n  tunnelrecon simulate --lining polycentric3 --scanner profile --profile-spacing-m 1.0 --profile-tilt-deg 1.5 --out horseshoe/\n  tunnelrecon simulate --epoch-of sim/ --seed 2 --out sim-b/     # the second epoch of sim/, with known changes\n  tunnelrecon simulate --blocks 4 --lines 1000 --out four/   # images in 4 blocks, shorter: a distributed run's test"
)]
pub struct Args {
    /// small: seconds, for tests (2 blocks, 4 images of 2048 x 3000); paper: the paper's rig (8 images of 6144 x 20000); curve: 200 m on a horizontal curve of R = 300 m with a crest vertical curve (grade +2 % to -2 %), the small preset's density and images; curve-small: its first 60 m
    #[arg(long, value_enum, default_value = "small")]
    preset: PresetArg,
    /// random seed (the same seed writes the same bytes)
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// output folder
    #[arg(long)]
    out: PathBuf,
    /// true lining shape
    #[arg(long, value_enum, default_value = "ellipse")]
    lining: LiningArg,
    /// the cloud: mls (dense mobile laser scan) or profile (planar profiles, whole millimetres)
    #[arg(long, value_enum, default_value = "mls")]
    scanner: ScannerArg,
    /// distance between profiles of --scanner profile (m)
    #[arg(long, default_value_t = 0.5)]
    profile_spacing_m: f64,
    /// tilt of the profile plane about the vertical, --scanner profile (deg)
    #[arg(long, default_value_t = 0.0)]
    profile_tilt_deg: f64,
    /// clutter in the cloud, comma-separated: catenary (two wires on the centre line), cables (a bundle on the right wall), lamps
    #[arg(long, value_enum, value_delimiter = ',')]
    clutter: Vec<ClutterArg>,
    /// a portal 6 m before the tunnel's end: beyond it no lining, terrain (ground and slopes)
    #[arg(long)]
    portal: bool,
    /// the second epoch of the simulated survey in this folder (its truth/truth.json), with known changes
    #[arg(long, value_name = "SIM_DIR")]
    epoch_of: Option<PathBuf>,
    /// the preset's images in each of this many blocks (the tunnel lengthened to cover them; straight presets): work for every block, e.g. for `tunnelrecon.dask.run`
    #[arg(long, value_name = "N")]
    blocks: Option<usize>,
    /// scan lines of every image (the preset's by default: small 3000, paper 20000); features and targets placed anew
    #[arg(long, value_name = "N")]
    lines: Option<u32>,
    /// the survey vehicle's run on --preset curve or curve-small: trajectory, whole-run images, lines tables
    #[arg(long)]
    vehicle: bool,
    /// with --vehicle: the laser sees the lining's texture (its intensity a blurred, gain- and offset-changed, partly correlated version of the cameras' concrete, points and lines every 20 mm: what `[calibration] mode = "ties"` matches; docs/ties.md); `--laser-texture uniform`: the weak-texture twin (one uniform lining for cameras and laser)
    #[arg(long, value_enum, value_name = "uniform", num_args = 0..=1)]
    laser_texture: Option<Option<LaserTextureArg>>,
    /// with --vehicle: a third whole-run image, lu-cam01, up the left wall above lw-cam01 sharing 0.38 m of lining with it (its own mounting, no targets): what the calibrate stage's image-to-image ties match (docs/ties.md, "Part 2")
    #[arg(long)]
    overlap_neighbour: bool,
}

/// `--overlap-neighbour`: the neighbour's view overlaps lw-cam01's by this
/// much of their view angles (deg; docs/ties.md: 0.38 m of lining).
const OVERLAP_NEIGHBOUR_DEG: f64 = 8.0;

/// `--laser-texture`'s one value.
#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum LaserTextureArg {
    /// one uniform lining: no texture to match
    Uniform,
}

#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum ScannerArg {
    Mls,
    Profile,
}

#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum ClutterArg {
    Catenary,
    Cables,
    Lamps,
}

/// Length of terrain beyond the portal that `--portal` puts in the tunnel's last metres (m).
const PORTAL_TERRAIN_M: f64 = 6.0;

#[derive(Clone, Copy, clap::ValueEnum)]
enum PresetArg {
    Small,
    Paper,
    Curve,
    CurveSmall,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum LiningArg {
    Ellipse,
    Horseshoe,
    Polycentric3,
    Polycentric5,
    Masonry,
    Design,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    if let Some(dir) = &a.epoch_of {
        return epoch(dir, a.seed, &a.out, quiet);
    }
    let preset = match a.preset {
        PresetArg::Small => Preset::Small,
        PresetArg::Paper => Preset::Paper,
        PresetArg::Curve => Preset::Curve,
        PresetArg::CurveSmall => Preset::CurveSmall,
    };
    let lining = match a.lining {
        LiningArg::Ellipse => Lining::Ellipse,
        LiningArg::Horseshoe => Lining::Horseshoe,
        LiningArg::Polycentric3 => Lining::Polycentric3,
        LiningArg::Polycentric5 => Lining::Polycentric5,
        LiningArg::Masonry => Lining::Masonry,
        LiningArg::Design => Lining::Design,
    };
    if !(a.profile_spacing_m.is_finite() && a.profile_spacing_m > 0.0) {
        return Err(BadInput(format!(
            "--profile-spacing-m must be a positive number of metres, not {}",
            a.profile_spacing_m
        ))
        .into());
    }
    if !(a.profile_tilt_deg.is_finite() && a.profile_tilt_deg.abs() < 45.0) {
        return Err(BadInput(format!("--profile-tilt-deg must be within +/-45 deg, not {}", a.profile_tilt_deg)).into());
    }
    let mut scenario = Scenario::preset(preset, lining, a.seed);
    if let Some(n) = a.blocks {
        if !(1..=50).contains(&n) {
            return Err(BadInput(format!("--blocks must be 1 to 50, not {n}")).into());
        }
        if matches!(preset, Preset::Curve | Preset::CurveSmall) {
            return Err(BadInput(
                "--blocks needs a straight preset (small or paper): the curve presets' sensors are fixed in block 0's section".into(),
            )
            .into());
        }
        scenario = scenario.with_blocks(n);
    }
    if let Some(n) = a.lines {
        if !(100..=100_000).contains(&n) {
            return Err(BadInput(format!("--lines must be 100 to 100000 scan lines, not {n}")).into());
        }
        scenario = scenario.with_lines(n);
    }
    if a.scanner == ScannerArg::Profile {
        scenario = scenario.with_scanner(Scanner::Profile {
            spacing_m: a.profile_spacing_m,
            tilt_rad: a.profile_tilt_deg.to_radians(),
        });
    }
    if !a.clutter.is_empty() || a.portal {
        let clutter = Clutter {
            catenary: a.clutter.contains(&ClutterArg::Catenary),
            cables: a.clutter.contains(&ClutterArg::Cables),
            lamps: a.clutter.contains(&ClutterArg::Lamps),
            portal_m: a.portal.then_some(scenario.tunnel.length_m - PORTAL_TERRAIN_M),
        };
        scenario = scenario.with_clutter(clutter);
    }
    if a.overlap_neighbour && !a.vehicle {
        return Err(BadInput(
            "--overlap-neighbour is the vehicle twin's: give --vehicle (with --preset curve or curve-small)".into(),
        )
        .into());
    }
    if a.laser_texture.is_some() && !a.vehicle {
        return Err(BadInput(
            "--laser-texture is the vehicle twin's: give --vehicle (with --preset curve or curve-small)".into(),
        )
        .into());
    }
    let t = std::time::Instant::now();
    if a.vehicle {
        if !matches!(preset, Preset::Curve | Preset::CurveSmall) {
            return Err(BadInput("--vehicle runs on the curved twin: give --preset curve or curve-small".into()).into());
        }
        if a.lines.is_some() {
            return Err(BadInput(
                "--lines with --vehicle: the vehicle's images span the whole run, their lines follow from its length"
                    .into(),
            )
            .into());
        }
        let mut run = tunnelrecon_sim::vehicle::VehicleRun::new(scenario, a.seed);
        if let Some(t) = a.laser_texture {
            run = run.with_laser_texture(t == Some(LaserTextureArg::Uniform));
        }
        if a.overlap_neighbour {
            run = run.with_overlapping_neighbour(OVERLAP_NEIGHBOUR_DEG);
        }
        let summary = tunnelrecon_sim::survey::write_vehicle::simulate_vehicle(&run, &a.out, true, &|_| {})?;
        if !quiet {
            println!(
                "simulated the vehicle on the {} preset (seed {}) in {:.1} s: {} cloud points, {} whole-run images, {} targets; survey: {}",
                run.scenario.name,
                a.seed,
                t.elapsed().as_secs_f64(),
                summary.cloud_points,
                summary.images.len(),
                summary.targets,
                summary.survey.display()
            );
        }
        return Ok(());
    }
    let summary = simulate_with_bar(quiet, &scenario, &a.out)?;
    if !quiet {
        println!(
            "simulated the {} preset (seed {}) in {:.1} s: {} cloud points, {} images, {} targets; survey: {}",
            scenario.name,
            a.seed,
            t.elapsed().as_secs_f64(),
            summary.cloud_points,
            summary.images.len(),
            summary.targets,
            summary.survey.display()
        );
    }
    Ok(())
}

/// `--epoch-of`: the second epoch of the survey in `dir`.
fn epoch(dir: &std::path::Path, seed: u64, out: &std::path::Path, quiet: bool) -> Result<()> {
    use tunnelrecon_sim::epoch::{reference_scenario, simulate_epoch, EpochChanges};
    let path = dir.join("truth/truth.json");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        BadInput(format!(
            "--epoch-of {}: cannot read {} ({e}); give a folder written by `tunnelrecon simulate`",
            dir.display(),
            path.display()
        ))
    })?;
    let truth: tunnelrecon_sim::Truth = serde_json::from_str(&text)
        .map_err(|e| BadInput(format!("--epoch-of: {} is not a simulator's truth: {e}", path.display())))?;
    if truth.seed == seed {
        return Err(BadInput(format!(
            "--seed {seed} is the reference epoch's seed: a second epoch needs another (say --seed {})",
            seed.wrapping_add(1)
        ))
        .into());
    }
    let s = reference_scenario(&truth).map_err(|m| BadInput(format!("--epoch-of {}: {m}", dir.display())))?;
    let table = s.tunnel.arc_table();
    let changes = EpochChanges::default_for(&s.tunnel, &table, s.block_length_m);
    let t = std::time::Instant::now();
    let summary = simulate_epoch(&truth, &changes, seed, out, &|_| {})?;
    if !quiet {
        println!(
            "simulated the second epoch of {} (seed {seed}) in {:.1} s: {} cloud points, {} images, {} targets, {} geometric changes (truth/changes.json) and the image changes (truth/truth.json epoch); survey: {}",
            dir.display(),
            t.elapsed().as_secs_f64(),
            summary.cloud_points,
            summary.images.len(),
            summary.targets,
            summary.changes.len(),
            summary.survey.display()
        );
    }
    Ok(())
}
