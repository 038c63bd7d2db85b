//! Stitching a block's images: each part of the lining from the image that
//! sees it finest.
//!
//! Along the profile's arc coordinate every image covers an interval.
//! Between two neighbouring images the seam goes where their pixel
//! footprints are equal, so on each side the finer image contributes; an
//! image contributes only the rows whose arc lies in its own interval, so no
//! surface is duplicated. (All images of a block share the block's profile, and a
//! line-scan image covers its whole along-track range at every arc, so the
//! choice depends on the arc only.)

use crate::ImageMapping;
use serde::Serialize;

/// A seam between two images.
#[derive(Debug, Clone, Serialize)]
pub struct Seam {
    /// arc coordinate (m)
    pub arc_m: f64,
    /// the image below the seam (smaller arc)
    pub below: usize,
    /// the image above it
    pub above: usize,
    /// their footprints at the seam (m)
    pub footprint_below_m: f64,
    /// footprint of the image above (m)
    pub footprint_above_m: f64,
}

/// Who sees what along the arc.
#[derive(Debug, Clone, Serialize)]
pub struct Assignment {
    /// `(arc_lo, arc_hi, image)` in increasing arc
    pub intervals: Vec<(f64, f64, usize)>,
    /// seams between consecutive intervals of different images
    pub seams: Vec<Seam>,
}

/// One image's pixels along the arc: the arc coordinate (m, monotone in
/// the pixel) and the footprint (m) of each.
#[derive(Debug, Clone, Copy)]
pub struct PixelArcs<'a> {
    /// arc coordinate of every pixel (m)
    pub arc_m: &'a [f64],
    /// footprint of every pixel along the arc (m)
    pub footprint_m: &'a [f64],
}

impl<'a> From<&'a ImageMapping> for PixelArcs<'a> {
    fn from(m: &'a ImageMapping) -> Self {
        PixelArcs { arc_m: &m.arc_m, footprint_m: &m.footprint_m }
    }
}

/// An image's rows that see the lining, ready for lookups by arc: those
/// past an open lining's feet (NaN) are at the ends and left out.
struct Rows<'a> {
    /// the arcs of the rows that see the lining (monotone)
    arcs: &'a [f64],
    /// their footprints
    footprints: &'a [f64],
    /// the arc range
    range: (f64, f64),
    increasing: bool,
}

impl<'a> Rows<'a> {
    fn of(m: &PixelArcs<'a>) -> Self {
        let range = m.arc_m.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)));
        let (first, last) =
            match (m.arc_m.iter().position(|a| a.is_finite()), m.arc_m.iter().rposition(|a| a.is_finite())) {
                (Some(f), Some(l)) => (f, l + 1),
                _ => (0, 0),
            };
        let arcs = &m.arc_m[first..last];
        let increasing = arcs.last() >= arcs.first();
        Rows { arcs, footprints: &m.footprint_m[first..last], range, increasing }
    }

    /// The footprint of the row nearest arc `s` (rows are monotone in arc).
    fn footprint_at(&self, s: f64) -> Option<f64> {
        if self.arcs.is_empty() || s < self.range.0 || s > self.range.1 {
            return None;
        }
        let k = if self.increasing {
            self.arcs.partition_point(|&a| !(a >= s))
        } else {
            self.arcs.partition_point(|&a| !(a <= s))
        };
        Some(self.footprints[k.min(self.arcs.len() - 1)])
    }
}

/// Assign arc intervals to images: images in the order of their coverage
/// along the arc; between two neighbours one seam, where their footprints
/// cross within the overlap (the crossing nearest the overlap's middle; when
/// they do not cross, the finer image keeps the whole overlap), sampled
/// every `step_m`. One seam per
/// pair of neighbours, no slivers where two footprints run close.
pub fn assign(maps: &[&ImageMapping], step_m: f64) -> Assignment {
    let arcs: Vec<PixelArcs> = maps.iter().map(|m| PixelArcs::from(*m)).collect();
    assign_arcs(&arcs, step_m)
}

/// [`assign`] on the pixel arcs of each image (the images' indices are the
/// slice's): what the stitching along the chainage runs at every knot.
pub fn assign_arcs(maps: &[PixelArcs], step_m: f64) -> Assignment {
    // each image's arc range and lookup once (not per comparison and sample)
    let rows: Vec<Rows> = maps.iter().map(Rows::of).collect();
    let range = |m: usize| rows[m].range;
    let footprint_at = |m: usize, s: f64| rows[m].footprint_at(s);
    let mut order: Vec<usize> = (0..maps.len()).collect();
    order.sort_by(|&a, &b| {
        let (ra, rb) = (range(a), range(b));
        (ra.0 + ra.1).total_cmp(&(rb.0 + rb.1))
    });
    let mut cuts = Vec::new();
    for w in order.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (ra, rb) = (range(a), range(b));
        let (lo, hi) = (rb.0, ra.1);
        let cut = if lo >= hi {
            0.5 * (lo + hi)
        } else {
            let mid = 0.5 * (lo + hi);
            let n = ((hi - lo) / step_m).ceil().max(1.0) as usize;
            let diff = |s: f64| match (footprint_at(a, s), footprint_at(b, s)) {
                (Some(fa), Some(fb)) => Some(fa - fb),
                _ => None,
            };
            let mut best: Option<f64> = None;
            let mut prev: Option<(f64, f64)> = None;
            for q in 0..=n {
                let s = (lo + q as f64 * step_m).min(hi);
                let Some(d) = diff(s) else { continue };
                if let Some((ps, pd)) = prev {
                    if pd.signum() != d.signum() {
                        let x = ps + (s - ps) * pd / (pd - d);
                        if best.is_none_or(|b| (x - mid).abs() < (b - mid).abs()) {
                            best = Some(x);
                        }
                    }
                }
                prev = Some((s, d));
            }
            // no crossing: the finer image keeps the whole overlap
            best.unwrap_or(match prev {
                Some((_, d)) if d < 0.0 => hi,
                Some(_) => lo,
                None => mid,
            })
        };
        cuts.push(cut);
    }
    let mut intervals = Vec::new();
    for (q, &m) in order.iter().enumerate() {
        let r = range(m);
        let lo = if q == 0 { r.0 } else { cuts[q - 1].max(r.0) };
        let hi = if q + 1 == order.len() { r.1 } else { cuts[q].min(r.1) };
        if hi > lo {
            intervals.push((lo, hi, m));
        }
    }
    let seams = intervals
        .windows(2)
        .filter(|w| (w[0].1 - w[1].0).abs() < 1e-9)
        .map(|w| Seam {
            arc_m: w[0].1,
            below: w[0].2,
            above: w[1].2,
            footprint_below_m: footprint_at(w[0].2, w[0].1).unwrap_or(f64::NAN),
            footprint_above_m: footprint_at(w[1].2, w[0].1).unwrap_or(f64::NAN),
        })
        .collect();
    Assignment { intervals, seams }
}

impl Assignment {
    /// Keep only arcs within `[lo, hi]` (the lining above its floor):
    /// intervals clipped, empty ones and seams outside dropped.
    pub fn clip(&mut self, lo: f64, hi: f64) {
        self.intervals =
            self.intervals.iter().map(|&(a, b, m)| (a.max(lo), b.min(hi), m)).filter(|(a, b, _)| b > a).collect();
        self.seams.retain(|s| s.arc_m > lo && s.arc_m < hi);
    }
    /// Whether image `k` owns arc position `s`.
    pub fn owns(&self, k: usize, s: f64) -> bool {
        self.intervals.iter().any(|&(lo, hi, img)| img == k && s >= lo && s < hi)
            || self.intervals.last().is_some_and(|&(_, hi, img)| img == k && s == hi)
    }
    /// The image owning arc position `s`, if any.
    pub fn owner(&self, s: f64) -> Option<usize> {
        self.intervals.iter().find(|&&(lo, hi, _)| s >= lo && s <= hi).map(|x| x.2)
    }
}

/// The stitching of a lining whose sections change along the chainage (a
/// measured lining): an [`Assignment`] at each of a row of chainage
/// *knots*, each from the images' pixel arcs cast on the section there, so
/// that a seam follows the footprints as they change along the track.
/// Between two knots whose intervals belong to the same images in the same
/// order the interval ends (and so the seams) move linearly with the
/// chainage; otherwise (an image starts or ends between them) the nearer
/// knot holds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct AlongAssignment {
    /// `(chainage_m, assignment)` at increasing chainage; image indices are
    /// the block's
    pub knots: Vec<(f64, Assignment)>,
}

impl AlongAssignment {
    /// The assignment at chainage `c_m` (see the type's docs); `None`
    /// without knots.
    pub fn at(&self, c_m: f64) -> Option<Assignment> {
        let n = self.knots.len();
        let first = self.knots.first()?;
        if n == 1 || c_m <= first.0 {
            return Some(first.1.clone());
        }
        let k = self.knots.partition_point(|(c, _)| *c <= c_m);
        if k >= n {
            return self.knots.last().map(|x| x.1.clone());
        }
        let ((c0, a0), (c1, a1)) = (&self.knots[k - 1], &self.knots[k]);
        let t = (c_m - c0) / (c1 - c0);
        let same = a0.intervals.len() == a1.intervals.len()
            && a0.intervals.iter().zip(&a1.intervals).all(|(x, y)| x.2 == y.2)
            && a0.seams.len() == a1.seams.len();
        if !same {
            return Some(if t < 0.5 { a0.clone() } else { a1.clone() });
        }
        let mix = |x: f64, y: f64| x + t * (y - x);
        Some(Assignment {
            intervals: a0
                .intervals
                .iter()
                .zip(&a1.intervals)
                .map(|(x, y)| (mix(x.0, y.0), mix(x.1, y.1), x.2))
                .collect(),
            seams: a0
                .seams
                .iter()
                .zip(&a1.seams)
                .map(|(x, y)| Seam {
                    arc_m: mix(x.arc_m, y.arc_m),
                    below: x.below,
                    above: x.above,
                    footprint_below_m: mix(x.footprint_below_m, y.footprint_below_m),
                    footprint_above_m: mix(x.footprint_above_m, y.footprint_above_m),
                })
                .collect(),
        })
    }

    /// The images used at any knot (block indices, increasing).
    pub fn images(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.knots.iter().flat_map(|(_, a)| a.intervals.iter().map(|x| x.2)).collect();
        v.sort_unstable();
        v.dedup();
        v
    }
}

impl Assignment {
    /// The images that contribute at arc `s` and their weights: the owner,
    /// or across a seam the two images blended linearly over `feather_m`
    /// (weights summing to 1).
    pub fn weights(&self, s: f64, feather_m: f64) -> impl Iterator<Item = (usize, f64)> {
        let mut w: [(usize, f64); 2] = [(0, 0.0); 2];
        if let Some(seam) = self.seams.iter().find(|seam| (s - seam.arc_m).abs() < 0.5 * feather_m) {
            let wa = ((s - seam.arc_m) / feather_m + 0.5).clamp(0.0, 1.0);
            w = [(seam.below, 1.0 - wa), (seam.above, wa)];
        } else if let Some(o) = self.owner(s) {
            w[0] = (o, 1.0);
        }
        w.into_iter().filter(|x: &(usize, f64)| x.1 > 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::tests::sensor;
    use tunnelrecon_camera::Direction;

    #[test]
    fn neighbours_get_one_seam_and_every_arc_one_owner() {
        // left wall, crown from the left, crown from the right, right wall
        let ss = [
            sensor(-1.54, 0.98, 159.0, Direction::Ccw),
            sensor(-1.88, 0.6, 61.0, Direction::Ccw),
            sensor(2.11, 0.72, 123.0, Direction::Cw),
            sensor(1.76, 0.58, 32.0, Direction::Ccw),
        ];
        let maps: Vec<ImageMapping> = ss.iter().map(|s| ImageMapping::new(s).unwrap()).collect();
        let a = assign(&maps.iter().collect::<Vec<_>>(), 0.001);
        assert_eq!(a.intervals.len(), 4);
        assert_eq!(a.seams.len(), 3);
        for w in a.intervals.windows(2) {
            assert_eq!(w[0].1, w[1].0, "intervals abut");
        }
        // at every arc, exactly one image owns it
        let (lo, hi) = (a.intervals[0].0, a.intervals[3].1);
        let mut s = lo + 1e-4;
        while s < hi {
            let owners = (0..4).filter(|&k| a.owns(k, s)).count();
            assert_eq!(owners, 1, "arc {s}");
            s += 0.01;
        }
        // on both sides of every seam the owner is the finer of the two images
        for seam in &a.seams {
            for (s, owner, other) in
                [(seam.arc_m - 0.005, seam.below, seam.above), (seam.arc_m + 0.005, seam.above, seam.below)]
            {
                let fo = Rows::of(&(&maps[owner]).into()).footprint_at(s).unwrap();
                if let Some(fx) = Rows::of(&(&maps[other]).into()).footprint_at(s) {
                    assert!(fo <= fx * 1.01, "{seam:?}: at {s} the owner's footprint {fo} > {fx}");
                }
            }
        }
    }
}
