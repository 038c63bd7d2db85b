//! Shared by the targets: the input as a file.

use std::path::PathBuf;

/// The input as a file with the extension the reader dispatches on (the
/// readers take paths; /dev/shm keeps it in memory).
pub fn as_file(data: &[u8], ext: &str) -> PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() { PathBuf::from("/dev/shm") } else { std::env::temp_dir() };
    let p = dir.join(format!("tunnelrecon-fuzz-{}.{ext}", std::process::id()));
    std::fs::write(&p, data).expect("temp file");
    p
}

/// As the CLI does: a panic inside a guarded call into a dependency becomes
/// an error; any other panic still aborts (libfuzzer-sys's hook). The CSV
/// and TOML targets call no guarded code and do not install it.
#[allow(dead_code)]
pub fn quiet_guarded_panics() {
    let abort = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !tunnelrecon_core::guard::in_guarded_call() {
            abort(info);
        }
    }));
}
