//! `nerf-asset serve PATH`: the asset (or a directory of assets) and the WebGPU viewer page
//! over HTTP, on 127.0.0.1 unless --host says otherwise. What is served and refused is the
//! web crate's (`nerf_asset_web`); this file parses flags and prints.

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
    /// Address to bind; anything but a loopback address makes the assets reachable from
    /// other machines (a warning says so).
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// Also answer requests whose Host header is NAME (with the port) or NAME:PORT; by
    /// default only the bound address, localhost, 127.0.0.1 and [::1] (against DNS rebinding).
    #[arg(long, value_name = "NAME")]
    pub allow_host: Vec<String>,
    /// Allow cross-origin use (the API, files, renders) from this one origin, e.g.
    /// http://localhost:5173; other origins are refused.
    #[arg(long, value_name = "ORIGIN")]
    pub cors: Option<String>,
    /// Open the page in the browser ($BROWSER when set, else the desktop's default).
    #[arg(long)]
    pub open: bool,
    /// Where index thumbnails are cached (default: the per-user cache directory's
    /// nerf-asset/thumbs, e.g. ~/.cache/nerf-asset/thumbs; created readable by you only).
    #[arg(long, value_name = "DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Renders waiting at most; more are answered 503 with Retry-After.
    #[arg(long, value_name = "N", default_value_t = nerf_asset_web::DEFAULT_RENDER_QUEUE)]
    pub render_queue: usize,
    /// Seconds one render may take, waiting included; past it the answer is 503.
    #[arg(long, value_name = "SECONDS", default_value_t = nerf_asset_web::DEFAULT_RENDER_DEADLINE.as_secs())]
    pub render_timeout: u64,
}

pub fn run(args: &Args) -> Result<Status> {
    let mut config = Config::new(&args.path);
    config.port = args.port;
    config.host = args.host.clone();
    config.allow_hosts = args.allow_host.clone();
    config.cors = args.cors.clone();
    config.render_queue = args.render_queue.max(1);
    config.render_deadline = std::time::Duration::from_secs(args.render_timeout.max(1));
    if let Some(c) = &args.cache_dir {
        config.cache_dir = Some(c.clone());
    }
    if let Some(w) = nerf_asset_web::exposure_warning(&args.host) {
        eprintln!("{w}");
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

/// Opens `url` with `$BROWSER` when set (as Python's webbrowser and xdg-open read it: the
/// first `:`-separated command, `%s` replaced by the URL or the URL appended), else the
/// platform's opener.
fn open_browser(url: &str) -> Result<()> {
    let (program, args) = match std::env::var("BROWSER")
        .ok()
        .and_then(|b| browser_command(&b, url))
    {
        Some(c) => c,
        None => platform_opener(url),
    };
    std::process::Command::new(&program)
        .args(&args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .with_context(|| format!("starting {program}"))?;
    Ok(())
}

/// `$BROWSER`'s first command as program and arguments; `None` when it names none.
fn browser_command(browser: &str, url: &str) -> Option<(String, Vec<String>)> {
    let first = browser.split(':').map(str::trim).find(|c| !c.is_empty())?;
    let mut words = first.split_whitespace().map(str::to_string);
    let program = words.next()?;
    let mut args: Vec<String> = words.collect();
    if args.iter().any(|a| a.contains("%s")) {
        for a in &mut args {
            *a = a.replace("%s", url);
        }
    } else {
        args.push(url.to_string());
    }
    Some((program, args))
}

fn platform_opener(url: &str) -> (String, Vec<String>) {
    let (program, pre): (&str, &[&str]) = if cfg!(target_os = "macos") {
        ("open", &[])
    } else if cfg!(windows) {
        ("cmd", &["/c", "start", ""])
    } else {
        ("xdg-open", &[])
    };
    let mut args: Vec<String> = pre.iter().map(|s| s.to_string()).collect();
    args.push(url.to_string());
    (program.to_string(), args)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn browser_variable_forms() {
        let url = "http://127.0.0.1:1/";
        assert_eq!(
            browser_command("firefox", url),
            Some(("firefox".into(), vec![url.into()]))
        );
        assert_eq!(
            browser_command("chromium --new-window %s:firefox", url),
            Some(("chromium".into(), vec!["--new-window".into(), url.into()]))
        );
        assert_eq!(browser_command(" : ", url), None);
    }
}
