//! `relic report`: the audit report of a restoration (HTML, Markdown or RO-Crate) into a folder.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::{Args, ValueEnum};
use relic::report::{License, ReportError, ReportFormat, ReportOptions};
use std::path::PathBuf;
use std::process::ExitCode;

/// The report's format on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// One self-contained index.html (pictures, 3-D viewer and retroanimation inlined)
    Html,
    /// README.md with the pictures as PNG files beside it
    Md,
    /// An RO-Crate (Process Run Crate) with PROV-JSON, the meshes and the pictures
    RoCrate,
}

/// Arguments of `relic report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The revision to report (default HEAD)
    pub rev: Option<String>,
    /// The folder to write into; it must be new or empty
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// The format
    #[arg(long, value_enum, default_value = "html")]
    pub format: FormatArg,
    /// Compare with other lines of restoration (branches or any revisions)
    #[arg(long, value_name = "BRANCH", num_args = 1..)]
    pub compare: Vec<String>,
    /// The license the report is published under: an SPDX identifier (CC-BY-4.0, CC0-1.0, …)
    /// or a license's URL; the RO-Crate's root names it, the page states it
    #[arg(long, value_name = "ID-OR-URL", value_parser = License::parse)]
    pub license: Option<License>,
}

fn report_err(e: ReportError) -> CliError {
    match e {
        ReportError::Repo(r) => r.into(),
        ReportError::BadCompare(..) => CliError::usage(e.to_string()),
        e => CliError::internal(e.into()),
    }
}

/// Runs `relic report`.
pub fn run(env: &Env, args: ReportArgs) -> CliResult<ExitCode> {
    let dir = env.output_dir(&args.output, "-o")?;
    if dir.exists() {
        if !dir.is_dir() {
            return Err(CliError::usage(format!("-o {}: not a folder", dir.display())));
        }
        let mut entries = std::fs::read_dir(&dir)
            .map_err(|e| CliError::input(anyhow::anyhow!("-o {}: cannot read it: {e}", dir.display())))?;
        if entries.next().is_some() {
            return Err(CliError::usage(format!(
                "-o {}: the folder is not empty; name a new or empty folder, so that no file of another report is left in it",
                dir.display()
            )));
        }
    }
    let repo = env.repo()?;
    let format = match args.format {
        FormatArg::Html => ReportFormat::Html,
        FormatArg::Md => ReportFormat::Markdown,
        FormatArg::RoCrate => ReportFormat::RoCrate,
    };
    let opts = ReportOptions { format, compare: args.compare.clone(), license: args.license.clone() };
    let bar = crate::cli::progress::Bar::new(env.quiet || env.json);
    let report = bar
        .phase("building the report", || {
            relic::report::build(&repo, args.rev.as_deref().unwrap_or("HEAD"), &opts)
        })
        .map_err(report_err)?;
    // Everything is computed; now write.
    let files = &report.files;
    let mut total = 0usize;
    for f in files {
        let path = f.path.split('/').fold(dir.clone(), |p, part| p.join(part));
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .map_err(|e| CliError::input(anyhow::anyhow!("cannot create {}: {e}", parent.display())))?;
        }
        env.write_output(&path, |w| w.write_all(&f.bytes))?;
        total += f.bytes.len();
    }
    let main = files.first().map(|f| dir.join(&f.path)).unwrap_or_else(|| dir.clone());
    if env.json {
        return env
            .print_json(&report.summary(&args.output.display().to_string()))
            .map(|_| ExitCode::SUCCESS);
    }
    env.note(format!("wrote {} file(s), {} bytes, into {}", files.len(), total, dir.display()));
    out!("{}", main.display());
    Ok(ExitCode::SUCCESS)
}
