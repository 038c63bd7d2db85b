//! The small CSV files tunnelrecon reads (targets, measure pixels): a
//! header naming the columns, `#` comments and blank lines skipped, values
//! separated by commas; every error names the file and the line.

use crate::SurveyError;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// A CSV file read and its header checked.
pub(crate) struct Table {
    path: PathBuf,
    /// the header's line (1-based)
    pub header_line: usize,
    /// the column names, lower case
    pub columns: Vec<String>,
    /// the data lines: (line, fields)
    pub rows: Vec<(usize, Vec<String>)>,
    /// `id,...` as the user should write it, for messages
    expected: String,
    seen: BTreeSet<String>,
}

impl Table {
    /// Read `path`; the header must hold every `required` column and no
    /// column outside `required` and `optional`.
    pub fn read(path: &Path, required: &[&str], optional: &[&str], expected: &str) -> Result<Table, SurveyError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| SurveyError::Read { path: path.to_path_buf(), source })?;
        let mut t = Table {
            path: path.to_path_buf(),
            header_line: 1,
            columns: Vec::new(),
            rows: Vec::new(),
            expected: expected.to_string(),
            seen: BTreeSet::new(),
        };
        let mut lines =
            text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let Some((hl, header)) = lines.next() else {
            return Err(t.bad(1, format!("empty; expected a header {expected}")));
        };
        t.header_line = hl + 1;
        t.columns = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
        for n in required {
            if !t.columns.iter().any(|c| c == n) {
                return Err(t.bad(
                    t.header_line,
                    format!("the header lacks the column `{n}`; expected {expected}, found {header:?}"),
                ));
            }
        }
        if let Some(c) = t.columns.iter().find(|c| !required.contains(&c.as_str()) && !optional.contains(&c.as_str())) {
            return Err(t.bad(t.header_line, format!("unknown column `{c}`; expected {expected}")));
        }
        t.rows = lines.map(|(n, l)| (n + 1, l.split(',').map(|f| f.trim().to_string()).collect())).collect();
        Ok(t)
    }

    /// An error at `line` of the file.
    pub fn bad(&self, line: usize, message: String) -> SurveyError {
        SurveyError::Value { path: self.path.clone(), key: format!("line {line}"), message }
    }

    /// The index of a column.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Check a data line's field count: at least up to the last required
    /// column (`need`), at most the header's.
    pub fn check_len(&self, line: usize, fields: &[String], need: usize) -> Result<(), SurveyError> {
        if fields.len() < need || fields.len() > self.columns.len() {
            return Err(
                self.bad(line, format!("{} values, expected {} ({})", fields.len(), self.columns.len(), self.expected))
            );
        }
        Ok(())
    }

    /// A finite number from column `k` of a data line.
    pub fn num(&self, line: usize, fields: &[String], k: usize, name: &str) -> Result<f64, SurveyError> {
        let s = fields.get(k).map(String::as_str).unwrap_or("");
        let v: f64 = s.parse().map_err(|_| self.bad(line, format!("{name} {s:?} is not a number")))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.bad(line, format!("{name} {s:?} is not finite")))
        }
    }

    /// A non-empty id, unique in the file.
    pub fn unique_id(&mut self, line: usize, id: &str) -> Result<String, SurveyError> {
        if id.is_empty() {
            return Err(self.bad(line, "empty id".into()));
        }
        if !self.seen.insert(id.to_string()) {
            return Err(self.bad(line, format!("id {id:?} appears twice; ids must be unique")));
        }
        Ok(id.to_string())
    }

    /// A pixel inside an image of `rows` x `cols` (pixel centres at integers).
    pub fn pixel_in(&self, line: usize, what: &str, rc: (f64, f64), rows: u32, cols: u32) -> Result<(), SurveyError> {
        let (r, c) = rc;
        if r < -0.5 || r > rows as f64 - 0.5 || c < -0.5 || c > cols as f64 - 0.5 {
            return Err(self.bad(
                line,
                format!("{what}: pixel (row {r}, col {c}) is outside the image ({rows} rows x {cols} columns)"),
            ));
        }
        Ok(())
    }
}
