//! Exit codes, the one-line error report, and the last-resort panic hook.

use std::process::ExitCode;

/// How a command finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// 0: success.
    Success,
    /// 1: the command ran and found validation errors.
    Invalid,
}

impl From<Status> for ExitCode {
    fn from(s: Status) -> ExitCode {
        match s {
            Status::Success => ExitCode::SUCCESS,
            Status::Invalid => ExitCode::from(1),
        }
    }
}

/// Exit code for "could not run" (bad file, bad arguments, missing adapter, ...).
pub const COULD_NOT_RUN: u8 = 2;

/// Flattens an error chain into one line: `outer: inner: root`, newlines removed.
/// A cause whose text the message already contains (errors that print their source) is
/// not repeated.
pub fn one_line(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Prints the error as one line on stderr and returns exit code 2.
pub fn report(e: &anyhow::Error) -> ExitCode {
    eprintln!("error: {}", one_line(e));
    ExitCode::from(COULD_NOT_RUN)
}

/// Help and version go to stdout with exit 0; usage errors become one line and exit 2.
pub fn clap_error(e: clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp
        | ErrorKind::DisplayVersion
        | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                ExitCode::from(COULD_NOT_RUN)
            } else {
                ExitCode::SUCCESS
            }
        }
        _ => {
            eprintln!("error: {} (see --help)", clap_first_paragraph(&e));
            ExitCode::from(COULD_NOT_RUN)
        }
    }
}

/// The first paragraph of clap's message on one line, with the indented lines that belong to
/// it ("the following required arguments were not provided:" is followed by their names).
fn clap_first_paragraph(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let para: Vec<&str> = text
        .lines()
        .map(str::trim)
        .skip_while(|l| l.is_empty())
        .take_while(|l| !l.is_empty())
        .collect();
    let joined = para.join(" ");
    let joined = joined.strip_prefix("error: ").unwrap_or(&joined);
    if joined.is_empty() {
        "invalid arguments".to_string()
    } else {
        joined.to_string()
    }
}

/// `nerf-asset inspect --json | head`: a closed stdout ends the program quietly, as SIGPIPE
/// would for a C tool (Rust ignores SIGPIPE, so `println!` panics instead).
fn broken_pipe(info: &std::panic::PanicHookInfo<'_>) -> bool {
    let text = panic_text(info);
    text.contains("failed printing to stdout") && text.contains("Broken pipe")
}

fn panic_text(info: &std::panic::PanicHookInfo<'_>) -> String {
    info.payload()
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| info.payload().downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown cause".to_string())
}

/// A panic is a bug, but the user still gets one line and exit code 2, not a backtrace.
pub fn install_panic_hook() {
    if std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0") {
        // Developers asking for a backtrace get the default hook plus the exit code.
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if broken_pipe(info) {
                std::process::exit(0);
            }
            default(info);
            std::process::exit(COULD_NOT_RUN as i32);
        }));
        return;
    }
    std::panic::set_hook(Box::new(|info| {
        if broken_pipe(info) {
            std::process::exit(0);
        }
        let msg = panic_text(info);
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        let msg = msg.split_whitespace().collect::<Vec<_>>().join(" ");
        eprintln!("error: internal error (a bug, please report it): {msg}{at}");
        std::process::exit(COULD_NOT_RUN as i32);
    }));
}
