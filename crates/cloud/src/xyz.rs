//! ASCII XYZ / CSV: one point per line, columns separated by spaces, tabs,
//! commas or semicolons; `#` and `//` start comments. A first line of names
//! (e.g. `x,y,z,intensity` or `//X Y Z`) selects the columns; otherwise the
//! first three columns are x, y, z and a fourth, if any, is intensity.
//! Files of two columns (or a header naming x and y but no z) are 2D
//! polylines: z is 0.
//!
//! The header line is parsed by the `csv` crate with its separator (the
//! first of `,` `;` tab found, else spaces), so quoted names read: PDAL's
//! `writers.text` writes `"X","Y","Z","Intensity",...` by default
//! (`quote_header`), CloudCompare `//X,Y,Z,Scalar field` (a name with a
//! space). Names match in any case. Data fields may be quoted too.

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

/// A field without the double quotes around it, if any.
fn unquote(s: &str) -> &str {
    s.strip_prefix('"').and_then(|s| s.strip_suffix('"')).unwrap_or(s)
}

/// The column names of a header line (comment markers already stripped),
/// lower case: split at its separator, quotes honoured.
fn header_names(t: &str) -> Result<Vec<String>, csv::Error> {
    let sep = [b',', b';', b'\t'].into_iter().find(|&c| t.as_bytes().contains(&c)).unwrap_or(b' ');
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(sep)
        .trim(csv::Trim::All)
        .from_reader(t.as_bytes());
    let mut names = Vec::new();
    if let Some(rec) = r.records().next() {
        names = rec?.iter().filter(|s| !s.is_empty()).map(|s| s.to_ascii_lowercase()).collect();
    }
    Ok(names)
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
            if unquote(fields[0]).parse::<f64>().is_ok() && !l.trim_start().starts_with('#') {
                if fields.len() == 2 {
                    z_col = None;
                    intensity_col = None;
                }
                pending = Some((line_no, l));
                break;
            }
            let names = header_names(t).map_err(|e| {
                CloudError::invalid(path, Some(line_no), format!("header {t:?} is not a valid CSV line: {e}"))
            })?;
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
            unquote(s)
                .parse::<f64>()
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

#[cfg(test)]
mod tests {
    use super::*;

    fn read(name: &str, text: &str) -> Result<PointChunk, CloudError> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        crate::read_all(&p)
    }

    /// What PDAL's `writers.text` writes by default: quoted header of every
    /// dimension in layout order, `,` separated, values with 3 decimals.
    const PDAL: &str = "\"X\",\"Y\",\"Z\",\"Intensity\",\"ReturnNumber\",\"NumberOfReturns\",\"ScanDirectionFlag\",\"EdgeOfFlightLine\",\"Classification\",\"ScanAngleRank\",\"UserData\",\"PointSourceId\",\"GpsTime\"\n\
        350000.125,4800000.500,512.250,1200.000,1.000,1.000,0.000,0.000,1.000,0.000,0.000,0.000,0.000\n\
        350001.000,4800002.000,511.750,7.000,1.000,1.000,0.000,0.000,1.000,0.000,0.000,0.000,0.000\n";

    #[test]
    fn pdal_text_export_with_a_quoted_header_reads() {
        let c = read("pdal.csv", PDAL).unwrap();
        assert_eq!(c.to_rows(), vec![[350000.125, 4800000.5, 512.25], [350001.0, 4800002.0, 511.75]]);
        assert_eq!(c.intensity, vec![1200, 7]);
    }

    #[test]
    fn quoted_headers_in_other_orders_cases_and_separators_read() {
        // columns reordered, lower case, `;` separated, quoted numbers
        let c = read("a.csv", "\"intensity\";\"z\";\"y\";\"x\"\n5;\"3.5\";2;1\n").unwrap();
        assert_eq!(c.to_rows(), vec![[1.0, 2.0, 3.5]]);
        assert_eq!(c.intensity, vec![5]);
        // CloudCompare: `//` header, a scalar field name with a space before the intensity
        let c = read("cc.txt", "//X,Y,Z,Scalar field,Intensity\n1,2,3,0.25,40\n").unwrap();
        assert_eq!(c.to_rows(), vec![[1.0, 2.0, 3.0]]);
        assert_eq!(c.intensity, vec![40]);
        // space separated with a quoted name holding a space
        let c = read("s.xyz", "\"X\"  \"Y\" \"Z\" \"return count\" \"Intensity\"\n1 2 3 1 9\n").unwrap();
        assert_eq!(c.intensity, vec![9]);
        // a quoted header without x still names the line
        let e = read("b.csv", "\"A\",\"B\"\n1,2\n").unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("does not name x and y"), "{e}");
    }
}
