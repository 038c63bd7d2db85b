use anyhow::Result;
use std::io::Write as _;
use std::net::IpAddr;
use std::path::PathBuf;
use tunnelrecon_view::{serve, Options};

/// The inspection workstation: a local web application over a run folder
///
/// Serves RUN (written by `run`) and the app (compiled into the binary,
/// nothing from the network) until stopped with Ctrl-C: the tunnel at a
/// glance (plan and long section of the axis, blocks, sections and their
/// fits over the LiDAR points, the accuracy figures), each block's
/// orthophoto as zoomable tiles, its 3D cloud, and tools that measure by
/// clicking (points, lengths, crack widths, 20 cm squares, with the
/// calibration's uncertainty) and save damage annotations to
/// RUN/annotations.geojson. Prints the URL; opens nothing. The tile pyramid
/// is cached in RUN/view-cache/ (safe to delete); its coarse levels come
/// from ortho/overview/block-KK.tif when the ortho stage wrote one
/// (`--make-overviews` writes it for an older run). Endpoints: docs/view.md.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  tunnelrecon view run/                          http://127.0.0.1:8686/\n  tunnelrecon view run/ --port 0                 any free port (printed)\n  tunnelrecon view run/ --bind 0.0.0.0 --token \"$(openssl rand -hex 16)\"\n                                                 on the network: every request needs the token\n  tunnelrecon view run/ --make-overviews         write ortho/overview/block-KK.tif for an older run, exit\n  curl http://127.0.0.1:8686/api/run             the run as JSON\n  curl -o notes.csv http://127.0.0.1:8686/api/annotations.csv"
)]
pub struct Args {
    /// the run folder
    run: PathBuf,
    /// the port (0: any free one)
    #[arg(long, default_value_t = 8686)]
    port: u16,
    /// the address to listen on; anything but a loopback address needs --token
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// a token every request must carry (?token=T or Authorization: Bearer T); at least 16 URL-safe characters
    #[arg(long)]
    token: Option<String>,
    /// (re)make each block's ortho/overview/block-KK.tif (the coarse tile levels, written by the ortho stage) from its TIFF, then exit without serving: for runs older than it
    #[arg(long)]
    make_overviews: bool,
}

pub fn run(a: Args, quiet: bool) -> Result<()> {
    if a.make_overviews {
        let t = std::time::Instant::now();
        let made = tunnelrecon_view::tiles::make_overviews(&a.run)?;
        if !quiet {
            for (k, p) in &made {
                println!("block {k}: {}", p.display());
            }
            println!("{} overview(s), {:.1} s", made.len(), t.elapsed().as_secs_f64());
        }
        return Ok(());
    }
    let token = a.token.clone();
    serve(Options { run: a.run, bind: a.bind, port: a.port, token: a.token }, move |addr| {
        let host = if addr.ip().is_unspecified() { "127.0.0.1".to_string() } else { addr.ip().to_string() };
        let host = if host.contains(':') { format!("[{host}]") } else { host };
        let q = token.map(|t| format!("?token={t}")).unwrap_or_default();
        // the URL is the one line a script waits for: print it even when quiet
        println!("http://{host}:{}/{q}", addr.port());
        if !quiet {
            println!("serving the run folder; Ctrl-C stops");
        }
        let _ = std::io::stdout().flush();
    })?;
    Ok(())
}
