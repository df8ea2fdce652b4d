//! `relic verify` and `relic fsck`: proving a history and checking a store.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use crate::cli::progress::Bar;
use clap::Args;
use relic::json::{FsckOutput, VerifyEntry};
use relic::progress::Progress;
use std::process::ExitCode;

/// Arguments of `relic verify`.
#[derive(Debug, Args)]
pub struct VerifyArgs {
    /// The commit (default HEAD)
    #[arg(conflicts_with = "all")]
    pub rev: Option<String>,
    /// Every commit a ref reaches
    #[arg(long)]
    pub all: bool,
}

/// Runs `relic verify`: exit 1 naming the first commit whose re-evaluated result differs.
pub fn verify(env: &Env, args: VerifyArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let ids: Vec<_> = if args.all {
        let mut all = repo.all_commits()?;
        all.reverse(); // oldest first, so the first mismatch named is the earliest
        all.into_iter().map(|(id, _)| id).collect()
    } else {
        vec![repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?]
    };
    let bar = Bar::new(env.quiet || env.json);
    bar.start("verifying", ids.len() as u64);
    let verified = repo.verify_all(&ids, &bar).map_err(|e| {
        bar.finish();
        CliError::check(format!("verify failed: {e}"))
    })?;
    let first_bad = verified.iter().find(|v| !v.ok()).cloned();
    let entries: Vec<VerifyEntry> = verified
        .iter()
        .map(|v| VerifyEntry { id: v.commit, recorded: v.recorded, evaluated: v.evaluated, ok: v.ok() })
        .collect();
    bar.finish();
    if env.json {
        env.print_json(&entries)?;
    } else {
        for e in &entries {
            out!("{} {} {}", if e.ok { "ok      " } else { "MISMATCH" }, e.id.0.short(12), e.evaluated);
        }
    }
    if let Some(bad) = first_bad {
        if let Some(p) = &bad.problem {
            return Err(CliError::check(format!("commit {}: {p}", bad.commit)));
        }
        return Err(CliError::check(format!(
            "commit {} records result {} but re-evaluates to {}",
            bad.commit, bad.recorded, bad.evaluated
        )));
    }
    env.note(format!("{} commit(s) verified: every result hash re-evaluates exactly", entries.len()));
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic fsck`: exit 1 listing what is wrong.
pub fn fsck(env: &Env) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let r = repo.fsck()?;
    if env.json {
        env.print_json(&FsckOutput {
            objects: r.objects as u64,
            refs: r.refs as u64,
            unreachable: r.unreachable as u64,
            problems: r.problems.clone(),
        })?;
    } else {
        let kinds = r.by_type.iter().map(|(k, n)| format!("{n} {k}")).collect::<Vec<_>>().join(", ");
        out!("checked {} objects ({kinds}) and {} refs", r.objects, r.refs);
        if r.unreachable > 0 {
            out!(
                "{} unreachable object(s) (left by an interrupted or undone command; harmless)",
                r.unreachable
            );
        }
        for p in &r.problems {
            out!("error: {p}");
        }
    }
    if !r.problems.is_empty() {
        return Err(CliError::check(format!("fsck found {} problem(s)", r.problems.len())));
    }
    Ok(ExitCode::SUCCESS)
}
