//! Writes sample clouds with extra dimensions for the independent-reader
//! checks of `scripts/check-formats.sh` (laspy, lazrs, plyfile).
//!
//! `cargo run --release -p tunnelrecon-cloud --example write_samples -- DIR`

use tunnelrecon_cloud::{create, ExtraDim, ExtraType, PointChunk, WriteOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).ok_or("usage: write_samples DIR")?);
    std::fs::create_dir_all(&dir)?;
    let n = 100_000;
    let mut c = PointChunk::default();
    let (mut rows, mut cols, mut dist) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let t = i as f64 * 1e-3;
        c.push([350_000.0 + t, 4_800_000.0 + 0.5 * t, 512.0 + (i % 100) as f64 * 0.01], (i * 7 % 65536) as u16);
        rows.push((i % 6144) as f64);
        cols.push((i / 6144) as f64);
        dist.push(i as f64 * 1e-6 - 0.01);
    }
    for ext in ["las", "laz", "ply"] {
        let opts = WriteOptions {
            extras: vec![
                ExtraDim::new("image_row", ExtraType::U16, "sensor pixel i"),
                ExtraDim::new("image_col", ExtraType::U32, "scan line k"),
                ExtraDim::new("c2c_distance", ExtraType::F64, "distance (m)"),
            ],
            ..Default::default()
        };
        let mut w = create(&dir.join(format!("sample.{ext}")), opts)?;
        w.write(&c, &[&rows, &cols, &dist])?;
        w.finish()?;
    }
    println!("wrote {n} points to {}/sample.{{las,laz,ply}}", dir.display());
    Ok(())
}
