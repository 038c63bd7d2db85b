//! `[calibration] trajectory_correction = true` in the calibrate stage
//! (docs/ties.md, "A smooth correction of the trajectory"): after every
//! image calibrated by ties has its own (or joint) solution, one
//! adjustment of all their mountings with a smooth correction of the
//! body's position (`tunnelrecon_ties::adjust_with_correction`), from
//! their accepted image-to-cloud ties, their controls and the used pairs'
//! image-to-image ties. The solution replaces each image's mounting,
//! standard deviations and tie residuals; the correction is written to
//! DIR/trajectory-correction.json and named by each image's sensor file,
//! so that every later stage poses the image on the corrected trajectory.

use crate::ties_stage::{JointSolution, TieCloud, TiePrepared};
use crate::Survey;
use tunnelrecon_rundir::{TieResidualRecord, TrajectoryCorrectionRecord};
use tunnelrecon_ties::{adjust_with_correction, CorrectionParams, JointImage, PairSet, PairTie, Source, TypeResiduals};

fn record_of(kind: &str, with: Option<String>, r: &TypeResiduals) -> TieResidualRecord {
    TieResidualRecord { kind: kind.into(), with, n: r.n, rms_across_m: r.rms_m[0], rms_along_m: r.rms_m[1] }
}

/// Estimate the correction over `preps` (survey.toml's order; `joint`:
/// their joint solutions, `pairs`: every matched pair as written to
/// DIR/ties-pairs.csv) and put its solution into them. `None` (with a
/// warning on every image) when fewer than one image has ties or the
/// adjustment is singular.
pub(crate) fn correct_trajectory(
    survey: &Survey,
    preps: &mut [TiePrepared<'_>],
    joint: &mut [Option<JointSolution>],
    pairs: &[(String, String, Vec<PairTie>)],
    cloud: &TieCloud,
    progress: &dyn Fn(&str),
) -> Option<TrajectoryCorrectionRecord> {
    let usable: Vec<usize> = (0..preps.len()).filter(|&i| preps[i].cal.source != Source::TargetsFallback).collect();
    let ids: Vec<String> = usable.iter().map(|&i| preps[i].im.id.clone()).collect();
    let index = |id: &str| ids.iter().position(|x| x == id);
    // the pairs the joint adjustment used, with its sigma
    let sets: Vec<(PairSet, f64)> = pairs
        .iter()
        .filter_map(|(a, b, ties)| {
            let (x, y) = (index(a)?, index(b)?);
            let rec = joint[usable[x]].as_ref()?.record.pairs.iter().find(|p| p.image_a == *a && p.image_b == *b)?;
            rec.used.then(|| (PairSet { a: x, b: y, ties: ties.clone() }, rec.sigma_m))
        })
        .collect();
    let start: Vec<_> = usable.iter().map(|&i| joint[i].as_ref().map_or(preps[i].cal.mount, |j| j.mount)).collect();
    let mut cloud_ties: Vec<Vec<tunnelrecon_ties::Tie>> = usable.iter().map(|&i| preps[i].ties.clone()).collect();
    let images: Vec<JointImage> = usable.iter().map(|&i| preps[i].joint_image()).collect();
    progress(&format!("trajectory correction from the ties of {}", ids.join(", ")));
    let params = CorrectionParams::default();
    let t = std::time::Instant::now();
    let solved = adjust_with_correction(&images, &start, &mut cloud_ties, &sets, &cloud.surface(), &params);
    drop(images);
    let Some(s) = solved else {
        let w = format!(
            "images {}: the adjustment with the trajectory's correction failed (no images with ties, or singular): the trajectory is not corrected",
            ids.join(", ")
        );
        progress(&w);
        for &i in &usable {
            preps[i].cal.warnings.push(w.clone());
        }
        return None;
    };
    progress(&format!(
        "trajectory correction: {} knots, {} iterations, {:.1} s",
        s.correction.knots.len(),
        s.iterations,
        t.elapsed().as_secs_f64()
    ));
    for (m, &i) in usable.iter().enumerate() {
        let id = &ids[m];
        preps[i].ties = std::mem::take(&mut cloud_ties[m]);
        let own: Vec<TypeResiduals> = s.residuals.iter().filter(|(n, _)| n == id).map(|(_, r)| *r).collect();
        match &mut joint[i] {
            Some(j) => {
                j.mount = s.mounts[m];
                j.std = s.std[m];
                let mut records: Vec<TieResidualRecord> = own.iter().map(|r| record_of(r.kind, None, r)).collect();
                for (ps, _) in &sets {
                    if ps.a != m && ps.b != m {
                        continue;
                    }
                    let name = format!("{}/{}", ids[ps.a], ids[ps.b]);
                    if let Some((_, r)) = s.residuals.iter().find(|(n, r)| r.kind == "image-image" && *n == name) {
                        records.push(record_of(r.kind, Some(ids[if ps.a == m { ps.b } else { ps.a }].clone()), r));
                    }
                }
                j.residuals = records;
            }
            None => {
                let cal = &mut preps[i].cal;
                cal.mount = s.mounts[m];
                cal.std = s.std[m];
                cal.residuals = own;
            }
        }
    }
    let c = &s.correction;
    Some(TrajectoryCorrectionRecord {
        schema_version: tunnelrecon_rundir::SCHEMA_VERSION,
        method: "the ties' adjustment of every image's mounting with the body's position corrected (knots linear in time; the prior a Gauss-Markov process of the INS's stated error)".into(),
        trajectory_file: survey
            .trajectory
            .as_ref()
            .map(|t| std::fs::canonicalize(&t.file).unwrap_or_else(|_| t.file.clone()))
            .unwrap_or_default(),
        images: ids,
        prior_sigma_m: params.sigma_m,
        prior_tau_s: params.tau_s,
        t0_s: c.t0_s,
        knot_s: c.knot_s,
        knots_m: c.knots.clone(),
        knots_sd_m: c.sd_m.clone(),
        iterations: s.iterations,
        adjustment_ms: t.elapsed().as_secs_f64() * 1e3,
    })
}
