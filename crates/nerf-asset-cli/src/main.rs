//! `nerf-asset`: the command-line tool for glTF neural assets (ADOBE_nerf_asset).
//!
//! One module per command under `commands/`. Exit codes: 0 success, 1 validation errors found,
//! 2 could not run. Every failure is one line on stderr naming the file and the field.

mod commands;
mod engine;
mod exit;
mod output;
mod progress;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    exit::install_panic_hook();
    let cli = match commands::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return exit::clap_error(e),
    };
    match commands::run(cli) {
        Ok(code) => code.into(),
        Err(e) => exit::report(&e),
    }
}
