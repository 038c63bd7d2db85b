//! LAS/LAZ through the `las` crate (LASzip via `laz`, decoded in parallel).

use crate::writer::{encode_extra, CloudWriter, WriteOptions};
use crate::{CloudError, CloudReader, PointChunk};
use las::{Builder, PointData, PointDataBuilder, Reader, Transform, Vector, Version, Vlr, Writer};
use rayon::prelude::*;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use tunnelrecon_core::{AtomicFile, TempPath};

pub(crate) struct LasReader {
    path: PathBuf,
    reader: Reader,
    total: u64,
    done: u64,
    buf: PointData,
}

fn las_err(path: &Path, e: las::Error) -> CloudError {
    match e {
        las::Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            CloudError::invalid(path, None, "unexpected end of file: the LAS/LAZ file is truncated or corrupt")
        }
        las::Error::Io(io) => CloudError::io(path, io),
        other => CloudError::invalid(path, None, format!("not a valid LAS/LAZ file: {other}")),
    }
}

/// Check what the header announces against the file's size before the
/// `las` and `laz` crates allocate for it: every VLR and EVLR, and the LAZ
/// chunk table, must fit in the file. (Found by fuzzing: a header announcing
/// a 2^58-byte EVLR or 2^32 chunks made the readers abort on allocation.)
fn precheck(path: &Path, len: u64) -> Result<(), CloudError> {
    use std::io::{Read, Seek, SeekFrom};
    let bad = |m: String| CloudError::invalid(path, None, m);
    let mut f = File::open(path).map_err(|e| CloudError::io(path, e))?;
    let mut h = [0u8; 375];
    let n = f.read(&mut h).map_err(|e| CloudError::io(path, e))?;
    if n < 227 || &h[..4] != b"LASF" {
        return Err(bad("no LAS signature (LASF) at the start: not a LAS/LAZ file".into()));
    }
    let u16_at = |o: usize| u16::from_le_bytes([h[o], h[o + 1]]) as u64;
    let u32_at = |o: usize| u32::from_le_bytes([h[o], h[o + 1], h[o + 2], h[o + 3]]) as u64;
    let u64_at = |o: usize| u64::from_le_bytes(std::array::from_fn(|i| h[o + i]));
    let header_size = u16_at(94);
    let offset_to_points = u32_at(96);
    let n_vlrs = u32_at(100);
    let compressed = h[104] & 0x80 != 0 || h[104] & 0x40 != 0;
    if header_size < 227 || header_size > len || offset_to_points > len || offset_to_points < header_size {
        return Err(bad(format!(
            "header size {header_size} / offset to the points {offset_to_points} do not fit a {len}-byte file: truncated or corrupt"
        )));
    }
    // VLRs: 54-byte headers, each followed by its record
    let mut at = header_size;
    let mut laszip_vlr = None;
    for k in 0..n_vlrs {
        let mut v = [0u8; 54];
        f.seek(SeekFrom::Start(at)).and_then(|_| f.read_exact(&mut v)).map_err(|_| {
            bad(format!("VLR {k} of {n_vlrs} starts at byte {at}, beyond the end of the file: truncated or corrupt"))
        })?;
        let rec = u16::from_le_bytes([v[20], v[21]]) as u64;
        // the LASzip VLR (`las` hands `laz` the first), checked with the chunks
        if &v[2..16] == b"laszip encoded" && u16::from_le_bytes([v[18], v[19]]) == 22204 && laszip_vlr.is_none() {
            let mut r = vec![0u8; rec as usize];
            f.read_exact(&mut r).map_err(|_| bad("the LASzip VLR is cut short: truncated".into()))?;
            laszip_vlr = Some(r);
        }
        at += 54 + rec;
        if at > offset_to_points {
            return Err(bad(format!(
                "VLR {k} ({rec} bytes) runs past the start of the points (byte {offset_to_points})"
            )));
        }
    }
    // LAS 1.4 EVLRs: 60-byte headers with 64-bit lengths
    let minor = h[25];
    if minor >= 4 && n >= 255 {
        let (start, count) = (u64_at(235), u32_at(243));
        let mut at = start;
        for k in 0..count {
            let mut v = [0u8; 60];
            f.seek(SeekFrom::Start(at)).and_then(|_| f.read_exact(&mut v)).map_err(|_| {
                bad(format!(
                    "EVLR {k} of {count} starts at byte {at}, beyond the end of the file: truncated or corrupt"
                ))
            })?;
            let rec = u64::from_le_bytes(std::array::from_fn(|i| v[20 + i]));
            at = at.saturating_add(60).saturating_add(rec);
            if at > len {
                return Err(bad(format!(
                    "EVLR {k} announces {rec} bytes, more than the file holds: truncated or corrupt"
                )));
            }
        }
    }
    // LAZ: the chunk table and every chunk's layer sizes
    if compressed {
        let vlr = laszip_vlr.ok_or_else(|| bad("compressed points but no LASzip VLR: corrupt".into()))?;
        // LAS 1.4 counts the points in 64 bits
        let points = if minor >= 4 && n >= 255 { u64_at(247) } else { u32_at(107) };
        check_laz_chunks(&mut f, path, len, (offset_to_points, u16_at(105), points), &vlr)?;
    }
    Ok(())
}

/// The largest LAZ chunk decoded, uncompressed: 1 GiB (28 M points of 38
/// bytes; LASzip writes 50 000-point chunks). Found by fuzzing: a chunk size
/// of 3 G points made `laz` 0.13 allocate 115 GB and abort.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// The LAZ point data before `laz` reads it: the offset of the chunk table
/// opens the point data; the table must lie in the file and hold no more
/// chunks than the data between could; each chunk must end inside the file,
/// and in the layered formats (LAS 1.4, point formats 6-10) each chunk's
/// layer sizes must add up to no more than the chunk. (Found by fuzzing: a
/// count of 2^32 chunks aborted on allocation, and a layer announcing 4 GB
/// made `laz` 0.13 allocate the 4 GB before its read failed.) A table of
/// variable-size chunks must count the header's points (`laz` reserves the
/// largest chunk's count in bytes).
fn check_laz_chunks(
    f: &mut File,
    path: &Path,
    len: u64,
    (data_start, record_len, points): (u64, u64, u64),
    vlr_bytes: &[u8],
) -> Result<(), CloudError> {
    use laz::LazItemType as T;
    use std::io::{Read, Seek, SeekFrom};
    let bad = |m: String| CloudError::invalid(path, None, m);
    let i64_at = |f: &mut File, at: SeekFrom| -> Option<i64> {
        let mut o = [0u8; 8];
        f.seek(at).and_then(|_| f.read_exact(&mut o)).ok()?;
        Some(i64::from_le_bytes(o))
    };
    let mut table = i64_at(f, SeekFrom::Start(data_start))
        .ok_or_else(|| bad("no LAZ chunk table offset after the header: truncated".into()))?;
    if table <= data_start as i64 {
        // a writer that could not seek back leaves the offset in the last 8 bytes
        table = i64_at(f, SeekFrom::End(-8)).unwrap_or(-1);
        if table <= data_start as i64 {
            return Ok(()); // no chunk table: `laz` reports it
        }
    }
    let table = table as u64;
    if table.saturating_add(8) > len {
        return Err(bad(format!(
            "the LAZ chunk table at byte {table} is outside the {len}-byte file: truncated or corrupt"
        )));
    }
    let mut t = [0u8; 8];
    f.seek(SeekFrom::Start(table)).and_then(|_| f.read_exact(&mut t)).map_err(|e| CloudError::io(path, e))?;
    let chunks = u32::from_le_bytes([t[4], t[5], t[6], t[7]]) as u64;
    // each chunk opens with one raw point record
    let data = table.saturating_sub(data_start + 8);
    if chunks > data / record_len.max(1) {
        return Err(bad(format!(
            "the LAZ chunk table announces {chunks} chunks, more than the {data} bytes of point data can hold"
        )));
    }
    // the LASzip VLR: items adding up to the point record length (fuzzing:
    // items of size 0 made `laz` divide by zero)
    let vlr = laz::LazVlr::from_buffer(vlr_bytes).map_err(|e| bad(format!("the LASzip VLR: {e}: corrupt")))?;
    let size: u64 = vlr.items().iter().map(|i| i.size() as u64).sum();
    if vlr.items().is_empty() || size != record_len {
        return Err(bad(format!(
            "the LASzip VLR's {} items add up to {size} bytes per point, the header says {record_len}: corrupt",
            vlr.items().len()
        )));
    }
    f.seek(SeekFrom::Start(table)).map_err(|e| CloudError::io(path, e))?;
    let entries = tunnelrecon_core::guard::guarded(|| {
        laz::laszip::ChunkTable::read(&mut std::io::BufReader::new(&mut *f), vlr.uses_variable_size_chunks())
    })
    .and_then(Result::ok)
    .ok_or_else(|| bad("the LAZ chunk table cannot be decoded: corrupt".into()))?;
    if vlr.uses_variable_size_chunks() {
        let counted = entries.as_ref().iter().try_fold(0u64, |s, e| s.checked_add(e.point_count));
        if counted != Some(points) {
            return Err(bad(format!(
                "the LAZ chunk table counts {} points, the header {points}: corrupt",
                counted.map_or("more than 2^64".to_string(), |c| c.to_string())
            )));
        }
    }
    // `laz` decodes a whole chunk at once (fixed-size chunks: the VLR's chunk
    // size, even for a last chunk holding fewer points)
    let largest = if vlr.uses_variable_size_chunks() {
        entries.as_ref().iter().map(|e| e.point_count).max().unwrap_or(0)
    } else {
        vlr.chunk_size() as u64
    };
    if largest.saturating_mul(record_len) > MAX_CHUNK_BYTES {
        return Err(bad(format!(
            "a LAZ chunk of {largest} points x {record_len} bytes is more than the {} MiB this reader decodes at once: \
             corrupt, or re-compress with smaller chunks (LASzip's default is 50000 points)",
            MAX_CHUNK_BYTES >> 20
        )));
    }
    // every item its own size (`laz` reads a chunk's first point by the
    // items' types, so a declared size that differs misplaces the layer
    // sizes), and the layers per item in the layered (version 3/4) formats
    let layered = vlr.items().first().is_some_and(|i| matches!(i.version(), 3 | 4));
    let mut layers = 0u64;
    for item in vlr.items() {
        let (size, n) = match item.item_type() {
            T::Byte(n) => (n, None),
            T::Point10 => (20, None),
            T::GpsTime => (8, None),
            T::RGB12 => (6, None),
            T::WavePacket13 => (29, None),
            T::Point14 => (30, Some(9)),
            T::RGB14 => (6, Some(1)),
            T::RGBNIR14 => (8, Some(2)),
            T::WavePacket14 => (29, Some(1)),
            T::Byte14(n) => (n, Some(n as u64)),
        };
        if item.size() != size {
            return Err(bad(format!(
                "the LASzip item {:?} declares {} bytes, that item has {size}: corrupt",
                item.item_type(),
                item.size()
            )));
        }
        match (layered, n) {
            (true, Some(n)) => layers += n,
            (true, None) => {
                return Err(bad(format!(
                    "the LASzip item {:?} cannot be in a layered (LAS 1.4) LAZ: corrupt",
                    item.item_type()
                )))
            }
            _ => {}
        }
    }
    let layers = layered.then_some(layers);
    let mut at = data_start + 8;
    for (k, e) in entries.as_ref().iter().enumerate() {
        let end = at.saturating_add(e.byte_count);
        if end > table {
            return Err(bad(format!(
                "LAZ chunk {k} ({} bytes from byte {at}) runs past the chunk table at byte {table}: truncated or corrupt",
                e.byte_count
            )));
        }
        if let Some(n) = layers.filter(|_| e.byte_count > 0) {
            let head = record_len + 4 + 4 * n;
            let mut sizes = vec![0u8; 4 * n as usize];
            f.seek(SeekFrom::Start(at + record_len + 4))
                .and_then(|_| f.read_exact(&mut sizes))
                .map_err(|_| bad(format!("LAZ chunk {k} is cut short before its layer sizes: truncated")))?;
            let sum: u64 = sizes.chunks_exact(4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64).sum();
            if head + sum > e.byte_count {
                return Err(bad(format!(
                    "LAZ chunk {k} announces {sum} bytes of layers in a {}-byte chunk: corrupt",
                    e.byte_count
                )));
            }
        }
        at = end;
    }
    Ok(())
}

impl LasReader {
    pub(crate) fn open(path: &Path) -> Result<Self, CloudError> {
        let len = std::fs::metadata(path).map_err(|e| CloudError::io(path, e))?.len();
        if len < 227 {
            return Err(CloudError::invalid(
                path,
                None,
                format!("{len} bytes is shorter than a LAS header (227 bytes): not a LAS/LAZ file, or truncated"),
            ));
        }
        precheck(path, len)?;
        let reader = tunnelrecon_core::guard::guarded(|| Reader::from_path(path))
            .ok_or_else(|| CloudError::invalid(path, None, "the LAS/LAZ reader failed on the header: corrupt"))?
            .map_err(|e| las_err(path, e))?;
        let h = reader.header();
        let total = h.number_of_points();
        if !h.point_format().is_compressed {
            // an uncompressed file must hold every announced record
            let raw = h.clone().into_raw().map_err(|e| las_err(path, e))?;
            let rec = raw.point_data_record_length as u64;
            let start = raw.offset_to_point_data as u64;
            let found = len.saturating_sub(start) / rec.max(1);
            if found < total {
                return Err(CloudError::Truncated { path: path.to_path_buf(), expected: total, found });
            }
        }
        let buf = PointDataBuilder::new().for_header(reader.header()).build();
        Ok(LasReader { path: path.to_path_buf(), reader, total, done: 0, buf })
    }
}

impl CloudReader for LasReader {
    fn path(&self) -> &Path {
        &self.path
    }
    fn len_hint(&self) -> Option<u64> {
        Some(self.total)
    }
    fn read_chunk(&mut self, chunk: &mut PointChunk, max: usize) -> Result<usize, CloudError> {
        chunk.clear();
        let want = (self.total - self.done).min(max as u64);
        if want == 0 {
            return Ok(0);
        }
        // the `laz` decoder can panic on corrupt data (fuzzing: an index out
        // of bounds in its arithmetic decoder): a guarded call makes it an error
        let (reader, buf) = (&mut self.reader, &mut self.buf);
        let n = tunnelrecon_core::guard::guarded(|| reader.fill_points(want, buf))
            .ok_or_else(|| {
                CloudError::invalid(&self.path, None, "the LAZ decoder failed on the compressed points: corrupt data")
            })?
            .map_err(|e| match e {
                las::Error::LasZipError(z) => CloudError::invalid(
                    &self.path,
                    None,
                    format!(
                        "the compressed points from point {} on cannot be decoded: corrupt or cut short ({z})",
                        self.done
                    ),
                ),
                other => las_err(&self.path, other),
            })?;
        if n < want {
            return Err(CloudError::Truncated { path: self.path.clone(), expected: self.total, found: self.done + n });
        }
        chunk.x.extend(self.buf.x());
        chunk.y.extend(self.buf.y());
        chunk.z.extend(self.buf.z());
        chunk.intensity.extend(self.buf.intensity());
        self.done += n;
        Ok(n as usize)
    }
}

/// The LAS 1.4 Extra Bytes VLR (LASF_Spec, record 4): 192 bytes per dimension.
fn extra_bytes_vlr(opts: &WriteOptions) -> Vlr {
    let mut data = Vec::with_capacity(192 * opts.extras.len());
    for d in &opts.extras {
        let mut rec = [0u8; 192];
        rec[2] = d.ty.las_code();
        // options: 0 (no no_data/min/max/scale/offset)
        let name = d.name.as_bytes();
        rec[4..4 + name.len().min(32)].copy_from_slice(&name[..name.len().min(32)]);
        let desc = d.description.as_bytes();
        rec[160..160 + desc.len().min(32)].copy_from_slice(&desc[..desc.len().min(32)]);
        data.extend_from_slice(&rec);
    }
    Vlr { user_id: "LASF_Spec".into(), record_id: 4, description: "Extra Bytes Record".into(), data }
}

pub(crate) struct LasWriter {
    target: PathBuf,
    /// the temporary, until the first chunk fixes the header
    file: Option<AtomicFile>,
    /// its rename, once `las` owns the stream
    pending: Option<TempPath>,
    compress: bool,
    opts: WriteOptions,
    /// from the first chunk on (its first point fixes the offset)
    started: Option<Started>,
    written: u64,
}

/// The `las` writer and the header's point layout.
struct Started {
    writer: Writer<BufWriter<File>>,
    transforms: Vector<Transform>,
    format: las::point::Format,
}

impl LasWriter {
    pub(crate) fn create(path: &Path, compress: bool, opts: WriteOptions) -> Result<Self, CloudError> {
        Ok(LasWriter {
            target: path.to_path_buf(),
            file: Some(AtomicFile::create(path).map_err(|e| CloudError::io(path, e))?),
            pending: None,
            compress,
            opts,
            started: None,
            written: 0,
        })
    }

    fn target(&self) -> PathBuf {
        self.target.clone()
    }

    fn start(&mut self, first: [f64; 3]) -> Result<Started, CloudError> {
        let offset = self.opts.offset.unwrap_or([first[0].round(), first[1].round(), first[2].round()]);
        let s = self.opts.scale_m;
        let transforms = Vector {
            x: Transform { scale: s, offset: offset[0] },
            y: Transform { scale: s, offset: offset[1] },
            z: Transform { scale: s, offset: offset[2] },
        };
        let mut format = las::point::Format::new(6).map_err(|e| las_err(&self.target(), e))?;
        format.extra_bytes = self.opts.extras.iter().map(|d| d.ty.size() as u16).sum();
        format.is_compressed = self.compress;
        let mut b = Builder::from(Version::new(1, 4));
        b.point_format = format;
        b.transforms = transforms;
        b.generating_software = format!("tunnelrecon {}", env!("CARGO_PKG_VERSION"));
        b.system_identifier = "tunnelrecon".into();
        if !self.opts.extras.is_empty() {
            b.vlrs.push(extra_bytes_vlr(&self.opts));
        }
        let header = b.into_header().map_err(|e| las_err(&self.target(), e))?;
        let Some((file, pending)) = self.file.take().map(AtomicFile::into_parts) else {
            return Err(CloudError::invalid(&self.target, None, "internal: the LAS writer was started twice"));
        };
        self.pending = Some(pending);
        let writer = Writer::new(file, header).map_err(|e| las_err(&self.target(), e))?;
        Ok(Started { writer, transforms, format })
    }
}

impl CloudWriter for LasWriter {
    fn write(&mut self, chunk: &PointChunk, extras: &[&[f64]]) -> Result<(), CloudError> {
        if chunk.is_empty() {
            return Ok(());
        }
        let extra_len: usize = self.opts.extras.iter().map(|d| d.ty.size()).sum();
        let target = self.target();
        let types: Vec<_> = self.opts.extras.iter().map(|d| d.ty).collect();
        let st = match self.started.take() {
            Some(st) => st,
            None => self.start(chunk.point(0))?,
        };
        let st = self.started.insert(st);
        let (t, format) = (st.transforms, st.format);
        let rec = 30 + extra_len;
        let mut bytes = vec![0u8; rec * chunk.len()];
        let bad = bytes
            .par_chunks_mut(rec)
            .enumerate()
            .map(|(i, out)| -> Result<(), String> {
                let q = |v: f64, tr: &Transform| -> Result<i32, String> {
                    let r = ((v - tr.offset) / tr.scale).round();
                    if r.is_finite() && r >= i32::MIN as f64 && r <= i32::MAX as f64 {
                        Ok(r as i32)
                    } else {
                        Err(format!("point {i}: coordinate {v} does not fit the LAS scale/offset"))
                    }
                };
                out[0..4].copy_from_slice(&q(chunk.x[i], &t.x)?.to_le_bytes());
                out[4..8].copy_from_slice(&q(chunk.y[i], &t.y)?.to_le_bytes());
                out[8..12].copy_from_slice(&q(chunk.z[i], &t.z)?.to_le_bytes());
                out[12..14].copy_from_slice(&chunk.intensity[i].to_le_bytes());
                out[14] = 0x11; // return 1 of 1
                let mut off = 30;
                for (col, ty) in extras.iter().zip(&types) {
                    off += encode_extra(*ty, col[i], &mut out[off..]);
                }
                Ok(())
            })
            .find_any(|r| r.is_err());
        if let Some(Err(msg)) = bad {
            return Err(CloudError::invalid(&target, None, msg));
        }
        let pd = PointDataBuilder::new()
            .with_format(format)
            .with_transforms(t)
            .build_from_bytes(bytes)
            .map_err(|e| las_err(&target, e))?;
        st.writer.write_points(&pd).map_err(|e| las_err(&target, e))?;
        self.written += chunk.len() as u64;
        Ok(())
    }

    fn finish(mut self: Box<Self>) -> Result<u64, CloudError> {
        let target = self.target();
        let mut w = match self.started.take() {
            Some(st) => st.writer,
            None => self.start([0.0; 3])?.writer,
        };
        w.close().map_err(|e| las_err(&target, e))?;
        let inner = w.into_inner().map_err(|e| las_err(&target, e))?;
        let f = inner.into_inner().map_err(|e| CloudError::io(&target, e.into_error()))?;
        f.sync_all().map_err(|e| CloudError::io(&target, e))?;
        drop(f);
        if let Some(pending) = self.pending.take() {
            pending.persist().map_err(|e| CloudError::io(&target, e))?;
        }
        Ok(self.written)
    }
}
