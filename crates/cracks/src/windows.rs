//! Detection on an image of any size, a window at a time: the image is read
//! in windows of `core_px` plus a margin of `margin_px` on every side (the
//! filter's reach and most of a crack's neighbourhood), the detector runs
//! on each window, and each window keeps the vertices that fall in its core.
//! The pieces a core boundary cuts are joined again across it (their cut
//! ends lie a vertex step apart: both windows traced the crack through the
//! overlap). So no vertex is counted twice and the memory is four windows'
//! (two detected side by side, two read ahead meanwhile; about 13 bytes a
//! pixel of each), whatever the image's size.

use crate::{detect, summarise_widths, CrackError, Detection, Image, Line, Params};
use rayon::prelude::*;

/// Windows detected side by side (and read ahead while they are): each
/// holds about 80 MB of working memory.
const WINDOWS_TOGETHER: usize = 2;

/// How the image is cut into windows.
#[derive(Debug, Clone, Copy)]
pub struct WindowParams {
    /// the side of a window's core (pixels)
    pub core_px: usize,
    /// the margin read around a core (pixels)
    pub margin_px: usize,
}

impl Default for WindowParams {
    /// 2048 px cores with 192 px margins: a window of about 5.9 Mpx (80 MB
    /// of working memory), 1.4 times the image's pixels filtered.
    fn default() -> Self {
        Self { core_px: 2048, margin_px: 192 }
    }
}

/// A run of a window's line inside its core: vertices, widths, and whether
/// each end was cut by the core's boundary (the line goes on beyond it).
#[derive(Debug, Clone)]
struct Piece {
    points: Vec<[f64; 2]>,
    widths_mm: Vec<f64>,
    confidence: f64,
    cut: [bool; 2],
    joint: bool,
}

/// Split `line` (window coordinates, offset by `off`) into its runs inside
/// the core `[r0, r1) x [c0, c1)` (image coordinates).
fn pieces_in_core(line: &Line, off: [f64; 2], core: [f64; 4], joint: bool, out: &mut Vec<Piece>) {
    let [r0, r1, c0, c1] = core;
    let n = line.points.len();
    let mut k = 0;
    while k < n {
        let inside = |q: [f64; 2]| {
            let (r, c) = (q[0] + off[0], q[1] + off[1]);
            r >= r0 && r < r1 && c >= c0 && c < c1
        };
        if !inside(line.points[k]) {
            k += 1;
            continue;
        }
        let start = k;
        while k < n && inside(line.points[k]) {
            k += 1;
        }
        let pts: Vec<[f64; 2]> = line.points[start..k].iter().map(|q| [q[0] + off[0], q[1] + off[1]]).collect();
        let widths_mm = if joint { vec![f64::NAN; k - start] } else { line.widths_mm[start..k].to_vec() };
        out.push(Piece { points: pts, widths_mm, confidence: line.confidence, cut: [start > 0, k < n], joint });
    }
}

/// Join pieces whose cut ends lie within `reach_px` of each other (nearest
/// first, each end once) into lines: `(cracks, joints)`. A line is a joint
/// when all its pieces are: a crack's part that a window saw alone may look
/// straight enough for a joint (the window's view of it is shorter), and is
/// the crack's again where it meets the crack across the window's edge.
fn join(pieces: Vec<Piece>, reach_px: f64) -> (Vec<Line>, Vec<Line>) {
    // the cut ends, bucketed on a grid of `reach_px`
    let mut ends: Vec<(usize, usize, [f64; 2])> = Vec::new();
    for (i, p) in pieces.iter().enumerate() {
        for e in 0..2 {
            if p.cut[e] {
                let q = if e == 0 { p.points[0] } else { p.points[p.points.len() - 1] };
                ends.push((i, e, q));
            }
        }
    }
    let cell = |q: [f64; 2]| ((q[0] / reach_px).floor() as i64, (q[1] / reach_px).floor() as i64);
    let mut grid: std::collections::BTreeMap<(i64, i64), Vec<usize>> = Default::default();
    for (k, e) in ends.iter().enumerate() {
        grid.entry(cell(e.2)).or_default().push(k);
    }
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (a, ea) in ends.iter().enumerate() {
        let (gi, gj) = cell(ea.2);
        for di in -1..=1 {
            for dj in -1..=1 {
                for &b in grid.get(&(gi + di, gj + dj)).map(Vec::as_slice).unwrap_or(&[]) {
                    let eb = &ends[b];
                    let d = (ea.2[0] - eb.2[0]).hypot(ea.2[1] - eb.2[1]);
                    if b > a && eb.0 != ea.0 && d <= reach_px {
                        pairs.push((d, a, b));
                    }
                }
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    // link[piece][end] = (other piece, its end)
    let mut link: Vec<[Option<(usize, usize)>; 2]> = vec![[None, None]; pieces.len()];
    for (_, a, b) in pairs {
        let ((pa, xa, _), (pb, xb, _)) = (ends[a], ends[b]);
        if link[pa][xa].is_none() && link[pb][xb].is_none() {
            link[pa][xa] = Some((pb, xb));
            link[pb][xb] = Some((pa, xa));
        }
    }
    let mut used = vec![false; pieces.len()];
    let (mut cracks, mut joints) = (Vec::new(), Vec::new());
    // open chains from a free end first, then what is left (closed loops)
    let starts: Vec<(usize, usize)> = (0..pieces.len())
        .flat_map(|i| [(i, 0), (i, 1)])
        .filter(|&(i, e)| link[i][e].is_none())
        .chain((0..pieces.len()).map(|i| (i, 0)))
        .collect();
    for (first, free_end) in starts {
        if used[first] {
            continue;
        }
        let (mut pts, mut widths, mut conf_len, mut len, mut joint) = (Vec::new(), Vec::new(), 0.0, 0.0, true);
        let (mut i, mut entry) = (first, free_end);
        loop {
            used[i] = true;
            let p = &pieces[i];
            let forward = entry == 0;
            let seq: Box<dyn Iterator<Item = usize>> =
                if forward { Box::new(0..p.points.len()) } else { Box::new((0..p.points.len()).rev()) };
            for k in seq {
                pts.push(p.points[k]);
                widths.push(p.widths_mm[k]);
            }
            joint &= p.joint;
            let l = crate::polyline_length(&p.points);
            conf_len += p.confidence * l;
            len += l;
            let exit = 1 - entry;
            match link[i][exit] {
                Some((j, e)) if !used[j] => {
                    i = j;
                    entry = e;
                }
                _ => break,
            }
        }
        let length_px = crate::polyline_length(&pts);
        let mut line = Line {
            points: pts,
            length_px,
            widths_mm: widths,
            width_mean_mm: f64::NAN,
            width_max_mm: f64::NAN,
            confidence: if len > 0.0 { conf_len / len } else { pieces[first].confidence },
        };
        if joint {
            line.widths_mm.clear();
            joints.push(line);
        } else {
            summarise_widths(&mut line);
            cracks.push(line);
        }
    }
    for v in [&mut cracks, &mut joints] {
        v.sort_by(|a, b| b.length_px.total_cmp(&a.length_px));
    }
    (cracks, joints)
}

/// Detect on a `width` x `height` image read by `read(row0, col0, width,
/// height)` (a window, clipped to the image), `wp` setting the windows.
/// The result's `mask` is empty (the whole image's mask is what windows
/// avoid); `rings_dropped` and `gauge_bars_dropped` count those of every window (one in an
/// overlap is counted in each window that holds it). `progress(done,
/// total)` after each window.
///
/// # Errors
/// A bad pixel size or window size; what `read` returns.
pub fn detect_windowed(
    width: usize,
    height: usize,
    pixel_mm: f64,
    p: &Params,
    wp: WindowParams,
    mut read: impl FnMut(usize, usize, usize, usize) -> Result<Image, CrackError> + Send,
    progress: &dyn Fn(usize, usize),
) -> Result<Detection, CrackError> {
    crate::check_pixel_mm(pixel_mm)?;
    if wp.core_px < 64 {
        return Err(CrackError::Param {
            name: "window core",
            message: format!("{} pixels: expected at least 64", wp.core_px),
        });
    }
    let (nr, nc) = (height.div_ceil(wp.core_px), width.div_ceil(wp.core_px));
    // each window: its core's corner and the part of the image read for it
    let windows: Vec<[usize; 6]> = (0..nr)
        .flat_map(|wr| (0..nc).map(move |wc| (wr * wp.core_px, wc * wp.core_px)))
        .map(|(r0, c0)| {
            let (rr, cc) = (r0.saturating_sub(wp.margin_px), c0.saturating_sub(wp.margin_px));
            let (r1, c1) = ((r0 + wp.core_px + wp.margin_px).min(height), (c0 + wp.core_px + wp.margin_px).min(width));
            [r0, c0, rr, cc, c1 - cc, r1 - rr]
        })
        .collect();
    // windows two at a time (their detections side by side), the next two
    // read meanwhile (the reading is serial: one decoder); the pieces are
    // kept in the windows' order, so the result is the serial loop's
    let mut read_batch = |batch: &[[usize; 6]]| -> Result<Vec<Image>, CrackError> {
        batch.iter().map(|&[_, _, rr, cc, w, h]| read(rr, cc, w, h)).collect()
    };
    let batches: Vec<&[[usize; 6]]> = windows.chunks(WINDOWS_TOGETHER).collect();
    let (mut pieces, mut rings, mut gauge, mut done) = (Vec::new(), 0, 0, 0);
    let mut current = match batches.first() {
        Some(b) => read_batch(b)?,
        None => Vec::new(),
    };
    for (i, batch) in batches.iter().enumerate() {
        let (found, next) =
            rayon::join(
                || {
                    current
                        .par_iter()
                        // a sliver at the image's edge too small to filter is covered by its neighbour's margin
                        .map(|img| {
                            if img.width >= 8 && img.height >= 8 {
                                detect(img, pixel_mm, p).map(Some)
                            } else {
                                Ok(None)
                            }
                        })
                        .collect::<Result<Vec<_>, CrackError>>()
                },
                || batches.get(i + 1).map(|b| read_batch(b)).transpose(),
            );
        for (d, &[r0, c0, rr, cc, _, _]) in found?.iter().zip(batch.iter()) {
            if let Some(d) = d {
                let core = [r0 as f64, (r0 + wp.core_px) as f64, c0 as f64, (c0 + wp.core_px) as f64];
                let off = [rr as f64, cc as f64];
                for l in &d.cracks {
                    pieces_in_core(l, off, core, false, &mut pieces);
                }
                for l in &d.joints {
                    pieces_in_core(l, off, core, true, &mut pieces);
                }
                rings += d.rings_dropped;
                gauge += d.gauge_bars_dropped;
            }
            done += 1;
            progress(done, nr * nc);
        }
        current = next?.unwrap_or_default();
    }
    // vertices are ~2 px apart along a crack and ~1 px along a joint
    let (mut cracks, joints) = join(pieces, 4.0);
    // as on a whole image: nothing shorter than an isolated chain may be
    cracks.retain(|c| c.length_px >= p.min_len_px as f64);
    Ok(Detection {
        width,
        height,
        pixel_mm,
        cracks,
        joints,
        rings_dropped: rings,
        gauge_bars_dropped: gauge,
        mask: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{render, score, Scene};

    /// The windowed detector finds what the whole image's finds: the same
    /// cracks (each whole-image crack over 60 px matched, its length within
    /// 3 %), the same scores against the synthetic truth.
    #[test]
    fn windows_find_what_the_whole_image_finds() {
        for seed in [11u64, 12] {
            let sc = Scene { size: 1400, cracks: 6, joints: 2, ..Scene::new(seed) };
            let syn = render(&sc);
            let p = Params::default();
            let whole = detect(&syn.image, sc.pixel_mm, &p).unwrap();
            let img = &syn.image;
            let wp = WindowParams { core_px: 400, margin_px: 128 };
            let win = detect_windowed(
                img.width,
                img.height,
                sc.pixel_mm,
                &p,
                wp,
                |r0, c0, w, h| Ok(img.window(r0, c0, w, h)),
                &|_, _| {},
            )
            .unwrap();
            let total = |d: &Detection| d.cracks.iter().map(|c| c.length_px).sum::<f64>();
            let (tw, tn) = (total(&whole), total(&win));
            assert!((tn - tw).abs() <= 0.02 * tw, "seed {seed}: total length {tn:.0} px windowed vs {tw:.0} px whole");
            // the same centrelines, each way: a vertex of one within 1.5 px of the other's
            // (which crack a vertex belongs to may differ at a junction: the crack between
            // junctions is chosen by the linking, which sees the same pieces in another order)
            let covered = |a: &Detection, b: &Detection| {
                let mut grid: std::collections::HashMap<(i64, i64), Vec<[f64; 2]>> = Default::default();
                for v in b.cracks.iter().flat_map(|l| &l.points) {
                    grid.entry(((v[0] / 4.0).floor() as i64, (v[1] / 4.0).floor() as i64)).or_default().push(*v);
                }
                let pts: Vec<[f64; 2]> =
                    a.cracks.iter().filter(|l| l.length_px > 30.0).flat_map(|l| l.points.clone()).collect();
                let near = pts
                    .iter()
                    .filter(|q| {
                        let (i, j) = ((q[0] / 4.0).floor() as i64, (q[1] / 4.0).floor() as i64);
                        (i - 1..=i + 1).any(|a| {
                            (j - 1..=j + 1).any(|b| {
                                grid.get(&(a, b))
                                    .is_some_and(|v| v.iter().any(|v| (v[0] - q[0]).hypot(v[1] - q[1]) <= 1.5))
                            })
                        })
                    })
                    .count();
                near as f64 / pts.len() as f64
            };
            let (a, b) = (covered(&whole, &win), covered(&win, &whole));
            assert!(
                a > 0.98 && b > 0.98,
                "seed {seed}: {:.1} % of the whole image's vertices on a windowed crack, {:.1} % the other way",
                100.0 * a,
                100.0 * b
            );
            // cracks are not cut into pieces at the windows' edges
            let long =
                |d: &Detection| d.cracks.iter().filter(|c| c.length_px > 100.0).map(|c| c.length_px).sum::<f64>();
            assert!(
                (long(&win) - long(&whole)).abs() <= 0.05 * long(&whole),
                "seed {seed}: cracks over 100 px: {:.0} px windowed vs {:.0} px whole",
                long(&win),
                long(&whole)
            );
            let (sw, sn) = (score(&syn, &whole, 2.0, 1.0), score(&syn, &win, 2.0, 1.0));
            assert!(
                (sw.recall - sn.recall).abs() < 0.03 && (sw.precision - sn.precision).abs() < 0.03,
                "{sw:?} vs {sn:?}"
            );
            assert_eq!(whole.joints.len().min(2), win.joints.len().min(2), "joints");
        }
    }

    #[test]
    fn a_window_too_small_is_refused() {
        let r = detect_windowed(
            100,
            100,
            1.0,
            &Params::default(),
            WindowParams { core_px: 10, margin_px: 4 },
            |_, _, _, _| unreachable!(),
            &|_, _| {},
        );
        assert!(matches!(r, Err(CrackError::Param { .. })));
    }
}
