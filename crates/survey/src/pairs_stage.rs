//! Image-to-image ties in the calibrate stage (docs/ties.md, "Part 2"):
//! the whole-run images calibrated by ties whose linings overlap (found
//! from their a-priori mountings) are matched to each other
//! (`tunnelrecon_ties::match_pair`) and adjusted together
//! (`adjust_jointly`: every image's image-to-cloud ties, its controls in
//! mode `targets+ties`, the pairs' image-to-image ties), one adjustment
//! per group of images connected by overlaps. Images that overlap no
//! other keep their own calibration (the per-image path, unchanged).

use crate::ties_stage::{line_image, JointSolution, TieCloud, TiePrepared};
use crate::{Survey, SurveyError};
use std::time::Instant;
use tunnelrecon_camera::LinePoses;
use tunnelrecon_rundir::{JointTieRecord, PairTieRecord, TieResidualRecord};
use tunnelrecon_ties::{
    adjust_jointly, match_pair, overlap_lines, JointCalibration, JointImage, JointParams, LineImage, PairParams,
    PairSet, PairTie, Side, Source, View,
};

/// The overlap is looked for every this many scan lines of image A.
const OVERLAP_EVERY_LINES: usize = 200;
/// The largest group of overlapping images adjusted together (`6 x` this
/// parameters in one Levenberg-Marquardt); a larger group is refused by a
/// warning and its images keep their own calibrations.
pub const MAX_GROUP: usize = 6;

/// What the pairing found: per prepared image its joint solution (`None`:
/// its own calibration stands), the pairs' ties for DIR/ties-pairs.csv (in
/// survey.toml's order of A, then B), the warnings printed.
pub(crate) struct Paired {
    pub joint: Vec<Option<JointSolution>>,
    pub csv: Vec<(String, String, Vec<PairTie>)>,
}

fn dispatch(
    images: &[JointImage<'_>],
    cloud: &mut [Vec<tunnelrecon_ties::Tie>],
    pairs: &mut [PairSet],
    surface: &dyn tunnelrecon_ties::Surface,
    p: &JointParams,
) -> Option<JointCalibration> {
    match images.len() {
        2 => adjust_jointly::<12>(images, cloud, pairs, surface, p),
        3 => adjust_jointly::<18>(images, cloud, pairs, surface, p),
        4 => adjust_jointly::<24>(images, cloud, pairs, surface, p),
        5 => adjust_jointly::<30>(images, cloud, pairs, surface, p),
        6 => adjust_jointly::<36>(images, cloud, pairs, surface, p),
        _ => None,
    }
}

fn side<'a>(p: &'a TiePrepared<'_>) -> Side<'a> {
    Side { cam: &p.cam, poses: &p.poses, lines: p.poses.lines().end as usize }
}

/// The groups of images connected by `pairs` (indices; each sorted, in
/// the order of their first image).
fn groups(n: usize, pairs: &[(usize, usize)]) -> Vec<Vec<usize>> {
    let mut root: Vec<usize> = (0..n).collect();
    fn find(root: &mut [usize], mut i: usize) -> usize {
        while root[i] != i {
            root[i] = root[root[i]];
            i = root[i];
        }
        i
    }
    for &(a, b) in pairs {
        let (ra, rb) = (find(&mut root, a), find(&mut root, b));
        root[ra.max(rb)] = ra.min(rb);
    }
    let mut out: Vec<Vec<usize>> = Vec::new();
    for i in 0..n {
        let r = find(&mut root, i);
        match out.iter_mut().find(|g| g[0] == r) {
            Some(g) => g.push(i),
            None => out.push(vec![i]),
        }
    }
    out.retain(|g| g.iter().any(|&i| pairs.iter().any(|&(a, b)| a == i || b == i)));
    out
}

/// Tie the overlapping images of `preps` (in survey.toml's order; their
/// cloud ties' residuals replaced by the joint solution's where adjusted
/// jointly).
///
/// # Errors
/// An image that cannot be read again.
pub(crate) fn tie_pairs(
    survey: &Survey,
    preps: &mut [TiePrepared<'_>],
    cloud: &TieCloud,
    progress: &dyn Fn(&str),
) -> Result<Paired, SurveyError> {
    let mut paired = Paired { joint: (0..preps.len()).map(|_| None).collect(), csv: Vec::new() };
    if !survey.calibration.uses_pair_ties() {
        return Ok(paired);
    }
    let surface = cloud.surface();
    let params = PairParams::default();
    // the pairs whose linings overlap under the a-priori mountings; an image
    // whose texture was too weak (targets alone) has no ties to join with
    let usable: Vec<usize> = (0..preps.len()).filter(|&i| preps[i].cal.source != Source::TargetsFallback).collect();
    let mut found = Vec::new();
    for (x, &a) in usable.iter().enumerate() {
        for &b in &usable[x + 1..] {
            if !overlap_lines(side(&preps[a]), side(&preps[b]), &surface, OVERLAP_EVERY_LINES, &params).is_empty() {
                found.push((a, b));
            }
        }
    }
    for group in groups(preps.len(), &found) {
        let ids: Vec<String> = group.iter().map(|&i| preps[i].im.id.clone()).collect();
        // the group's pairs by their indices in the group (survey.toml's order of A, then B)
        let mut group_pairs: Vec<(usize, usize)> = Vec::new();
        for (x, a) in group.iter().enumerate() {
            for (y, b) in group.iter().enumerate().skip(x + 1) {
                if found.contains(&(*a, *b)) {
                    group_pairs.push((x, y));
                }
            }
        }
        if group.len() > MAX_GROUP {
            let w = format!(
                "images {}: {} images overlap in one group (at most {MAX_GROUP} are adjusted together): each keeps its own calibration by image-to-cloud ties, no image-to-image ties",
                ids.join(", "),
                group.len()
            );
            progress(&w);
            for &i in &group {
                preps[i].cal.warnings.push(w.clone());
            }
            continue;
        }
        // match every pair from the a-priori mountings, each image read once
        let t_match = Instant::now();
        let images: Vec<LineImage> = group.iter().map(|&i| line_image(preps[i].im)).collect::<Result<_, _>>()?;
        let view = |x: usize| View { cam: &preps[group[x]].cam, poses: &preps[group[x]].poses, image: &images[x] };
        let mut sets: Vec<PairSet> = Vec::new();
        for &(a, b) in &group_pairs {
            progress(&format!("image-to-image ties {} / {}", ids[a], ids[b]));
            sets.push(PairSet { a, b, ties: match_pair(view(a), view(b), &surface, &params) });
        }
        drop(images);
        let matching_ms = t_match.elapsed().as_secs_f64() * 1e3;
        let t_adjust = Instant::now();
        let mut cloud_ties: Vec<Vec<tunnelrecon_ties::Tie>> = group.iter().map(|&i| preps[i].ties.clone()).collect();
        let joint_images: Vec<JointImage> = group.iter().map(|&i| preps[i].joint_image()).collect();
        let joint = dispatch(&joint_images, &mut cloud_ties, &mut sets, &surface, &JointParams::default());
        let adjustment_ms = t_adjust.elapsed().as_secs_f64() * 1e3;
        let used = |j: &JointCalibration, q: usize| {
            j.residuals.iter().any(|(name, r)| r.kind == "image-image" && *name == pair_name(&ids, &sets[q]))
        };
        let joint = match joint {
            Some(j) if (0..sets.len()).any(|q| used(&j, q)) => j,
            other => {
                // no pair used: the images keep their own calibrations, with the pairs' warnings
                let mut w = other.map(|j| j.warnings).unwrap_or_default();
                if w.is_empty() {
                    w.push(format!(
                        "images {}: the joint adjustment with their image-to-image ties failed (singular): each keeps its own calibration",
                        ids.join(", ")
                    ));
                }
                for m in &w {
                    progress(m);
                }
                for &i in &group {
                    preps[i].cal.warnings.extend(w.iter().cloned());
                }
                for ps in sets {
                    paired.csv.push((ids[ps.a].clone(), ids[ps.b].clone(), ps.ties));
                }
                continue;
            }
        };
        for m in &joint.warnings {
            progress(m);
        }
        let pair_records: Vec<PairTieRecord> = sets
            .iter()
            .enumerate()
            .map(|(q, ps)| PairTieRecord {
                image_a: ids[ps.a].clone(),
                image_b: ids[ps.b].clone(),
                accepted: joint.pairs[q].0,
                matched: joint.pairs[q].1,
                sigma_m: joint.pairs[q].2,
                used: used(&joint, q),
            })
            .collect();
        for (m, &i) in group.iter().enumerate() {
            let id = &ids[m];
            let mut residuals: Vec<TieResidualRecord> = joint
                .residuals
                .iter()
                .filter(|(name, r)| r.kind != "image-image" && name == id)
                .map(|(_, r)| TieResidualRecord {
                    kind: r.kind.into(),
                    with: None,
                    n: r.n,
                    rms_across_m: r.rms_m[0],
                    rms_along_m: r.rms_m[1],
                })
                .collect();
            for ps in &sets {
                if ps.a != m && ps.b != m {
                    continue;
                }
                let name = pair_name(&ids, ps);
                if let Some((_, r)) = joint.residuals.iter().find(|(n, r)| r.kind == "image-image" && *n == name) {
                    residuals.push(TieResidualRecord {
                        kind: r.kind.into(),
                        with: Some(ids[if ps.a == m { ps.b } else { ps.a }].clone()),
                        n: r.n,
                        rms_across_m: r.rms_m[0],
                        rms_along_m: r.rms_m[1],
                    });
                }
            }
            preps[i].ties = std::mem::take(&mut cloud_ties[m]);
            paired.joint[i] = Some(JointSolution {
                mount: joint.mounts[m],
                std: joint.std[m],
                residuals,
                warnings: joint.warnings.clone(),
                record: JointTieRecord {
                    images: ids.clone(),
                    own_lever_arm_m: preps[i].cal.mount.lever_arm_m,
                    own_boresight_deg: preps[i].cal.mount.boresight_deg,
                    pairs: pair_records.clone(),
                    iterations: joint.iterations,
                    matching_ms,
                    adjustment_ms,
                },
            });
        }
        for ps in sets {
            paired.csv.push((ids[ps.a].clone(), ids[ps.b].clone(), ps.ties));
        }
    }
    Ok(paired)
}

/// The joint adjustment's name of a pair (`A/B`).
fn pair_name(ids: &[String], ps: &PairSet) -> String {
    format!("{}/{}", ids[ps.a], ids[ps.b])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_are_the_connected_images_of_the_pairs() {
        assert_eq!(groups(5, &[(0, 2), (3, 4), (2, 3)]), vec![vec![0, 2, 3, 4]]);
        assert_eq!(groups(5, &[(1, 4), (0, 2)]), vec![vec![0, 2], vec![1, 4]]);
        assert!(groups(3, &[]).is_empty());
    }
}
