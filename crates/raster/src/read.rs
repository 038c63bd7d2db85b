use crate::RasterError;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;
use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::ColorType;

/// A grayscale raster in memory, row-major, samples as u16 (8-bit data
/// keeps its 0-255 values).
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    /// width (TIFF columns; for a line-scan image, scan lines)
    pub width: u32,
    /// height (TIFF rows; for a line-scan image, sensor pixels)
    pub height: u32,
    /// 8 or 16
    pub bits: u8,
    /// samples, `height` rows of `width`
    pub data: Vec<u16>,
}

impl Raster {
    /// Sample at (row, col).
    pub fn get(&self, row: u32, col: u32) -> u16 {
        self.data[row as usize * self.width as usize + col as usize]
    }
}

/// Size and depth of a TIFF.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TiffInfo {
    /// width
    pub width: u32,
    /// height
    pub height: u32,
    /// 8 or 16
    pub bits: u8,
}

/// Walk the first IFD before the `tiff` crate does: every entry must lie in
/// the file and hold at least one value. (Found by fuzzing: a SampleFormat
/// tag with no values made the decoder panic on an empty list.)
fn precheck(path: &Path, f: &mut File) -> Result<(), RasterError> {
    use std::io::{Read, Seek, SeekFrom};
    let bad = |m: String| RasterError::Unsupported { path: path.into(), message: format!("not a readable TIFF: {m}") };
    let io = |source| RasterError::Io { path: path.into(), source };
    let len = f.metadata().map_err(io)?.len();
    let mut h = [0u8; 16];
    let n = f.read(&mut h).map_err(io)?;
    let le = match &h[..2.min(n)] {
        b"II" => true,
        b"MM" => false,
        _ => return Err(bad("no TIFF byte-order mark (II or MM)".into())),
    };
    let u16_of = |b: &[u8]| if le { u16::from_le_bytes([b[0], b[1]]) } else { u16::from_be_bytes([b[0], b[1]]) };
    let u32_of = |b: &[u8]| {
        let a = [b[0], b[1], b[2], b[3]];
        if le {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        }
    };
    let u64_of = |b: &[u8]| {
        let a: [u8; 8] = std::array::from_fn(|i| b[i]);
        if le {
            u64::from_le_bytes(a)
        } else {
            u64::from_be_bytes(a)
        }
    };
    if n < 8 {
        return Err(bad(format!("{n} bytes, shorter than a TIFF header")));
    }
    let big = match u16_of(&h[2..4]) {
        42 => false,
        43 if n >= 16 => true,
        m => return Err(bad(format!("magic number {m}, expected 42 (TIFF) or 43 (BigTIFF)"))),
    };
    let ifd = if big { u64_of(&h[8..16]) } else { u32_of(&h[4..8]) as u64 };
    let (count_len, entry_len) = if big { (8u64, 20u64) } else { (2, 12) };
    if ifd.saturating_add(count_len) > len {
        return Err(bad(format!("the first IFD at byte {ifd} is beyond the end of the {len}-byte file")));
    }
    f.seek(SeekFrom::Start(ifd)).map_err(io)?;
    let mut c = [0u8; 8];
    f.read_exact(&mut c[..count_len as usize]).map_err(io)?;
    let entries = if big { u64_of(&c) } else { u16_of(&c) as u64 };
    // (saturating: fuzzing found an entry count whose product wrapped)
    if ifd.saturating_add(count_len).saturating_add(entries.saturating_mul(entry_len)) > len {
        return Err(bad(format!("the first IFD announces {entries} entries, more than the file holds (truncated?)")));
    }
    let mut e = vec![0u8; (entries * entry_len) as usize];
    f.read_exact(&mut e).map_err(io)?;
    for k in 0..entries as usize {
        let b = &e[k * entry_len as usize..];
        let (tag, count) = (u16_of(&b[0..2]), if big { u64_of(&b[4..12]) } else { u32_of(&b[4..8]) as u64 });
        if count == 0 {
            return Err(bad(format!("tag {tag} has no values")));
        }
    }
    f.seek(SeekFrom::Start(0)).map_err(io)?;
    Ok(())
}

/// Run a call into the `tiff` crate; its panic (fuzzing found assertions in
/// its LZW reader on corrupt data) is an error naming the file.
pub(crate) fn guarded<T>(path: &Path, f: impl FnOnce() -> Result<T, RasterError>) -> Result<T, RasterError> {
    tunnelrecon_core::guard::guarded(f).unwrap_or_else(|| {
        Err(RasterError::Unsupported {
            path: path.into(),
            message: "cannot decode the image data: the TIFF decoder failed on it (corrupt data)".into(),
        })
    })
}

pub(crate) fn open(path: &Path) -> Result<Decoder<BufReader<File>>, RasterError> {
    let mut f = File::open(path).map_err(|source| RasterError::Io { path: path.into(), source })?;
    precheck(path, &mut f)?;
    Decoder::new(BufReader::new(f))
        .map_err(|e| RasterError::Unsupported { path: path.into(), message: format!("not a readable TIFF: {e}") })
}

/// Width, height and bit depth, checking for one grayscale band of 8 or 16 bit.
///
/// # Errors
/// Missing file, not a TIFF, colour, other bit depths.
pub fn tiff_info(path: &Path) -> Result<TiffInfo, RasterError> {
    guarded(path, || {
        let mut d = open(path)?;
        info(path, &mut d)
    })
}

pub(crate) fn info(path: &Path, d: &mut Decoder<BufReader<File>>) -> Result<TiffInfo, RasterError> {
    let bad = |m: String| RasterError::Unsupported { path: path.into(), message: m };
    let (width, height) = d.dimensions().map_err(|e| bad(format!("unreadable TIFF header: {e}")))?;
    let bits = match d.colortype().map_err(|e| bad(format!("unreadable TIFF header: {e}")))? {
        ColorType::Gray(8) => 8,
        ColorType::Gray(16) => 16,
        other => return Err(bad(format!("{other:?} image; expected one grayscale band of 8 or 16 bit"))),
    };
    Ok(TiffInfo { width, height, bits })
}

/// The decoder's limits for reading a whole image: the `tiff` crate's
/// default buffer (256 MiB) refuses a 16-bit image over 128 Mpx ("decoder
/// limits exceeded": a paper-preset block ortho is 478 Mpx, a whole-run
/// image can be more); 16 GiB lets any image this machine can hold be read,
/// and still refuses a corrupt header claiming more.
fn whole_image_limits() -> Limits {
    let mut l = Limits::default();
    l.decoding_buffer_size = 16 << 30;
    l.intermediate_buffer_size = 1 << 30;
    l
}

/// Read a whole grayscale TIFF.
///
/// # Errors
/// As [`tiff_info`], and truncated or corrupt data.
pub fn read_tiff(path: &Path) -> Result<Raster, RasterError> {
    let mut d = guarded(path, || open(path))?.with_limits(whole_image_limits());
    let i = guarded(path, || info(path, &mut d))?;
    let image = guarded(path, || {
        d.read_image().map_err(|e| RasterError::Unsupported {
            path: path.into(),
            message: format!("cannot decode the image data (truncated or corrupt?): {e}"),
        })
    })?;
    let data = match image {
        DecodingResult::U8(v) => v.into_iter().map(u16::from).collect(),
        DecodingResult::U16(v) => v,
        _ => return Err(RasterError::Unsupported { path: path.into(), message: "unexpected sample type".into() }),
    };
    Ok(Raster { width: i.width, height: i.height, bits: i.bits, data })
}

/// Read a whole signed 16-bit grayscale TIFF (SampleFormat 2, as
/// [`crate::BitDepth::I16`] writes): `(width, height, samples)`, row-major.
///
/// # Errors
/// As [`read_tiff`], and an image that is not signed 16-bit.
pub fn read_tiff_i16(path: &Path) -> Result<(u32, u32, Vec<i16>), RasterError> {
    let mut d = guarded(path, || open(path))?.with_limits(whole_image_limits());
    let i = guarded(path, || info(path, &mut d))?;
    let image = guarded(path, || {
        d.read_image().map_err(|e| RasterError::Unsupported {
            path: path.into(),
            message: format!("cannot decode the image data (truncated or corrupt?): {e}"),
        })
    })?;
    match image {
        DecodingResult::I16(v) => Ok((i.width, i.height, v)),
        _ => Err(RasterError::Unsupported { path: path.into(), message: "not a signed 16-bit image".into() }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BitDepth, TiledTiffWriter};

    #[test]
    fn a_whole_image_over_the_decoders_default_limit_is_read() {
        // 11 700 x 11 700 16-bit: 274 MB of samples, over the tiff crate's
        // default 256 MiB (a constant image: a small deflated file)
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.tif");
        let n = 11_700u32;
        let mut tw = TiledTiffWriter::create(&p, n, n, 512, BitDepth::U16, "{}").unwrap();
        tw.write_all_u16(|r, c| if r == n - 1 && c == n - 1 { 7 } else { 1234 }).unwrap();
        tw.finish().unwrap();
        // the default limits refuse it (what read_tiff did before)
        assert!(open(&p).unwrap().read_image().is_err());
        let r = read_tiff(&p).unwrap();
        assert_eq!((r.width, r.height, r.bits), (n, n, 16));
        assert_eq!((r.get(0, 0), r.get(n - 1, n - 2), r.get(n - 1, n - 1)), (1234, 1234, 7));
    }

    #[test]
    fn tiles_written_out_of_order_read_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        for depth in [BitDepth::U8, BitDepth::U16] {
            let p = dir.path().join(format!("t{}.tif", depth.bytes()));
            let (w, h, t) = (300u32, 70u32, 32u32);
            let value = |r: u32, c: u32| ((r * 7 + c * 3) % if depth == BitDepth::U8 { 256 } else { 65536 }) as u16;
            let mut tw = TiledTiffWriter::create(&p, w, h, t, depth, "{\"test\":1}").unwrap();
            let (nx, ny) = tw.tiles();
            // column bands first, as a line-scan renderer does
            for tx in (0..nx).rev() {
                for ty in 0..ny {
                    let mut s = vec![0u16; (t * t) as usize];
                    for r in 0..t {
                        for c in 0..t {
                            let (rr, cc) = (ty * t + r, tx * t + c);
                            if rr < h && cc < w {
                                s[(r * t + c) as usize] = value(rr, cc);
                            }
                        }
                    }
                    tw.write_tile_u16(tx, ty, &s).unwrap();
                }
            }
            assert!(tw.write_tile_u16(0, 0, &vec![0; (t * t) as usize]).is_err(), "a tile twice");
            tw.finish().unwrap();
            let r = read_tiff(&p).unwrap();
            assert_eq!((r.width, r.height, r.bits as usize), (w, h, 8 * depth.bytes()));
            for row in 0..h {
                for col in 0..w {
                    assert_eq!(r.get(row, col), value(row, col));
                }
            }
        }
    }

    #[test]
    fn signed_tiles_with_nodata_read_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.tif");
        let (w, h) = (40u32, 20u32);
        let value = |r: u32, c: u32| if r == 3 { i16::MIN } else { (r as i16 - 10) * 100 + c as i16 };
        let mut tw = TiledTiffWriter::create(&p, w, h, 16, BitDepth::I16, "signed").unwrap();
        tw.set_nodata(i16::MIN as i64);
        let (nx, ny) = tw.tiles();
        for ty in 0..ny {
            for tx in 0..nx {
                let s: Vec<i16> = (0..256u32)
                    .map(|q| {
                        let (r, c) = (ty * 16 + q / 16, tx * 16 + q % 16);
                        if r < h && c < w {
                            value(r, c)
                        } else {
                            0
                        }
                    })
                    .collect();
                tw.write_tile_i16(tx, ty, &s).unwrap();
            }
        }
        tw.finish().unwrap();
        let (rw, rh, v) = read_tiff_i16(&p).unwrap();
        assert_eq!((rw, rh), (w, h));
        for r in 0..h {
            for c in 0..w {
                assert_eq!(v[(r * w + c) as usize], value(r, c));
            }
        }
        assert!(read_tiff(&p).is_err(), "the unsigned reader refuses signed data");
        let b = std::fs::read(&p).unwrap();
        assert!(b.windows(7).any(|x| x == b"-32768\0"), "GDAL_NODATA");
    }

    #[test]
    fn bigtiff_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.tif");
        let mut w = TiledTiffWriter::create_with(&p, 100, 40, 16, BitDepth::U16, "big", true).unwrap();
        let (nx, ny) = w.tiles();
        for ty in 0..ny {
            for tx in 0..nx {
                let s: Vec<u16> = (0..256).map(|q| (tx * 1000 + ty * 100 + q % 16) as u16).collect();
                w.write_tile_u16(tx, ty, &s).unwrap();
            }
        }
        w.finish().unwrap();
        let b = std::fs::read(&p).unwrap();
        assert_eq!(&b[..4], &[b'I', b'I', 43, 0], "a BigTIFF header");
        let r = read_tiff(&p).unwrap();
        assert_eq!((r.width, r.height), (100, 40));
        assert_eq!(r.get(17, 35), (2 * 1000 + 100 + 3) as u16);
    }

    #[test]
    fn unfinished_writer_leaves_nothing_and_bad_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.tif");
        {
            let _w = TiledTiffWriter::create(&p, 64, 64, 32, BitDepth::U8, "").unwrap();
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        std::fs::write(&p, b"not a tiff").unwrap();
        let e = read_tiff(&p).unwrap_err().to_string();
        assert!(e.contains("x.tif") && e.contains("not a readable TIFF"), "{e}");
    }
}
