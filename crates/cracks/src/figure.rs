//! The figures of cracks on an orthophoto, as pixels (the caller reads
//! the ortho and writes the PNGs): a close-up's window and its stretched
//! image with the centrelines blended red, the preview with cracks and
//! joints drawn, two close-ups side by side.

use crate::{Image, Line};

/// The close-up's largest side (px).
pub const CLOSE_UP_PX: usize = 1024;
/// The most of the ortho a close-up reads on a side (px).
pub const CLOSE_UP_READ_PX: i64 = 6000;

/// The ortho window `(row0, col0, rows, cols)` of a close-up of `pts`
/// (`[row, col]`): their extent with a margin of 24 px, the short side at
/// least a third of the long one, at most [`CLOSE_UP_READ_PX`] a side.
/// `pts` must not be empty (a crack has points); for none the window is
/// meaningless.
pub fn close_up_window(pts: &[[f64; 2]]) -> (i64, i64, u32, u32) {
    const MARGIN: f64 = 24.0;
    let lo = |k: usize| pts.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
    let hi = |k: usize| pts.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
    // the short side at least a third of the long one: a straight crack
    // keeps some of the lining around it
    let (h0, w0) = (hi(0) - lo(0) + 2.0 * MARGIN, hi(1) - lo(1) + 2.0 * MARGIN);
    let (mr, mc) = (MARGIN + (w0 / 3.0 - h0).max(0.0) / 2.0, MARGIN + (h0 / 3.0 - w0).max(0.0) / 2.0);
    let (r0, c0) = ((lo(0) - mr).floor() as i64, (lo(1) - mc).floor() as i64);
    let rows = ((hi(0) + mr).ceil() as i64 - r0).clamp(1, CLOSE_UP_READ_PX) as u32;
    let cols = ((hi(1) + mc).ceil() as i64 - c0).clamp(1, CLOSE_UP_READ_PX) as u32;
    (r0, c0, rows, cols)
}

/// A close-up of the ortho `window` (see [`close_up_window`]) from its
/// samples `v` (`rows x cols` of the window, row-major, 0 no data): box
/// means of a whole factor to at most [`CLOSE_UP_PX`] a side, stretched
/// between the 1st and 99th percentiles (no data left out, drawn black),
/// each of `lines` (`[row, col]` in the ortho) blended red at half
/// strength. Returns `(width, height, rgb)`.
///
/// # Panics
/// If `v` holds fewer than the window's `rows x cols` samples.
pub fn render_close_up(v: &[u16], window: (i64, i64, u32, u32), lines: &[&[[f64; 2]]]) -> (usize, usize, Vec<u8>) {
    let (r0, c0, rows, cols) = window;
    let f = (rows.max(cols) as usize).div_ceil(CLOSE_UP_PX).max(1);
    let (h, w) = ((rows as usize).div_ceil(f), (cols as usize).div_ceil(f));
    let mut mean = vec![0f64; h * w];
    for y in 0..h {
        for x in 0..w {
            let (mut s, mut n) = (0.0, 0usize);
            for yy in y * f..((y + 1) * f).min(rows as usize) {
                for xx in x * f..((x + 1) * f).min(cols as usize) {
                    let q = v[yy * cols as usize + xx];
                    if q > 0 {
                        s += f64::from(q);
                        n += 1;
                    }
                }
            }
            mean[y * w + x] = if n > 0 { s / n as f64 } else { f64::NAN };
        }
    }
    let mut sorted: Vec<f64> = mean.iter().copied().filter(|m| m.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let pct = |p: f64| sorted.get(((sorted.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(0.0);
    let (a, b) = (pct(0.01), pct(0.99).max(pct(0.01) + 1.0));
    let mut rgb: Vec<u8> = mean
        .iter()
        .flat_map(|m| {
            let g = if m.is_finite() { (255.0 * (m - a) / (b - a)).clamp(0.0, 255.0) as u8 } else { 0 };
            [g; 3]
        })
        .collect();
    for seg in lines.iter().flat_map(|pts| pts.windows(2)) {
        let at = |p: [f64; 2]| [(p[0] - r0 as f64) / f as f64, (p[1] - c0 as f64) / f as f64];
        let (p, q) = (at(seg[0]), at(seg[1]));
        let n = ((q[0] - p[0]).hypot(q[1] - p[1]) / 0.5).ceil().max(1.0) as usize;
        for s in 0..=n {
            let t = s as f64 / n as f64;
            let (y, x) = ((p[0] + t * (q[0] - p[0])).floor(), (p[1] + t * (q[1] - p[1])).floor());
            if y >= 0.0 && x >= 0.0 && (y as usize) < h && (x as usize) < w {
                let o = 3 * (y as usize * w + x as usize);
                rgb[o] = rgb[o] / 2 + 127;
                rgb[o + 1] /= 2;
                rgb[o + 2] /= 2;
            }
        }
    }
    (w, h, rgb)
}

/// The ortho's preview `img` (of an ortho of `width_px` x `height_px`)
/// in 8-bit RGB with the joints drawn blue and the cracks red over them
/// (2 px wide, ortho pixels scaled to the preview's).
pub fn overlay_rgb(img: &Image, width_px: u32, height_px: u32, cracks: &[&Line], joints: &[Line]) -> Vec<u8> {
    let (w, h) = (img.width, img.height);
    let (sr, sc) = (h as f64 / height_px.max(1) as f64, w as f64 / width_px.max(1) as f64);
    let k = 255.0 / img.saturation as f32;
    let mut rgb: Vec<u8> = img.data.iter().flat_map(|v| [(v * k) as u8; 3]).collect();
    let mut draw = |pts: &[[f64; 2]], colour: [u8; 3]| {
        for seg in pts.windows(2) {
            let (a, b) = ([seg[0][0] * sr, seg[0][1] * sc], [seg[1][0] * sr, seg[1][1] * sc]);
            let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / 0.5).ceil().max(1.0) as usize;
            for q in 0..=n {
                let t = q as f64 / n as f64;
                let (r, c) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
                // 2 px wide
                for (dr, dc) in [(0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5)] {
                    let (y, x) = ((r + dr).floor(), (c + dc).floor());
                    if y >= 0.0 && x >= 0.0 && (y as usize) < h && (x as usize) < w {
                        let o = 3 * (y as usize * w + x as usize);
                        rgb[o..o + 3].copy_from_slice(&colour);
                    }
                }
            }
        }
    };
    for j in joints {
        draw(&j.points, [40, 90, 255]);
    }
    for c in cracks {
        draw(&c.points, [255, 30, 30]);
    }
    rgb
}

/// Two RGB images of `w` x `h` side by side, `gap` white columns between:
/// `(2 w + gap) x h`.
///
/// # Panics
/// If `left` or `right` holds fewer than `3 w h` bytes.
pub fn side_by_side(left: &[u8], right: &[u8], w: usize, h: usize, gap: usize) -> Vec<u8> {
    let mut rgb = vec![255u8; 3 * (2 * w + gap) * h];
    for y in 0..h {
        let row = 3 * (2 * w + gap) * y;
        rgb[row..row + 3 * w].copy_from_slice(&left[3 * w * y..3 * w * (y + 1)]);
        rgb[row + 3 * (w + gap)..row + 3 * (2 * w + gap)].copy_from_slice(&right[3 * w * y..3 * w * (y + 1)]);
    }
    rgb
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_straight_cracks_window_keeps_a_third_of_its_length_across() {
        // 300 px along a row: 348 px wide with the margins, so 116 px high
        assert_eq!(close_up_window(&[[100.0, 100.0], [100.0, 400.0]]), (42, 76, 116, 348));
        // a short one: the margins all round
        assert_eq!(close_up_window(&[[50.5, 60.0], [60.0, 70.0]]), (26, 36, 58, 58));
        // a long one: read at most CLOSE_UP_READ_PX
        let (_, _, rows, cols) = close_up_window(&[[0.0, 0.0], [0.0, 9000.0]]);
        assert_eq!((rows, cols), (3016, 6000));
    }

    #[test]
    fn the_close_up_stretches_the_percentiles_and_blends_the_line_red() {
        // 4 x 4 samples 1..16, one no data
        let mut v: Vec<u16> = (1..=16).collect();
        v[15] = 0;
        let line = [[10.0, 20.0], [10.0, 23.0]];
        let (w, h, rgb) = render_close_up(&v, (10, 20, 4, 4), &[&line]);
        assert_eq!((w, h), (4, 4));
        // 15 values: the 1st percentile is 1 (index 0), the 99th 15 (index 14)
        let grey = |m: f64| (255.0 * (m - 1.0) / 14.0) as u8;
        // row 0 on the line: [g / 2 + 127, g / 2, g / 2] at each of the
        // line's half-pixel steps that falls in the pixel (0, 0.5 | 1, 1.5 |
        // 2, 2.5 | 3: pixels 0-2 twice, pixel 3 once)
        let blend = |g: u8, times: usize| (0..times).fold([g; 3], |p, _| [p[0] / 2 + 127, p[1] / 2, p[2] / 2]);
        for (x, times) in [2, 2, 2, 1].into_iter().enumerate() {
            let g = grey(1.0 + x as f64);
            assert_eq!(rgb[3 * x..3 * x + 3], blend(g, times), "{x}");
        }
        // row 1 grey, no data black
        assert_eq!(rgb[12..15], [grey(5.0); 3]);
        assert_eq!(rgb[45..48], [0, 0, 0]);
        // a window wider than CLOSE_UP_PX: box means of the smallest whole factor
        let (w, h, rgb) = render_close_up(&vec![7u16; 2 * 2050], (0, 0, 2, 2050), &[]);
        assert_eq!((w, h, rgb.len()), (684, 1, 3 * 684));
    }

    #[test]
    fn the_overlay_draws_joints_blue_and_cracks_red_over_them() {
        // a 10 x 10 preview at half the ortho's scale, mid grey
        let img = Image { width: 10, height: 10, saturation: 255.0, data: vec![128.0; 100] };
        let l = |points: Vec<[f64; 2]>| Line {
            points,
            length_px: 0.0,
            widths_mm: Vec::new(),
            width_mean_mm: 0.0,
            width_max_mm: 0.0,
            confidence: 1.0,
        };
        let crack = l(vec![[0.0, 0.0], [0.0, 19.0]]);
        let joint = l(vec![[0.0, 8.0], [19.0, 8.0]]);
        let rgb = overlay_rgb(&img, 20, 20, &[&crack], &[joint]);
        let px = |y: usize, x: usize| [rgb[3 * (y * 10 + x)], rgb[3 * (y * 10 + x) + 1], rgb[3 * (y * 10 + x) + 2]];
        // row 0: the crack over the joint
        assert!((0..10).all(|x| px(0, x) == [255, 30, 30]));
        // column 4 (ortho column 8), 2 px wide to column 4.5 -> 4 only: the joint
        assert!((1..10).all(|y| px(y, 4) == [40, 90, 255]));
        assert_eq!(px(5, 2), [128, 128, 128]);
        assert_eq!(px(5, 5), [128, 128, 128]);
    }

    #[test]
    fn side_by_side_puts_a_white_gap_between() {
        let (l, r) = ([1u8, 2, 3, 4, 5, 6], [7u8, 8, 9, 10, 11, 12]);
        // 1 x 2 each, a gap of 1
        assert_eq!(
            side_by_side(&l, &r, 1, 2, 1),
            vec![1, 2, 3, 255, 255, 255, 7, 8, 9, 4, 5, 6, 255, 255, 255, 10, 11, 12]
        );
    }
}
