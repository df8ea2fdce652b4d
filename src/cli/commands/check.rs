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
    for p in repo.bad_refs()? {
        env.note(format!("warning: {p} (skipped; `relic fsck` lists every problem)"));
    }
    let ids: Vec<_> = if args.all {
        // A branch or tag whose commit cannot be read has history that cannot be verified; one
        // at another type of object is a damaged ref, skipped like a malformed ref file.
        let reach = repo.all_commits()?;
        if let Some(p) = reach.unreadable.first() {
            return Err(CliError::check(format!("verify failed: {p} (`relic fsck` lists every problem)")));
        }
        for p in &reach.not_commits {
            env.note(format!("warning: {p} (skipped; `relic fsck` lists every problem)"));
        }
        let mut all = reach.commits;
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

/// Arguments of `relic fsck`.
#[derive(Debug, Args)]
pub struct FsckArgs {
    /// Remove what is provably garbage: stale locks, temporary files and folders of interrupted commands
    #[arg(long)]
    pub repair: bool,
}

/// Arguments of `relic gc`.
#[derive(Debug, Args)]
pub struct GcArgs {
    /// Keep only the newest N operation-log entries (and what they reach); default all
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub keep_ops: Option<u64>,
}

/// Runs `relic gc`: removes objects nothing reaches.
pub fn gc(env: &Env, args: GcArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let keep = args.keep_ops.map(|n| usize::try_from(n).unwrap_or(usize::MAX));
    let r = repo.gc(keep, &env.context()?)?;
    if env.json {
        env.print_json(&relic::json::GcOutput {
            removed: r.removed as u64,
            bytes: r.bytes,
            kept: r.kept as u64,
            dropped_ops: r.dropped_ops as u64,
        })?;
    } else {
        out!("removed {} unreachable object(s) ({} bytes); {} kept", r.removed, r.bytes, r.kept);
    }
    if r.dropped_ops > 0 {
        env.note(format!(
            "{} older operation-log entr(y/ies) cut; `relic undo` reaches the rest",
            r.dropped_ops
        ));
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic fsck`: exit 1 listing what is wrong.
pub fn fsck(env: &Env, args: FsckArgs) -> CliResult<ExitCode> {
    let repo = if args.repair { env.repo()? } else { env.repo_unlocked()? };
    if !args.repair {
        repo.replay_journal()?;
        // The refs and the log of one operation, whatever a writer commits meanwhile.
        repo.pin_view()?;
    }
    if args.repair {
        for line in repo.fsck_repair()? {
            env.note(line);
        }
    }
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
