//! The app's files, compiled into the binary (no CDN, no build step).

/// `(name, content type, bytes)` of the app's files, served under `/app/`.
pub(crate) const FILES: &[(&str, &str, &str)] = &[
    ("app.js", "text/javascript; charset=utf-8", include_str!("../app/app.js")),
    ("ortho.js", "text/javascript; charset=utf-8", include_str!("../app/ortho.js")),
    ("cloud.js", "text/javascript; charset=utf-8", include_str!("../app/cloud.js")),
    ("plots.js", "text/javascript; charset=utf-8", include_str!("../app/plots.js")),
    ("style.css", "text/css; charset=utf-8", include_str!("../app/style.css")),
];

/// The page.
pub(crate) const INDEX: &str = include_str!("../app/index.html");
