//! Round trips and bad files for every format tunnelrecon reads and writes.

// test helpers outside #[test] functions: a panic is a failed test
#![allow(clippy::unwrap_used, clippy::expect_used)]

use tunnelrecon_cloud::{create, open, read_all, CloudError, ExtraDim, ExtraType, PointChunk, WriteOptions};

fn sample(n: usize) -> PointChunk {
    let mut c = PointChunk::default();
    for i in 0..n {
        let t = i as f64 * 0.001;
        c.push([350_000.123_4 + t, 4_800_000.5 + 2.0 * t, 512.25 - t], (i % 65535) as u16);
    }
    c
}

fn write(path: &std::path::Path, c: &PointChunk, extras: bool) {
    let opts = WriteOptions {
        extras: if extras {
            vec![
                ExtraDim::new("image_row", ExtraType::U16, "sensor pixel"),
                ExtraDim::new("c2c_distance", ExtraType::F64, "distance (m)"),
            ]
        } else {
            vec![]
        },
        ..Default::default()
    };
    let rows: Vec<f64> = (0..c.len()).map(|i| (i % 6144) as f64).collect();
    let dist: Vec<f64> = (0..c.len()).map(|i| i as f64 * 1e-3).collect();
    let mut w = create(path, opts).unwrap();
    // two chunks
    let half = c.len() / 2;
    let split = |a: usize, b: usize| PointChunk {
        x: c.x[a..b].to_vec(),
        y: c.y[a..b].to_vec(),
        z: c.z[a..b].to_vec(),
        intensity: c.intensity[a..b].to_vec(),
    };
    if extras {
        w.write(&split(0, half), &[&rows[..half], &dist[..half]]).unwrap();
        w.write(&split(half, c.len()), &[&rows[half..], &dist[half..]]).unwrap();
    } else {
        w.write(&split(0, half), &[]).unwrap();
        w.write(&split(half, c.len()), &[]).unwrap();
    }
    assert_eq!(w.finish().unwrap(), c.len() as u64);
}

#[test]
fn round_trip_every_writable_format() {
    let dir = tempfile::tempdir().unwrap();
    let c = sample(10_001);
    for ext in ["las", "laz", "ply", "xyz"] {
        let p = dir.path().join(format!("cloud.{ext}"));
        write(&p, &c, true);
        let back = read_all(&p).unwrap();
        assert_eq!(back.len(), c.len(), "{ext}");
        let tol = if ext == "ply" { 0.0 } else { 0.000_05 + 1e-9 };
        for i in (0..c.len()).step_by(97) {
            for (a, b) in [(c.x[i], back.x[i]), (c.y[i], back.y[i]), (c.z[i], back.z[i])] {
                assert!((a - b).abs() <= tol, "{ext} point {i}: {a} vs {b}");
            }
            assert_eq!(c.intensity[i], back.intensity[i], "{ext}");
        }
        // no temporary left behind
        let leftovers: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty());
    }
}

#[test]
fn las_extra_bytes_are_described() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.las");
    write(&p, &sample(100), true);
    let r = las::Reader::from_path(&p).unwrap();
    let h = r.header();
    assert_eq!(h.point_format().extra_bytes, 10);
    assert_eq!((h.version().major, h.version().minor), (1, 4));
    let vlr = h.all_vlrs().find(|v| v.user_id == "LASF_Spec" && v.record_id == 4).expect("extra bytes vlr");
    assert_eq!(vlr.data.len(), 2 * 192);
    assert_eq!(&vlr.data[4..13], b"image_row");
    assert_eq!(vlr.data[2], 3);
    assert_eq!(&vlr.data[192 + 4..192 + 16], b"c2c_distance");
    assert_eq!(vlr.data[192 + 2], 10);
    // the values are where the descriptors say
    let mut r = las::Reader::from_path(&p).unwrap();
    let pts = r.read_all().unwrap();
    let raw = pts.raw_bytes();
    let rec = pts.record_len();
    let row = u16::from_le_bytes([raw[rec * 7 + 30], raw[rec * 7 + 31]]);
    let d = f64::from_le_bytes(raw[rec * 7 + 32..rec * 7 + 40].try_into().unwrap());
    assert_eq!(row, 7);
    assert!((d - 0.007).abs() < 1e-15);
}

#[test]
fn truncated_las_is_reported_with_counts() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.las");
    write(&p, &sample(1000), false);
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() - 30 * 10]).unwrap();
    match open(&p) {
        Err(CloudError::Truncated { expected, found, .. }) => assert_eq!((expected, found), (1000, 990)),
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("truncated file accepted"),
    }
    // truncated laz
    let pz = dir.path().join("t.laz");
    write(&pz, &sample(100_000), false);
    let bytes = std::fs::read(&pz).unwrap();
    std::fs::write(&pz, &bytes[..bytes.len() / 2]).unwrap();
    let err = open(&pz).and_then(|mut r| {
        let mut c = PointChunk::default();
        while r.read_chunk(&mut c, 50_000)? > 0 {}
        Ok(())
    });
    assert!(err.is_err(), "half a LAZ file read without error");
    // a header-sized scrap
    let ps = dir.path().join("s.las");
    std::fs::write(&ps, b"LASF").unwrap();
    let msg = open(&ps).err().unwrap().to_string();
    assert!(msg.contains("s.las") && msg.contains("shorter than a LAS header"), "{msg}");
}

#[test]
fn text_formats_name_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.xyz");
    std::fs::write(&p, "x y z intensity\n1 2 3 4\n1 nan 3 4\n").unwrap();
    let e = read_all(&p).unwrap_err();
    assert!(matches!(e, CloudError::NonFinite { line: Some(3), .. }), "{e}");
    std::fs::write(&p, "1,2,3\n4,5\n").unwrap();
    let msg = read_all(&p).unwrap_err().to_string();
    assert!(msg.contains("line 2"), "{msg}");
    std::fs::write(&p, "").unwrap();
    assert!(matches!(read_all(&p), Err(CloudError::Empty { .. })));
    // ascii ply with a face element after the vertices, intensity as float
    let q = dir.path().join("b.ply");
    std::fs::write(&q, "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty float scalar_intensity\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n1 2 3 10\n4 5 6 20\n").unwrap();
    let c = read_all(&q).unwrap();
    assert_eq!(c.to_rows(), vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    assert_eq!(c.intensity, vec![10, 20]);
    std::fs::write(&q, "ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty double x\nproperty double y\nproperty double z\nend_header\n").unwrap();
    assert!(matches!(read_all(&q), Err(CloudError::Truncated { expected: 5, found: 0, .. })));
    assert!(matches!(open(&dir.path().join("missing.laz")), Err(CloudError::Io { .. })));
    assert!(matches!(
        open(&dir.path().join("a.obj")),
        Err(CloudError::Io { .. }) | Err(CloudError::UnsupportedFormat { .. })
    ));
}

#[test]
fn e57_written_by_the_e57_crate_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.e57");
    {
        let mut w = e57::E57Writer::from_file(&p, "guid-file").unwrap();
        let proto = vec![
            e57::Record {
                name: e57::RecordName::CartesianX,
                data_type: e57::RecordDataType::Double { min: None, max: None },
            },
            e57::Record {
                name: e57::RecordName::CartesianY,
                data_type: e57::RecordDataType::Double { min: None, max: None },
            },
            e57::Record {
                name: e57::RecordName::CartesianZ,
                data_type: e57::RecordDataType::Double { min: None, max: None },
            },
        ];
        let mut pc = w.add_pointcloud("guid-pc", proto).unwrap();
        for i in 0..1000 {
            let v = i as f64;
            pc.add_point(vec![
                e57::RecordValue::Double(350_000.0 + v),
                e57::RecordValue::Double(4_800_000.0 - v),
                e57::RecordValue::Double(0.5 * v),
            ])
            .unwrap();
        }
        pc.finalize().unwrap();
        w.finalize().unwrap();
    }
    let c = read_all(&p).unwrap();
    assert_eq!(c.len(), 1000);
    assert_eq!(c.point(999), [350_999.0, 4_799_001.0, 499.5]);
}

#[test]
fn las_1_2_point_formats_written_by_the_las_crate_are_read() {
    let dir = tempfile::tempdir().unwrap();
    for (minor, fmt) in [(2u8, 0u8), (2, 1), (2, 3), (3, 2), (4, 6), (4, 7), (4, 8)] {
        let p = dir.path().join(format!("v1{minor}-f{fmt}.las"));
        let mut b = las::Builder::from((1, minor));
        b.point_format = las::point::Format::new(fmt).unwrap();
        b.transforms = las::Vector {
            x: las::Transform { scale: 0.001, offset: 350_000.0 },
            y: las::Transform { scale: 0.001, offset: 4_800_000.0 },
            z: las::Transform { scale: 0.001, offset: 0.0 },
        };
        let mut w = las::Writer::from_path(&p, b.into_header().unwrap()).unwrap();
        for i in 0..500 {
            let mut pt = las::Point {
                x: 350_000.5 + i as f64 * 0.01,
                y: 4_800_000.25,
                z: 500.0 + i as f64 * 0.001,
                intensity: i as u16,
                ..Default::default()
            };
            if b_has_gps(fmt) {
                pt.gps_time = Some(i as f64);
            }
            if matches!(fmt, 2 | 3 | 5 | 7 | 8 | 10) {
                pt.color = Some(las::Color { red: 1, green: 2, blue: 3 });
            }
            if matches!(fmt, 8 | 10) {
                pt.nir = Some(4);
            }
            w.write_point(pt).unwrap();
        }
        w.close().unwrap();
        drop(w);
        let c = read_all(&p).unwrap_or_else(|e| panic!("1.{minor} format {fmt}: {e}"));
        assert_eq!(c.len(), 500);
        assert!((c.x[499] - (350_000.5 + 4.99)).abs() < 1e-6 && c.intensity[7] == 7);
    }
}

fn b_has_gps(fmt: u8) -> bool {
    matches!(fmt, 1 | 3 | 4 | 5 | 6 | 7 | 8 | 9 | 10)
}

#[test]
fn laz_layer_sizes_beyond_their_chunk_are_refused_before_decoding() {
    // Found by fuzzing: `laz` 0.13 allocates a layer's announced size before
    // reading it. Every chunk of a valid file passes the check; a layer
    // announcing more bytes than its chunk holds is refused by name.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cloud.laz");
    let c = sample(120_000); // three 50 000-point chunks
    write(&p, &c, true);
    assert_eq!(read_all(&p).unwrap().len(), c.len());
    let bytes = std::fs::read(&p).unwrap();
    let data = u32::from_le_bytes(bytes[96..100].try_into().unwrap()) as usize;
    let rec = u16::from_le_bytes(bytes[105..107].try_into().unwrap()) as usize;
    // chunk 0: chunk table offset (8), one raw point, the point count (4), then
    // the layer sizes; the z layer is the second
    let mut bad = bytes.clone();
    let z = data + 8 + rec + 4 + 4;
    bad[z..z + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    std::fs::write(&p, &bad).unwrap();
    let e = read_all(&p).unwrap_err().to_string();
    assert!(e.contains("LAZ chunk 0 announces") && e.contains("bytes of layers"), "{e}");
    // a chunk table announcing more chunks than the point data can hold
    let table = i64::from_le_bytes(bytes[data..data + 8].try_into().unwrap()) as usize;
    let mut bad = bytes.clone();
    bad[table + 4..table + 8].copy_from_slice(&(bytes.len() as u32).to_le_bytes());
    std::fs::write(&p, &bad).unwrap();
    let e = read_all(&p).unwrap_err().to_string();
    assert!(e.contains("more than the") && e.contains("point data can hold"), "{e}");
    // a LASzip item declaring another size than its type's (the sizes still
    // adding up to the record): Point14 31 bytes, the extra bytes one fewer
    let vlr = bytes.windows(14).position(|w| w == b"laszip encoded").unwrap() - 2 + 54;
    let item = |k: usize| vlr + 34 + 6 * k + 2;
    let mut bad = bytes.clone();
    assert_eq!(u16::from_le_bytes([bad[item(0)], bad[item(0) + 1]]), 30);
    bad[item(0)..item(0) + 2].copy_from_slice(&31u16.to_le_bytes());
    let extra = u16::from_le_bytes([bad[item(1)], bad[item(1) + 1]]);
    bad[item(1)..item(1) + 2].copy_from_slice(&(extra - 1).to_le_bytes());
    std::fs::write(&p, &bad).unwrap();
    let e = read_all(&p).unwrap_err().to_string();
    assert!(e.contains("the LASzip item Point14 declares 31 bytes, that item has 30"), "{e}");
}
