//! The TIFF fuzz corpus as regression tests (see docs/fuzzing.md): every
//! seed and every input that once crashed the reader reads or fails
//! cleanly; a `regress-*` input must be an error.

use std::path::Path;

#[test]
fn every_tiff_corpus_file_reads_or_fails_cleanly() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/tiff");
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let r = tunnelrecon_raster::tiff_info(&e.path()).and_then(|_| tunnelrecon_raster::read_tiff(&e.path()));
        if e.file_name().to_string_lossy().starts_with("regress-") {
            assert!(r.is_err(), "{}", e.path().display());
        } else {
            assert!(r.is_ok(), "{}: {:?}", e.path().display(), r.err());
        }
        n += 1;
    }
    assert!(n >= 3);
}
