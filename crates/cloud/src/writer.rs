use crate::reader::Format;
use crate::{CloudError, PointChunk};
use std::path::Path;

/// Storage type of an extra per-point dimension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExtraType {
    /// unsigned 8 bit
    U8,
    /// unsigned 16 bit
    U16,
    /// unsigned 32 bit
    U32,
    /// signed 32 bit
    I32,
    /// 32-bit float
    F32,
    /// 64-bit float
    F64,
}

impl ExtraType {
    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            ExtraType::U8 => 1,
            ExtraType::U16 => 2,
            ExtraType::U32 | ExtraType::I32 | ExtraType::F32 => 4,
            ExtraType::F64 => 8,
        }
    }
    /// LAS 1.4 Extra Bytes data type code.
    pub fn las_code(self) -> u8 {
        match self {
            ExtraType::U8 => 1,
            ExtraType::U16 => 3,
            ExtraType::U32 => 5,
            ExtraType::I32 => 6,
            ExtraType::F32 => 9,
            ExtraType::F64 => 10,
        }
    }
    /// PLY property type name.
    pub fn ply_name(self) -> &'static str {
        match self {
            ExtraType::U8 => "uchar",
            ExtraType::U16 => "ushort",
            ExtraType::U32 => "uint",
            ExtraType::I32 => "int",
            ExtraType::F32 => "float",
            ExtraType::F64 => "double",
        }
    }
}

/// Write one value little-endian; returns the bytes written.
pub(crate) fn encode_extra(ty: ExtraType, v: f64, out: &mut [u8]) -> usize {
    match ty {
        ExtraType::U8 => out[0] = v.round().clamp(0.0, u8::MAX as f64) as u8,
        ExtraType::U16 => out[..2].copy_from_slice(&(v.round().clamp(0.0, u16::MAX as f64) as u16).to_le_bytes()),
        ExtraType::U32 => out[..4].copy_from_slice(&(v.round().clamp(0.0, u32::MAX as f64) as u32).to_le_bytes()),
        ExtraType::I32 => {
            out[..4].copy_from_slice(&(v.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32).to_le_bytes())
        }
        ExtraType::F32 => out[..4].copy_from_slice(&(v as f32).to_le_bytes()),
        ExtraType::F64 => out[..8].copy_from_slice(&v.to_le_bytes()),
    }
    ty.size()
}

/// An extra per-point dimension (a LAS Extra Bytes field, a PLY property,
/// an XYZ column).
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraDim {
    /// name (at most 32 bytes in LAS), e.g. `c2c_distance`
    pub name: String,
    /// storage type
    pub ty: ExtraType,
    /// description (at most 32 bytes in LAS)
    pub description: String,
}

impl ExtraDim {
    /// A new extra dimension.
    pub fn new(name: &str, ty: ExtraType, description: &str) -> Self {
        ExtraDim { name: name.into(), ty, description: description.into() }
    }
}

/// Options of [`create`].
#[derive(Debug, Clone)]
pub struct WriteOptions {
    /// extra dimensions, in order; each [`CloudWriter::write`] gives one column per dimension
    pub extras: Vec<ExtraDim>,
    /// LAS coordinate resolution (default 0.0001 m)
    pub scale_m: f64,
    /// LAS offset; default: the first point rounded to the metre
    pub offset: Option<[f64; 3]>,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions { extras: Vec::new(), scale_m: 1e-4, offset: None }
    }
}

/// A sink of points, written a chunk at a time, committed by `finish`.
pub trait CloudWriter: Send {
    /// Append a chunk; `extras` holds one column (chunk length) per extra dimension.
    ///
    /// # Errors
    /// I/O errors, a coordinate that the format cannot hold.
    fn write(&mut self, chunk: &PointChunk, extras: &[&[f64]]) -> Result<(), CloudError>;
    /// Close, sync and rename into place; returns the points written.
    ///
    /// # Errors
    /// I/O errors (a full disk).
    fn finish(self: Box<Self>) -> Result<u64, CloudError>;
}

/// Create a writer by extension: .las, .laz (LAS 1.4, point format 6, Extra
/// Bytes), .ply (binary little endian), .xyz/.txt/.csv (ASCII).
///
/// # Errors
/// An unsupported extension (E57 is read-only) or an unwritable folder.
pub fn create(path: &Path, opts: WriteOptions) -> Result<Box<dyn CloudWriter>, CloudError> {
    for d in &opts.extras {
        if d.name.len() > 32 || d.name.is_empty() {
            return Err(CloudError::invalid(
                path,
                None,
                format!("extra dimension name {:?} must be 1-32 bytes", d.name),
            ));
        }
    }
    Ok(match Format::of(path)? {
        Format::Las => Box::new(crate::las_io::LasWriter::create(path, false, opts)?),
        Format::Laz => Box::new(crate::las_io::LasWriter::create(path, true, opts)?),
        Format::Ply => Box::new(crate::ply::PlyWriter::create(path, opts)?),
        Format::Xyz => Box::new(crate::xyz::XyzWriter::create(path, opts)?),
        Format::E57 => {
            return Err(CloudError::UnsupportedFormat {
                path: path.to_path_buf(),
                ext: "e57 (reading only; write .las, .laz, .ply or .xyz)".into(),
            })
        }
    })
}
