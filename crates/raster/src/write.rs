use crate::RasterError;
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use tunnelrecon_core::AtomicFile;

/// Sample size of a grayscale raster.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BitDepth {
    /// 8 bit
    U8,
    /// 16 bit
    U16,
    /// 16 bit signed (SampleFormat 2), e.g. deviations in mm; samples are
    /// given to [`TiledTiffWriter::write_tile_i16`]
    I16,
    /// 32-bit float (SampleFormat 3), e.g. changes in mm; samples are given
    /// to [`TiledTiffWriter::write_tile_f32`]
    F32,
}

impl BitDepth {
    /// Bytes per sample.
    pub fn bytes(self) -> usize {
        match self {
            BitDepth::U8 => 1,
            BitDepth::U16 | BitDepth::I16 => 2,
            BitDepth::F32 => 4,
        }
    }
    /// Largest sample value.
    pub fn max_value(self) -> f64 {
        match self {
            BitDepth::U8 => 255.0,
            BitDepth::U16 => 65535.0,
            BitDepth::I16 => 32767.0,
            BitDepth::F32 => f32::MAX as f64,
        }
    }
}

/// Streaming writer of a tiled grayscale TIFF. Written to a temporary file
/// beside the target and renamed by [`TiledTiffWriter::finish`]; dropped
/// unfinished, the temporary is removed.
pub struct TiledTiffWriter {
    target: PathBuf,
    out: AtomicFile,
    width: u32,
    height: u32,
    tile: u32,
    depth: BitDepth,
    big: bool,
    offsets: Vec<u64>,
    pos: u64,
    description: String,
    nodata: Option<i64>,
}

const TAG_GDAL_NODATA: u16 = 42113;
const TAG_WIDTH: u16 = 256;
const TAG_HEIGHT: u16 = 257;
const TAG_BITS: u16 = 258;
const TAG_COMPRESSION: u16 = 259;
const TAG_PHOTOMETRIC: u16 = 262;
const TAG_DESCRIPTION: u16 = 270;
const TAG_SAMPLES: u16 = 277;
const TAG_PLANAR: u16 = 284;
const TAG_SOFTWARE: u16 = 305;
const TAG_TILE_WIDTH: u16 = 322;
const TAG_TILE_LENGTH: u16 = 323;
const TAG_TILE_OFFSETS: u16 = 324;
const TAG_TILE_BYTES: u16 = 325;
const TAG_SAMPLE_FORMAT: u16 = 339;

impl TiledTiffWriter {
    /// Start a `width` x `height` image with square tiles of `tile` pixels
    /// (a multiple of 16). `description` goes into ImageDescription.
    ///
    /// # Errors
    /// The folder is not writable, or a size is zero.
    pub fn create(
        path: &Path,
        width: u32,
        height: u32,
        tile: u32,
        depth: BitDepth,
        description: &str,
    ) -> Result<Self, RasterError> {
        Self::create_with(path, width, height, tile, depth, description, false)
    }

    /// [`TiledTiffWriter::create`], BigTIFF even when the file would fit a
    /// classic TIFF (`force_big`).
    ///
    /// # Errors
    /// As [`TiledTiffWriter::create`].
    pub fn create_with(
        path: &Path,
        width: u32,
        height: u32,
        tile: u32,
        depth: BitDepth,
        description: &str,
        force_big: bool,
    ) -> Result<Self, RasterError> {
        if width == 0 || height == 0 || tile == 0 || !tile.is_multiple_of(16) {
            return Err(RasterError::Usage {
                path: path.into(),
                message: format!(
                    "image {width} x {height}, tile {tile}: sizes must be positive and tiles a multiple of 16"
                ),
            });
        }
        let out = AtomicFile::create(path).map_err(|source| RasterError::Io { path: path.into(), source })?;
        let tiles = (width.div_ceil(tile) * height.div_ceil(tile)) as usize;
        let tile_bytes = (tile as u64).pow(2) * depth.bytes() as u64;
        let big = force_big || tiles as u64 * tile_bytes + 1_000_000 + 16 * tiles as u64 > u32::MAX as u64;
        let mut w = TiledTiffWriter {
            target: path.into(),
            out,
            width,
            height,
            tile,
            depth,
            big,
            offsets: vec![0; tiles],
            pos: 0,
            description: description.to_string(),
            nodata: None,
        };
        // header with a placeholder for the first IFD offset
        let header: Vec<u8> = if big {
            [b"II".as_slice(), &43u16.to_le_bytes(), &8u16.to_le_bytes(), &0u16.to_le_bytes(), &0u64.to_le_bytes()]
                .concat()
        } else {
            [b"II".as_slice(), &42u16.to_le_bytes(), &0u32.to_le_bytes()].concat()
        };
        w.put(&header)?;
        Ok(w)
    }

    /// Write every tile from `value(row, col)` (padding beyond the edges
    /// 0), row of tiles by row of tiles: an image given by a function (test
    /// images, synthetic targets).
    ///
    /// # Errors
    /// As [`TiledTiffWriter::write_tile_u16`].
    pub fn write_all_u16(&mut self, value: impl Fn(u32, u32) -> u16) -> Result<(), RasterError> {
        let (nx, ny) = self.tiles();
        let t = self.tile;
        for ty in 0..ny {
            for tx in 0..nx {
                let s: Vec<u16> = (0..t * t)
                    .map(|q| {
                        let (r, c) = (ty * t + q / t, tx * t + q % t);
                        if r < self.height && c < self.width {
                            value(r, c)
                        } else {
                            0
                        }
                    })
                    .collect();
                self.write_tile_u16(tx, ty, &s)?;
            }
        }
        Ok(())
    }

    /// Tiles across and down.
    pub fn tiles(&self) -> (u32, u32) {
        (self.width.div_ceil(self.tile), self.height.div_ceil(self.tile))
    }

    /// Tile size (px).
    pub fn tile_size(&self) -> u32 {
        self.tile
    }

    fn err(&self, source: std::io::Error) -> RasterError {
        RasterError::Io { path: self.target.clone(), source }
    }

    fn put(&mut self, b: &[u8]) -> Result<(), RasterError> {
        if let Err(e) = self.out.writer().write_all(b) {
            return Err(RasterError::Io { path: self.target.clone(), source: e });
        }
        self.pos += b.len() as u64;
        Ok(())
    }

    /// Write tile (`tx`, `ty`): `tile * tile` samples in row-major order
    /// (samples beyond the image edge are padding). Each tile once.
    ///
    /// # Errors
    /// A tile out of range or written twice, a wrong sample count, I/O.
    pub fn write_tile_u16(&mut self, tx: u32, ty: u32, samples: &[u16]) -> Result<(), RasterError> {
        let mut bytes = Vec::with_capacity(samples.len() * self.depth.bytes());
        match self.depth {
            BitDepth::U16 | BitDepth::I16 => samples.iter().for_each(|v| bytes.extend_from_slice(&v.to_le_bytes())),
            BitDepth::U8 => bytes.extend(samples.iter().map(|v| (*v).min(255) as u8)),
            BitDepth::F32 => samples.iter().for_each(|v| bytes.extend_from_slice(&f32::from(*v).to_le_bytes())),
        }
        self.write_tile_bytes(tx, ty, &bytes, samples.len())
    }

    /// [`TiledTiffWriter::write_tile_u16`] for a signed image ([`BitDepth::I16`]).
    ///
    /// # Errors
    /// As `write_tile_u16`, and an image that is not signed.
    pub fn write_tile_i16(&mut self, tx: u32, ty: u32, samples: &[i16]) -> Result<(), RasterError> {
        if self.depth != BitDepth::I16 {
            return Err(RasterError::Usage {
                path: self.target.clone(),
                message: format!("signed samples for a {:?} image", self.depth),
            });
        }
        let bytes: Vec<u8> = samples.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.write_tile_bytes(tx, ty, &bytes, samples.len())
    }

    /// [`TiledTiffWriter::write_tile_u16`] for a float image ([`BitDepth::F32`]).
    ///
    /// # Errors
    /// As `write_tile_u16`, and an image that is not float.
    pub fn write_tile_f32(&mut self, tx: u32, ty: u32, samples: &[f32]) -> Result<(), RasterError> {
        if self.depth != BitDepth::F32 {
            return Err(RasterError::Usage {
                path: self.target.clone(),
                message: format!("float samples for a {:?} image", self.depth),
            });
        }
        let bytes: Vec<u8> = samples.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.write_tile_bytes(tx, ty, &bytes, samples.len())
    }

    /// Write the GDAL_NODATA tag (42113) with this value, so that GIS
    /// readers leave those samples out.
    pub fn set_nodata(&mut self, value: i64) {
        self.nodata = Some(value);
    }

    fn write_tile_bytes(&mut self, tx: u32, ty: u32, bytes: &[u8], n: usize) -> Result<(), RasterError> {
        let (nx, ny) = self.tiles();
        if tx >= nx || ty >= ny || n != (self.tile * self.tile) as usize {
            return Err(RasterError::Usage {
                path: self.target.clone(),
                message: format!(
                    "tile ({tx}, {ty}) with {n} samples: out of range or not {} x {}",
                    self.tile, self.tile
                ),
            });
        }
        let idx = (ty * nx + tx) as usize;
        if self.offsets[idx] != 0 {
            return Err(RasterError::Usage {
                path: self.target.clone(),
                message: format!("tile ({tx}, {ty}) written twice"),
            });
        }
        self.offsets[idx] = self.pos;
        self.put(bytes)
    }

    /// Write the directory, sync and rename into place. Tiles never written
    /// are zeros.
    ///
    /// # Errors
    /// I/O (a full disk).
    pub fn finish(mut self) -> Result<(), RasterError> {
        let tile_bytes = (self.tile as u64).pow(2) * self.depth.bytes() as u64;
        // unwritten tiles: one shared zero tile
        if self.offsets.contains(&0) {
            let zero_at = self.pos;
            self.put(&vec![0u8; tile_bytes as usize])?;
            for o in self.offsets.iter_mut().filter(|o| **o == 0) {
                *o = zero_at;
            }
        }
        if !self.pos.is_multiple_of(2) {
            self.put(&[0])?;
        }
        let mut desc = self.description.clone().into_bytes();
        desc.push(0);
        let software = format!("tunnelrecon {}\0", env!("CARGO_PKG_VERSION")).into_bytes();
        // out-of-line data: descriptions and the offset/byte-count arrays
        let desc_at = self.pos;
        self.put(&desc)?;
        let soft_at = self.pos;
        self.put(&software)?;
        if !self.pos.is_multiple_of(2) {
            self.put(&[0])?;
        }
        let nodata = self.nodata.map(|v| format!("{v}\0").into_bytes());
        let nodata_at = self.pos;
        if let Some(b) = &nodata {
            self.put(b)?;
            if !self.pos.is_multiple_of(2) {
                self.put(&[0])?;
            }
        }
        let n = self.offsets.len();
        let offsets_at = self.pos;
        let offsets = self.offsets.clone();
        for o in &offsets {
            if self.big {
                self.put(&o.to_le_bytes())?;
            } else {
                self.put(&(*o as u32).to_le_bytes())?;
            }
        }
        let counts_at = self.pos;
        for _ in 0..n {
            if self.big {
                self.put(&tile_bytes.to_le_bytes())?;
            } else {
                self.put(&(tile_bytes as u32).to_le_bytes())?;
            }
        }
        // the IFD: (tag, type, count, value-or-offset); types 2 ASCII, 3 SHORT, 4 LONG, 16 LONG8
        let long = if self.big { 16u16 } else { 4u16 };
        let mut entries: Vec<(u16, u16, u64, u64)> = vec![
            (TAG_WIDTH, 4, 1, self.width as u64),
            (TAG_HEIGHT, 4, 1, self.height as u64),
            (TAG_BITS, 3, 1, 8 * self.depth.bytes() as u64),
            (TAG_COMPRESSION, 3, 1, 1),
            (TAG_PHOTOMETRIC, 3, 1, 1),
            (TAG_DESCRIPTION, 2, desc.len() as u64, desc_at),
            (TAG_SAMPLES, 3, 1, 1),
            (TAG_PLANAR, 3, 1, 1),
            (TAG_SOFTWARE, 2, software.len() as u64, soft_at),
            (TAG_TILE_WIDTH, 4, 1, self.tile as u64),
            (TAG_TILE_LENGTH, 4, 1, self.tile as u64),
            (TAG_TILE_OFFSETS, long, n as u64, offsets_at),
            (TAG_TILE_BYTES, long, n as u64, counts_at),
            (
                TAG_SAMPLE_FORMAT,
                3,
                1,
                match self.depth {
                    BitDepth::I16 => 2,
                    BitDepth::F32 => 3,
                    BitDepth::U8 | BitDepth::U16 => 1,
                },
            ),
        ];
        if let Some(b) = &nodata {
            entries.push((TAG_GDAL_NODATA, 2, b.len() as u64, nodata_at));
        }
        let ifd_at = self.pos;
        let inline = if self.big { 8 } else { 4 };
        let mut ifd = Vec::new();
        if self.big {
            ifd.extend_from_slice(&(entries.len() as u64).to_le_bytes());
        } else {
            ifd.extend_from_slice(&(entries.len() as u16).to_le_bytes());
        }
        for (tag, ty, count, value) in &entries {
            ifd.extend_from_slice(&tag.to_le_bytes());
            ifd.extend_from_slice(&ty.to_le_bytes());
            let size = match ty {
                2 => 1,
                3 => 2,
                4 => 4,
                _ => 8,
            } * *count;
            if self.big {
                ifd.extend_from_slice(&count.to_le_bytes());
            } else {
                ifd.extend_from_slice(&(*count as u32).to_le_bytes());
            }
            // values that fit are stored inline (left-justified), else an offset
            let mut field = vec![0u8; inline];
            if size <= inline as u64 && *ty != 2 {
                match ty {
                    3 => field[..2].copy_from_slice(&(*value as u16).to_le_bytes()),
                    4 => field[..4].copy_from_slice(&(*value as u32).to_le_bytes()),
                    _ => field[..8].copy_from_slice(&value.to_le_bytes()),
                }
            } else if self.big {
                field.copy_from_slice(&value.to_le_bytes());
            } else {
                field.copy_from_slice(&(*value as u32).to_le_bytes());
            }
            ifd.extend_from_slice(&field);
        }
        ifd.extend_from_slice(&vec![0u8; inline]); // no next IFD
        self.put(&ifd)?;
        let patch = (|| {
            let out = self.out.writer();
            out.flush()?;
            let f = out.get_mut();
            if self.big {
                f.seek(SeekFrom::Start(8))?;
                f.write_all(&ifd_at.to_le_bytes())?;
            } else {
                f.seek(SeekFrom::Start(4))?;
                f.write_all(&(ifd_at as u32).to_le_bytes())?;
            }
            f.flush()
        })();
        patch.map_err(|e| self.err(e))?;
        // synced, closed and renamed
        self.out.commit().map_err(|source| RasterError::Io { path: self.target, source })
    }
}

/// Write an 8-bit grayscale PNG (for previews), atomically.
///
/// # Errors
/// I/O, or a data length that is not `width * height`.
pub fn write_png_gray8(path: &Path, width: u32, height: u32, data: &[u8]) -> Result<(), RasterError> {
    if data.len() != (width as usize) * (height as usize) {
        return Err(RasterError::Usage {
            path: path.into(),
            message: format!("{} samples for {width} x {height}", data.len()),
        });
    }
    let io = |source| RasterError::Io { path: path.into(), source };
    let mut file = AtomicFile::create(path).map_err(io)?;
    {
        let mut enc = png::Encoder::new(file.writer(), width, height);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(|e| RasterError::Usage { path: path.into(), message: e.to_string() })?;
        w.write_image_data(data).map_err(|e| RasterError::Usage { path: path.into(), message: e.to_string() })?;
        w.finish().map_err(|e| RasterError::Usage { path: path.into(), message: e.to_string() })?;
    }
    // a failure above drops `file`, which removes the temporary
    file.commit().map_err(io)
}

/// Write an 8-bit RGB PNG (for previews in colour), atomically.
///
/// # Errors
/// I/O, or a data length that is not `3 * width * height`.
pub fn write_png_rgb8(path: &Path, width: u32, height: u32, data: &[u8]) -> Result<(), RasterError> {
    if data.len() != 3 * (width as usize) * (height as usize) {
        return Err(RasterError::Usage {
            path: path.into(),
            message: format!("{} bytes for {width} x {height} RGB", data.len()),
        });
    }
    let io = |source| RasterError::Io { path: path.into(), source };
    let mut file = AtomicFile::create(path).map_err(io)?;
    {
        let mut enc = png::Encoder::new(file.writer(), width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(|e| RasterError::Usage { path: path.into(), message: e.to_string() })?;
        w.write_image_data(data).map_err(|e| RasterError::Usage { path: path.into(), message: e.to_string() })?;
        w.finish().map_err(|e| RasterError::Usage { path: path.into(), message: e.to_string() })?;
    }
    file.commit().map_err(io)
}
