//! The routes, the token, the limits and the files under RUN.
//!
//! # Security
//! - Bound to 127.0.0.1 unless `--bind` says otherwise; another address
//!   needs a token ([`check_bind`]), and with a token every request must
//!   carry it (`Authorization: Bearer T`, or `?token=T` for the app's image
//!   URLs), else 401.
//! - Without a token the server answers only requests whose `Host` is a
//!   loopback name (`localhost`, `127.0.0.1`, `[::1]`): a web page
//!   elsewhere cannot reach it by DNS rebinding.
//! - `/files/PATH` serves a regular file under RUN only: a path with `..`,
//!   a root, a drive or a backslash (also percent-encoded: the path is
//!   decoded first) is 404, and so is one whose canonical path (symlinks
//!   resolved) leaves RUN's canonical path; folders are 404 (no listings).
//! - Request bodies are bounded ([`MAX_BODY`], 413 beyond).
//! - The only writes: RUN/annotations.geojson and RUN/view-cache/.

use crate::annotations::{self, NewAnnotation};
use crate::app;
use crate::cloud::{self, Slice, MAX_POINTS};
use crate::measure::{OrthoMeasure, Refused, Request as MeasureRequest};
use crate::run_info::{run_json, BlockRecords};
use crate::tiles::{TileError, TileSource, TILE_PX};
use crate::ViewError;
use axum::body::Body;
use axum::extract::{DefaultBodyLimit, Path as UrlPath, Query, Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{delete, get, post};
use axum::{Json, Router};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr};
use std::path::{Component, Path, PathBuf};
use std::sync::{Arc, Mutex};
use tunnelrecon_raster::TiffWindows;
use tunnelrecon_rundir::{AnnotationsRecord, ProfileRecord, RunDir, RunDirError};

/// The largest request body accepted (bytes).
pub const MAX_BODY: usize = 1 << 20;

/// How to serve.
#[derive(Debug, Clone)]
pub struct Options {
    /// the run folder
    pub run: PathBuf,
    /// the address to listen on (127.0.0.1 by default)
    pub bind: IpAddr,
    /// the port (0: any free one)
    pub port: u16,
    /// the token every request must carry, if any
    pub token: Option<String>,
}

/// Refuse a non-loopback address without a token, and a token that is too
/// short or not URL-safe.
///
/// # Errors
/// [`ViewError::CommandLine`] naming `--bind` or `--token`.
pub fn check_bind(bind: IpAddr, token: Option<&str>) -> Result<(), ViewError> {
    if let Some(t) = token {
        if t.len() < 16 || !t.chars().all(|c| c.is_ascii_alphanumeric() || "-._~".contains(c)) {
            return Err(ViewError::CommandLine {
                option: "--token",
                found: format!("of {} characters", t.len()),
                expected: "at least 16 characters of A-Z a-z 0-9 - . _ ~ (e.g. `openssl rand -hex 16`)".into(),
            });
        }
    }
    if !bind.is_loopback() && token.is_none() {
        return Err(ViewError::CommandLine {
            option: "--bind",
            found: bind.to_string(),
            expected: "a loopback address (127.0.0.1, ::1), or --token T: another address serves the run to the network, which needs a token".into(),
        });
    }
    Ok(())
}

struct BlockView {
    tiles: TileSource,
    ortho: OrthoMeasure,
}

/// The server's state: the run's records, read once at start, and the
/// annotations.
pub struct ViewState {
    run: RunDir,
    root: PathBuf,
    token: Option<String>,
    info: Value,
    profile: Option<ProfileRecord>,
    blocks: BTreeMap<usize, BlockView>,
    annotations: Mutex<AnnotationsRecord>,
    clouds: Mutex<BTreeMap<(usize, usize), Decimated>>,
    sections: Mutex<Option<SectionPoints>>,
}

impl std::fmt::Debug for ViewState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewState").field("run", &self.run).finish()
    }
}

impl ViewState {
    /// Read the run folder: profile.json, the sensors, each block's
    /// orthophoto sidecar and TIFF, the comparisons, the annotations.
    ///
    /// # Errors
    /// RUN is not a folder or has no profile.json; a record is malformed
    /// or newer; an orthophoto TIFF cannot be read.
    pub fn open(run: &Path, token: Option<String>) -> Result<Self, ViewError> {
        let root = std::fs::canonicalize(run)
            .map_err(|e| ViewError::NotARun { path: run.to_path_buf(), problem: e.to_string() })?;
        if !root.is_dir() {
            return Err(ViewError::NotARun { path: run.to_path_buf(), problem: "not a folder".into() });
        }
        let rd = RunDir::new(&root);
        let profile = rd.load_profile()?;
        let sensors = rd.sensor_ids().iter().map(|id| rd.load_sensor(id)).collect::<Result<Vec<_>, _>>()?;
        let mut blocks = BTreeMap::new();
        let mut records = Vec::new();
        for b in &profile.blocks {
            let k = b.block;
            let mut rec = BlockRecords { cloud: rd.block_cloud(k, "laz").is_file(), ..Default::default() };
            if rd.ortho_json(k).is_file() {
                let o = rd.load_ortho(k)?;
                let surface = rd.ortho_surface(k)?;
                let tif = rd.ortho_tif(k);
                let tiles = TileSource::open(&tif, &rd.view_cache_dir())?;
                rec.ortho = Some((o.clone(), tiles.top_level(), tiles.stretch()));
                rec.overview_level = tiles.overview_level();
                let ortho = OrthoMeasure::new(surface, o, &sensors, TiffWindows::open(&tif)?);
                blocks.insert(k, BlockView { tiles, ortho });
            }
            rec.compare = match rd.load_compare(k) {
                Ok(c) => Some(c),
                Err(RunDirError::StageNotRun { .. }) => None,
                Err(e) => return Err(e.into()),
            };
            records.push((k, rec));
        }
        let annotations = rd.load_annotations()?;
        let info = run_json(&profile.survey, Some(&profile), &sensors, &records, TILE_PX);
        Ok(ViewState {
            run: rd,
            root,
            token,
            info,
            profile: Some(profile),
            blocks,
            annotations: Mutex::new(annotations),
            clouds: Mutex::new(BTreeMap::new()),
            sections: Mutex::new(None),
        })
    }
}

/// An error answer: a status and a message, as `{"error": "..."}`.
struct ApiError(StatusCode, String);

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.0, Json(json!({"error": self.1}))).into_response()
    }
}

impl From<Refused> for ApiError {
    fn from(r: Refused) -> Self {
        ApiError(StatusCode::UNPROCESSABLE_ENTITY, r.0)
    }
}

fn not_found() -> ApiError {
    ApiError(StatusCode::NOT_FOUND, "not found".into())
}

type Shared = Arc<ViewState>;

/// A block's decimated cloud, by (block, point budget).
type Decimated = Arc<Vec<u8>>;

/// Each section's LiDAR points, `[x, y]` in its block frame.
type SectionPoints = Arc<Vec<Vec<[f32; 2]>>>;

/// The app's routes over `state`.
pub fn router(state: Arc<ViewState>) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/app/{file}", get(app_file))
        .route("/api/run", get(|State(s): State<Shared>| async move { Json(s.info.clone()) }))
        .route("/api/blocks/{k}/tiles/{z}/{x}/{y}", get(tile))
        .route("/api/blocks/{k}/cloud", get(block_cloud))
        .route("/api/blocks/{k}/measure", post(measure))
        .route("/api/sections/{i}", get(section))
        .route("/api/annotations", get(list_annotations).post(add_annotation))
        .route("/api/annotations/{id}", delete(delete_annotation))
        .route("/api/annotations.csv", get(annotations_csv))
        .route("/files/{*path}", get(file))
        .fallback(|| async { not_found() })
        .layer(DefaultBodyLimit::max(MAX_BODY))
        .layer(middleware::from_fn_with_state(state.clone(), guard))
        .with_state(state)
}

/// The token, the Host check, the body size and the common headers.
async fn guard(State(s): State<Shared>, req: Request, next: Next) -> Response {
    let declared = req.headers().get(header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()?.parse::<u64>().ok());
    if declared.is_some_and(|n| n > MAX_BODY as u64) {
        return ApiError(StatusCode::PAYLOAD_TOO_LARGE, format!("request bodies are at most {MAX_BODY} bytes"))
            .into_response();
    }
    match &s.token {
        Some(t) => {
            let bearer = req
                .headers()
                .get(header::AUTHORIZATION)
                .and_then(|v| v.to_str().ok())
                .and_then(|v| v.strip_prefix("Bearer "));
            let query = req.uri().query().unwrap_or("").split('&').find_map(|kv| kv.strip_prefix("token="));
            if !bearer.or(query).is_some_and(|given| same(given, t)) {
                return ApiError(
                    StatusCode::UNAUTHORIZED,
                    "this server needs its token: ?token=T or Authorization: Bearer T".into(),
                )
                .into_response();
            }
        }
        None => {
            let host = req.headers().get(header::HOST).and_then(|v| v.to_str().ok()).unwrap_or("");
            if !is_loopback_host(host) {
                return ApiError(
                    StatusCode::FORBIDDEN,
                    format!("host {host:?}: this server answers to localhost only"),
                )
                .into_response();
            }
        }
    }
    let mut r = next.run(req).await;
    let h = r.headers_mut();
    h.insert(header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff"));
    h.insert(header::REFERRER_POLICY, HeaderValue::from_static("no-referrer"));
    r
}

/// Compare in time independent of where they differ.
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

fn is_loopback_host(host: &str) -> bool {
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |(n, port)| if port.chars().all(|c| c.is_ascii_digit()) { n } else { host })
    };
    name.eq_ignore_ascii_case("localhost") || name.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

async fn index() -> Response {
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8"), (header::CACHE_CONTROL, "no-cache")], app::INDEX)
        .into_response()
}

async fn app_file(UrlPath(file): UrlPath<String>) -> Response {
    match app::FILES.iter().find(|(n, _, _)| *n == file) {
        Some((_, ty, body)) => {
            ([(header::CONTENT_TYPE, *ty), (header::CACHE_CONTROL, "no-cache")], *body).into_response()
        }
        None => not_found().into_response(),
    }
}

/// Run blocking work (file reads, decoding) off the async threads.
async fn blocking<T: Send + 'static>(f: impl FnOnce() -> Result<T, ApiError> + Send + 'static) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(f)
        .await
        .unwrap_or_else(|e| Err(ApiError(StatusCode::INTERNAL_SERVER_ERROR, format!("the request failed: {e}"))))
}

async fn tile(
    State(s): State<Shared>,
    UrlPath((k, z, x, y)): UrlPath<(usize, u32, u32, String)>,
) -> Result<Response, ApiError> {
    let y: u32 = y.strip_suffix(".png").and_then(|v| v.parse().ok()).ok_or_else(not_found)?;
    let png = blocking(move || {
        let b = s.blocks.get(&k).ok_or_else(not_found)?;
        b.tiles.png(z, x, y).map_err(|e| match e {
            TileError::OutOfRange => not_found(),
            TileError::Raster(e) => ApiError(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()),
            TileError::Io(p, e) => ApiError(StatusCode::INTERNAL_SERVER_ERROR, format!("{}: {e}", p.display())),
        })
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "image/png"), (header::CACHE_CONTROL, "max-age=3600")], png).into_response())
}

#[derive(serde::Deserialize)]
struct CloudQuery {
    points: Option<usize>,
}

async fn block_cloud(
    State(s): State<Shared>,
    UrlPath(k): UrlPath<usize>,
    Query(q): Query<CloudQuery>,
) -> Result<Response, ApiError> {
    let budget = q.points.unwrap_or(300_000).clamp(1, MAX_POINTS);
    let bytes = blocking(move || {
        if let Some(b) = s.clouds.lock().unwrap_or_else(|p| p.into_inner()).get(&(k, budget)) {
            return Ok(b.clone());
        }
        let path = s.run.block_cloud(k, "laz");
        if !path.is_file() {
            return Err(not_found());
        }
        let origin = block_origin(&s, k).ok_or_else(not_found)?;
        let (_, bytes) = cloud::decimated(&path, budget, origin)
            .map_err(|e| ApiError(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
        let bytes = Arc::new(bytes);
        let mut cache = s.clouds.lock().unwrap_or_else(|p| p.into_inner());
        if cache.len() >= 8 {
            cache.clear();
        }
        cache.insert((k, budget), bytes.clone());
        Ok(bytes)
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], Body::from(bytes.as_ref().clone())).into_response())
}

fn block_origin(s: &ViewState, k: usize) -> Option<[f64; 3]> {
    s.profile.as_ref()?.blocks.iter().find(|b| b.block == k).map(|b| b.frame.origin_world)
}

async fn measure(
    State(s): State<Shared>,
    UrlPath(k): UrlPath<usize>,
    Json(req): Json<MeasureRequest>,
) -> Result<Json<crate::measure::Response>, ApiError> {
    blocking(move || {
        let b = s.blocks.get(&k).ok_or_else(not_found)?;
        Ok(Json(b.ortho.measure(&req)?))
    })
    .await
}

async fn section(State(s): State<Shared>, UrlPath(i): UrlPath<usize>) -> Result<Json<Value>, ApiError> {
    blocking(move || {
        let p = s.profile.as_ref().ok_or_else(not_found)?;
        let fit = p.sections.get(i).ok_or_else(not_found)?;
        let points = section_points(&s, p)?;
        let curve = p
            .lining
            .iter()
            .filter(|l| l.block == fit.block)
            .min_by(|a, b| (a.chainage_m - fit.chainage_m).abs().total_cmp(&(b.chainage_m - fit.chainage_m).abs()))
            .map(|l| &l.points_m);
        Ok(Json(json!({
            "index": i, "block": fit.block, "section": fit.section, "chainage_m": fit.chainage_m,
            "slice_m": [fit.slice_from_m, fit.slice_to_m],
            "ellipse": {"a_m": fit.a_m, "b_m": fit.b_m, "phi_rad": fit.phi_rad, "x0_m": fit.x0_m, "y0_m": fit.y0_m, "rms_m": fit.rms_m},
            "curve_m": curve, "points_m": points[i],
        })))
    })
    .await
}

/// Every section's LiDAR points, read in one pass on the first request.
fn section_points(s: &ViewState, p: &ProfileRecord) -> Result<SectionPoints, ApiError> {
    let mut cached = s.sections.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(v) = cached.as_ref() {
        return Ok(v.clone());
    }
    let slices: Vec<Slice> = p
        .sections
        .iter()
        .map(|f| {
            let frame = p.blocks.iter().find(|b| b.block == f.block).map(|b| (&b.frame).into());
            frame.map(|frame| Slice { frame, from_m: f.slice_from_m, to_m: f.slice_to_m })
        })
        .collect::<Option<_>>()
        .ok_or_else(|| ApiError(StatusCode::INTERNAL_SERVER_ERROR, "a section of a block without a frame".into()))?;
    let files: Vec<PathBuf> = p.cloud_files.iter().filter(|f| f.is_file()).cloned().collect();
    let v = Arc::new(
        cloud::section_points(&files, &slices, 20_000)
            .map_err(|e| ApiError(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?,
    );
    *cached = Some(v.clone());
    Ok(v)
}

async fn list_annotations(State(s): State<Shared>) -> Json<AnnotationsRecord> {
    Json(s.annotations.lock().unwrap_or_else(|p| p.into_inner()).clone())
}

async fn add_annotation(State(s): State<Shared>, Json(a): Json<NewAnnotation>) -> Result<Response, ApiError> {
    blocking(move || {
        let b = s.blocks.get(&a.block).ok_or_else(|| {
            ApiError(StatusCode::UNPROCESSABLE_ENTITY, format!("block {} has no orthophoto", a.block))
        })?;
        let mut record = s.annotations.lock().unwrap_or_else(|p| p.into_inner());
        let f = annotations::feature(&b.ortho, &a, annotations::next_id(&record))?;
        let mut next = record.clone();
        next.features.push(f.clone());
        save(&s, &next)?;
        *record = next;
        Ok((StatusCode::CREATED, Json(f)).into_response())
    })
    .await
}

async fn delete_annotation(State(s): State<Shared>, UrlPath(id): UrlPath<u64>) -> Result<StatusCode, ApiError> {
    blocking(move || {
        let mut record = s.annotations.lock().unwrap_or_else(|p| p.into_inner());
        let mut next = record.clone();
        next.features.retain(|f| f.id != id);
        if next.features.len() == record.features.len() {
            return Err(not_found());
        }
        save(&s, &next)?;
        *record = next;
        Ok(StatusCode::NO_CONTENT)
    })
    .await
}

fn save(s: &ViewState, r: &AnnotationsRecord) -> Result<(), ApiError> {
    s.run.save_annotations(r).map(|_| ()).map_err(|e| ApiError(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))
}

async fn annotations_csv(State(s): State<Shared>) -> Response {
    let text = annotations::csv(&s.annotations.lock().unwrap_or_else(|p| p.into_inner()));
    (
        [
            (header::CONTENT_TYPE, "text/csv; charset=utf-8"),
            (header::CONTENT_DISPOSITION, "attachment; filename=\"annotations.csv\""),
        ],
        text,
    )
        .into_response()
}

/// The file under RUN that `rel` names, or `None`: see the module docs.
pub fn resolve(root: &Path, rel: &str) -> Option<PathBuf> {
    if rel.is_empty() || rel.contains(['\\', '\0']) || rel.contains(':') {
        return None;
    }
    let p = Path::new(rel);
    if !p.components().all(|c| matches!(c, Component::Normal(_))) {
        return None;
    }
    let full = std::fs::canonicalize(root.join(p)).ok()?;
    (full.starts_with(root) && full.is_file()).then_some(full)
}

async fn file(State(s): State<Shared>, UrlPath(rel): UrlPath<String>) -> Result<Response, ApiError> {
    let root = s.root.clone();
    let (path, bytes) = blocking(move || {
        let path = resolve(&root, &rel).ok_or_else(not_found)?;
        let bytes = std::fs::read(&path).map_err(|_| not_found())?;
        Ok((path, bytes))
    })
    .await?;
    let ty = match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "html" => "text/html; charset=utf-8",
        "json" | "geojson" => "application/json",
        "csv" => "text/csv; charset=utf-8",
        "png" => "image/png",
        "svg" => "image/svg+xml",
        "txt" | "toml" | "md" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    };
    // a run's HTML may show, not run scripts against this origin
    Ok(([(header::CONTENT_TYPE, ty), (header::CONTENT_SECURITY_POLICY, "sandbox")], bytes).into_response())
}

/// Serve `opts.run` until the process ends; `ready` is told the address
/// (with the port chosen when `opts.port` is 0) once it listens.
///
/// # Errors
/// As [`check_bind`] and [`ViewState::open`]; the address cannot be bound.
pub fn serve(opts: Options, ready: impl FnOnce(SocketAddr)) -> Result<(), ViewError> {
    check_bind(opts.bind, opts.token.as_deref())?;
    let state = Arc::new(ViewState::open(&opts.run, opts.token.clone())?);
    let addr = SocketAddr::new(opts.bind, opts.port);
    let listener =
        std::net::TcpListener::bind(addr).map_err(|source| ViewError::Bind { addr: addr.to_string(), source })?;
    listener.set_nonblocking(true).map_err(|source| ViewError::Bind { addr: addr.to_string(), source })?;
    let local = listener.local_addr().map_err(|source| ViewError::Bind { addr: addr.to_string(), source })?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_io()
        .build()
        .map_err(|source| ViewError::Bind { addr: addr.to_string(), source })?;
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::from_std(listener)
            .map_err(|source| ViewError::Bind { addr: addr.to_string(), source })?;
        ready(local);
        axum::serve(listener, router(state)).await.map_err(|source| ViewError::Bind { addr: addr.to_string(), source })
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn files_resolve_under_the_run_only() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("run");
        std::fs::create_dir_all(root.join("ortho")).unwrap();
        std::fs::write(root.join("ortho/a.json"), "{}").unwrap();
        std::fs::write(dir.path().join("secret.txt"), "outside").unwrap();
        let root = std::fs::canonicalize(&root).unwrap();
        assert_eq!(resolve(&root, "ortho/a.json"), Some(root.join("ortho/a.json")));
        for bad in [
            "",
            "ortho",
            "../secret.txt",
            "ortho/../../secret.txt",
            "/etc/passwd",
            "ortho\\a.json",
            "./ortho/a.json",
            "c:/x",
        ] {
            assert_eq!(resolve(&root, bad), None, "{bad:?}");
        }
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(dir.path().join("secret.txt"), root.join("out.txt")).unwrap();
            std::os::unix::fs::symlink(root.join("ortho/a.json"), root.join("in.json")).unwrap();
            assert_eq!(resolve(&root, "out.txt"), None, "a symlink out of RUN");
            assert_eq!(resolve(&root, "in.json"), Some(root.join("ortho/a.json")), "a symlink inside RUN");
        }
    }

    #[test]
    fn a_network_address_needs_a_good_token() {
        let any: IpAddr = "0.0.0.0".parse().unwrap();
        let e = check_bind(any, None).unwrap_err().to_string();
        assert!(e.contains("--bind 0.0.0.0") && e.contains("--token"), "{e}");
        assert!(check_bind(any, Some("0123456789abcdef")).is_ok());
        assert!(check_bind(any, Some("short")).unwrap_err().to_string().contains("--token"));
        assert!(check_bind("127.0.0.1".parse().unwrap(), None).is_ok());
        assert!(check_bind("::1".parse().unwrap(), None).is_ok());
    }

    #[test]
    fn loopback_hosts() {
        for h in ["localhost", "localhost:8686", "127.0.0.1:1", "[::1]:8686", "127.1.2.3"] {
            assert!(is_loopback_host(h), "{h}");
        }
        for h in ["", "evil.example", "evil.example:8686", "10.0.0.1:80", "localhost.evil.example"] {
            assert!(!is_loopback_host(h), "{h}");
        }
        assert!(same("abc", "abc") && !same("abc", "abd") && !same("abc", "ab"));
    }
}
