//! The small CSV files tunnelrecon reads (targets, measure pixels): a
//! header naming the columns, `#` comments and blank lines skipped, values
//! separated by commas; every error names the file and the line.
//!
//! Parsed by the `csv` crate, so quoted fields and quoted headers
//! (`"id","x"`, a note with a comma in it) read as spreadsheets and PDAL
//! write them; whitespace around every field is trimmed. Comment and blank
//! lines are emptied before parsing (the crate skips empty lines); a
//! record's line is counted from its byte offset, since the crate's own
//! position is where the previous record ended, before the skipped lines.

use crate::SurveyError;
use std::borrow::Cow;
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

/// A free-text value (an id, a name, a note) as a CSV field: as it is when
/// it holds no separator, quote or line break, else quoted by the `csv`
/// crate (RFC 4180: `"kerb, left"`, inner quotes doubled). Plain values,
/// and so every numeric output, stay byte for byte what they were.
pub(crate) fn field(s: &str) -> Cow<'_, str> {
    if !s.contains([',', '"', '\n', '\r']) {
        return Cow::Borrowed(s);
    }
    // a record of one field (the closing quote is written with the record's end)
    let mut w = csv::WriterBuilder::new()
        .quote_style(csv::QuoteStyle::Necessary)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    match w.write_record([s]).map_err(|_| ()).and_then(|()| w.into_inner().map_err(|_| ())) {
        Ok(mut bytes) => {
            bytes.pop(); // the record's terminator
            Cow::Owned(String::from_utf8_lossy(&bytes).into_owned())
        }
        // writing to memory does not fail; keep the value rather than lose it
        Err(()) => Cow::Borrowed(s),
    }
}

/// `text` with comment lines (first non-blank character `#`) and blank lines
/// emptied, every line ending kept.
fn blank_comments(text: &str) -> String {
    text.split_inclusive('\n')
        .map(|l| if l.trim().is_empty() || l.trim_start().starts_with('#') { "\n" } else { l })
        .collect()
}

/// The 1-based line at which the record found at `byte` of `text` starts
/// (past the line endings the parser skipped to reach it).
fn line_at(text: &[u8], byte: u64) -> usize {
    let mut at = (byte as usize).min(text.len());
    while at < text.len() && (text[at] == b'\n' || text[at] == b'\r') {
        at += 1;
    }
    1 + text[..at].iter().filter(|&&b| b == b'\n').count()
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
        let cleaned = blank_comments(&text);
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(cleaned.as_bytes());
        let mut records = Vec::new();
        for r in reader.records() {
            let r = r.map_err(|e| {
                let line = e.position().map_or(0, |p| line_at(cleaned.as_bytes(), p.byte()));
                t.bad(line, format!("not a valid CSV line ({e})"), "UTF-8 text, fields separated by commas")
            })?;
            let line = r.position().map_or(0, |p| line_at(cleaned.as_bytes(), p.byte()));
            records.push((line, r.iter().map(str::to_string).collect::<Vec<String>>()));
        }
        let mut records = records.into_iter();
        let Some((hl, header)) = records.next() else {
            return Err(t.bad(1, "empty".into(), &format!("a header {expected}")));
        };
        t.header_line = hl;
        t.columns = header.iter().map(|c| c.to_ascii_lowercase()).collect();
        for n in required {
            if !t.columns.iter().any(|c| c == n) {
                let raw = text.lines().nth(hl.saturating_sub(1)).unwrap_or_default();
                return Err(t.bad(
                    t.header_line,
                    format!("the header lacks the column `{n}`: {raw:?}"),
                    &format!("a header {expected}"),
                ));
            }
        }
        if let Some(c) = t.columns.iter().find(|c| !required.contains(&c.as_str()) && !optional.contains(&c.as_str())) {
            return Err(t.bad(t.header_line, format!("unknown column `{c}`"), &format!("a header {expected}")));
        }
        t.rows = records.collect();
        Ok(t)
    }

    /// An error at `line` of the file: what is there, what should be.
    pub fn bad(&self, line: usize, found: String, expected: &str) -> SurveyError {
        SurveyError::Line { path: self.path.clone(), line, found, expected: expected.to_string() }
    }

    /// The index of a column.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Check a data line's field count: at least up to the last required
    /// column (`need`), at most the header's.
    pub fn check_len(&self, line: usize, fields: &[String], need: usize) -> Result<(), SurveyError> {
        if fields.len() < need || fields.len() > self.columns.len() {
            return Err(self.bad(
                line,
                format!("{} values", fields.len()),
                &format!("{} ({})", self.columns.len(), self.expected),
            ));
        }
        Ok(())
    }

    /// A finite number from column `k` of a data line.
    pub fn num(&self, line: usize, fields: &[String], k: usize, name: &str) -> Result<f64, SurveyError> {
        let s = fields.get(k).map(String::as_str).unwrap_or("");
        let v: f64 = s.parse().map_err(|_| self.bad(line, format!("{name} {s:?} is not a number"), "a number"))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.bad(line, format!("{name} {s:?} is not finite"), "a finite number"))
        }
    }

    /// A non-empty id, unique in the file; `what` names it in messages
    /// (`"id"`, `"target id"`).
    pub fn unique_id(&mut self, line: usize, id: &str, what: &str) -> Result<String, SurveyError> {
        if id.is_empty() {
            return Err(self.bad(line, format!("empty {what}"), &format!("a non-empty {what}")));
        }
        if !self.seen.insert(id.to_string()) {
            return Err(self.bad(line, format!("{what} {id:?} appears twice"), &format!("a unique {what} per line")));
        }
        Ok(id.to_string())
    }

    /// A pixel inside an image of `rows` x `cols` (pixel centres at integers).
    pub fn pixel_in(&self, line: usize, what: &str, rc: (f64, f64), rows: u32, cols: u32) -> Result<(), SurveyError> {
        let (r, c) = rc;
        if r < -0.5 || r > rows as f64 - 0.5 || c < -0.5 || c > cols as f64 - 0.5 {
            return Err(self.bad(
                line,
                format!("{what}: pixel (row {r}, col {c}) is outside the image"),
                &format!("a pixel inside the image ({rows} rows x {cols} columns, centres at integers)"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(name: &str, text: &str) -> Result<Table, SurveyError> {
        let p = std::env::temp_dir().join(format!("tr-csv-{}-{name}.csv", std::process::id()));
        std::fs::write(&p, text).unwrap();
        let r = Table::read(&p, &["id", "x"], &["note"], "id,x[,note]");
        let _ = std::fs::remove_file(&p);
        r
    }

    #[test]
    fn free_text_is_quoted_only_where_needed_and_reads_back() {
        assert!(matches!(field("crack-07"), Cow::Borrowed("crack-07")));
        assert_eq!(field(""), "");
        assert_eq!(field("left, lower"), "\"left, lower\"");
        assert_eq!(field("the \"big\" one"), "\"the \"\"big\"\" one\"");
        assert_eq!(field("two\nlines"), "\"two\nlines\"");
        let text = format!("id,x,note\n{},1,{}\nB,2,\n", field("a,b"), field("say \"hi\", twice"));
        let t = read("roundtrip", &text).unwrap();
        assert_eq!(t.rows[0].1, ["a,b", "1", "say \"hi\", twice"]);
        assert_eq!(t.rows[1], (3, vec!["B".to_string(), "2".into(), "".into()]));
    }

    #[test]
    fn quoted_headers_and_fields_read_as_written() {
        let t = read("quoted", "\"ID\",\"X\",\"Note\"\nA, 1.5 ,\"kerb, left side\"\n\"B\",2,\"said \"\"hi\"\"\"\n")
            .unwrap();
        assert_eq!(t.columns, ["id", "x", "note"]);
        assert_eq!(t.rows[0], (2, vec!["A".to_string(), "1.5".into(), "kerb, left side".into()]));
        assert_eq!(t.rows[1], (3, vec!["B".to_string(), "2".into(), "said \"hi\"".into()]));
    }

    #[test]
    fn comments_and_blank_lines_keep_the_line_numbers() {
        let t = read("comments", "# targets of block 0\n\n  # indented comment\nid,x\r\n\r\nA,1\r\n   \n# gap\nB,2\n")
            .unwrap();
        assert_eq!(t.header_line, 4);
        assert_eq!(t.rows.iter().map(|r| r.0).collect::<Vec<_>>(), [6, 9]);
        assert_eq!(t.rows[1].1, ["B", "2"]);
        let mut t = t;
        let e = t.unique_id(9, "A", "id").and_then(|_| t.unique_id(9, "A", "id")).unwrap_err();
        assert!(matches!(e, SurveyError::Line { line: 9, .. }), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("line 9") && e.contains("twice"), "{e}");
    }

    #[test]
    fn header_errors_name_the_line_and_the_columns() {
        let e = read("missing", "# c\nid,y\nA,1\n").err().unwrap().to_string();
        assert!(e.contains("line 2") && e.contains("lacks the column `x`") && e.contains("\"id,y\""), "{e}");
        let e = read("unknown", "id,x,colour\nA,1,red\n").err().unwrap().to_string();
        assert!(e.contains("unknown column `colour`"), "{e}");
        let e = read("empty", "# only a comment\n\n").err().unwrap().to_string();
        assert!(e.contains("line 1`: empty; expected a header id,x[,note]"), "{e}");
    }

    #[test]
    fn field_counts_and_numbers_are_checked() {
        let t = read("counts", "id,x\nA\nB,1,2\nC,abc\nD,inf\n").unwrap();
        let e = t.check_len(t.rows[0].0, &t.rows[0].1, 2).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("1 values; expected 2"), "{e}");
        assert!(t.check_len(t.rows[1].0, &t.rows[1].1, 2).is_err());
        let e = t.num(t.rows[2].0, &t.rows[2].1, 1, "x").unwrap_err().to_string();
        assert!(e.contains("line 4") && e.contains("x \"abc\" is not a number"), "{e}");
        let e = t.num(t.rows[3].0, &t.rows[3].1, 1, "x").unwrap_err().to_string();
        assert!(e.contains("not finite"), "{e}");
    }
}
