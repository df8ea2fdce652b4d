//! `relic branch`, `switch`, `checkout`, `tag`: naming and moving between lines of history.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::history::refs::{BranchScope, HEAD, HEADS, RefName, RefNameError, TAGS, list_branches};
use relic::repo::{Head, RefChange};
use relic::store::RefTarget;
use std::process::ExitCode;

/// Arguments of `relic branch`.
#[derive(Debug, Args)]
pub struct BranchArgs {
    /// The branch to create (list branches when absent)
    pub name: Option<String>,
    /// Where it starts (default HEAD)
    pub start: Option<String>,
    /// Delete the branch NAME
    #[arg(short = 'd', long = "delete", value_name = "NAME", conflicts_with_all = ["name", "start"])]
    pub delete: Option<String>,
    /// List the remote-tracking branches (REMOTE/BRANCH, as the last fetch left them)
    #[arg(short = 'r', long = "remotes", conflicts_with_all = ["name", "start", "delete", "all"])]
    pub remotes: bool,
    /// List the local and the remote-tracking branches
    #[arg(short = 'a', long = "all", conflicts_with_all = ["name", "start", "delete"])]
    pub all: bool,
}

/// Arguments of `relic switch`.
#[derive(Debug, Args)]
pub struct SwitchArgs {
    /// The branch
    pub name: String,
}

/// Arguments of `relic checkout`.
#[derive(Debug, Args)]
pub struct CheckoutArgs {
    /// The revision (a branch name switches to it)
    pub rev: String,
}

/// Arguments of `relic tag`.
#[derive(Debug, Args)]
pub struct TagArgs {
    /// The tag to create (list tags when absent)
    pub name: Option<String>,
    /// What it names (default HEAD)
    pub rev: Option<String>,
    /// Delete the tag NAME
    #[arg(short = 'd', long = "delete", value_name = "NAME", conflicts_with_all = ["name", "rev"])]
    pub delete: Option<String>,
}

fn bad_name(e: RefNameError) -> CliError {
    CliError::usage(e.to_string())
}

/// Runs `relic branch`.
pub fn branch(env: &Env, args: BranchArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let head = repo.head()?;
    if let Some(name) = args.delete {
        let full = RefName::branch(&name).map_err(bad_name)?.to_string();
        let Some(old) = repo.read_ref(&full)? else {
            return Err(CliError::usage(format!("no branch named {name:?}")));
        };
        if matches!(&head, Head::Branch(b, _) if *b == name) {
            return Err(CliError::usage(format!(
                "cannot delete branch {name:?}: it is the current branch; switch first"
            )));
        }
        repo.transact(&[RefChange { name: full, expected: Some(old.clone()), new: None }], &env.context()?)?;
        if let RefTarget::Commit(c) = old {
            env.note(format!("Deleted branch {name} (was {}); `relic undo` brings it back", c.0.short(12)));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let Some(name) = args.name else {
        let scope = match (args.remotes, args.all) {
            (true, _) => BranchScope::Remote,
            (false, true) => BranchScope::All,
            (false, false) => BranchScope::Local,
        };
        let listed = list_branches(&repo, scope)?;
        let detached = matches!(head, Head::Detached(_)).then(|| head.commit());
        if env.json {
            let mut branches = Vec::new();
            for b in listed {
                let message = repo.commit(&b.commit)?.message.lines().next().unwrap_or("").to_string();
                branches.push(relic::json::BranchEntry {
                    name: b.name,
                    remote: b.remote,
                    commit: b.commit,
                    current: b.current,
                    message,
                });
            }
            env.print_json(&relic::json::BranchList { detached, branches })?;
            return Ok(ExitCode::SUCCESS);
        }
        if let (Some(c), false) = (detached, args.remotes) {
            out!("* (HEAD detached at {})", c.0.short(12));
        }
        for b in &listed {
            let mark = if b.current { "*" } else { " " };
            // As git: `-a` shows remote-tracking branches as remotes/REMOTE/BRANCH.
            let shown =
                if args.all && b.remote.is_some() { format!("remotes/{}", b.name) } else { b.name.clone() };
            let msg = repo.commit(&b.commit)?.message;
            out!("{mark} {shown:<20} {} {}", b.commit.0.short(12), msg.lines().next().unwrap_or(""));
        }
        return Ok(ExitCode::SUCCESS);
    };
    let full = RefName::branch(&name).map_err(bad_name)?.to_string();
    if repo.read_ref(&full)?.is_some() {
        return Err(CliError::usage(format!("a branch named {name:?} already exists")));
    }
    let start = repo.resolve(args.start.as_deref().unwrap_or("HEAD"))?;
    repo.transact(
        &[RefChange { name: full, expected: None, new: Some(RefTarget::Commit(start)) }],
        &env.context()?,
    )?;
    env.note(format!("Created branch {name} at {}", start.0.short(12)));
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic switch`.
pub fn switch(env: &Env, args: SwitchArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let full = RefName::branch(&args.name).map_err(bad_name)?.to_string();
    if !matches!(repo.read_ref(&full)?, Some(RefTarget::Commit(_))) {
        return Err(CliError::usage(format!(
            "no branch named {:?}; `relic branch {0}` creates it, `relic checkout REV` visits a commit",
            args.name
        )));
    }
    let old = repo.read_ref(HEAD)?;
    let behind = match repo.head()? {
        Head::Detached(c) => {
            let kept: Vec<_> =
                repo.list_refs(HEADS)?.into_iter().chain(repo.list_refs(TAGS)?).map(|(_, c)| c).collect();
            relic::history::walk::left_behind(repo.store(), c, &kept)?
        }
        Head::Branch(..) => vec![],
    };
    repo.transact(
        &[RefChange { name: HEAD.into(), expected: old, new: Some(RefTarget::Symbolic(full)) }],
        &env.context()?,
    )?;
    if !behind.is_empty() {
        let mut msg = format!(
            "warning: you are leaving {} behind, not on any branch or tag:",
            relic::ops::plural(behind.len() as u64, "commit")
        );
        for (id, c) in behind.iter().take(5) {
            msg.push_str(&format!("\n  {} {}", id.0.short(12), c.message.lines().next().unwrap_or("")));
        }
        if behind.len() > 5 {
            msg.push_str(&format!("\n  … and {} more", behind.len() - 5));
        }
        msg.push_str(&format!(
            "\nto keep {}: relic branch NAME {} (or `relic undo` to go back)",
            if behind.len() == 1 { "it" } else { "them" },
            behind[0].0.0.short(12)
        ));
        env.note(msg);
    }
    env.note(format!("Switched to branch {}", args.name));
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic checkout`: a branch name switches to it, anything else detaches HEAD.
pub fn checkout(env: &Env, args: CheckoutArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let is_branch =
        RefName::branch(&args.rev).is_ok_and(|b| repo.read_ref(b.as_str()).is_ok_and(|t| t.is_some()));
    if is_branch {
        return switch(env, SwitchArgs { name: args.rev });
    }
    let id = repo.resolve(&args.rev)?;
    let old = repo.read_ref(HEAD)?;
    repo.transact(
        &[RefChange { name: HEAD.into(), expected: old, new: Some(RefTarget::Commit(id)) }],
        &env.context()?,
    )?;
    let c = repo.commit(&id)?;
    env.note(format!(
        "HEAD is now at {} {} (detached; `relic branch NAME` keeps new steps on a branch)",
        id.0.short(12),
        c.message.lines().next().unwrap_or("")
    ));
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic tag`.
pub fn tag(env: &Env, args: TagArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    if let Some(name) = args.delete {
        let full = RefName::tag(&name).map_err(bad_name)?.to_string();
        let Some(old) = repo.read_ref(&full)? else {
            return Err(CliError::usage(format!("no tag named {name:?}")));
        };
        repo.transact(&[RefChange { name: full, expected: Some(old), new: None }], &env.context()?)?;
        env.note(format!("Deleted tag {name}"));
        return Ok(ExitCode::SUCCESS);
    }
    let Some(name) = args.name else {
        if env.json {
            let tags: Vec<_> = repo
                .list_refs(TAGS)?
                .into_iter()
                .map(|(full, commit)| relic::json::TagEntry {
                    name: full.trim_start_matches(TAGS).to_string(),
                    commit,
                })
                .collect();
            env.print_json(&tags)?;
            return Ok(ExitCode::SUCCESS);
        }
        for (full, c) in repo.list_refs(TAGS)? {
            out!("{:<20} {}", full.trim_start_matches(TAGS), c.0.short(12));
        }
        return Ok(ExitCode::SUCCESS);
    };
    let full = RefName::tag(&name).map_err(bad_name)?.to_string();
    if repo.read_ref(&full)?.is_some() {
        return Err(CliError::usage(format!("a tag named {name:?} already exists")));
    }
    let id = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    repo.transact(
        &[RefChange { name: full, expected: None, new: Some(RefTarget::Commit(id)) }],
        &env.context()?,
    )?;
    env.note(format!("Tagged {} as {name}", id.0.short(12)));
    Ok(ExitCode::SUCCESS)
}
