//! Who may talk to the server: the Host check (against DNS rebinding, where a page on another
//! site renames itself to 127.0.0.1 and reads what the server answers) and the Origin check
//! (cross-origin use only for the one origin `--cors` names).

use std::net::{IpAddr, SocketAddr};

/// The names a request's Host may carry, and the origin allowed cross-origin.
#[derive(Debug, Clone)]
pub struct Guard {
    port: u16,
    /// Lower-case host names (IPv6 in brackets), matched with the bound port.
    names: Vec<String>,
    /// `--allow-host` entries that carry their own port (`name:port`), lower-case.
    with_port: Vec<String>,
    cors: Option<String>,
}

impl Guard {
    pub fn new(bound: SocketAddr, allow_hosts: &[String], cors: Option<&str>) -> Guard {
        let mut names: Vec<String> = ["localhost", "127.0.0.1", "[::1]"]
            .map(str::to_string)
            .to_vec();
        names.push(host_literal(bound.ip()));
        names.dedup();
        let mut with_port = Vec::new();
        for h in allow_hosts {
            let h = h.trim().to_ascii_lowercase();
            match split_port(&h) {
                (name, Some(_)) if !name.is_empty() => with_port.push(h.clone()),
                _ if !names.contains(&h) => names.push(h),
                _ => {}
            }
        }
        Guard {
            port: bound.port(),
            names,
            with_port,
            cors: cors.map(|c| c.trim_end_matches('/').to_string()),
        }
    }

    /// `Err(one-line reason)` when the Host header names something not allowed.
    pub fn check_host(&self, host: Option<&str>) -> Result<(), String> {
        let Some(raw) = host.map(str::trim).filter(|h| !h.is_empty()) else {
            return Err("no Host header: this server answers only requests that name it".into());
        };
        let h = raw.to_ascii_lowercase();
        if self.with_port.contains(&h) {
            return Ok(());
        }
        let (name, port) = split_port(&h);
        let port_ok = match port {
            Some(p) => p.parse::<u16>().ok() == Some(self.port),
            None => self.port == 80,
        };
        if port_ok && self.names.iter().any(|n| n == name) {
            return Ok(());
        }
        Err(format!(
            "Host {raw:?} is not allowed: this server answers {} on port {} (name more hosts with --allow-host)",
            self.names.join(", "),
            self.port
        ))
    }

    /// `Err(one-line reason)` for a cross-origin request from an origin `--cors` did not name.
    /// Same-origin requests (Origin `http://HOST`) and requests without Origin pass.
    pub fn check_origin(&self, origin: Option<&str>, host: Option<&str>) -> Result<(), String> {
        let Some(origin) = origin.map(str::trim) else {
            return Ok(());
        };
        let same = host.is_some_and(|h| origin.eq_ignore_ascii_case(&format!("http://{h}")));
        if same || self.allows_cors(origin) {
            return Ok(());
        }
        Err(format!(
            "cross-origin request from {origin:?} refused (allow one origin with --cors ORIGIN)"
        ))
    }

    /// Whether `origin` is the one `--cors` named (responses to it carry
    /// `Access-Control-Allow-Origin`).
    pub fn allows_cors(&self, origin: &str) -> bool {
        self.cors
            .as_deref()
            .is_some_and(|c| c.eq_ignore_ascii_case(origin.trim_end_matches('/')))
    }
}

/// `name` and `port` of `host[:port]` (`[v6]:port` keeps its brackets).
fn split_port(h: &str) -> (&str, Option<&str>) {
    if h.starts_with('[') {
        return match h.find(']') {
            Some(i) => (&h[..=i], h[i + 1..].strip_prefix(':')),
            None => (h, None),
        };
    }
    match h.rsplit_once(':') {
        Some((n, p)) if !n.contains(':') => (n, Some(p)),
        _ => (h, None),
    }
}

/// An address as it appears in a Host header.
fn host_literal(ip: IpAddr) -> String {
    match ip {
        IpAddr::V4(v4) => v4.to_string(),
        IpAddr::V6(v6) => format!("[{v6}]"),
    }
}

/// What binding `host` exposes, when it is not a loopback address: a warning for the user.
pub fn exposure_warning(host: &str) -> Option<String> {
    let loopback = host.eq_ignore_ascii_case("localhost")
        || host
            .trim_matches(['[', ']'])
            .parse::<IpAddr>()
            .is_ok_and(|ip| ip.is_loopback());
    (!loopback).then(|| {
        format!(
            "warning: --host {host} is not a loopback address: every machine that can reach this port \
can read the served .gltf/.glb files, the resources they reference, the index and thumbnails, \
and have frames rendered; requests must still name an allowed Host (add this machine's name \
or address with --allow-host)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hosts() {
        let g = Guard::new(
            "127.0.0.1:8080".parse().unwrap(),
            &["my.box".into(), "other:9".into()],
            Some("http://app.example"),
        );
        for ok in [
            "localhost:8080",
            "LOCALHOST:8080",
            "127.0.0.1:8080",
            "[::1]:8080",
            "my.box:8080",
            "other:9",
        ] {
            assert!(g.check_host(Some(ok)).is_ok(), "{ok}");
        }
        for bad in [
            "evil.example",
            "evil.example:8080",
            "localhost:8081",
            "localhost",
            "other:8080",
            "127.0.0.1.evil.example:8080",
            "",
        ] {
            let e = g.check_host(Some(bad)).unwrap_err();
            assert!(!e.contains('\n'), "{e}");
        }
        assert!(g.check_host(None).is_err());
        assert!(g
            .check_origin(Some("http://localhost:8080"), Some("localhost:8080"))
            .is_ok());
        assert!(g
            .check_origin(Some("http://app.example/"), Some("localhost:8080"))
            .is_ok());
        assert!(g
            .check_origin(Some("http://evil.example"), Some("localhost:8080"))
            .is_err());
        assert!(g.check_origin(None, Some("localhost:8080")).is_ok());
        let v6 = Guard::new("[::1]:80".parse().unwrap(), &[], None);
        assert!(v6.check_host(Some("[::1]")).is_ok());
        assert!(v6.check_host(Some("localhost")).is_ok());
    }

    #[test]
    fn exposure() {
        assert!(exposure_warning("127.0.0.1").is_none());
        assert!(exposure_warning("::1").is_none());
        assert!(exposure_warning("localhost").is_none());
        assert!(exposure_warning("0.0.0.0")
            .unwrap()
            .contains("--allow-host"));
    }
}
