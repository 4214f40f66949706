//! `nerf-asset serve PATH`: the asset (or a directory of assets) and the WebGPU viewer page
//! over HTTP, on 127.0.0.1 unless --host says otherwise.

use std::path::PathBuf;

use anyhow::{Context, Result};
use nerf_asset_web::{Config, Server};

use crate::exit::Status;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A .gltf/.glb file, or a directory of them (an index with thumbnails).
    pub path: PathBuf,
    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to bind; anything but 127.0.0.1 / ::1 makes the files reachable from other machines.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// Open the page in the default browser.
    #[arg(long)]
    pub open: bool,
    /// Where index thumbnails are cached (default: nerf-asset-thumbs in the system temp dir;
    /// never inside PATH).
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
}

pub fn run(args: &Args) -> Result<Status> {
    let mut config = Config::new(&args.path);
    config.port = args.port;
    config.host = args.host.clone();
    if let Some(c) = &args.cache_dir {
        config.cache_dir = c.clone();
    }
    let server = Server::start(&config)?;
    let page = server.start_page();
    // The first line is the address (scripts and tests read it).
    println!("serving {} at {}", args.path.display(), server.url());
    println!("open {page}  (Ctrl-C stops)");
    if args.open {
        if let Err(e) = open_browser(&page) {
            eprintln!("warning: could not open a browser: {e:#}");
        }
    }
    server.wait();
    Ok(Status::Success)
}

fn open_browser(url: &str) -> Result<()> {
    let (program, pre): (&str, &[&str]) = if cfg!(target_os = "macos") {
        ("open", &[])
    } else if cfg!(windows) {
        ("cmd", &["/c", "start", ""])
    } else {
        ("xdg-open", &[])
    };
    std::process::Command::new(program)
        .args(pre)
        .arg(url)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .with_context(|| format!("starting {program}"))?;
    Ok(())
}
