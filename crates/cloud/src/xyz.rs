//! ASCII XYZ / CSV: one point per line, columns separated by spaces, tabs,
//! commas or semicolons; `#` and `//` start comments. A first line of names
//! (e.g. `x,y,z,intensity` or `//X Y Z`) selects the columns; otherwise the
//! first three columns are x, y, z and a fourth, if any, is intensity.
//! Files of two columns (or a header naming x and y but no z) are 2D
//! polylines: z is 0.

use crate::writer::{CloudWriter, WriteOptions};
use crate::{CloudError, CloudReader, PointChunk};
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use tunnelrecon_core::AtomicFile;

pub(crate) struct XyzReader {
    path: PathBuf,
    lines: std::io::Lines<BufReader<File>>,
    line_no: u64,
    cols: [usize; 2],
    z_col: Option<usize>,
    intensity_col: Option<usize>,
    pending: Option<(u64, String)>,
    index: u64,
}

fn split(line: &str) -> impl Iterator<Item = &str> {
    line.split(|c: char| c.is_whitespace() || c == ',' || c == ';').filter(|s| !s.is_empty())
}

impl XyzReader {
    pub(crate) fn open(path: &Path) -> Result<Self, CloudError> {
        let f = File::open(path).map_err(|e| CloudError::io(path, e))?;
        let mut lines = BufReader::new(f).lines();
        let mut line_no = 0;
        let mut cols = [0, 1];
        let mut z_col = Some(2);
        let mut intensity_col = Some(3);
        let mut pending = None;
        // find the first non-empty line: names or data
        for l in lines.by_ref() {
            line_no += 1;
            let l = l.map_err(|e| CloudError::invalid(path, Some(line_no), format!("not text: {e}")))?;
            let t = l.trim().trim_start_matches("//").trim_start_matches('#').trim();
            if t.is_empty() {
                continue;
            }
            let fields: Vec<&str> = split(t).collect();
            // a line of separators only (fuzzing found ",") holds nothing
            if fields.is_empty() {
                continue;
            }
            if fields[0].parse::<f64>().is_ok() && !l.trim_start().starts_with('#') {
                if fields.len() == 2 {
                    z_col = None;
                    intensity_col = None;
                }
                pending = Some((line_no, l));
                break;
            }
            let names: Vec<String> = fields.iter().map(|s| s.to_ascii_lowercase()).collect();
            let find = |n: &[&str]| names.iter().position(|x| n.contains(&x.as_str()));
            match (find(&["x", "//x"]), find(&["y"])) {
                (Some(x), Some(y)) => {
                    cols = [x, y];
                    z_col = find(&["z"]);
                    intensity_col = find(&["intensity", "i", "scalar_intensity"]);
                }
                _ if l.trim_start().starts_with('#') => continue,
                _ => {
                    return Err(CloudError::invalid(
                        path,
                        Some(line_no),
                        format!(
                            "header {t:?} does not name x and y columns; expected e.g. \"x,y,z,intensity\" or numbers"
                        ),
                    ));
                }
            }
            break;
        }
        Ok(XyzReader { path: path.to_path_buf(), lines, line_no, cols, z_col, intensity_col, pending, index: 0 })
    }

    fn parse(&self, line_no: u64, l: &str, chunk: &mut PointChunk) -> Result<bool, CloudError> {
        let t = l.trim();
        if t.is_empty() || t.starts_with('#') || t.starts_with("//") {
            return Ok(false);
        }
        let f: Vec<&str> = split(t).collect();
        let get = |c: usize, what: &str| -> Result<f64, CloudError> {
            let s = f.get(c).ok_or_else(|| {
                CloudError::invalid(
                    &self.path,
                    Some(line_no),
                    format!("{} columns, but {what} is column {}", f.len(), c + 1),
                )
            })?;
            s.parse::<f64>()
                .map_err(|_| CloudError::invalid(&self.path, Some(line_no), format!("{what} {s:?} is not a number")))
        };
        let (x, y) = (get(self.cols[0], "x")?, get(self.cols[1], "y")?);
        let z = match self.z_col {
            Some(c) => get(c, "z")?,
            None => 0.0,
        };
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return Err(CloudError::NonFinite {
                path: self.path.clone(),
                index: self.index + chunk.len() as u64,
                line: Some(line_no),
                x,
                y,
                z,
            });
        }
        let i = match self.intensity_col {
            Some(c) if c < f.len() => get(c, "intensity")?.round().clamp(0.0, 65535.0) as u16,
            _ => 0,
        };
        chunk.push([x, y, z], i);
        Ok(true)
    }
}

impl CloudReader for XyzReader {
    fn path(&self) -> &Path {
        &self.path
    }
    fn len_hint(&self) -> Option<u64> {
        None
    }
    fn read_chunk(&mut self, chunk: &mut PointChunk, max: usize) -> Result<usize, CloudError> {
        chunk.clear();
        if let Some((n, l)) = self.pending.take() {
            self.parse(n, &l, chunk)?;
        }
        while chunk.len() < max {
            let Some(l) = self.lines.next() else { break };
            self.line_no += 1;
            let l = l.map_err(|e| CloudError::invalid(&self.path, Some(self.line_no), format!("not text: {e}")))?;
            self.parse(self.line_no, &l, chunk)?;
        }
        self.index += chunk.len() as u64;
        Ok(chunk.len())
    }
}

pub(crate) struct XyzWriter {
    file: AtomicFile,
    written: u64,
}

impl XyzWriter {
    pub(crate) fn create(path: &Path, opts: WriteOptions) -> Result<Self, CloudError> {
        let mut file = AtomicFile::create(path).map_err(|e| CloudError::io(path, e))?;
        let mut head = String::from("x,y,z,intensity");
        for d in &opts.extras {
            head.push(',');
            head.push_str(&d.name);
        }
        writeln!(file.writer(), "{head}").map_err(|e| CloudError::io(path, e))?;
        Ok(XyzWriter { file, written: 0 })
    }
}

impl CloudWriter for XyzWriter {
    fn write(&mut self, chunk: &PointChunk, extras: &[&[f64]]) -> Result<(), CloudError> {
        let target = self.file.target().to_path_buf();
        let w = self.file.writer();
        for i in 0..chunk.len() {
            let r = (|| {
                write!(w, "{:.4},{:.4},{:.4},{}", chunk.x[i], chunk.y[i], chunk.z[i], chunk.intensity[i])?;
                for col in extras {
                    write!(w, ",{}", col[i])?;
                }
                writeln!(w)
            })();
            r.map_err(|e| CloudError::io(&target, e))?;
        }
        self.written += chunk.len() as u64;
        Ok(())
    }
    fn finish(self: Box<Self>) -> Result<u64, CloudError> {
        let n = self.written;
        let target = self.file.target().to_path_buf();
        self.file.commit().map_err(|e| CloudError::io(&target, e))?;
        Ok(n)
    }
}
