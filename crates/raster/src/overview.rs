//! The display pyramid's arithmetic, shared by the ortho stage (which writes
//! an orthophoto's coarse level ahead, the *overview*) and the viewer
//! (`tunnelrecon view`, which builds the rest on demand).
//!
//! A level-0 sample `v` is shown as [`display_u8`]`(v, stretch)`: 0 stays 0
//! (no data); 16-bit samples are stretched between the 1st and 99th
//! percentile of [`display_stretch`]'s sample to 1..255, 8-bit ones shown
//! as they are. Level `z` halves level `z - 1` on a grid padded with 0
//! beyond the image: each pixel is [`mean_of_data`] of the 2 x 2 under it.
//!
//! The overview of `ortho/block-KK.tif` is `ortho/overview/block-KK.tif`
//! (a folder of its own: `ortho/block-*.tif` still lists the orthos only):
//! level [`OVERVIEW_LEVEL`] (1/16 per side) of that pyramid, 8 bit, tiled
//! 256 px, `ceil(W / 16)` x `ceil(H / 16)` px; its ImageDescription names
//! the source and the stretch ([`OverviewMeta`]), so that a viewer uses it
//! only for the TIFF it was made from.

use crate::read::{guarded, open};
use crate::{BitDepth, RasterError, TiffWindows, TiledTiffWriter};
use std::path::{Path, PathBuf};

/// The pyramid level the overview holds (2^4 = 16 level-0 px per side).
pub const OVERVIEW_LEVEL: u32 = 4;

/// The overview's tile side (px), the viewer's tile side.
const TILE: u32 = 256;

/// Where the overview of `tif` lives: `overview/NAME` in its folder.
pub fn overview_path(tif: &Path) -> PathBuf {
    let name = tif.file_name().map_or_else(|| "ortho.tif".into(), |s| s.to_os_string());
    tif.with_file_name("overview").join(name)
}

/// What an overview was made from, kept in its ImageDescription.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverviewMeta {
    /// the pyramid level it holds
    pub level: u32,
    /// the source TIFF's width (px)
    pub source_width: u32,
    /// its height (px)
    pub source_height: u32,
    /// its bit depth
    pub source_bits: u8,
    /// its size (bytes)
    pub source_bytes: u64,
    /// the display stretch used (16 bit), `None` for 8 bit
    pub stretch: Option<(f64, f64)>,
}

impl OverviewMeta {
    /// The ImageDescription line (the stretch in Rust's shortest round-trip
    /// notation, so that it parses back to the same `f64`).
    pub fn description(&self) -> String {
        let stretch = self.stretch.map_or("none".to_string(), |(lo, hi)| format!("{lo:?} {hi:?}"));
        format!(
            "tunnelrecon ortho overview: level {} of source {} x {} px {} bit {} bytes, stretch {stretch}",
            self.level, self.source_width, self.source_height, self.source_bits, self.source_bytes
        )
    }

    /// [`OverviewMeta::description`] read back; `None` for anything else.
    pub fn parse(s: &str) -> Option<Self> {
        let rest = s.strip_prefix("tunnelrecon ortho overview: level ")?;
        let w: Vec<&str> = rest.split_whitespace().collect();
        // level L of source W x H px B bit N bytes, stretch LO HI | none
        if w.len() < 13 || w[1..3] != ["of", "source"] || w[4] != "x" || w[6] != "px" || w[8] != "bit" {
            return None;
        }
        let stretch = match &w[12..] {
            ["none"] => None,
            [lo, hi] => Some((lo.parse().ok()?, hi.parse().ok()?)),
            _ => return None,
        };
        (w[10..12] == ["bytes,", "stretch"]).then_some(())?;
        Some(OverviewMeta {
            level: w[0].parse().ok()?,
            source_width: w[3].parse().ok()?,
            source_height: w[5].parse().ok()?,
            source_bits: w[7].parse().ok()?,
            source_bytes: w[9].parse().ok()?,
            stretch,
        })
    }
}

/// A TIFF's ImageDescription, if it has one.
///
/// # Errors
/// The file cannot be read as a TIFF.
pub fn tiff_description(path: &Path) -> Result<Option<String>, RasterError> {
    guarded(path, || {
        let mut d = open(path)?;
        Ok(d.get_tag_ascii_string(tiff::tags::Tag::ImageDescription).ok())
    })
}

/// The 1st and 99th percentile of the data (samples > 0) in up to 8 x 8
/// chunks spread over the image, each read to at most 256 x 256 px: the
/// display stretch of a 16-bit orthophoto. `(0, 65535)` without data.
///
/// # Errors
/// A chunk cannot be decoded.
pub fn display_stretch(r: &mut TiffWindows) -> Result<(f64, f64), RasterError> {
    let info = r.info();
    let (cw, ch) = r.chunk_size();
    let (nx, ny) = (info.width.div_ceil(cw), info.height.div_ceil(ch));
    let mut v: Vec<u16> = Vec::new();
    for j in 0..ny.min(8) {
        for i in 0..nx.min(8) {
            let (tx, ty) = (i * nx / nx.min(8), j * ny / ny.min(8));
            let s = r.read_window((ty * ch) as i64, (tx * cw) as i64, ch.min(256), cw.min(256))?;
            v.extend(s.into_iter().filter(|&x| x > 0));
        }
    }
    v.sort_unstable();
    if v.is_empty() {
        return Ok((0.0, 65535.0));
    }
    let (lo, hi) = (v[v.len() / 100] as f64, v[v.len() * 99 / 100] as f64);
    Ok((lo, hi.max(lo + 1.0)))
}

/// A sample on the display's 8 bits (0 is no data and stays 0).
pub fn display_u8(v: u16, stretch: Option<(f64, f64)>) -> u8 {
    match stretch {
        _ if v == 0 => 0,
        None => v.min(255) as u8,
        Some((lo, hi)) => ((v as f64 - lo) / (hi - lo) * 254.0 + 1.0).clamp(1.0, 255.0) as u8,
    }
}

/// The mean of the samples that hold data (rounded), 0 where none does.
pub fn mean_of_data(q: [u8; 4]) -> u8 {
    let (sum, k) = q.iter().filter(|&&v| v > 0).fold((0u32, 0u32), |(s, k), &v| (s + v as u32, k + 1));
    (sum + k / 2).checked_div(k).map_or(0, |m| m as u8)
}

/// A `side` x `side` square (row-major, `side` even) halved to
/// `side / 2` x `side / 2` by [`mean_of_data`] of each 2 x 2.
pub fn halve(src: &[u8], side: usize) -> Vec<u8> {
    let h = side / 2;
    let mut out = vec![0u8; h * h];
    for r in 0..h {
        for c in 0..h {
            let (a, b) = ((2 * r) * side + 2 * c, (2 * r + 1) * side + 2 * c);
            out[r * h + c] = mean_of_data([src[a], src[a + 1], src[b], src[b + 1]]);
        }
    }
    out
}

/// Write the overview of `tif` ([`overview_path`]): level
/// [`OVERVIEW_LEVEL`] of its display pyramid. Each overview tile reads its
/// 4096 x 4096 px of the source (only the chunks under it), maps them to 8
/// bit and halves them four times; tiles are made on every core (a reader
/// each), written in order, atomically (temporary + rename).
///
/// # Errors
/// The source cannot be read, the overview cannot be written.
pub fn write_overview(tif: &Path) -> Result<(PathBuf, OverviewMeta), RasterError> {
    use rayon::prelude::*;
    let mut r = TiffWindows::open(tif)?;
    let info = r.info();
    let stretch = if info.bits == 16 { Some(display_stretch(&mut r)?) } else { None };
    let source_bytes = std::fs::metadata(tif).map_err(|source| RasterError::Io { path: tif.into(), source })?.len();
    let meta = OverviewMeta {
        level: OVERVIEW_LEVEL,
        source_width: info.width,
        source_height: info.height,
        source_bits: info.bits,
        source_bytes,
        stretch,
    };
    let f = 1u32 << OVERVIEW_LEVEL;
    let (w, h) = (info.width.div_ceil(f), info.height.div_ceil(f));
    let (nx, ny) = (w.div_ceil(TILE), h.div_ceil(TILE));
    let span = TILE * f;
    let tiles: Vec<(u32, u32)> = (0..ny).flat_map(|ty| (0..nx).map(move |tx| (tx, ty))).collect();
    // display_u8 of every sample value, looked up (the same bytes, cheaper)
    let lut: Vec<u8> = (0..=u16::MAX).map(|v| display_u8(v, stretch)).collect();
    let readers = std::sync::Mutex::new(vec![r]);
    let made: Vec<Vec<u8>> = tiles
        .par_iter()
        .map(|&(tx, ty)| {
            let pooled = readers.lock().unwrap_or_else(|p| p.into_inner()).pop();
            let mut rd = match pooled {
                Some(rd) => rd,
                None => TiffWindows::open(tif)?,
            };
            let s = rd.read_window((ty * span) as i64, (tx * span) as i64, span, span);
            readers.lock().unwrap_or_else(|p| p.into_inner()).push(rd);
            let mut g: Vec<u8> = s?.into_iter().map(|v| lut[v as usize]).collect();
            let mut side = span as usize;
            while side > TILE as usize {
                g = halve(&g, side);
                side /= 2;
            }
            Ok(g)
        })
        .collect::<Result<_, RasterError>>()?;
    let out = overview_path(tif);
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(|source| RasterError::Io { path: dir.into(), source })?;
    }
    let mut tw = TiledTiffWriter::create(&out, w, h, TILE, BitDepth::U8, &meta.description())?;
    for (&(tx, ty), g) in tiles.iter().zip(&made) {
        let s: Vec<u16> = g.iter().map(|&v| u16::from(v)).collect();
        tw.write_tile_u16(tx, ty, &s)?;
    }
    tw.finish()?;
    Ok((out, meta))
}

/// The overview of `tif`, if there is one made from it: its description
/// names `tif`'s size, depth and byte count and `stretch` (the viewer's
/// own, of the same TIFF), and it is not older than `tif`. `None` (build
/// from `tif` itself) for a missing, unreadable, foreign or stale one.
pub fn matching_overview(tif: &Path, stretch: Option<(f64, f64)>) -> Option<PathBuf> {
    let ov = overview_path(tif);
    let (mt, mo) = (std::fs::metadata(tif).ok()?, std::fs::metadata(&ov).ok()?);
    if mo.modified().ok()? < mt.modified().ok()? {
        return None;
    }
    let meta = OverviewMeta::parse(&tiff_description(&ov).ok()??)?;
    let info = crate::tiff_info(tif).ok()?;
    let ok = meta.level == OVERVIEW_LEVEL
        && (meta.source_width, meta.source_height, meta.source_bits) == (info.width, info.height, info.bits)
        && meta.source_bytes == mt.len()
        && meta.stretch == stretch;
    let oinfo = crate::tiff_info(&ov).ok()?;
    let f = 1u32 << OVERVIEW_LEVEL;
    let sized = (oinfo.width, oinfo.height, oinfo.bits) == (info.width.div_ceil(f), info.height.div_ceil(f), 8);
    (ok && sized).then_some(ov)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::read_tiff;

    /// The oracle: the whole image read at once, mapped, and each overview
    /// pixel computed as the recursive 2 x 2 means over its 16 x 16 px.
    #[test]
    fn the_overview_is_level_4_of_the_whole_image() {
        let dir = tempfile::tempdir().unwrap();
        for (depth, tile) in [(BitDepth::U16, 64u32), (BitDepth::U8, 48)] {
            let tif = dir.path().join(format!("o{}.tif", depth.bytes()));
            let (w, h) = (5000u32, 700u32);
            let value = |r: u32, c: u32| {
                if (r / 7 + c / 5).is_multiple_of(9) || (300..333).contains(&r) {
                    0
                } else if depth == BitDepth::U8 {
                    (1 + (r * 13 + c * 7) % 255) as u16
                } else {
                    (3000 + (r * 131 + c * 71) % 5000) as u16
                }
            };
            let mut tw = TiledTiffWriter::create(&tif, w, h, tile, depth, "o").unwrap();
            tw.write_all_u16(value).unwrap();
            tw.finish().unwrap();
            let (ov, meta) = write_overview(&tif).unwrap();
            assert_eq!(ov, dir.path().join(format!("overview/o{}.tif", depth.bytes())));
            let stretch = meta.stretch;
            assert_eq!(stretch.is_some(), depth == BitDepth::U16);
            let whole = read_tiff(&tif).unwrap();
            let l0 = |r: u32, c: u32| if r < h && c < w { display_u8(whole.get(r, c), stretch) } else { 0 };
            fn level(l0: &dyn Fn(u32, u32) -> u8, z: u32, r: u32, c: u32) -> u8 {
                if z == 0 {
                    return l0(r, c);
                }
                let q = [(0, 0), (0, 1), (1, 0), (1, 1)].map(|(dr, dc)| level(l0, z - 1, 2 * r + dr, 2 * c + dc));
                mean_of_data(q)
            }
            let got = read_tiff(&ov).unwrap();
            assert_eq!((got.width, got.height, got.bits), (313, 44, 8));
            for r in 0..got.height {
                for c in 0..got.width {
                    assert_eq!(got.get(r, c) as u8, level(&l0, 4, r, c), "overview ({r}, {c})");
                }
            }
            assert!(got.data.contains(&0) && got.data.iter().filter(|&&v| v > 0).count() > 10_000);
            assert_eq!(OverviewMeta::parse(&tiff_description(&ov).unwrap().unwrap()), Some(meta));
            assert_eq!(matching_overview(&tif, stretch), Some(ov.clone()));
            // another stretch, another source: not this TIFF's overview
            assert_eq!(matching_overview(&tif, Some((1.0, 2.0))), None);
            assert_eq!(matching_overview(&dir.path().join("none.tif"), stretch), None);
        }
    }

    #[test]
    fn descriptions_round_trip_and_others_are_refused() {
        let m = OverviewMeta {
            level: 4,
            source_width: 20_000,
            source_height: 23_907,
            source_bits: 16,
            source_bytes: 956_000_123,
            stretch: Some((1234.0, 0.1 + 0.2)),
        };
        assert_eq!(OverviewMeta::parse(&m.description()), Some(m));
        let m8 = OverviewMeta { stretch: None, source_bits: 8, ..m };
        assert_eq!(OverviewMeta::parse(&m8.description()), Some(m8));
        for bad in
            ["", "o", "tunnelrecon ortho overview: level 4 of source 3 x 4 px", &m.description().replace("bytes", "b")]
        {
            assert_eq!(OverviewMeta::parse(bad), None, "{bad}");
        }
        assert_eq!(mean_of_data([0, 0, 0, 0]), 0);
        assert_eq!(mean_of_data([0, 10, 11, 0]), 11);
        assert_eq!(halve(&[1, 3, 0, 0, 5, 0, 0, 0, 9, 9, 9, 9, 9, 9, 9, 8], 4), vec![3, 0, 9, 9]);
    }
}
