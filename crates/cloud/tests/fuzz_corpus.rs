//! The fuzz corpus as regression tests: every seed and every input that
//! once crashed a reader (fuzz/corpus/cloud_*/, see docs/fuzzing.md) must
//! read to a cloud or an error, never a panic or an abort.

use std::path::Path;

/// As the `cloud_e57_pages` target does: its logical input paged with CRCs.
#[path = "../../../fuzz/fuzz_targets/paging.rs"]
mod paging;

#[test]
fn every_corpus_file_reads_or_fails_cleanly() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus");
    let mut n = 0;
    for (dir, ext) in [
        ("cloud_las", "las"),
        ("cloud_laz", "laz"),
        ("cloud_ply", "ply"),
        ("cloud_xyz", "xyz"),
        ("cloud_e57", "e57"),
        ("cloud_e57_pages", "e57"),
    ] {
        for e in std::fs::read_dir(root.join(dir)).unwrap().flatten() {
            // the readers dispatch on the extension: give each input its target's
            let tmp = std::env::temp_dir().join(format!("tunnelrecon-corpus-{}-{n}.{ext}", std::process::id()));
            let bytes = std::fs::read(e.path()).unwrap();
            std::fs::write(&tmp, if dir == "cloud_e57_pages" { paging::paged(&bytes) } else { bytes }).unwrap();
            let r = tunnelrecon_cloud::read_all(&tmp);
            if e.file_name().to_string_lossy().starts_with("seed") {
                assert!(r.is_ok(), "{}: a seed is a valid file: {:?}", e.path().display(), r.err());
            }
            let _ = std::fs::remove_file(&tmp);
            if e.file_name().to_string_lossy().starts_with("regress-") {
                assert!(r.is_err(), "{}: a malformed input must be an error", e.path().display());
            }
            n += 1;
        }
    }
    assert!(n >= 8, "{n} corpus files");
}
