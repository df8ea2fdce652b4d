//! `relic merge`, `relic resolve`: joining two lines of restoration.

use crate::cli::Env;
use crate::cli::commands::history::refuse_during_merge;
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::history::merge::{self, Choice, Pending};
use relic::history::refs::HEADS;
use relic::ops::Operation;
use relic::repo::{Head, RefChange, Repo};
use relic::store::{self, RefTarget};
use std::process::ExitCode;

/// Arguments of `relic merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The branch (or any revision) to merge into the current one
    #[arg(required_unless_present = "abort")]
    pub branch: Option<String>,
    /// Commit message
    #[arg(short, long)]
    pub message: Option<String>,
    /// Give up the merge in progress; the branch stays as it was
    #[arg(long, conflicts_with_all = ["branch", "message"])]
    pub abort: bool,
}

/// Arguments of `relic resolve`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("side").required(true).args(["ours", "theirs", "base", "value"])))]
pub struct ResolveArgs {
    /// `SEGMENT.CHANNEL` (location, rotation, scale), `SEGMENT`, or `rig`, `weights`, `axes`, `recon`
    pub path: String,
    /// Take the current branch's value
    #[arg(long)]
    pub ours: bool,
    /// Take the merged branch's value
    #[arg(long)]
    pub theirs: bool,
    /// Take the merge base's value
    #[arg(long)]
    pub base: bool,
    /// Give the value: location X,Y,Z; rotation W,X,Y,Z (quaternion); scale X,Y,Z
    #[arg(long, allow_hyphen_values = true)]
    pub value: Option<String>,
}

/// Reads the merge in progress, if any.
pub fn read_pending(repo: &Repo) -> CliResult<Option<Pending>> {
    Ok(repo.pending_merge()?)
}

/// Refuses to finish a merge anywhere but on the commit it started from.
fn check_ours(head: &Head, p: &Pending) -> CliResult<()> {
    if head.commit() != p.ours {
        return Err(CliError::usage(format!(
            "HEAD is at {}, but the merge in progress started on {}; `relic merge --abort` and merge again",
            head.commit().0.short(12),
            p.ours.0.short(12)
        )));
    }
    Ok(())
}

fn print_conflicts(p: &Pending) -> CliResult<()> {
    for c in &p.conflicts {
        out!("  conflict {:<24} {}", c.path, c.description);
    }
    Ok(())
}

fn finish(env: &Env, repo: &Repo, p: &Pending) -> CliResult<()> {
    let state = merge::finish(repo.store(), p).map_err(|e| match e {
        relic::history::HistoryError::Refused(m) => CliError::internal(anyhow::anyhow!(m)),
        other => CliError::from(other),
    })?;
    let op = Operation::Merge(merge::MergeOp {
        ours: p.ours,
        theirs: p.theirs,
        base: p.base,
        resolved: p.resolved.clone(),
    });
    // One operation: the merge commit, the branch's move and the end of the merge state.
    let mut tx = repo.begin(&env.context()?)?;
    check_ours(&tx.head()?, p)?;
    let id = tx.record(op, &state, &p.message, Some(p.theirs))?;
    tx.set_merge(None)?;
    tx.commit()?;
    out!("{} merged {} (base {})", id.0.short(12), p.theirs.0.short(12), p.base.0.short(12));
    Ok(())
}

/// Runs `relic merge`.
pub fn run(env: &Env, args: MergeArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    if args.abort {
        if read_pending(&repo)?.is_none() {
            return Err(CliError::usage("no merge in progress"));
        }
        let mut tx = repo.begin(&env.context()?)?;
        tx.set_merge(None)?;
        tx.commit()?;
        env.note("merge aborted; the branch is as it was");
        return Ok(ExitCode::SUCCESS);
    }
    refuse_during_merge(&repo)?;
    let branch = args.branch.unwrap_or_default();
    let theirs = repo.resolve(&branch)?;
    let head = repo.head()?;
    let ours = head.commit();
    let base = repo
        .merge_base(ours, theirs)?
        .ok_or_else(|| CliError::usage(format!("{branch} shares no history with HEAD")))?;
    if base == theirs {
        out!("already up to date: {branch} is part of this history");
        return Ok(ExitCode::SUCCESS);
    }
    if base == ours {
        let name = match &head {
            Head::Branch(b, _) => format!("{HEADS}{b}"),
            Head::Detached(_) => "HEAD".into(),
        };
        repo.transact(
            &[RefChange {
                name,
                expected: Some(RefTarget::Commit(ours)),
                new: Some(RefTarget::Commit(theirs)),
            }],
            &env.context()?,
        )?;
        out!("fast-forward to {} ({branch})", theirs.0.short(12));
        return Ok(ExitCode::SUCCESS);
    }
    let state =
        |id| -> CliResult<store::State> { Ok(store::read_state(repo.store(), &repo.commit(&id)?.state)?) };
    let (sb, so, st) = (state(base)?, state(ours)?, state(theirs)?);
    let message = args.message.unwrap_or_else(|| format!("merge {branch}"));
    let pending = merge::merge(repo.store(), [(&sb, base), (&so, ours), (&st, theirs)], &message)
        .map_err(CliError::from)?;
    if pending.conflicts.is_empty() {
        finish(env, &repo, &pending)?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut tx = repo.begin(&env.context()?)?;
    tx.set_merge(Some(&pending))?;
    tx.commit()?;
    out!("merge of {branch} stopped on {} conflict(s):", pending.conflicts.len());
    print_conflicts(&pending)?;
    out!("resolve each with `relic resolve PATH --ours|--theirs|--base|--value V`, or `relic merge --abort`");
    Err(CliError::check(format!("{} conflict(s) to resolve", pending.conflicts.len())))
}

/// Runs `relic resolve`.
pub fn resolve(env: &Env, args: ResolveArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let mut p = read_pending(&repo)?.ok_or_else(|| CliError::usage("no merge in progress"))?;
    check_ours(&repo.head()?, &p)?;
    let choice = if args.ours {
        Choice::Ours
    } else if args.theirs {
        Choice::Theirs
    } else if args.base {
        Choice::Base
    } else {
        let v = args.value.unwrap_or_default();
        let nums: Result<Vec<f32>, _> = v.split(',').map(|x| x.trim().parse::<f32>()).collect();
        match nums {
            Ok(n) if n.iter().all(|x| x.is_finite()) => Choice::Value(n),
            _ => return Err(CliError::usage(format!("--value {v:?}: comma-separated finite numbers"))),
        }
    };
    let n = merge::resolve(repo.store(), &mut p, &args.path, &choice).map_err(CliError::from)?;
    // What each conflict now holds, as the merge records it ("seg4.rotation: value [w, x, y, z]").
    for r in &p.resolved[p.resolved.len() - n..] {
        env.note(format!("resolved {r}"));
    }
    if p.conflicts.is_empty() {
        finish(env, &repo, &p)?;
    } else {
        let mut tx = repo.begin(&env.context()?)?;
        tx.set_merge(Some(&p))?;
        tx.commit()?;
        out!("{} conflict(s) left:", p.conflicts.len());
        print_conflicts(&p)?;
    }
    Ok(ExitCode::SUCCESS)
}
