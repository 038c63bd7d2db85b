//! The targets CSV: `id,image_row,image_col,x,y,z[,role]`, pixel position
//! (fractional allowed) and world position; role `control` (default) or
//! `check`. Read once, checked at the edge.

use crate::SurveyError;
use std::collections::BTreeSet;
use std::path::Path;

/// One target as read.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetRow {
    /// id
    pub id: String,
    /// image row (sensor pixel i)
    pub image_row: f64,
    /// image column (scan line k)
    pub image_col: f64,
    /// world position
    pub world: [f64; 3],
    /// true for a control target
    pub control: bool,
    /// line in the file
    pub line: usize,
}

/// Read and check a targets file against the image size (`pixels` rows,
/// `lines` columns).
///
/// # Errors
/// Missing file or columns, bad numbers, duplicate ids, pixels outside the
/// image, an unknown role — each naming the file and line.
pub fn read_targets(path: &Path, pixels: u32, lines: u32) -> Result<Vec<TargetRow>, SurveyError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| SurveyError::Read { path: path.to_path_buf(), source })?;
    let bad = |line: usize, m: String| SurveyError::Value {
        path: path.to_path_buf(),
        key: format!("line {line}"),
        message: m,
    };
    let mut lines_it =
        text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((hl, header)) = lines_it.next() else {
        return Err(bad(1, "empty; expected a header id,image_row,image_col,x,y,z[,role]".into()));
    };
    let cols: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
    let need = ["id", "image_row", "image_col", "x", "y", "z"];
    let idx: Vec<usize> = need
        .iter()
        .map(|n| cols.iter().position(|c| c == n).ok_or_else(|| bad(hl + 1, format!("the header lacks the column `{n}`; expected id,image_row,image_col,x,y,z[,role], found {header:?}"))))
        .collect::<Result<_, _>>()?;
    for c in &cols {
        if !need.contains(&c.as_str()) && c != "role" {
            return Err(bad(hl + 1, format!("unknown column `{c}`; expected id,image_row,image_col,x,y,z[,role]")));
        }
    }
    let role = cols.iter().position(|c| c == "role");
    let mut seen = BTreeSet::new();
    let mut out = Vec::new();
    for (n, l) in lines_it {
        let line = n + 1;
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() < cols.len() - usize::from(role.is_some_and(|r| r == cols.len() - 1)) {
            return Err(bad(line, format!("{} values, expected {}", f.len(), cols.len())));
        }
        let num = |k: usize, name: &str| -> Result<f64, SurveyError> {
            let s = f.get(idx[k]).copied().unwrap_or("");
            let v: f64 = s.parse().map_err(|_| bad(line, format!("{name} {s:?} is not a number")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(bad(line, format!("{name} {s:?} is not finite")))
            }
        };
        let id = f[idx[0]].to_string();
        if id.is_empty() {
            return Err(bad(line, "empty target id".into()));
        }
        if !seen.insert(id.clone()) {
            return Err(bad(line, format!("target id {id:?} appears twice; ids must be unique")));
        }
        let (r, c) = (num(1, "image_row")?, num(2, "image_col")?);
        if r < -0.5 || r > pixels as f64 - 0.5 || c < -0.5 || c > lines as f64 - 0.5 {
            return Err(bad(
                line,
                format!("target {id}: pixel (row {r}, col {c}) is outside the image ({pixels} rows x {lines} columns)"),
            ));
        }
        let world = [num(3, "x")?, num(4, "y")?, num(5, "z")?];
        let control = match role.and_then(|k| f.get(k)).map(|s| s.to_ascii_lowercase()) {
            None => true,
            Some(s) if s.is_empty() || s == "control" => true,
            Some(s) if s == "check" => false,
            Some(s) => return Err(bad(line, format!("target {id}: role {s:?}; expected control or check"))),
        };
        out.push(TargetRow { id, image_row: r, image_col: c, world, control, line });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    fn read(text: &str) -> Result<Vec<TargetRow>, SurveyError> {
        let p = std::env::temp_dir().join(format!("tr-targets-{}-{}.csv", std::process::id(), text.len()));
        std::fs::write(&p, text).unwrap();
        let r = read_targets(&p, 6144, 20000);
        let _ = std::fs::remove_file(&p);
        r
    }
    #[test]
    fn good_and_bad_targets() {
        let ok = read("id,image_row,image_col,x,y,z,role\nA,10.5,100,350000.1,4800000.2,512.3,control\nB,6000,19000,1,2,3,check\nC,3000,50,1,2,3\n").unwrap();
        assert_eq!(ok.len(), 3);
        assert!(ok[0].control && !ok[1].control && ok[2].control);
        let e = read("id,image_row,image_col,x,y\nA,1,2,3,4\n").unwrap_err().to_string();
        assert!(e.contains("lacks the column `z`"), "{e}");
        let e = read("id,image_row,image_col,x,y,z\nA,1,2,3,4,5\nA,1,2,3,4,5\n").unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("twice"), "{e}");
        let e = read("id,image_row,image_col,x,y,z\nA,7000,2,3,4,5\n").unwrap_err().to_string();
        assert!(e.contains("outside the image"), "{e}");
        let e = read("id,image_row,image_col,x,y,z\nA,1,2,nan,4,5\n").unwrap_err().to_string();
        assert!(e.contains("not finite"), "{e}");
        let e = read("id,image_row,image_col,x,y,z,role\nA,1,2,3,4,5,master\n").unwrap_err().to_string();
        assert!(e.contains("expected control or check"), "{e}");
    }
}
