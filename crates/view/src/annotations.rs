//! The inspector's damage annotations: drawn on an orthophoto, stored in 3D
//! world coordinates in RUN/annotations.geojson (rewritten atomically on
//! every change, read back on start), exported as CSV.

use crate::measure::{Kind, OrthoMeasure, Refused, Request as MeasureRequest};
use serde::Deserialize;
use std::fmt::Write as _;
use tunnelrecon_rundir::{AnnotationFeature, AnnotationGeometry, AnnotationProperties, AnnotationsRecord};

/// The longest class name and note accepted (characters).
pub const MAX_CLASS: usize = 64;
/// The longest note accepted (characters).
pub const MAX_NOTE: usize = 4000;

/// The shape drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// one pixel
    Point,
    /// a polyline (a crack)
    Line,
    /// a closed ring (a spall)
    Polygon,
}

/// `POST /api/annotations`.
#[derive(Debug, Clone, Deserialize)]
pub struct NewAnnotation {
    /// the block whose orthophoto it is drawn on
    pub block: usize,
    /// point, line or polygon
    pub shape: Shape,
    /// the pixels `[row, col]`
    pub pixels: Vec<[f64; 2]>,
    /// damage class
    pub class: String,
    /// a note
    #[serde(default)]
    pub note: String,
}

/// The feature of a new annotation with id `id`, its pixels mapped to the world.
///
/// # Errors
/// A class or note too long or empty class, too few pixels, a pixel off the image.
pub fn feature(ortho: &OrthoMeasure, a: &NewAnnotation, id: u64) -> Result<AnnotationFeature, Refused> {
    let class = a.class.trim();
    if class.is_empty() || class.chars().count() > MAX_CLASS || class.chars().any(char::is_control) {
        return Err(Refused(format!("class {class:?}: 1 to {MAX_CLASS} characters, no control characters")));
    }
    if a.note.chars().count() > MAX_NOTE {
        return Err(Refused(format!("a note of {} characters: at most {MAX_NOTE}", a.note.chars().count())));
    }
    let need = match a.shape {
        Shape::Point => 1,
        Shape::Line => 2,
        Shape::Polygon => 3,
    };
    if a.pixels.len() < need || (a.shape == Shape::Point && a.pixels.len() != 1) {
        return Err(Refused(format!("{} pixels for a {:?}: needs {need}", a.pixels.len(), a.shape)));
    }
    let mut pixels = a.pixels.clone();
    if a.shape == Shape::Polygon && pixels.first() != pixels.last() {
        pixels.push(pixels[0]);
    }
    let kind = if pixels.len() == 1 { Kind::Point } else { Kind::Length };
    let m = ortho.measure(&MeasureRequest { kind, pixels: pixels.clone(), contrast: None })?;
    let world: Vec<[f64; 3]> = m.points.iter().map(|p| p.world).collect();
    let geometry = match a.shape {
        Shape::Point => AnnotationGeometry::Point(world[0]),
        Shape::Line => AnnotationGeometry::LineString(world),
        Shape::Polygon => AnnotationGeometry::Polygon(vec![world]),
    };
    Ok(AnnotationFeature {
        kind: "Feature".into(),
        id,
        geometry,
        properties: AnnotationProperties {
            class: class.to_string(),
            note: a.note.clone(),
            block: a.block,
            pixels,
            chainage_m: m.points.iter().map(|p| p.chainage_m).collect(),
            length_m: (a.shape != Shape::Point).then_some(m.length_m),
        },
    })
}

/// The next id: one past the largest in the file.
pub fn next_id(record: &AnnotationsRecord) -> u64 {
    record.features.iter().map(|f| f.id).max().map_or(1, |m| m + 1)
}

/// RFC 4180 quoting of one field.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The annotations as CSV: one line per annotation,
/// `id,class,note,block,geometry,n_vertices,length_m,chainage_from_m,chainage_to_m,x,y,z,wkt`
/// (x, y, z of the first vertex; `wkt` the whole 3D geometry).
pub fn csv(record: &AnnotationsRecord) -> String {
    let mut s =
        String::from("id,class,note,block,geometry,n_vertices,length_m,chainage_from_m,chainage_to_m,x,y,z,wkt\n");
    for f in &record.features {
        let (name, verts): (&str, Vec<[f64; 3]>) = match &f.geometry {
            AnnotationGeometry::Point(p) => ("Point", vec![*p]),
            AnnotationGeometry::LineString(v) => ("LineString", v.clone()),
            AnnotationGeometry::Polygon(r) => ("Polygon", r.first().cloned().unwrap_or_default()),
        };
        let coords =
            verts.iter().map(|p| format!("{:.4} {:.4} {:.4}", p[0], p[1], p[2])).collect::<Vec<_>>().join(", ");
        let wkt = match &f.geometry {
            AnnotationGeometry::Point(_) => format!("POINT Z ({coords})"),
            AnnotationGeometry::LineString(_) => format!("LINESTRING Z ({coords})"),
            AnnotationGeometry::Polygon(_) => format!("POLYGON Z (({coords}))"),
        };
        let p = &f.properties;
        let c = &p.chainage_m;
        let (c0, c1) =
            (c.iter().copied().fold(f64::INFINITY, f64::min), c.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        let first = verts.first().copied().unwrap_or([f64::NAN; 3]);
        let _ = writeln!(
            s,
            "{},{},{},{},{name},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{}",
            f.id,
            field(&p.class),
            field(&p.note),
            p.block,
            verts.len(),
            p.length_m.map_or(String::new(), |l| format!("{l:.4}")),
            c0,
            c1,
            first[0],
            first[1],
            first[2],
            field(&wkt)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn csv_quotes_notes_and_writes_wkt() {
        let mut r = AnnotationsRecord::default();
        r.features.push(AnnotationFeature {
            kind: "Feature".into(),
            id: 3,
            geometry: AnnotationGeometry::LineString(vec![[1.0, 2.0, 3.0], [1.0, 2.0, 4.0]]),
            properties: AnnotationProperties {
                class: "crack".into(),
                note: "wet, \"active\"".into(),
                block: 0,
                pixels: vec![[0.0, 0.0], [0.0, 1.0]],
                chainage_m: vec![5.0, 6.0],
                length_m: Some(1.0),
            },
        });
        let text = csv(&r);
        let line = text.lines().nth(1).unwrap();
        assert!(
            line.starts_with(
                "3,crack,\"wet, \"\"active\"\"\",0,LineString,2,1.0000,5.0000,6.0000,1.0000,2.0000,3.0000,"
            ),
            "{line}"
        );
        assert!(line.ends_with("\"LINESTRING Z (1.0000 2.0000 3.0000, 1.0000 2.0000 4.0000)\""), "{line}");
        assert_eq!(next_id(&r), 4);
        assert_eq!(next_id(&AnnotationsRecord::default()), 1);
        let back: AnnotationsRecord = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(back, r);
        assert!(serde_json::to_string(&r)
            .unwrap()
            .contains("\"geometry\":{\"type\":\"LineString\",\"coordinates\":[[1.0,2.0,3.0]"));
    }
}
