use anyhow::Result;
use std::path::PathBuf;
use tunnelrecon_survey::change_stage::{change, ChangeParams};

/// Compare two epochs of a tunnel: registration, convergence, M3C2 change maps
///
/// RUN_A is the reference, RUN_B the later survey; both are run folders of
/// `tunnelrecon run` (or `profile`) of the same tunnel with the same profile
/// model. B's cloud is registered to A's by robust point-to-plane ICP on what
/// did not change (changed patches left out); per section of A the change of
/// the ellipse's a and b and of the lining along its arc; per block the M3C2
/// distances on a developed grid of 5 cm with 0.1 m cylinders (local changes)
/// and of 10 cm with 0.5 m cylinders (broad ones, files *-broad.*), normals
/// toward the axis, LoD95 with the registration error, and the
/// significant-change regions. Warns when the registration is poor or leaves
/// a direction unfixed (the shift along a straight tunnel's axis). Writes
/// DIR/change.json, DIR/convergence.csv, DIR/m3c2-block-KK.laz,
/// DIR/change-block-KK.tif (float32 mm, rows arc, columns chainage) and
/// DIR/change-block-KK.png. Where both runs have a block's orthophoto, B's
/// is registered to A's (128 px tiles every 256 px matched by NCC about the
/// clouds' registration, to a fraction of a pixel: this also fixes the shift
/// along the axis) and differenced: DIR/ortho-diff-block-KK.tif (int16,
/// 1e-4 of A's local mean brightness, after B's exposure is matched),
/// DIR/ortho-diff-block-KK.png, DIR/ortho-tiles-block-KK.csv. There the
/// cracks of both epochs (each run's cracks stage, RUN/cracks, or found by
/// `change` with the same detector when a run has none) are matched on A's
/// ortho through that registration: grown (the new part's length, chainage
/// and arc), widened (the mean width change beyond 3 of its uncertainty),
/// new, gone, unchanged: DIR/cracks-change.csv and DIR/crack-change-NNN.png
/// (A's ortho left, B's right). DIR/change.html shows it all: the
/// registration, the convergence figure along the chainage, the maps, the
/// regions, the ortho differences, the crack changes with their close-ups.
/// All is written at once (nothing is left at DIR on error; DIR may not be
/// a run folder). docs/change.md.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon simulate --preset small --seed 1 --out sim-a/\n  tunnelrecon simulate --epoch-of sim-a/ --seed 2 --out sim-b/\n  tunnelrecon run sim-a/survey.toml --out run-a/\n  tunnelrecon run sim-b/survey.toml --out run-b/\n  tunnelrecon cracks run-a/ --out run-a/cracks   # optional: else change finds them\n  tunnelrecon change run-a/ run-b/ --out change/   # then open change/change.html"
)]
pub struct Args {
    /// the reference epoch's run folder
    run_a: PathBuf,
    /// the compared epoch's run folder
    run_b: PathBuf,
    /// output folder (replaced when the comparison succeeds)
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    let t = std::time::Instant::now();
    let r = change(&a.run_a, &a.run_b, &a.out, &ChangeParams::default())?;
    for w in &r.warnings {
        tracing::warn!("{w}");
    }
    if !quiet {
        let g = &r.registration;
        let regions: usize = r.blocks.iter().map(|b| b.regions.len()).sum();
        for o in &r.orthos {
            println!(
                "block {}: orthos registered on {} of {} tiles (residual {:.2} px; {:+.1} / {:+.1} mm along the arc / chainage from the clouds' registration); difference: {}",
                o.block,
                o.tiles_used,
                o.tiles,
                o.residual_px,
                o.median_from_prior_mm[0],
                o.median_from_prior_mm[1],
                a.out.join(&o.diff_tif).display()
            );
        }
        if let Some(c) = &r.cracks {
            let count = |s: &str| c.changes.iter().filter(|x| x.status.name() == s).count();
            println!(
                "cracks: {} of A, {} of B matched into {} changes ({} grown, {} widened, {} grown+widened, {} new, {} gone, {} unchanged): {}",
                c.cracks_a,
                c.cracks_b,
                c.changes.len(),
                count("grown"),
                count("widened"),
                count("grown+widened"),
                count("new"),
                count("gone"),
                count("unchanged"),
                a.out.join(&c.csv).display()
            );
        }
        println!(
            "registered B to A: moved up to {:.1} mm on A's axis, turned {:.4} deg (registration error {:.2} mm); {} sections, {} maps, {} significant regions in {:.1} s: {}",
            r.registration_move_m * 1e3,
            g.angle_rad.to_degrees(),
            g.registration_error_m * 1e3,
            r.sections.len(),
            r.blocks.len(),
            regions,
            t.elapsed().as_secs_f64(),
            a.out.join("change.json").display()
        );
    }
    Ok(())
}
