//! A concrete-like lining texture: multi-octave value noise, aggregate
//! speckle and stains, a pure function of the surface coordinates
//! `(sigma, c)` (m) and a seed, so every image sees the same wall.

fn hash(x: i64, y: i64, seed: u64) -> u64 {
    let mut h = seed ^ (x as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (y as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^= h >> 33;
    h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    h ^ (h >> 33)
}

fn unit(h: u64) -> f64 {
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth value noise in [0, 1) at unit cell size.
fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (xf, yf) = (x.floor(), y.floor());
    let (ix, iy) = (xf as i64, yf as i64);
    let (fx, fy) = (x - xf, y - yf);
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let v = |dx: i64, dy: i64| unit(hash(ix + dx, iy + dy, seed));
    let a = v(0, 0) + sx * (v(1, 0) - v(0, 0));
    let b = v(0, 1) + sx * (v(1, 1) - v(0, 1));
    a + sy * (b - a)
}

/// Reflectance of the bare concrete at `(sigma, c)`, about 0.35-0.75.
pub fn concrete(sigma: f64, c: f64, seed: u64) -> f64 {
    // octaves from 0.8 m down to 6 mm
    let mut v = 0.0;
    let mut amp = 0.5;
    let mut scale = 0.8;
    let mut norm = 0.0;
    for o in 0..6u64 {
        v += amp * value_noise(sigma / scale, c / scale, seed.wrapping_add(o * 7919));
        norm += amp;
        amp *= 0.55;
        scale *= 0.42;
    }
    let mut r = 0.42 + 0.28 * v / norm;
    // aggregate speckle: a few-mm grain in about a third of 8 mm cells
    let cell = 0.008;
    let (gx, gy) = ((sigma / cell).floor() as i64, (c / cell).floor() as i64);
    let h = hash(gx, gy, seed ^ 0x5eed);
    if unit(h) < 0.35 {
        let cx = (gx as f64 + 0.2 + 0.6 * unit(h.rotate_left(17))) * cell;
        let cy = (gy as f64 + 0.2 + 0.6 * unit(h.rotate_left(29))) * cell;
        let rad = 0.0008 + 0.0017 * unit(h.rotate_left(41));
        let d2 = (sigma - cx).powi(2) + (c - cy).powi(2);
        if d2 < rad * rad {
            r += if unit(h.rotate_left(7)) < 0.5 { -0.12 } else { 0.1 };
        }
    }
    // stains: darker blotches at the metre scale
    let st = value_noise(sigma / 1.7 + 31.0, c / 1.7 - 17.0, seed ^ 0x57a1);
    if st > 0.72 {
        r *= 1.0 - 0.9 * (st - 0.72).min(0.2);
    }
    r.clamp(0.02, 0.98)
}

/// The laser's own darkening of wet patches (what the cameras' flash does
/// not see the same way): a factor in (0.6, 1], 1 outside the patches.
pub fn wet_factor(sigma: f64, c: f64, seed: u64, depth: f64) -> f64 {
    let w = value_noise(sigma / 2.3 - 11.0, c / 2.3 + 5.0, seed ^ 0x3e7);
    if w > 0.75 {
        1.0 - depth * ((w - 0.75) / 0.25).min(1.0)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn texture_is_deterministic_varied_and_in_range() {
        let (mut lo, mut hi) = (1.0f64, 0.0f64);
        for k in 0..10_000 {
            let (s, c) = (k as f64 * 0.0137, (k % 97) as f64 * 0.021);
            let v = concrete(s, c, 3);
            assert_eq!(v, concrete(s, c, 3));
            lo = lo.min(v);
            hi = hi.max(v);
        }
        assert!(lo > 0.0 && hi < 1.0 && hi - lo > 0.25, "{lo} {hi}");
        assert_ne!(concrete(1.0, 2.0, 3), concrete(1.0, 2.0, 4));
    }
}
