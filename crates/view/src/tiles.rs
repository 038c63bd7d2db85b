//! The orthophoto as a pyramid of 256 px PNG tiles.
//!
//! Level 0 is the orthophoto's own pixels: tile `(x, y)` holds columns
//! `256 x ..` and rows `256 y ..`, read from the tiled TIFF chunk by chunk
//! ([`TiffWindows`]; never the whole image). Level `z` halves level
//! `z - 1`: each pixel is the mean of the 2 x 2 pixels under it that hold
//! data (0 is no data, and stays 0 where none does). The top level is the
//! first whose one tile holds the whole image. Tiles are built on demand,
//! from the level below, and cached as PNG under RUN/view-cache/ in a
//! folder named after the TIFF's size and modification time (a new `ortho`
//! run gets a new pyramid), each written atomically. A tile's four
//! children are built in parallel (rayon), each thread reading the TIFF
//! through a reader of its own from a small pool: a cold top tile, which
//! needs the whole level 0, uses every core.
//!
//! 16-bit orthophotos are shown in 8 bit: stretched between the 1st and
//! 99th percentile of a sample of the TIFF's tiles (as the ortho stage's
//! preview is stretched over the whole image) to 1..255; 8-bit ones as
//! they are. Pixels outside the image and no-data are 0.

use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use tunnelrecon_raster::{display_stretch, display_u8, matching_overview, RasterError, TiffWindows};
pub use tunnelrecon_raster::{mean_of_data, OVERVIEW_LEVEL};

/// Tile side (px).
pub const TILE_PX: u32 = 256;

/// Why a tile cannot be served.
#[derive(Debug)]
pub enum TileError {
    /// no such level or tile
    OutOfRange,
    /// the TIFF cannot be read
    Raster(RasterError),
    /// the cache cannot be read or written
    Io(PathBuf, std::io::Error),
}

/// One block's orthophoto as tiles.
#[derive(Debug)]
pub struct TileSource {
    /// the TIFF, for more readers
    tif: PathBuf,
    /// readers not in use (one per thread reading at a time)
    readers: Mutex<Vec<TiffWindows>>,
    width: u32,
    height: u32,
    /// the 16-bit display stretch `(lo, hi)`; `None` for 8 bit
    stretch: Option<(f64, f64)>,
    cache: PathBuf,
    top: u32,
    /// the ortho stage's overview of this TIFF (level [`OVERVIEW_LEVEL`])
    /// and its readers, when there is a matching one
    overview: Option<(PathBuf, Mutex<Vec<TiffWindows>>)>,
}

impl TileSource {
    /// Open `tif` and size its pyramid; tiles are cached under `cache_root`.
    ///
    /// # Errors
    /// The TIFF cannot be read.
    pub fn open(tif: &Path, cache_root: &Path) -> Result<Self, RasterError> {
        let mut reader = TiffWindows::open(tif)?;
        let info = reader.info();
        let stretch = if info.bits == 16 { Some(display_stretch(&mut reader)?) } else { None };
        let stamp = std::fs::metadata(tif)
            .map(|m| {
                let t = m.modified().ok().and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok());
                format!("{}-{}", m.len(), t.map_or(0, |d| d.as_secs()))
            })
            .unwrap_or_default();
        let stem = tif.file_stem().and_then(|s| s.to_str()).unwrap_or("ortho");
        let mut top = 0;
        while (TILE_PX << top) < info.width.max(info.height) {
            top += 1;
        }
        let overview = matching_overview(tif, stretch).map(|p| (p, Mutex::new(Vec::new())));
        Ok(TileSource {
            tif: tif.to_path_buf(),
            readers: Mutex::new(vec![reader]),
            width: info.width,
            height: info.height,
            stretch,
            cache: cache_root.join(format!("{stem}-{stamp}")),
            top,
            overview,
        })
    }

    /// The top level (one tile holds the whole image there).
    pub fn top_level(&self) -> u32 {
        self.top
    }

    /// The level read from the ortho stage's overview (`None`: every level
    /// from the TIFF itself).
    pub fn overview_level(&self) -> Option<u32> {
        self.overview.as_ref().map(|_| OVERVIEW_LEVEL)
    }

    /// The display stretch of a 16-bit orthophoto.
    pub fn stretch(&self) -> Option<(f64, f64)> {
        self.stretch
    }

    /// Tiles across and down at level `z`.
    pub fn tiles_at(&self, z: u32) -> (u32, u32) {
        let side = TILE_PX << z;
        (self.width.div_ceil(side), self.height.div_ceil(side))
    }

    /// The PNG of tile (`x`, `y`) at level `z`.
    ///
    /// # Errors
    /// A tile outside the pyramid; an unreadable TIFF or cache.
    pub fn png(&self, z: u32, x: u32, y: u32) -> Result<Vec<u8>, TileError> {
        let (nx, ny) = if z <= self.top { self.tiles_at(z) } else { (0, 0) };
        if x >= nx || y >= ny {
            return Err(TileError::OutOfRange);
        }
        let path = self.cache_path(z, x, y);
        if let Ok(bytes) = std::fs::read(&path) {
            if complete_png(&bytes) {
                return Ok(bytes);
            }
        }
        let (_, png) = self.build(z, x, y)?;
        Ok(png)
    }

    fn cache_path(&self, z: u32, x: u32, y: u32) -> PathBuf {
        self.cache.join(format!("{z}")).join(format!("{x}-{y}.png"))
    }

    /// The tile's 8-bit samples: level 0 straight from the TIFF (cheaper
    /// than its PNG; cached only when asked for), the levels above from the
    /// cache or built and cached.
    fn gray(&self, z: u32, x: u32, y: u32) -> Result<Vec<u8>, TileError> {
        let (nx, ny) = self.tiles_at(z);
        if x >= nx || y >= ny {
            return Ok(vec![0; (TILE_PX * TILE_PX) as usize]);
        }
        if z == 0 {
            return self.level0(x, y);
        }
        if let Some(g) = self.overview_tile(z, x, y) {
            return g;
        }
        if let Ok(bytes) = std::fs::read(self.cache_path(z, x, y)) {
            if let Some(g) = decode_gray(&bytes) {
                return Ok(g);
            }
        }
        Ok(self.build(z, x, y)?.0)
    }

    fn level0(&self, x: u32, y: u32) -> Result<Vec<u8>, TileError> {
        let pooled = self.readers.lock().unwrap_or_else(|p| p.into_inner()).pop();
        let mut r = match pooled {
            Some(r) => r,
            None => TiffWindows::open(&self.tif).map_err(TileError::Raster)?,
        };
        let samples = r.read_window((y * TILE_PX) as i64, (x * TILE_PX) as i64, TILE_PX, TILE_PX);
        self.readers.lock().unwrap_or_else(|p| p.into_inner()).push(r);
        let samples = samples.map_err(TileError::Raster)?;
        Ok(samples.into_iter().map(|v| self.display(v)).collect())
    }

    /// Tile (`x`, `y`) of level `z` read from the overview, if `z` is its
    /// level and there is one: its samples are that level's already.
    fn overview_tile(&self, z: u32, x: u32, y: u32) -> Option<Result<Vec<u8>, TileError>> {
        let (path, pool) = self.overview.as_ref().filter(|_| z == OVERVIEW_LEVEL)?;
        let pooled = pool.lock().unwrap_or_else(|p| p.into_inner()).pop();
        let mut r = match pooled.map_or_else(|| TiffWindows::open(path), Ok) {
            Ok(r) => r,
            Err(e) => return Some(Err(TileError::Raster(e))),
        };
        let samples = r.read_window((y * TILE_PX) as i64, (x * TILE_PX) as i64, TILE_PX, TILE_PX);
        pool.lock().unwrap_or_else(|p| p.into_inner()).push(r);
        Some(samples.map(|s| s.into_iter().map(|v| v.min(255) as u8).collect()).map_err(TileError::Raster))
    }

    fn build(&self, z: u32, x: u32, y: u32) -> Result<(Vec<u8>, Vec<u8>), TileError> {
        let n = TILE_PX as usize;
        let gray = if z == 0 {
            self.level0(x, y)?
        } else if let Some(g) = self.overview_tile(z, x, y) {
            g?
        } else {
            let mut out = vec![0u8; n * n];
            let quads = [(0, 0), (0, 1), (1, 0), (1, 1)];
            let children: Vec<Vec<u8>> =
                quads.par_iter().map(|&(dy, dx)| self.gray(z - 1, 2 * x + dx, 2 * y + dy)).collect::<Result<_, _>>()?;
            for (&(dy, dx), child) in quads.iter().zip(&children) {
                let (oy, ox) = (dy as usize * n / 2, dx as usize * n / 2);
                for r in 0..n / 2 {
                    for c in 0..n / 2 {
                        let q = [
                            child[2 * r * n + 2 * c],
                            child[2 * r * n + 2 * c + 1],
                            child[(2 * r + 1) * n + 2 * c],
                            child[(2 * r + 1) * n + 2 * c + 1],
                        ];
                        out[(oy + r) * n + ox + c] = mean_of_data(q);
                    }
                }
            }
            out
        };
        let png = encode_gray(&gray, TILE_PX);
        let path = self.cache_path(z, x, y);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| TileError::Io(dir.to_path_buf(), e))?;
        }
        write_cache(&path, &png).map_err(|e| TileError::Io(path.clone(), e))?;
        Ok((gray, png))
    }

    /// A TIFF sample on the display's 8 bits.
    pub fn display(&self, v: u16) -> u8 {
        display_u8(v, self.stretch)
    }
}

/// (Re)make the overview of every block's orthophoto in `run`
/// ([`tunnelrecon_raster::write_overview`], what the ortho stage writes)
/// without rendering again: for run folders older than the overview. The
/// blocks in order, each with its overview's path.
///
/// # Errors
/// RUN is not a run folder, a record is malformed, a TIFF unreadable.
pub fn make_overviews(run: &Path) -> Result<Vec<(usize, PathBuf)>, crate::ViewError> {
    let rd = tunnelrecon_rundir::RunDir::new(run);
    if !run.is_dir() {
        return Err(crate::ViewError::NotARun { path: run.to_path_buf(), problem: "not a folder".into() });
    }
    let profile = rd.load_profile()?;
    let mut out = Vec::new();
    for b in &profile.blocks {
        if rd.ortho_json(b.block).is_file() {
            let (ov, _) = tunnelrecon_raster::write_overview(&rd.ortho_tif(b.block))?;
            out.push((b.block, ov));
        }
    }
    Ok(out)
}

/// A cached tile written under a temporary name of its own (`.NAME~N.PID.tmp`:
/// two requests building the same tile at once do not share one) and
/// renamed. Not synced to the disk: it is a cache, and a tile that a power
/// loss leaves torn is no [`complete_png`] and is built again.
fn write_cache(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path.file_name().and_then(|s| s.to_str()).unwrap_or("tile");
    let temp = path.with_file_name(format!(".{name}~{n}.{}.tmp", std::process::id()));
    std::fs::write(&temp, bytes)?;
    std::fs::rename(&temp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&temp);
    })
}

/// Whether `b` is a whole PNG: its signature and its closing IEND chunk.
fn complete_png(b: &[u8]) -> bool {
    const IEND: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xAE, 0x42, 0x60, 0x82];
    b.len() > 8 + 12 && b.starts_with(b"\x89PNG\r\n\x1a\n") && b.ends_with(&IEND)
}

fn encode_gray(gray: &[u8], side: u32) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut e = png::Encoder::new(&mut out, side, side);
        e.set_color(png::ColorType::Grayscale);
        e.set_depth(png::BitDepth::Eight);
        e.set_compression(png::Compression::Fast);
        // writing into memory cannot fail but for a bug
        if let Ok(mut w) = e.write_header() {
            let _ = w.write_image_data(gray);
        }
    }
    out
}

fn decode_gray(bytes: &[u8]) -> Option<Vec<u8>> {
    let d = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut r = d.read_info().ok()?;
    let mut buf = vec![0; r.output_buffer_size()?];
    let info = r.next_frame(&mut buf).ok()?;
    (info.color_type == png::ColorType::Grayscale && info.width == TILE_PX && info.height == TILE_PX)
        .then(|| buf[..info.buffer_size()].to_vec())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use tunnelrecon_raster::{read_tiff, BitDepth, TiledTiffWriter};

    /// A 16-bit tiled TIFF of `value(row, col)`.
    fn write_tif(tif: &Path, w: u32, h: u32, tile: u32, value: impl Fn(u32, u32) -> u16) {
        let mut tw = TiledTiffWriter::create(tif, w, h, tile, BitDepth::U16, "o").unwrap();
        tw.write_all_u16(value).unwrap();
        tw.finish().unwrap();
    }

    /// The oracle: the whole image read at once, mapped and averaged by hand.
    #[test]
    fn tiles_are_the_image_mapped_and_halved() {
        let dir = tempfile::tempdir().unwrap();
        let tif = dir.path().join("o.tif");
        let (w, h, t) = (700u32, 300u32, 64u32);
        // a ramp with a no-data band (0) and an odd edge
        let value = |r: u32, c: u32| if (100..110).contains(&r) { 0 } else { (1000 + r * 37 + c * 11) as u16 };
        write_tif(&tif, w, h, t, value);
        let src = TileSource::open(&tif, &dir.path().join("cache")).unwrap();
        assert_eq!(src.top_level(), 2, "700 px fit one tile at 1/4");
        let whole = read_tiff(&tif).unwrap();
        let level0 = |r: u32, c: u32| if r < h && c < w { src.display(whole.get(r, c)) } else { 0 };
        let decode = |b: Vec<u8>| decode_gray(&b).unwrap();
        let t01 = decode(src.png(0, 2, 1).unwrap());
        for (r, c) in [(0u32, 0u32), (5, 7), (40, 255), (43, 187), (255, 255)] {
            assert_eq!(t01[(r * 256 + c) as usize], level0(256 + r, 512 + c), "level 0 at ({r}, {c})");
        }
        let t1 = decode(src.png(1, 1, 0).unwrap());
        for (r, c) in [(0u32, 0u32), (50, 5), (52, 100), (149, 80), (160, 30)] {
            let q = [
                level0(2 * r, 512 + 2 * c),
                level0(2 * r, 513 + 2 * c),
                level0(2 * r + 1, 512 + 2 * c),
                level0(2 * r + 1, 513 + 2 * c),
            ];
            assert_eq!(t1[(r * 256 + c) as usize], mean_of_data(q), "level 1 at ({r}, {c})");
        }
        let top = decode(src.png(2, 0, 0).unwrap());
        assert!(top.iter().any(|&v| v > 0) && top[(100 * 256 + 100) as usize] == 0, "outside the image: 0");
        assert!(matches!(src.png(3, 0, 0), Err(TileError::OutOfRange)));
        assert!(matches!(src.png(0, 3, 0), Err(TileError::OutOfRange)));
        // the second time from the cache, the same bytes
        assert_eq!(decode(src.png(1, 1, 0).unwrap()), t1);
        let (lo, hi) = src.stretch().unwrap();
        assert!(lo >= 1000.0 && hi > lo && hi <= (1000 + 299 * 37 + 699 * 11) as f64);
        assert_eq!(mean_of_data([0, 0, 0, 0]), 0);
        assert_eq!(mean_of_data([0, 10, 11, 0]), 11);
    }

    /// The oracle: the tiles built from the TIFF alone (as before the
    /// overview). With the ortho stage's overview beside it, every tile of
    /// levels 4.. (read from the overview) and below has the same bytes; the
    /// overview is really read (a changed overview pixel shows), and one
    /// older than the TIFF is not used (another stretch or size: the raster
    /// crate's test).
    #[test]
    fn tiles_from_the_overview_equal_the_tiles_from_the_tiff() {
        let dir = tempfile::tempdir().unwrap();
        let tif = dir.path().join("block-00.tif");
        let (w, h) = (9000u32, 1400u32);
        let value = |r: u32, c: u32| {
            if (r / 13 + c / 3).is_multiple_of(11) || (600..700).contains(&r) || c > 8700 {
                0
            } else {
                (2000 + (r * 37 + c * 53) % 9000) as u16
            }
        };
        write_tif(&tif, w, h, 256, value);
        let plain = TileSource::open(&tif, &dir.path().join("plain")).unwrap();
        assert_eq!((plain.top_level(), plain.overview_level()), (6, None));
        let every = |src: &TileSource, levels: std::ops::RangeInclusive<u32>| -> Vec<Vec<u8>> {
            let mut v = Vec::new();
            for z in levels {
                let (nx, ny) = src.tiles_at(z);
                for y in 0..ny {
                    for x in 0..nx {
                        v.push(src.png(z, x, y).unwrap());
                    }
                }
            }
            v
        };
        let want = every(&plain, 2..=6);
        let (ov, meta) = tunnelrecon_raster::write_overview(&tif).unwrap();
        assert_eq!(meta.stretch, plain.stretch());
        let fast = TileSource::open(&tif, &dir.path().join("fast")).unwrap();
        assert_eq!(fast.overview_level(), Some(OVERVIEW_LEVEL));
        // coarse first (from the overview), then the finer ones (from the TIFF)
        let mut got = every(&fast, 4..=6);
        got.splice(0..0, every(&fast, 2..=3));
        assert_eq!(got.len(), want.len());
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert!(g == w, "tile {i} differs");
        }
        // the overview is what level 4 is read from: one pixel changed shows
        let mut bytes = std::fs::read(&ov).unwrap();
        let r = tunnelrecon_raster::read_tiff(&ov).unwrap();
        let first = r.data.iter().position(|&v| v > 0).unwrap();
        assert!(first < 256, "a pixel with data in the first tile row");
        // (the first tile's samples start at byte 8: the writer's header is 8 bytes)
        bytes[8 + first] = bytes[8 + first].wrapping_add(1);
        std::fs::write(&ov, &bytes).unwrap();
        let tampered = TileSource::open(&tif, &dir.path().join("tampered")).unwrap();
        let t = decode_gray(&tampered.png(4, 0, 0).unwrap()).unwrap();
        assert_eq!(t[first], r.data[first].wrapping_add(1) as u8);
        // an overview older than the TIFF is not used
        let f = std::fs::File::options().write(true).open(&ov).unwrap();
        f.set_modified(std::time::SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(1_000_000)).unwrap();
        drop(f);
        let stale = TileSource::open(&tif, &dir.path().join("stale")).unwrap();
        assert_eq!(stale.overview_level(), None);
        assert_eq!(every(&stale, 4..=4), every(&plain, 4..=4));
    }

    /// Built by several requests at once (each building in parallel), from
    /// a cold cache: the same tiles as one request alone; a torn cache file
    /// is built again, and no temporary is left.
    #[test]
    fn concurrent_cold_builds_agree_and_a_torn_tile_is_built_again() {
        let dir = tempfile::tempdir().unwrap();
        let tif = dir.path().join("o.tif");
        let (w, h) = (1500u32, 900u32);
        let value = |r: u32, c: u32| {
            if (r / 7 + c / 5).is_multiple_of(9) {
                0
            } else {
                (3000 + (r * 131 + c * 71) % 5000) as u16
            }
        };
        write_tif(&tif, w, h, 128, value);
        let alone = TileSource::open(&tif, &dir.path().join("alone")).unwrap();
        let top = alone.top_level();
        assert_eq!(top, 3);
        let want: Vec<Vec<u8>> = (0..4).map(|z| alone.png(z.min(top), 0, 0).unwrap()).collect();
        let shared = TileSource::open(&tif, &dir.path().join("shared")).unwrap();
        let got: Vec<Vec<Vec<u8>>> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..4)
                .map(|_| s.spawn(|| (0..4).rev().map(|z| shared.png(z, 0, 0).unwrap()).rev().collect::<Vec<_>>()))
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for g in &got {
            assert_eq!(g, &want);
        }
        // a tile cut short on the disk: served again whole
        let p = shared.cache_path(2, 0, 0);
        let full = std::fs::read(&p).unwrap();
        assert!(complete_png(&full));
        std::fs::write(&p, &full[..full.len() / 2]).unwrap();
        assert_eq!(shared.png(2, 0, 0).unwrap(), full);
        let temps =
            walk(&dir.path().join("shared")).into_iter().filter(|p| p.to_string_lossy().ends_with(".tmp")).count();
        assert_eq!(temps, 0);
    }

    fn walk(d: &Path) -> Vec<PathBuf> {
        let mut v = Vec::new();
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                v.extend(walk(&p));
            } else {
                v.push(p);
            }
        }
        v
    }
}
