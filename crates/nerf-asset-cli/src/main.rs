//! `nerf-asset`: the command-line tool for glTF neural assets (ADOBE_nerf_asset).
//!
//! One module per command under `commands/`. Exit codes: 0 success, 1 validation errors found,
//! 2 could not run, 130 interrupted by Ctrl-C. Every failure is one line on stderr naming the file and the field.

mod cancel;
mod commands;
mod compute;
mod exit;
mod output;
mod progress;
mod timings;

use std::process::ExitCode;

use clap::Parser;

/// Without `XDG_RUNTIME_DIR` (root in a container, CI) Mesa's Vulkan loader prints
/// "error: XDG_RUNTIME_DIR is invalid or not set" on every adapter query, which reads like
/// one of our errors; point it at the temp directory for this process only. Runs first, while
/// the process has one thread.
fn quiet_vulkan_loader() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
}

fn main() -> ExitCode {
    quiet_vulkan_loader();
    exit::install_panic_hook();
    cancel::install();
    let cli = match commands::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return exit::clap_error(e),
    };
    match commands::run(cli) {
        Ok(code) => code.into(),
        Err(e) if cancel::is_interrupted(&e) => {
            eprintln!(
                "error: interrupted: stopped before writing any output (temporary files removed)"
            );
            ExitCode::from(cancel::EXIT_INTERRUPTED)
        }
        Err(e) => exit::report(&e),
    }
}
