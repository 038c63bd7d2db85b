//! Cracks of two epochs matched on the reference's orthophoto: grown,
//! widened, new, gone, unchanged.
//!
//! Input: each epoch's cracks as polylines in epoch A's ortho pixels (B's
//! mapped there through the orthos' registration), with per vertex the
//! width (mm, NaN where none), the chainage and arc on A's lining and
//! whether the other epoch's ortho covers it, and per segment its length
//! on the lining (m). A vertex of one epoch is *on* the other's crack when
//! it lies within `tolerance_px` of it across and does not run past its
//! ends (at most 1 px): so the part of a grown crack beyond the old end
//! starts at the old end, not a tolerance later.
//!
//! Cracks are grouped by overlap (a crack seen whole in one epoch and in
//! two pieces in the other is one group). Per group: the length change
//! (B's lengths minus A's), the new part (B's segments off A's cracks: its
//! length and chainage/arc range), the part gone (A's off B's), and the
//! width change on the common part: for each B vertex on A's crack with a
//! width, B's width minus that of A's nearest vertex with a width; the mean,
//! its sd and their number. A crack of one epoch on no crack of the other
//! is new (or gone) when it is at least `min_length_m` long and the other
//! epoch's ortho covers most of it; shorter ones (fragments of cracks at
//! the detector's limit, which come and go between epochs) are only
//! counted.

use serde::{Deserialize, Serialize};
use tunnelrecon_geometry::stats::mad_sigma;
use tunnelrecon_geometry::P3;

/// One epoch's crack in A's ortho frame.
#[derive(Debug, Clone)]
pub struct EpochCrack {
    /// the crack's number in its epoch (its cracks.csv `crack`)
    pub id: usize,
    /// its block
    pub block: usize,
    /// the centreline in A's ortho pixels `[row, col]`
    pub pixels: Vec<[f64; 2]>,
    /// width at each vertex (mm, NaN where none)
    pub widths_mm: Vec<f64>,
    /// `[chainage_m, arc_m]` of each vertex on A's lining
    pub chainage_arc_m: Vec<[f64; 2]>,
    /// whether the other epoch's ortho covers each vertex
    pub covered: Vec<bool>,
    /// length on the lining of each segment (m; `pixels.len() - 1` of them)
    pub segment_m: Vec<f64>,
}

impl EpochCrack {
    /// Its length on the lining (m).
    pub fn length_m(&self) -> f64 {
        self.segment_m.iter().sum()
    }

    /// Crack `id` of block `block` of an epoch, from its centreline on its
    /// own ortho (`pixels`, `[row, col]`, with `widths_mm` per vertex), put
    /// in A's ortho frame: a vertex is kept where `own_world` puts it on
    /// its own lining and `to_a` maps it into A's ortho; each kept vertex
    /// gets its `(arc, chainage)` on A's lining (`arc_chainage_a` of the A
    /// pixel) and whether the other epoch's ortho `covered` the A pixel;
    /// the segments' lengths are between consecutive kept world points.
    /// `None` with fewer than two vertices kept.
    #[allow(clippy::too_many_arguments)]
    pub fn in_a(
        id: usize,
        block: usize,
        pixels: &[[f64; 2]],
        widths_mm: &[f64],
        own_world: &dyn Fn([f64; 2]) -> Option<P3>,
        to_a: &dyn Fn([f64; 2]) -> Option<[f64; 2]>,
        arc_chainage_a: &dyn Fn([f64; 2]) -> (f64, f64),
        covered: &dyn Fn([f64; 2]) -> bool,
    ) -> Option<EpochCrack> {
        let mut e = EpochCrack {
            id,
            block,
            pixels: Vec::new(),
            widths_mm: Vec::new(),
            chainage_arc_m: Vec::new(),
            covered: Vec::new(),
            segment_m: Vec::new(),
        };
        let mut last: Option<P3> = None;
        for (q, w) in pixels.iter().zip(widths_mm) {
            let (Some(world), Some(pa)) = (own_world(*q), to_a(*q)) else { continue };
            if let Some(l) = last {
                e.segment_m.push((0..3).map(|j| (world[j] - l[j]).powi(2)).sum::<f64>().sqrt());
            }
            last = Some(world);
            let (arc, chainage) = arc_chainage_a(pa);
            e.pixels.push(pa);
            e.widths_mm.push(*w);
            e.chainage_arc_m.push([chainage, arc]);
            e.covered.push(covered(pa));
        }
        (e.pixels.len() >= 2).then_some(e)
    }
}

/// Settings of the matching.
#[derive(Debug, Clone, Copy)]
pub struct CrackMatchParams {
    /// a vertex within this of the other epoch's centreline, across, is on it (px)
    pub tolerance_px: f64,
    /// cracks sharing at least this much of their length are the same (m)
    pub min_overlap_m: f64,
    /// a crack on no crack of the other epoch is new or gone from this length (m)
    pub min_length_m: f64,
    /// a new part at least this long makes a crack grown (m)
    pub min_growth_m: f64,
    /// a mean width change at least this large, and beyond `width_sigmas`
    /// of its standard error, makes a crack widened (mm)
    pub min_widening_mm: f64,
    /// see `min_widening_mm`
    pub width_sigmas: f64,
    /// the least scatter of the cracks' width changes taken (mm), see [`classify`]
    pub min_width_scatter_mm: f64,
    /// the width pairs are correlated along a crack (a width profile spans
    /// a few vertices): the standard error takes one pair in this many
    pub width_correlation: f64,
}

impl Default for CrackMatchParams {
    fn default() -> Self {
        CrackMatchParams {
            tolerance_px: 6.0,
            min_overlap_m: 0.02,
            min_length_m: 0.1,
            min_growth_m: 0.02,
            min_widening_mm: 0.1,
            width_sigmas: 3.0,
            min_width_scatter_mm: 0.05,
            width_correlation: 5.0,
        }
    }
}

/// What happened to a crack.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CrackStatus {
    /// on cracks of both epochs, neither grown nor widened
    Unchanged,
    /// longer (a new part at least `min_growth_m`)
    Grown,
    /// wider
    Widened,
    /// both
    #[serde(rename = "grown+widened")]
    GrownWidened,
    /// only in B
    New,
    /// only in A, where B's ortho covers it
    Gone,
}

impl CrackStatus {
    /// Its name (as in the JSON).
    pub fn name(self) -> &'static str {
        match self {
            CrackStatus::Unchanged => "unchanged",
            CrackStatus::Grown => "grown",
            CrackStatus::Widened => "widened",
            CrackStatus::GrownWidened => "grown+widened",
            CrackStatus::New => "new",
            CrackStatus::Gone => "gone",
        }
    }
}

/// A part of a crack (the new part, the part gone).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrackPart {
    /// its length on the lining (m)
    pub length_m: f64,
    /// its chainage range on A's lining (m)
    pub chainage_m: [f64; 2],
    /// its arc range (m)
    pub arc_m: [f64; 2],
}

/// One crack change: a group of cracks of A and B that overlap, or a crack of one epoch alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrackChange {
    /// its number in cracks-change.csv
    pub change: usize,
    /// the block
    pub block: usize,
    /// what happened
    pub status: CrackStatus,
    /// the cracks of A (their cracks.csv `crack`)
    pub cracks_a: Vec<usize>,
    /// the cracks of B
    pub cracks_b: Vec<usize>,
    /// A's length (m, 0 for a new crack)
    pub length_a_m: f64,
    /// B's length (m, 0 for a gone crack)
    pub length_b_m: f64,
    /// B's minus A's (m)
    pub length_change_m: f64,
    /// B's part off A's cracks (None: none)
    pub new_part: Option<CrackPart>,
    /// A's part off B's cracks, where B's ortho covers it
    pub gone_part: Option<CrackPart>,
    /// mean width of A's / B's on the common part (mm; the whole crack for a new or gone one)
    #[serde(with = "opt_nan")]
    pub width_a_mm: f64,
    /// see `width_a_mm`
    #[serde(with = "opt_nan")]
    pub width_b_mm: f64,
    /// mean of B's minus A's nearest widths on the common part (mm)
    #[serde(with = "opt_nan")]
    pub width_change_mm: f64,
    /// their sd (mm)
    #[serde(with = "opt_nan")]
    pub width_change_sd_mm: f64,
    /// their number
    pub width_pairs: usize,
    /// the width change's uncertainty (mm, 1 sigma; see [`classify`])
    #[serde(with = "opt_nan")]
    pub width_change_uncertainty_mm: f64,
    /// the change's centre on A's lining `[chainage_m, arc_m]`
    pub centre_m: [f64; 2],
    /// its extent in A's ortho pixels `[row0, col0, row1, col1]` (both epochs' cracks)
    pub pixel_box: [f64; 4],
}

/// NaN as null in the JSON.
mod opt_nan {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// The cracks matched, and what was not classified.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CrackMatching {
    /// the changes: blocks in order, then by chainage
    pub changes: Vec<CrackChange>,
    /// cracks of either epoch on no crack of the other, shorter than `min_length_m`
    pub short_unmatched: usize,
    /// cracks of either epoch on no crack of the other, mostly outside the other's ortho
    pub not_covered: usize,
}

/// Where a vertex lies against a polyline: across distance, overshoot past its ends.
fn against(p: [f64; 2], line: &[[f64; 2]]) -> (f64, f64, usize) {
    let mut best = (f64::INFINITY, 0.0, 0usize);
    if line.len() == 1 {
        let d = (p[0] - line[0][0]).hypot(p[1] - line[0][1]);
        return (0.0, d, 0);
    }
    let last = line.len() - 2;
    for (i, s) in line.windows(2).enumerate() {
        let (d0, d1) = ([s[1][0] - s[0][0], s[1][1] - s[0][1]], [p[0] - s[0][0], p[1] - s[0][1]]);
        let l2 = d0[0] * d0[0] + d0[1] * d0[1];
        let t = if l2 > 0.0 { (d0[0] * d1[0] + d0[1] * d1[1]) / l2 } else { 0.0 };
        let l = l2.sqrt();
        // past the polyline's own ends only
        let over = if i == 0 && t < 0.0 {
            -t * l
        } else if i == last && t > 1.0 {
            (t - 1.0) * l
        } else {
            0.0
        };
        let tc = t.clamp(if i == 0 { f64::NEG_INFINITY } else { 0.0 }, if i == last { f64::INFINITY } else { 1.0 });
        let (fx, fy) = (s[0][0] + tc * d0[0], s[0][1] + tc * d0[1]);
        let across = (p[0] - fx).hypot(p[1] - fy);
        let i_near = if t < 0.5 { i } else { i + 1 };
        let key = across + over;
        if key < best.0 + best.1 {
            best = (across, over, i_near);
        }
    }
    best
}

fn bbox(c: &EpochCrack, margin: f64) -> [f64; 4] {
    c.pixels.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, p| {
        [b[0].min(p[0] - margin), b[1].min(p[1] - margin), b[2].max(p[0] + margin), b[3].max(p[1] + margin)]
    })
}

fn boxes_meet(a: &[f64; 4], b: &[f64; 4]) -> bool {
    a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3]
}

/// For each vertex of `c`: the crack of `others` (index) and vertex it lies on, if any.
fn on_others(c: &EpochCrack, others: &[EpochCrack], tol: f64) -> Vec<Option<(usize, usize)>> {
    let bc = bbox(c, tol);
    let near: Vec<usize> =
        (0..others.len()).filter(|&j| others[j].block == c.block && boxes_meet(&bc, &bbox(&others[j], 0.0))).collect();
    c.pixels
        .iter()
        .map(|p| {
            let mut best: Option<(f64, usize, usize)> = None;
            for &j in &near {
                let (across, over, v) = against(*p, &others[j].pixels);
                if across <= tol && over <= 1.0 && best.is_none_or(|b| across < b.0) {
                    best = Some((across, j, v));
                }
            }
            best.map(|b| (b.1, b.2))
        })
        .collect()
}

/// The segments of `c` whose two ends are both off (`on[i].is_none()`): their length and ranges.
fn part_off(c: &EpochCrack, on: &[Option<(usize, usize)>]) -> Option<CrackPart> {
    let mut len = 0.0;
    let mut ch = [f64::INFINITY, f64::NEG_INFINITY];
    let mut arc = [f64::INFINITY, f64::NEG_INFINITY];
    for i in 0..c.segment_m.len() {
        // a segment from the last vertex on to the first off counts half
        let off = [on[i].is_none(), on[i + 1].is_none()];
        let w = match off {
            [true, true] => 1.0,
            [false, false] => 0.0,
            _ => 0.5,
        };
        if w == 0.0 {
            continue;
        }
        len += w * c.segment_m[i];
        for k in [i, i + 1] {
            if on[k].is_none() {
                let q = c.chainage_arc_m[k];
                ch = [ch[0].min(q[0]), ch[1].max(q[0])];
                arc = [arc[0].min(q[1]), arc[1].max(q[1])];
            }
        }
    }
    (len > 0.0).then_some(CrackPart { length_m: len, chainage_m: ch, arc_m: arc })
}

/// Parts of several cracks as one: their lengths summed, their ranges joined.
fn merge(parts: impl Iterator<Item = CrackPart>) -> Option<CrackPart> {
    parts.reduce(|x, y| CrackPart {
        length_m: x.length_m + y.length_m,
        chainage_m: [x.chainage_m[0].min(y.chainage_m[0]), x.chainage_m[1].max(y.chainage_m[1])],
        arc_m: [x.arc_m[0].min(y.arc_m[0]), x.arc_m[1].max(y.arc_m[1])],
    })
}

fn mean_finite(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.filter(|x| x.is_finite()).fold((0.0, 0usize), |a, x| (a.0 + x, a.1 + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

fn union(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        parent[ra.max(rb)] = ra.min(rb);
    }
}

fn find(parent: &mut [usize], mut a: usize) -> usize {
    while parent[a] != a {
        parent[a] = parent[parent[a]];
        a = parent[a];
    }
    a
}

/// The nearest vertex of `c` to vertex `v` (by index) with a finite width, within `reach` vertices.
fn width_near(c: &EpochCrack, v: usize, reach: usize) -> f64 {
    (0..=reach)
        .flat_map(|d| [v.checked_sub(d), Some(v + d)])
        .flatten()
        .filter_map(|i| c.widths_mm.get(i).copied())
        .find(|w| w.is_finite())
        .unwrap_or(f64::NAN)
}

/// Match the cracks of A and B (both in A's ortho frame; see the module doc).
pub fn match_cracks(a: &[EpochCrack], b: &[EpochCrack], p: &CrackMatchParams) -> CrackMatching {
    let tol = p.tolerance_px;
    let on_a: Vec<Vec<Option<(usize, usize)>>> = b.iter().map(|c| on_others(c, a, tol)).collect();
    let on_b: Vec<Vec<Option<(usize, usize)>>> = a.iter().map(|c| on_others(c, b, tol)).collect();
    // groups: a and b cracks sharing at least min_overlap_m (nodes: a's then b's)
    let n = a.len() + b.len();
    let mut parent: Vec<usize> = (0..n).collect();
    let shared = |c: &EpochCrack, on: &[Option<(usize, usize)>]| -> std::collections::BTreeMap<usize, f64> {
        let mut m = std::collections::BTreeMap::new();
        for i in 0..c.segment_m.len() {
            if let (Some(x), Some(y)) = (on[i], on[i + 1]) {
                if x.0 == y.0 {
                    *m.entry(x.0).or_insert(0.0) += c.segment_m[i];
                }
            }
        }
        m
    };
    for (j, c) in b.iter().enumerate() {
        for (i, len) in shared(c, &on_a[j]) {
            if len >= p.min_overlap_m {
                union(&mut parent, i, a.len() + j);
            }
        }
    }
    for (i, c) in a.iter().enumerate() {
        for (j, len) in shared(c, &on_b[i]) {
            if len >= p.min_overlap_m {
                union(&mut parent, i, a.len() + j);
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, (Vec<usize>, Vec<usize>)> = std::collections::BTreeMap::new();
    for k in 0..n {
        let r = find(&mut parent, k);
        let g = groups.entry(r).or_default();
        if k < a.len() {
            g.0.push(k);
        } else {
            g.1.push(k - a.len());
        }
    }
    let mut out = CrackMatching::default();
    for (ia, ib) in groups.into_values() {
        let len_a: f64 = ia.iter().map(|&i| a[i].length_m()).fold(0.0, |s, l| s + l);
        let len_b: f64 = ib.iter().map(|&j| b[j].length_m()).fold(0.0, |s, l| s + l);
        let all: Vec<&EpochCrack> = ia.iter().map(|&i| &a[i]).chain(ib.iter().map(|&j| &b[j])).collect();
        let pixel_box =
            all.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |x, c| {
                let y = bbox(c, 0.0);
                [x[0].min(y[0]), x[1].min(y[1]), x[2].max(y[2]), x[3].max(y[3])]
            });
        let centre_m = {
            let pts: Vec<[f64; 2]> = all.iter().flat_map(|c| c.chainage_arc_m.iter().copied()).collect();
            let k = pts.len().max(1) as f64;
            [pts.iter().map(|q| q[0]).sum::<f64>() / k, pts.iter().map(|q| q[1]).sum::<f64>() / k]
        };
        let block = all[0].block;
        let covered = |cs: &[&EpochCrack]| -> bool {
            let (c, t) = cs
                .iter()
                .fold((0usize, 0usize), |s, c| (s.0 + c.covered.iter().filter(|x| **x).count(), s.1 + c.covered.len()));
            2 * c > t
        };
        let single = |c: &[&EpochCrack]| -> f64 { mean_finite(c.iter().flat_map(|x| x.widths_mm.iter().copied())) };
        let mut change = CrackChange {
            change: 0,
            block,
            status: CrackStatus::Unchanged,
            cracks_a: ia.iter().map(|&i| a[i].id).collect(),
            cracks_b: ib.iter().map(|&j| b[j].id).collect(),
            length_a_m: len_a,
            length_b_m: len_b,
            length_change_m: len_b - len_a,
            new_part: None,
            gone_part: None,
            width_a_mm: f64::NAN,
            width_b_mm: f64::NAN,
            width_change_mm: f64::NAN,
            width_change_sd_mm: f64::NAN,
            width_pairs: 0,
            width_change_uncertainty_mm: f64::NAN,
            centre_m,
            pixel_box,
        };
        if ia.is_empty() || ib.is_empty() {
            let (cs, status, len): (Vec<&EpochCrack>, _, _) = if ia.is_empty() {
                (ib.iter().map(|&j| &b[j]).collect(), CrackStatus::New, len_b)
            } else {
                (ia.iter().map(|&i| &a[i]).collect(), CrackStatus::Gone, len_a)
            };
            if len < p.min_length_m {
                out.short_unmatched += 1;
                continue;
            }
            if !covered(&cs) {
                out.not_covered += 1;
                continue;
            }
            change.status = status;
            let part = merge(cs.iter().filter_map(|c| part_off(c, &vec![None; c.pixels.len()])));
            if status == CrackStatus::New {
                change.new_part = part;
                change.width_b_mm = single(&cs);
            } else {
                change.gone_part = part;
                change.width_a_mm = single(&cs);
            }
            out.changes.push(change);
            continue;
        }
        // the parts off the other epoch's cracks (of this group)
        let in_group = |on: &[Option<(usize, usize)>], others: &[usize]| -> Vec<Option<(usize, usize)>> {
            on.iter().map(|x| x.filter(|y| others.contains(&y.0))).collect()
        };
        change.new_part = merge(ib.iter().filter_map(|&j| part_off(&b[j], &in_group(&on_a[j], &ia))));
        change.gone_part = merge(ia.iter().filter_map(|&i| {
            // only where B's ortho covers it
            let on: Vec<Option<(usize, usize)>> = in_group(&on_b[i], &ib)
                .into_iter()
                .zip(&a[i].covered)
                .map(|(x, cov)| if *cov { x } else { Some((usize::MAX, 0)) })
                .collect();
            part_off(&a[i], &on)
        }));
        // widths on the common part: B's vertex against A's nearest
        let mut d = Vec::new();
        let (mut wa, mut wb) = (Vec::new(), Vec::new());
        for &j in &ib {
            for (v, on) in in_group(&on_a[j], &ia).iter().enumerate() {
                let (Some((i, va)), w_b) = (*on, b[j].widths_mm[v]) else { continue };
                let w_a = width_near(&a[i], va, 2);
                if w_b.is_finite() && w_a.is_finite() {
                    d.push(w_b - w_a);
                    wa.push(w_a);
                    wb.push(w_b);
                }
            }
        }
        change.width_pairs = d.len();
        if !d.is_empty() {
            let m = d.iter().sum::<f64>() / d.len() as f64;
            let sd = if d.len() > 1 {
                (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (d.len() - 1) as f64).sqrt()
            } else {
                f64::NAN
            };
            change.width_change_mm = m;
            change.width_change_sd_mm = sd;
            change.width_a_mm = mean_finite(wa.into_iter());
            change.width_b_mm = mean_finite(wb.into_iter());
        }
        out.changes.push(change);
    }
    out.changes.sort_by(|x, y| x.block.cmp(&y.block).then(x.centre_m[0].total_cmp(&y.centre_m[0])));
    for (k, c) in out.changes.iter_mut().enumerate() {
        c.change = k;
    }
    classify(&mut out.changes, p);
    out
}

/// The status of each matched change: grown when its new part is at least
/// `min_growth_m`; widened when its mean width change is at least
/// `min_widening_mm` and beyond `width_sigmas` of its uncertainty: the
/// pairs' standard error (one pair in `width_correlation`) and, in
/// quadrature, the scatter of the other matched cracks' width changes
/// (1.4826 MAD, at least `min_width_scatter_mm`; the floor alone with
/// fewer than 4 others): a detector's width of a crack of a few pixels
/// differs between two images of it by more than its pairs' spread says.
/// New and gone changes keep theirs. Call again over changes of several
/// calls (blocks) to take the scatter over all of them.
pub fn classify(changes: &mut [CrackChange], p: &CrackMatchParams) {
    let matched = |c: &CrackChange| !c.cracks_a.is_empty() && !c.cracks_b.is_empty();
    let d: Vec<(usize, f64)> = changes
        .iter()
        .enumerate()
        .filter(|(_, c)| matched(c) && c.width_change_mm.is_finite())
        .map(|(i, c)| (i, c.width_change_mm))
        .collect();
    for i in 0..changes.len() {
        if !matched(&changes[i]) {
            continue;
        }
        let others: Vec<f64> = d.iter().filter(|x| x.0 != i).map(|x| x.1).collect();
        let scatter =
            if others.len() >= 4 { mad_sigma(&others).unwrap_or(0.0) } else { 0.0 }.max(p.min_width_scatter_mm);
        let c = &mut changes[i];
        let n_eff = (c.width_pairs as f64 / p.width_correlation.max(1.0)).max(1.0);
        let se = if c.width_change_sd_mm.is_finite() { c.width_change_sd_mm / n_eff.sqrt() } else { f64::INFINITY };
        c.width_change_uncertainty_mm = se.hypot(scatter);
        let grown = c.new_part.as_ref().is_some_and(|x| x.length_m >= p.min_growth_m);
        let widened = c.width_change_mm >= p.min_widening_mm
            && c.width_change_mm > p.width_sigmas * c.width_change_uncertainty_mm;
        c.status = match (grown, widened) {
            (true, true) => CrackStatus::GrownWidened,
            (true, false) => CrackStatus::Grown,
            (false, true) => CrackStatus::Widened,
            (false, false) => CrackStatus::Unchanged,
        };
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// A crack along `f(t)` for t in 0..=n (px), 1 mm/px, width `w(t)`.
    fn crack(id: usize, n: usize, f: &dyn Fn(f64) -> [f64; 2], w: &dyn Fn(f64) -> f64) -> EpochCrack {
        let pixels: Vec<[f64; 2]> = (0..=n).map(|t| f(t as f64)).collect();
        let segment_m = pixels.windows(2).map(|s| 1e-3 * (s[1][0] - s[0][0]).hypot(s[1][1] - s[0][1])).collect();
        EpochCrack {
            id,
            block: 0,
            widths_mm: (0..=n).map(|t| w(t as f64)).collect(),
            chainage_arc_m: pixels.iter().map(|p| [p[1] * 1e-3, p[0] * 1e-3]).collect(),
            covered: vec![true; n + 1],
            pixels,
            segment_m,
        }
    }

    fn wavy(r0: f64, c0: f64) -> impl Fn(f64) -> [f64; 2] {
        move |t| [r0 + 0.3 * t + 4.0 * (t / 40.0).sin(), c0 + t]
    }

    #[test]
    fn a_grown_widened_crack_its_new_part_and_a_new_and_a_gone_crack() {
        // A: a crack of 300 px, B: the same 0.5 px off (registration), 80 px
        // longer, 0.4 mm wider with noise; a new one in B, a gone one in A
        let f = wavy(100.0, 100.0);
        let noise = |t: f64| 0.1 * (t * 1.7).sin();
        let a = vec![
            crack(0, 300, &f, &|t| 2.0 + noise(t)),
            crack(1, 200, &|t| [600.0 + t, 50.0 + 0.5 * t], &|_| 1.0),
            // a fragment under min_length: only counted
            crack(2, 40, &|t| [900.0, 900.0 + t], &|_| 0.5),
        ];
        let b = vec![
            crack(5, 380, &|t| [f(t)[0] + 0.5, f(t)[1] - 0.3], &|t| 2.4 + noise(t + 3.0)),
            crack(6, 250, &|t| [300.0 + 0.2 * t, 700.0 + t], &|_| 1.5),
        ];
        let m = match_cracks(&a, &b, &CrackMatchParams::default());
        assert_eq!(m.changes.len(), 3, "{m:#?}");
        assert_eq!(m.short_unmatched, 1);
        let g = m.changes.iter().find(|c| c.cracks_a == [0]).unwrap();
        assert_eq!(g.status, CrackStatus::GrownWidened);
        assert_eq!(g.cracks_b, [5]);
        // the truth: the 80 px beyond the old end (by the same polyline)
        let true_new: f64 = (300..380).map(|t| 1e-3 * (f(t as f64 + 1.0)[0] - f(t as f64)[0]).hypot(1.0)).sum();
        let part = g.new_part.as_ref().unwrap();
        // the vertex past the old end by at most 1 px is on it, the next segment counts half: up to 1.5 px short
        assert!(part.length_m < true_new && true_new - part.length_m < 0.002, "{} vs {true_new}", part.length_m);
        assert!((g.length_change_m - true_new).abs() < 1e-9, "{}", g.length_change_m);
        assert!((part.chainage_m[0] - 0.4).abs() < 0.003 && (part.chainage_m[1] - 0.48).abs() < 0.002, "{part:?}");
        assert!((g.width_change_mm - 0.4).abs() < 0.05 && g.width_change_sd_mm < 0.2, "{g:?}");
        assert!(g.gone_part.is_none(), "{g:?}");
        let new = m.changes.iter().find(|c| c.status == CrackStatus::New).unwrap();
        assert_eq!(new.cracks_b, [6]);
        assert!((new.new_part.as_ref().unwrap().length_m - b[1].length_m()).abs() < 1e-9);
        let gone = m.changes.iter().find(|c| c.status == CrackStatus::Gone).unwrap();
        assert_eq!(gone.cracks_a, [1]);
        // sorted by chainage
        assert!(m.changes.windows(2).all(|w| w[0].centre_m[0] <= w[1].centre_m[0]));
    }

    #[test]
    fn a_width_change_within_the_cracks_scatter_is_not_a_widening() {
        // nine cracks, each measured with its own width bias in B (+-0.25
        // mm), and one widened by 0.8 mm: only that one is widened
        let bias = [0.2, -0.25, 0.1, -0.1, 0.25, 0.0, -0.15, 0.05, 0.15];
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for (k, w) in bias.iter().chain([0.8].iter()).enumerate() {
            let f = wavy(100.0 + 50.0 * k as f64, 100.0);
            a.push(crack(k, 300, &f, &|t| 2.0 + 0.2 * (t * 1.3).sin()));
            b.push(crack(k, 300, &f, &|t| 2.0 + w + 0.2 * (t * 0.7).sin()));
        }
        let m = match_cracks(&a, &b, &CrackMatchParams::default());
        assert_eq!(m.changes.len(), 10);
        for c in &m.changes {
            let want = if c.cracks_a == [9] { CrackStatus::Widened } else { CrackStatus::Unchanged };
            assert_eq!(c.status, want, "{c:?}");
        }
    }

    #[test]
    fn a_crack_seen_in_two_pieces_is_one_unchanged_crack() {
        let f = wavy(100.0, 100.0);
        let a = vec![crack(0, 400, &f, &|_| 2.0)];
        // B: two pieces with a gap of 10 px, 1 px off
        let b = vec![
            crack(0, 195, &|t| [f(t)[0] + 1.0, f(t)[1]], &|_| 2.02),
            crack(1, 195, &|t| [f(t + 205.0)[0] + 1.0, f(t + 205.0)[1]], &|_| 1.98),
        ];
        let m = match_cracks(&a, &b, &CrackMatchParams::default());
        assert_eq!(m.changes.len(), 1, "{m:#?}");
        let c = &m.changes[0];
        assert_eq!((c.status, c.cracks_b.clone()), (CrackStatus::Unchanged, vec![0, 1]));
        assert!(c.new_part.is_none());
        // the gap is A's part off B's
        assert!(c.gone_part.as_ref().is_some_and(|g| g.length_m < 0.012), "{c:?}");
        assert!(c.width_change_mm.abs() < 0.05);
    }

    #[test]
    fn a_crack_outside_the_other_epochs_ortho_is_not_gone() {
        let mut a = vec![crack(0, 300, &wavy(10.0, 10.0), &|_| 2.0)];
        a[0].covered = vec![false; 301];
        let m = match_cracks(&a, &[], &CrackMatchParams::default());
        assert!(m.changes.is_empty() && m.not_covered == 1, "{m:?}");
    }

    #[test]
    fn a_parallel_crack_beyond_the_tolerance_is_another_crack() {
        let f = wavy(100.0, 100.0);
        let a = vec![crack(0, 300, &f, &|_| 2.0)];
        let b = vec![crack(0, 300, &|t| [f(t)[0] + 10.0, f(t)[1]], &|_| 2.0)];
        let m = match_cracks(&a, &b, &CrackMatchParams::default());
        let mut s: Vec<CrackStatus> = m.changes.iter().map(|c| c.status).collect();
        s.sort_by_key(|x| x.name());
        assert_eq!(s, [CrackStatus::Gone, CrackStatus::New]);
    }

    #[test]
    fn an_epochs_crack_is_put_in_a_with_the_vertices_on_both_linings() {
        // own lining: 1 mm/px, row -> z, col -> x; rows < 0 are off it (a foot)
        let own = |q: [f64; 2]| (q[0] >= 0.0).then_some([q[1] * 1e-3, 0.0, q[0] * 1e-3]);
        // into A: one row down, two columns right; beyond column 100 outside A's ortho
        let to_a = |q: [f64; 2]| (q[1] <= 100.0).then_some([q[0] + 1.0, q[1] + 2.0]);
        let arc_chainage = |q: [f64; 2]| (q[0] * 1e-3, q[1] * 1e-3);
        let covered = |q: [f64; 2]| q[1] < 5.0;
        let pixels = [[0.0, 0.0], [0.0, 3.0], [-1.0, 3.0], [4.0, 3.0], [4.0, 200.0]];
        let widths = [1.0, 2.0, 3.0, 4.0, 5.0];
        let e = EpochCrack::in_a(7, 2, &pixels, &widths, &own, &to_a, &arc_chainage, &covered).unwrap();
        assert_eq!((e.id, e.block), (7, 2));
        assert_eq!(e.pixels, vec![[1.0, 2.0], [1.0, 5.0], [5.0, 5.0]]);
        assert_eq!(e.widths_mm, vec![1.0, 2.0, 4.0]);
        let want = [[0.002, 0.001], [0.005, 0.001], [0.005, 0.005]];
        assert_eq!(e.chainage_arc_m.len(), 3);
        for (got, want) in e.chainage_arc_m.iter().zip(want) {
            assert!((got[0] - want[0]).abs() < 1e-15 && (got[1] - want[1]).abs() < 1e-15, "{:?}", e.chainage_arc_m);
        }
        assert_eq!(e.covered, vec![true, false, false]);
        // the segments join the kept world points: 3 mm along x, then 4 mm up (the vertex off the lining skipped)
        assert_eq!(e.segment_m.len(), 2);
        assert!((e.segment_m[0] - 0.003).abs() < 1e-15 && (e.segment_m[1] - 0.004).abs() < 1e-15, "{:?}", e.segment_m);
        assert!((e.length_m() - 0.007).abs() < 1e-15);
        // one vertex left: no crack
        assert!(EpochCrack::in_a(0, 0, &pixels[2..], &widths[2..], &own, &to_a, &arc_chainage, &covered).is_none());
    }
}
