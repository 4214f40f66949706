//! `nerf-asset validate`: every problem in a file, grouped by severity, like the Khronos
//! glTF-Validator. Exit 1 when there are errors, 0 otherwise (2 when the file cannot be read).

use std::path::PathBuf;

use anyhow::{bail, Result};
use nerf_asset::format::{validate_path, Limits, Report, Severity};
use serde_json::json;

use crate::exit::Status;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The .gltf or .glb file.
    pub file: PathBuf,
    /// Print the report as JSON (Khronos validator style) instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &Args) -> Result<Status> {
    if args.file.is_dir() {
        bail!(
            "{}: is a directory, expected a .gltf or .glb file",
            args.file.display()
        );
    }
    let (report, timings) = validate_path(&args.file, &Limits::default())?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&to_json(args, &report, timings.total()))?
        );
    } else {
        print_text(args, &report);
    }
    Ok(if report.has_errors() {
        Status::Invalid
    } else {
        Status::Success
    })
}

fn to_json(args: &Args, report: &Report, took: std::time::Duration) -> serde_json::Value {
    let messages: Vec<_> = [Severity::Error, Severity::Warning, Severity::Info]
        .into_iter()
        .flat_map(|s| report.with_severity(s))
        .map(|p| {
            json!({
                "code": p.code.as_str(),
                "severity": p.severity.as_str(),
                "pointer": p.pointer(),
                "path": p.path,
                "message": p.message,
            })
        })
        .collect();
    json!({
        "uri": args.file.display().to_string(),
        "validatedMs": took.as_secs_f64() * 1e3,
        "issues": {
            "numErrors": report.errors().count(),
            "numWarnings": report.warnings().count(),
            "numInfos": report.infos().count(),
            "messages": messages,
        },
    })
}

fn print_text(args: &Args, report: &Report) {
    let (e, w, i) = (
        report.errors().count(),
        report.warnings().count(),
        report.infos().count(),
    );
    println!(
        "{}: {e} error{}, {w} warning{}, {i} info{}",
        args.file.display(),
        plural(e),
        plural(w),
        plural(i)
    );
    for (sev, title) in [
        (Severity::Error, "Errors"),
        (Severity::Warning, "Warnings"),
        (Severity::Info, "Infos"),
    ] {
        let problems: Vec<_> = report.with_severity(sev).collect();
        if problems.is_empty() {
            continue;
        }
        println!();
        println!("{title}:");
        let code_w = problems
            .iter()
            .map(|p| p.code.as_str().len())
            .max()
            .unwrap_or(0);
        for p in problems {
            let pointer = p.pointer();
            println!(
                "  {:<code_w$}  {}  {}",
                p.code.as_str(),
                if pointer.is_empty() { "/" } else { &pointer },
                p.message
            );
        }
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}
