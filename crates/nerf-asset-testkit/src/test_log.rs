//! The log `cargo xtask test` reads after the suites (`$NERF_ASSET_TEST_LOG`): skip lines and
//! case counts, so a skipped GPU or validator check is counted instead of passing silently.

use std::io::Write;

/// Appends `line` to `$NERF_ASSET_TEST_LOG` when it is set (one write per line: `O_APPEND`
/// keeps concurrent tests' lines whole). Printing it is the caller's choice.
pub fn record(line: &str) {
    if let Some(path) = std::env::var_os("NERF_ASSET_TEST_LOG") {
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
        {
            let _ = f.write_all(format!("{line}\n").as_bytes());
        }
    }
}
