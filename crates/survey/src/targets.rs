//! The targets CSV: `id,image_row,image_col,x,y,z[,role]`, pixel position
//! (fractional allowed) and world position; role `control` (default) or
//! `check`. Read once, checked at the edge.

use crate::SurveyError;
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

impl TargetRow {
    /// The target of a whole-run image's mounting calibration.
    pub fn mount_target(self) -> tunnelrecon_camera::calibrate::mount::MountTarget {
        tunnelrecon_camera::calibrate::mount::MountTarget {
            id: self.id,
            pixel: self.image_row,
            line: self.image_col,
            world: self.world,
            role: if self.control {
                tunnelrecon_camera::TargetRole::Control
            } else {
                tunnelrecon_camera::TargetRole::Check
            },
        }
    }
}

/// Read and check a targets file against the image size (`pixels` rows,
/// `lines` columns).
///
/// # Errors
/// Missing file or columns, bad numbers, duplicate ids, pixels outside the
/// image, an unknown role — each naming the file and line.
pub fn read_targets(path: &Path, pixels: u32, lines: u32) -> Result<Vec<TargetRow>, SurveyError> {
    let need = ["id", "image_row", "image_col", "x", "y", "z"];
    let mut t = crate::csv::Table::read(path, &need, &["role"], "id,image_row,image_col,x,y,z[,role]")?;
    let idx: Vec<usize> = need.iter().map(|n| t.col(n).unwrap_or(0)).collect();
    let role = t.col("role");
    let last = idx.iter().copied().max().unwrap_or(0) + 1;
    let mut out = Vec::new();
    for (line, f) in std::mem::take(&mut t.rows) {
        t.check_len(line, &f, last)?;
        let id = t.unique_id(line, &f[idx[0]], "target id")?;
        let (r, c) = (t.num(line, &f, idx[1], "image_row")?, t.num(line, &f, idx[2], "image_col")?);
        t.pixel_in(line, &format!("target {id}"), (r, c), pixels, lines)?;
        let world = [t.num(line, &f, idx[3], "x")?, t.num(line, &f, idx[4], "y")?, t.num(line, &f, idx[5], "z")?];
        let control = match role.and_then(|k| f.get(k)).map(|s| s.to_ascii_lowercase()) {
            None => true,
            Some(s) if s.is_empty() || s == "control" => true,
            Some(s) if s == "check" => false,
            Some(s) => return Err(t.bad(line, format!("target {id}: role {s:?}"), "control or check")),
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
