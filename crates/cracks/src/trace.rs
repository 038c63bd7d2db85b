//! From the ridge response to centreline polylines: non-maximum suppression
//! across the ridge, hysteresis, thinning, 8-connected tracing split at
//! junctions, spur pruning.

use crate::filter::Ridge;

/// Bilinear sample at a fractional (row, col), clamped to the image.
pub(crate) fn bilinear(v: &[f32], w: usize, h: usize, r: f64, c: f64) -> f64 {
    let r = r.clamp(0.0, (h - 1) as f64);
    let c = c.clamp(0.0, (w - 1) as f64);
    let (r0, c0) = (r.floor() as usize, c.floor() as usize);
    let (r1, c1) = ((r0 + 1).min(h - 1), (c0 + 1).min(w - 1));
    let (fr, fc) = (r - r0 as f64, c - c0 as f64);
    let a = v[r0 * w + c0] as f64 * (1.0 - fc) + v[r0 * w + c1] as f64 * fc;
    let b = v[r1 * w + c0] as f64 * (1.0 - fc) + v[r1 * w + c1] as f64 * fc;
    a * (1.0 - fr) + b * fr
}

/// Centreline pixels: local maxima of the response across the ridge, above
/// `low`, connected (8-neighbours) to one above `high`; thinned to one
/// pixel. Also the sub-pixel offset along the normal of each.
pub fn centreline(rd: &Ridge, low: f64, high: f64) -> (Vec<bool>, Vec<f32>) {
    let (w, h) = (rd.width, rd.height);
    let mut cand = vec![false; w * h];
    let mut offset = vec![0f32; w * h];
    for r in 0..h {
        for c in 0..w {
            let i = r * w + c;
            let v = rd.response[i] as f64;
            if v <= low {
                continue;
            }
            let n = rd.normal[i];
            let (nr, nc) = (n[0] as f64, n[1] as f64);
            let p = bilinear(&rd.response, w, h, r as f64 + nr, c as f64 + nc);
            let m = bilinear(&rd.response, w, h, r as f64 - nr, c as f64 - nc);
            if v >= p && v > m {
                cand[i] = true;
                let den = m - 2.0 * v + p;
                if den < 0.0 {
                    offset[i] = (0.5 * (m - p) / den).clamp(-0.5, 0.5) as f32;
                }
            }
        }
    }
    // hysteresis
    let mut keep = vec![false; w * h];
    let mut stack: Vec<usize> = (0..w * h).filter(|&i| cand[i] && rd.response[i] as f64 > high).collect();
    for &i in &stack {
        keep[i] = true;
    }
    while let Some(i) = stack.pop() {
        for j in neighbours(i, w, h) {
            if cand[j] && !keep[j] {
                keep[j] = true;
                stack.push(j);
            }
        }
    }
    thin(&mut keep, w, h);
    (keep, offset)
}

fn neighbours(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (r, c) = ((i / w) as isize, (i % w) as isize);
    const D: [(isize, isize); 8] = [(-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1)];
    D.into_iter().filter_map(move |(dr, dc)| {
        let (rr, cc) = (r + dr, c + dc);
        (rr >= 0 && cc >= 0 && rr < h as isize && cc < w as isize).then_some(rr as usize * w + cc as usize)
    })
}

/// Zhang-Suen thinning, in place.
fn thin(m: &mut [bool], w: usize, h: usize) {
    if w < 3 || h < 3 {
        return;
    }
    loop {
        let mut changed = false;
        for pass in 0..2 {
            let mut del = Vec::new();
            for r in 1..h - 1 {
                for c in 1..w - 1 {
                    let i = r * w + c;
                    if !m[i] {
                        continue;
                    }
                    // P2..P9 clockwise from north
                    let p = [
                        m[i - w],
                        m[i - w + 1],
                        m[i + 1],
                        m[i + w + 1],
                        m[i + w],
                        m[i + w - 1],
                        m[i - 1],
                        m[i - w - 1],
                    ];
                    let b = p.iter().filter(|v| **v).count();
                    if !(2..=6).contains(&b) {
                        continue;
                    }
                    let a = (0..8).filter(|&k| !p[k] && p[(k + 1) % 8]).count();
                    if a != 1 {
                        continue;
                    }
                    let ok = if pass == 0 {
                        !(p[0] && p[2] && p[4]) && !(p[2] && p[4] && p[6])
                    } else {
                        !(p[0] && p[2] && p[6]) && !(p[0] && p[4] && p[6])
                    };
                    if ok {
                        del.push(i);
                    }
                }
            }
            changed |= !del.is_empty();
            for i in del {
                m[i] = false;
            }
        }
        if !changed {
            break;
        }
    }
    // one pass removing staircase corners: a pixel with two set 4-neighbours
    // at a right angle (N and E, ...) whose set neighbours stay one
    // 8-connected group without it is redundant and would make a false
    // junction
    const POS: [(i32, i32); 8] = [(-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1)];
    for r in 1..h - 1 {
        for c in 1..w - 1 {
            let i = r * w + c;
            if !m[i] {
                continue;
            }
            let p = [m[i - w], m[i - w + 1], m[i + 1], m[i + w + 1], m[i + w], m[i + w - 1], m[i - 1], m[i - w - 1]];
            let corner = (p[0] && p[2]) || (p[2] && p[4]) || (p[4] && p[6]) || (p[6] && p[0]);
            if !corner {
                continue;
            }
            // connected components of the set neighbours
            let mut label = [usize::MAX; 8];
            let mut groups = 0;
            for k in 0..8 {
                if !p[k] || label[k] != usize::MAX {
                    continue;
                }
                groups += 1;
                let mut stack = vec![k];
                label[k] = groups;
                while let Some(a) = stack.pop() {
                    for b in 0..8 {
                        let near = (POS[a].0 - POS[b].0).abs() <= 1 && (POS[a].1 - POS[b].1).abs() <= 1;
                        if p[b] && label[b] == usize::MAX && near {
                            label[b] = groups;
                            stack.push(b);
                        }
                    }
                }
            }
            if groups == 1 {
                m[i] = false;
            }
        }
    }
}

/// Trace the skeleton into pixel chains between nodes (ends and junctions;
/// a chain's end pixels are its nodes). Closed loops without a node are
/// chains whose first pixel is repeated at the end.
pub fn chains(m: &[bool], w: usize, h: usize) -> Vec<Vec<usize>> {
    let deg = |i: usize| neighbours(i, w, h).filter(|&j| m[j]).count();
    let is_node: Vec<bool> = (0..w * h).map(|i| m[i] && deg(i) != 2).collect();
    let mut visited = vec![false; w * h];
    let mut out = Vec::new();
    for s in 0..w * h {
        if !is_node[s] {
            continue;
        }
        for first in neighbours(s, w, h).filter(|&j| m[j]).collect::<Vec<_>>() {
            if is_node[first] {
                // two adjacent nodes (inside a junction): no chain of their own
                continue;
            }
            if visited[first] {
                continue;
            }
            let mut chain = vec![s, first];
            visited[first] = true;
            let mut cur = first;
            loop {
                let prev = chain[chain.len() - 2];
                let next = neighbours(cur, w, h).find(|&j| m[j] && j != prev && (is_node[j] || !visited[j]));
                match next {
                    Some(j) => {
                        chain.push(j);
                        if is_node[j] {
                            break;
                        }
                        visited[j] = true;
                        cur = j;
                    }
                    None => break,
                }
            }
            out.push(chain);
        }
    }
    // loops
    for s in 0..w * h {
        if m[s] && !is_node[s] && !visited[s] {
            let mut chain = vec![s];
            visited[s] = true;
            let mut cur = s;
            while let Some(j) = neighbours(cur, w, h).find(|&j| m[j] && !visited[j]) {
                chain.push(j);
                visited[j] = true;
                cur = j;
            }
            chain.push(s);
            out.push(chain);
        }
    }
    out
}

/// Drop spurs: chains with one free end (a pixel of one neighbour) and the
/// other at a junction, shorter than `spur` pixels; and isolated chains
/// shorter than `min_len`.
pub fn prune(chains: Vec<Vec<usize>>, m: &[bool], w: usize, h: usize, spur: usize, min_len: usize) -> Vec<Vec<usize>> {
    let deg = |i: usize| neighbours(i, w, h).filter(|&j| m[j]).count();
    chains
        .into_iter()
        .filter(|ch| {
            let (a, b) = (deg(ch[0]), deg(ch[ch.len() - 1]));
            let free = (a <= 1) as u8 + (b <= 1) as u8;
            match free {
                2 => ch.len() >= min_len,
                1 => ch.len() >= spur,
                _ => true,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A "Y": three arms meeting at a junction give three chains whose
    /// pixels cover the skeleton; a closed square ring gives one loop.
    #[test]
    fn y_and_loop_traced() {
        let (w, h) = (60usize, 60usize);
        let mut m = vec![false; w * h];
        for r in 5..30 {
            m[r * w + 20] = true;
        }
        for k in 1..15 {
            m[(30 + k) * w + 20 - k] = true;
            m[(30 + k) * w + 20 + k] = true;
        }
        m[30 * w + 20] = true;
        for k in 0..10 {
            m[50 * w + 40 + k] = true;
            m[59 * w + 40 + k] = true;
            m[(50 + k) * w + 40] = true;
            m[(50 + k) * w + 49] = true;
        }
        thin(&mut m, w, h);
        let ch = chains(&m, w, h);
        let covered: std::collections::HashSet<usize> = ch.iter().flatten().cloned().collect();
        let total = m.iter().filter(|v| **v).count();
        assert_eq!(covered.len(), total);
        let long: Vec<_> = ch.iter().filter(|c| c.len() >= 10).collect();
        assert_eq!(long.len(), 4, "three arms and a loop: {:?}", ch.iter().map(|c| c.len()).collect::<Vec<_>>());
    }
}
