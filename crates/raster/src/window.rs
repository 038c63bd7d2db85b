//! Windows of a tiled (or striped) grayscale TIFF, decoding only the chunks
//! (tiles or strips) the window touches: the viewer's tiles and the
//! measurements on a 20 000 x 24 000 px orthophoto never decode the whole
//! image.

use crate::read::{guarded, info, open};
use crate::{RasterError, TiffInfo};
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use tiff::decoder::{Decoder, DecodingResult};

/// An open TIFF whose windows are read chunk by chunk (the checks of
/// [`crate::read_tiff`] done once, at [`TiffWindows::open`]).
pub struct TiffWindows {
    path: PathBuf,
    decoder: Decoder<BufReader<File>>,
    info: TiffInfo,
    /// chunk (tile or strip) width and height
    chunk: (u32, u32),
}

impl std::fmt::Debug for TiffWindows {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TiffWindows").field("path", &self.path).field("info", &self.info).finish()
    }
}

impl TiffWindows {
    /// Open `path` (one grayscale band of 8 or 16 bit).
    ///
    /// # Errors
    /// As [`crate::tiff_info`].
    pub fn open(path: &Path) -> Result<Self, RasterError> {
        guarded(path, || {
            let mut decoder = open(path)?;
            let info = info(path, &mut decoder)?;
            let chunk = decoder.chunk_dimensions();
            if chunk.0 == 0 || chunk.1 == 0 {
                return Err(RasterError::Unsupported { path: path.into(), message: "a chunk of zero size".into() });
            }
            Ok(TiffWindows { path: path.into(), decoder, info, chunk })
        })
    }

    /// Size and depth.
    pub fn info(&self) -> TiffInfo {
        self.info
    }

    /// The chunk size (tile width and height; a strip is the image's width).
    pub fn chunk_size(&self) -> (u32, u32) {
        self.chunk
    }

    /// The `rows` x `cols` samples from (`row0`, `col0`), row-major; samples
    /// outside the image are `0` (no data). Only the chunks the window
    /// touches are decoded.
    ///
    /// # Errors
    /// Truncated or corrupt chunk data.
    pub fn read_window(&mut self, row0: i64, col0: i64, rows: u32, cols: u32) -> Result<Vec<u16>, RasterError> {
        let mut out = vec![0u16; rows as usize * cols as usize];
        let (w, h) = (self.info.width as i64, self.info.height as i64);
        let (r_from, r_to) = (row0.max(0), (row0 + rows as i64).min(h));
        let (c_from, c_to) = (col0.max(0), (col0 + cols as i64).min(w));
        if r_from >= r_to || c_from >= c_to {
            return Ok(out);
        }
        let (cw, ch) = (self.chunk.0 as i64, self.chunk.1 as i64);
        let across = (w + cw - 1) / cw;
        for cy in r_from / ch..=(r_to - 1) / ch {
            for cx in c_from / cw..=(c_to - 1) / cw {
                let index = (cy * across + cx) as u32;
                let (data_w, samples) = self.chunk_samples(index)?;
                let (y0, x0) = (cy * ch, cx * cw);
                let (ca, cb) = (c_from.max(x0), c_to.min(x0 + cw));
                for r in r_from.max(y0)..r_to.min(y0 + ch) {
                    let (src, dst) =
                        (((r - y0) * data_w + (ca - x0)) as usize, ((r - row0) * cols as i64 + (ca - col0)) as usize);
                    let n = (cb - ca) as usize;
                    if cb - x0 <= data_w && src + n <= samples.len() {
                        // the row's run in one copy
                        out[dst..dst + n].copy_from_slice(&samples[src..src + n]);
                        continue;
                    }
                    for c in ca..cb {
                        let s = samples.get(((r - y0) * data_w + (c - x0)) as usize).copied().unwrap_or(0);
                        out[((r - row0) * cols as i64 + (c - col0)) as usize] = s;
                    }
                }
            }
        }
        Ok(out)
    }

    /// One chunk's samples and its data width.
    fn chunk_samples(&mut self, index: u32) -> Result<(i64, Vec<u16>), RasterError> {
        let path = self.path.clone();
        let decoder = &mut self.decoder;
        guarded(&path, || {
            let data_w = decoder.chunk_data_dimensions(index).0 as i64;
            let samples = match decoder.read_chunk(index) {
                Ok(DecodingResult::U8(v)) => v.into_iter().map(u16::from).collect(),
                Ok(DecodingResult::U16(v)) => v,
                Ok(_) => {
                    return Err(RasterError::Unsupported {
                        path: path.clone(),
                        message: "unexpected sample type".into(),
                    })
                }
                Err(e) => {
                    return Err(RasterError::Unsupported {
                        path: path.clone(),
                        message: format!("cannot decode chunk {index} (truncated or corrupt?): {e}"),
                    })
                }
            };
            Ok((data_w, samples))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{read_tiff, BitDepth, TiledTiffWriter};

    /// The oracle: the whole image read by `read_tiff`, cut by hand.
    #[test]
    fn windows_equal_the_whole_image_cut() {
        let dir = tempfile::tempdir().unwrap();
        for (depth, big) in [(BitDepth::U8, false), (BitDepth::U16, false), (BitDepth::U16, true)] {
            let p = dir.path().join(format!("w{}{big}.tif", depth.bytes()));
            let (w, h, t) = (150u32, 70u32, 32u32);
            let modulus = if depth == BitDepth::U8 { 256 } else { 65536 };
            let value = |r: u32, c: u32| ((r * 131 + c * 7 + 1) % modulus) as u16;
            let mut tw = TiledTiffWriter::create_with(&p, w, h, t, depth, "w", big).unwrap();
            tw.write_all_u16(value).unwrap();
            tw.finish().unwrap();
            let whole = read_tiff(&p).unwrap();
            let mut win = TiffWindows::open(&p).unwrap();
            assert_eq!(win.chunk_size(), (t, t));
            for (r0, c0, rows, cols) in
                [(0i64, 0i64, 70u32, 150u32), (-5, -9, 20, 30), (31, 63, 40, 90), (60, 140, 30, 30)]
            {
                let got = win.read_window(r0, c0, rows, cols).unwrap();
                for r in 0..rows as i64 {
                    for c in 0..cols as i64 {
                        let (rr, cc) = (r0 + r, c0 + c);
                        let want = if rr >= 0 && cc >= 0 && rr < h as i64 && cc < w as i64 {
                            whole.get(rr as u32, cc as u32)
                        } else {
                            0
                        };
                        assert_eq!(got[(r * cols as i64 + c) as usize], want, "({rr}, {cc})");
                    }
                }
            }
            assert!(win.read_window(500, 500, 4, 4).unwrap().iter().all(|&v| v == 0));
        }
    }
}
