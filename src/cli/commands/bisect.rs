//! `relic bisect`: finding the step that first made a result bad.

use crate::cli::Env;
use crate::cli::commands::history::refuse_during_merge;
use crate::cli::error::{CliError, CliResult};
use clap::{Args, Subcommand};
use relic::history::bisect::{self, Bisect, Marked, Next};
use relic::history::refs::HEAD;
use relic::repo::Repo;
use relic::store::{CommitId, RefTarget};
use std::process::ExitCode;

/// `relic bisect …`.
#[derive(Debug, Subcommand)]
pub enum BisectCommand {
    /// Start between a bad and a good commit (the good one an ancestor of the bad)
    Start {
        /// A commit whose result is bad
        bad: String,
        /// An older commit whose result is good
        good: String,
    },
    /// The commit being tested is good
    Good,
    /// The commit being tested is bad
    Bad,
    /// The commit being tested cannot be judged
    Skip,
    /// End the bisection and return HEAD to where it was
    Reset,
    /// What the bisection did so far
    Log,
    /// Test automatically: a built-in check, or a command ({mesh} is the result's file)
    Run(RunArgs),
}

/// Arguments of `relic bisect run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// tension>X, hausdorff(FILE)>MM, volume-change>PCT, self-intersections>0, boundary-edges>N.
    /// X is the largest edge-length ratio (an edge's length in the result over its length in the
    /// delineated mesh; 1.2 = some edge stretched by 20 %), as `relic show` reports it
    #[arg(long, conflicts_with = "command")]
    pub check: Option<String>,
    /// A command: exit 0 good, 1–124 bad, 125 skip ({mesh} is replaced by a PLY of the result)
    #[arg(last = true)]
    pub command: Vec<String>,
}

fn load(repo: &Repo) -> CliResult<Bisect> {
    repo.bisection()?
        .ok_or_else(|| CliError::usage("no bisection in progress; `relic bisect start BAD GOOD` first"))
}

/// Saves the bisection and moves HEAD to the next commit to test, in one operation that
/// `relic undo` passes over.
fn save(env: &Env, repo: &Repo, b: &Bisect, head: Option<CommitId>) -> CliResult<()> {
    let mut tx = repo.begin(&env.context()?)?;
    tx.set_transient();
    tx.set_bisect(Some(b))?;
    if let Some(id) = head {
        tx.set_ref(HEAD, Some(RefTarget::Commit(id)))?;
    }
    tx.commit()?;
    Ok(())
}

fn checkout(env: &Env, repo: &Repo, id: CommitId) -> CliResult<()> {
    let mut tx = repo.begin(&env.context()?)?;
    tx.set_transient();
    tx.set_ref(HEAD, Some(RefTarget::Commit(id)))?;
    tx.commit()?;
    Ok(())
}

/// Saves the bisection and moves to the next commit to test, or reports the first bad one.
fn advance(env: &Env, repo: &Repo, b: &Bisect) -> CliResult<Option<CommitId>> {
    let next = b.next();
    save(env, repo, b, if let Next::Test(id) = &next { Some(*id) } else { None })?;
    report(repo, b, next)
}

/// Prints where the bisection stands: the commit to test and how much is left, or the answer.
fn report(repo: &Repo, b: &Bisect, next: Next) -> CliResult<Option<CommitId>> {
    match next {
        Next::Test(id) => {
            let c = repo.commit(&id)?;
            out!(
                "testing {} {} ({} for the first bad commit, roughly {} left)",
                id.0.short(12),
                c.message.lines().next().unwrap_or(""),
                relic::ops::plural(b.remaining() as u64, "candidate"),
                relic::ops::plural(u64::from(b.tests_left()), "test")
            );
            Ok(Some(id))
        }
        Next::FirstBad(id) => {
            let c = repo.commit(&id)?;
            out!("{}: {}", id.0.short(12), c.op.summary());
            out!("{id} is the first bad commit");
            Ok(None)
        }
        Next::OnlySkipped(ids) => {
            out!("only skipped commits are left; the first bad commit is one of:");
            for id in ids {
                out!("  {id}");
            }
            Ok(None)
        }
    }
}

/// Runs `relic bisect …`.
pub fn run(env: &Env, cmd: BisectCommand) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    match cmd {
        BisectCommand::Start { bad, good } => {
            refuse_during_merge(&repo)?;
            if repo.bisection()?.is_some() {
                return Err(CliError::usage("a bisection is in progress; `relic bisect reset` first"));
            }
            let (bad, good) = (repo.resolve(&bad)?, repo.resolve(&good)?);
            let original = repo.read_ref(HEAD)?.ok_or_else(|| CliError::usage("HEAD is missing"))?;
            let b = Bisect::start(repo.store(), bad, good, original)?.map_err(CliError::usage)?;
            let unchanged = b.unchanged_commits().len() as u64;
            if unchanged > 0 {
                env.note(format!(
                    "skipping {} whose result equals its parent's (never the first bad commit)",
                    relic::ops::plural(unchanged, "commit")
                ));
            }
            advance(env, &repo, &b)?;
        }
        BisectCommand::Good | BisectCommand::Bad | BisectCommand::Skip => {
            let mut b = load(&repo)?;
            let verdict = match cmd {
                BisectCommand::Good => Some(false),
                BisectCommand::Bad => Some(true),
                _ => None,
            };
            let head = repo.head()?.commit();
            match b.mark(head, verdict).map_err(|e| CliError::usage(e.to_string()))? {
                Marked::Recorded => {
                    advance(env, &repo, &b)?;
                }
                Marked::AlreadyKnown => {
                    env.note(format!(
                        "{} is already marked {}; nothing changed",
                        head.0.short(12),
                        bisect::verdict_word(verdict)
                    ));
                    report(&repo, &b, b.next())?;
                }
            }
        }
        BisectCommand::Reset => {
            let b = load(&repo)?;
            let mut tx = repo.begin(&env.context()?)?;
            tx.set_transient();
            tx.set_ref(HEAD, Some(b.original.clone()))?;
            tx.set_bisect(None)?;
            tx.commit()?;
            env.note("bisection ended; HEAD is back where it was");
        }
        BisectCommand::Log => {
            for line in load(&repo)?.log {
                out!("{line}");
            }
        }
        BisectCommand::Run(args) => return run_auto(env, &repo, args),
    }
    Ok(ExitCode::SUCCESS)
}

fn run_auto(env: &Env, repo: &Repo, args: RunArgs) -> CliResult<ExitCode> {
    let mut b = load(repo)?;
    let check = match (&args.check, args.command.is_empty()) {
        (Some(c), _) => Some(bisect::parse_check(c).map_err(CliError::usage)?),
        (None, false) => None,
        (None, true) => return Err(CliError::usage("bisect run needs --check EXPR or -- CMD ARGS…")),
    };
    let reference = match &check {
        Some(bisect::Check::Hausdorff(f, _)) => {
            let p = if f.is_absolute() { f.clone() } else { env.cwd.join(f) };
            Some(super::read_mesh_arg(&p)?.0)
        }
        _ => None,
    };
    let unchanged = b.unchanged_commits();
    if !unchanged.is_empty() {
        out!(
            "skipping {} whose result equals its parent's (it cannot be the first bad commit):",
            relic::ops::plural(unchanged.len() as u64, "commit")
        );
        for id in &unchanged {
            out!("  {} {}", id.0.short(12), repo.commit(id)?.message.lines().next().unwrap_or(""));
        }
    }
    let (good, bad) = b.ends();
    let before = repo.read_ref(HEAD)?;
    // The result a command is given to judge is removed however the run ends.
    struct Removed(std::path::PathBuf);
    impl Drop for Removed {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
    let _result_file = Removed(repo.dot_dir().join("bisect-result.ply"));
    let judge = |id: CommitId| -> CliResult<Option<bool>> {
        checkout(env, repo, id)?;
        let c = repo.commit(&id)?;
        let state = relic::store::read_state(repo.store(), &c.state)?;
        let traced = relic::ops::evaluate_traced(repo.store(), &state)?;
        let verdict = match &check {
            Some(ch) => Some(bisect::is_bad(ch, &traced, reference.as_ref())),
            None => {
                let file = repo.dot_dir().join("bisect-result.ply");
                relic::io::atomic_write(&file, |w| {
                    relic::io::write_mesh(w, &traced.result, relic::io::Format::Ply, None)
                })?;
                let argv: Vec<String> =
                    args.command.iter().map(|a| a.replace("{mesh}", &file.display().to_string())).collect();
                let status = std::process::Command::new(&argv[0])
                    .args(&argv[1..])
                    .current_dir(&env.cwd)
                    .stdin(std::process::Stdio::null())
                    .status()
                    .map_err(|e| CliError::usage(format!("cannot run {:?}: {e}", argv[0])))?;
                match status.code() {
                    Some(0) => Some(false),
                    Some(125) => None,
                    Some(c) if (1..=124).contains(&c) => Some(true),
                    _ => {
                        return Err(CliError::check(format!(
                            "`{}` {} (0 is good, 1–124 bad, 125 skip); bisection stopped at {}",
                            argv[0],
                            how_it_ended(&status),
                            id.0.short(12)
                        )));
                    }
                }
            }
        };
        if id == good || id == bad {
            let (end, expected) = if id == good { ("good", Some(false)) } else { ("bad", Some(true)) };
            if verdict == expected {
                out!(
                    "the {end} end {} {} the check",
                    id.0.short(12),
                    if id == good { "passes" } else { "fails" }
                );
            }
        }
        Ok(verdict)
    };
    let judged = |b: &Bisect, id: CommitId, verdict: Option<bool>| -> CliResult<()> {
        let c = repo.commit(&id)?;
        out!(
            "{} {} {}",
            id.0.short(12),
            match verdict {
                Some(true) => "bad ",
                Some(false) => "good",
                None => "skip",
            },
            c.message.lines().next().unwrap_or("")
        );
        save(env, repo, b, None)
    };
    let bound = (b.steps() as f64).log2().ceil() as usize + 1;
    let evaluations = match b.run(judge, judged)? {
        Ok((_, n)) => n,
        Err(e) => {
            // Back to where `bisect run` found HEAD; the bisection stays as it was.
            let mut tx = repo.begin(&env.context()?)?;
            tx.set_transient();
            tx.set_ref(HEAD, before)?;
            tx.commit()?;
            return Err(CliError::usage(e.to_string()));
        }
    };
    env.note(format!(
        "{evaluations} evaluations: the two ends and {} between them, for {} steps (at most {bound} needed)",
        evaluations - 2,
        b.steps()
    ));
    advance(env, repo, &b)?;
    Ok(ExitCode::SUCCESS)
}

/// How a command ended, for a message: `exited with 126`, `was killed by signal 9`.
fn how_it_ended(status: &std::process::ExitStatus) -> String {
    if let Some(code) = status.code() {
        return format!("exited with {code}");
    }
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        if let Some(signal) = status.signal() {
            return format!("was killed by signal {signal}");
        }
    }
    format!("ended abnormally ({status})")
}
