//! Stanford PLY, `ascii`, `binary_little_endian` and `binary_big_endian`.
//! Reads the `vertex` element's `x y z` (float or double) and `intensity` /
//! `scalar_intensity` when present; skips other properties and elements.
//! Writes binary little endian with doubles and the extra dimensions as
//! properties (CloudCompare shows them as scalar fields).

use crate::writer::{encode_extra, CloudWriter, WriteOptions};
use crate::{CloudError, CloudReader, PointChunk};
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use tunnelrecon_core::AtomicFile;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Enc {
    Ascii,
    Le,
    Be,
}

#[derive(Debug, Clone, Copy)]
enum Ty {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Ty {
    fn parse(s: &str) -> Option<Ty> {
        Some(match s {
            "char" | "int8" => Ty::I8,
            "uchar" | "uint8" => Ty::U8,
            "short" | "int16" => Ty::I16,
            "ushort" | "uint16" => Ty::U16,
            "int" | "int32" => Ty::I32,
            "uint" | "uint32" => Ty::U32,
            "float" | "float32" => Ty::F32,
            "double" | "float64" => Ty::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Ty::I8 | Ty::U8 => 1,
            Ty::I16 | Ty::U16 => 2,
            Ty::I32 | Ty::U32 | Ty::F32 => 4,
            Ty::F64 => 8,
        }
    }
    fn read(self, b: &[u8], enc: Enc) -> f64 {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let a: [u8; $n] = b[..$n].try_into().expect("sized");
                (if enc == Enc::Be { <$t>::from_be_bytes(a) } else { <$t>::from_le_bytes(a) }) as f64
            }};
        }
        match self {
            Ty::I8 => b[0] as i8 as f64,
            Ty::U8 => b[0] as f64,
            Ty::I16 => rd!(i16, 2),
            Ty::U16 => rd!(u16, 2),
            Ty::I32 => rd!(i32, 4),
            Ty::U32 => rd!(u32, 4),
            Ty::F32 => rd!(f32, 4),
            Ty::F64 => rd!(f64, 8),
        }
    }
}

pub(crate) struct PlyReader {
    path: PathBuf,
    input: BufReader<File>,
    enc: Enc,
    props: Vec<Ty>,
    record: usize,
    xyz: [usize; 3],
    intensity: Option<usize>,
    total: u64,
    done: u64,
    line: u64,
    buf: Vec<u8>,
}

impl PlyReader {
    pub(crate) fn open(path: &Path) -> Result<Self, CloudError> {
        let f = File::open(path).map_err(|e| CloudError::io(path, e))?;
        let mut input = BufReader::new(f);
        let bad = |line: u64, m: String| CloudError::invalid(path, Some(line), m);
        let mut line = 0u64;
        let mut next_line = |input: &mut BufReader<File>| -> Result<String, CloudError> {
            let mut s = Vec::new();
            let n = input.read_until(b'\n', &mut s).map_err(|e| CloudError::io(path, e))?;
            line += 1;
            if n == 0 {
                return Err(bad(line, "unexpected end of file in the PLY header (no end_header)".into()));
            }
            if s.len() > 4096 {
                return Err(bad(line, "PLY header line longer than 4096 bytes".into()));
            }
            Ok(String::from_utf8_lossy(&s).trim().to_string())
        };
        if next_line(&mut input)? != "ply" {
            return Err(bad(1, "not a PLY file: the first line must be \"ply\"".into()));
        }
        let mut enc = None;
        let mut in_vertex = false;
        let mut seen_vertex = false;
        let mut props: Vec<(String, Ty)> = Vec::new();
        let mut total = 0u64;
        let mut header_lines = 1u64;
        loop {
            let l = next_line(&mut input)?;
            header_lines += 1;
            let f: Vec<&str> = l.split_whitespace().collect();
            match f.first().copied() {
                Some("format") => {
                    enc = Some(match f.get(1).copied() {
                        Some("ascii") => Enc::Ascii,
                        Some("binary_little_endian") => Enc::Le,
                        Some("binary_big_endian") => Enc::Be,
                        other => {
                            return Err(bad(
                                header_lines,
                                format!(
                            "unknown PLY format {other:?}; expected ascii, binary_little_endian or binary_big_endian"
                        ),
                            ))
                        }
                    })
                }
                Some("element") => {
                    if seen_vertex && !in_vertex {
                        // a later element: fine, we stop reading after the vertices
                    }
                    in_vertex = f.get(1) == Some(&"vertex");
                    if in_vertex {
                        if seen_vertex {
                            return Err(bad(header_lines, "two vertex elements".into()));
                        }
                        seen_vertex = true;
                        total = f
                            .get(2)
                            .and_then(|s| s.parse().ok())
                            .ok_or_else(|| bad(header_lines, format!("element vertex needs a count, got {l:?}")))?;
                    } else if !seen_vertex {
                        return Err(bad(header_lines, "elements before \"element vertex\" are not supported".into()));
                    }
                }
                Some("property") if in_vertex => {
                    if f.get(1) == Some(&"list") {
                        return Err(bad(
                            header_lines,
                            "list properties in the vertex element are not supported".into(),
                        ));
                    }
                    let ty = f
                        .get(1)
                        .and_then(|t| Ty::parse(t))
                        .ok_or_else(|| bad(header_lines, format!("unknown property type in {l:?}")))?;
                    let name = f.get(2).ok_or_else(|| bad(header_lines, format!("property without a name: {l:?}")))?;
                    props.push((name.to_string(), ty));
                }
                Some("end_header") => break,
                Some("comment") | Some("obj_info") | Some("property") | None => {}
                Some(other) => return Err(bad(header_lines, format!("unexpected PLY header keyword {other:?}"))),
            }
        }
        let enc = enc.ok_or_else(|| bad(header_lines, "PLY header has no format line".into()))?;
        if !seen_vertex {
            return Err(bad(header_lines, "PLY header has no vertex element".into()));
        }
        let idx = |n: &str| props.iter().position(|(p, _)| p == n);
        let xyz = match (idx("x"), idx("y"), idx("z")) {
            (Some(x), Some(y), Some(z)) => [x, y, z],
            _ => return Err(bad(header_lines, "the vertex element needs x, y and z properties".into())),
        };
        let intensity = idx("intensity").or_else(|| idx("scalar_intensity"));
        let record = props.iter().map(|(_, t)| t.size()).sum();
        Ok(PlyReader {
            path: path.to_path_buf(),
            input,
            enc,
            props: props.into_iter().map(|p| p.1).collect(),
            record,
            xyz,
            intensity,
            total,
            done: 0,
            line: header_lines,
            buf: Vec::new(),
        })
    }
}

impl CloudReader for PlyReader {
    fn path(&self) -> &Path {
        &self.path
    }
    fn len_hint(&self) -> Option<u64> {
        Some(self.total)
    }
    fn read_chunk(&mut self, chunk: &mut PointChunk, max: usize) -> Result<usize, CloudError> {
        chunk.clear();
        let want = (self.total - self.done).min(max as u64) as usize;
        if want == 0 {
            return Ok(0);
        }
        let mut vals = vec![0.0; self.props.len()];
        if self.enc == Enc::Ascii {
            let mut s = String::new();
            for k in 0..want {
                s.clear();
                self.line += 1;
                let n = self
                    .input
                    .read_line(&mut s)
                    .map_err(|e| CloudError::invalid(&self.path, Some(self.line), format!("not text: {e}")))?;
                if n == 0 {
                    return Err(CloudError::Truncated {
                        path: self.path.clone(),
                        expected: self.total,
                        found: self.done + k as u64,
                    });
                }
                let f: Vec<&str> = s.split_whitespace().collect();
                if f.len() < self.props.len() {
                    return Err(CloudError::invalid(
                        &self.path,
                        Some(self.line),
                        format!("{} values, expected {}", f.len(), self.props.len()),
                    ));
                }
                for (v, t) in vals.iter_mut().zip(&f) {
                    *v = t.parse().map_err(|_| {
                        CloudError::invalid(&self.path, Some(self.line), format!("{t:?} is not a number"))
                    })?;
                }
                self.push(&vals, chunk);
            }
        } else {
            self.buf.resize(want * self.record, 0);
            let mut got = 0;
            while got < self.buf.len() {
                let n = self.input.read(&mut self.buf[got..]).map_err(|e| CloudError::io(&self.path, e))?;
                if n == 0 {
                    return Err(CloudError::Truncated {
                        path: self.path.clone(),
                        expected: self.total,
                        found: self.done + (got / self.record) as u64,
                    });
                }
                got += n;
            }
            for r in 0..want {
                let mut off = r * self.record;
                for (v, t) in vals.iter_mut().zip(&self.props) {
                    *v = t.read(&self.buf[off..], self.enc);
                    off += t.size();
                }
                self.push(&vals, chunk);
            }
        }
        self.done += want as u64;
        Ok(want)
    }
}

impl PlyReader {
    fn push(&self, vals: &[f64], chunk: &mut PointChunk) {
        let i = self.intensity.map_or(0, |c| vals[c].round().clamp(0.0, 65535.0) as u16);
        chunk.push([vals[self.xyz[0]], vals[self.xyz[1]], vals[self.xyz[2]]], i);
    }
}

/// Binary PLY writer. The vertex count is in the header, so points are
/// spooled to the temporary file after a fixed-width placeholder count that
/// is patched on finish.
pub(crate) struct PlyWriter {
    file: AtomicFile,
    opts: WriteOptions,
    written: u64,
    count_at: u64,
}

const COUNT_WIDTH: usize = 20;

impl PlyWriter {
    pub(crate) fn create(path: &Path, opts: WriteOptions) -> Result<Self, CloudError> {
        let mut file = AtomicFile::create(path).map_err(|e| CloudError::io(path, e))?;
        let mut head =
            String::from("ply\nformat binary_little_endian 1.0\ncomment written by tunnelrecon\nelement vertex ");
        let count_at = head.len() as u64;
        head.push_str(&" ".repeat(COUNT_WIDTH));
        head.push_str("\nproperty double x\nproperty double y\nproperty double z\nproperty ushort intensity\n");
        for d in &opts.extras {
            head.push_str(&format!("property {} {}\n", d.ty.ply_name(), d.name));
        }
        head.push_str("end_header\n");
        file.writer().write_all(head.as_bytes()).map_err(|e| CloudError::io(path, e))?;
        Ok(PlyWriter { file, opts, written: 0, count_at })
    }
}

impl CloudWriter for PlyWriter {
    fn write(&mut self, chunk: &PointChunk, extras: &[&[f64]]) -> Result<(), CloudError> {
        let rec = 26 + self.opts.extras.iter().map(|d| d.ty.size()).sum::<usize>();
        let mut buf = vec![0u8; rec * chunk.len()];
        for (i, out) in buf.chunks_mut(rec).enumerate() {
            out[0..8].copy_from_slice(&chunk.x[i].to_le_bytes());
            out[8..16].copy_from_slice(&chunk.y[i].to_le_bytes());
            out[16..24].copy_from_slice(&chunk.z[i].to_le_bytes());
            out[24..26].copy_from_slice(&chunk.intensity[i].to_le_bytes());
            let mut off = 26;
            for (col, d) in extras.iter().zip(&self.opts.extras) {
                off += encode_extra(d.ty, col[i], &mut out[off..]);
            }
        }
        let target = self.file.target().to_path_buf();
        self.file.writer().write_all(&buf).map_err(|e| CloudError::io(&target, e))?;
        self.written += chunk.len() as u64;
        Ok(())
    }
    fn finish(mut self: Box<Self>) -> Result<u64, CloudError> {
        use std::io::{Seek, SeekFrom};
        let target = self.file.target().to_path_buf();
        let count = format!("{:<width$}", self.written, width = COUNT_WIDTH);
        let w = self.file.writer();
        w.flush().map_err(|e| CloudError::io(&target, e))?;
        let f = w.get_mut();
        f.seek(SeekFrom::Start(self.count_at)).map_err(|e| CloudError::io(&target, e))?;
        f.write_all(count.as_bytes()).map_err(|e| CloudError::io(&target, e))?;
        f.seek(SeekFrom::End(0)).map_err(|e| CloudError::io(&target, e))?;
        let n = self.written;
        self.file.commit().map_err(|e| CloudError::io(&target, e))?;
        Ok(n)
    }
}
