//! `relic status`, `log`, `show`, `rev-parse`, `oplog`: reading history.

use crate::cli::Env;
use crate::cli::error::CliResult;
use clap::Args;
use relic::json::{LogEntry, Provenance, ShowOutput, StatusOutput, format_time};
use relic::repo::Head;
use relic::store::RefTarget;
use std::process::ExitCode;

/// Arguments of `relic log`.
#[derive(Debug, Args)]
pub struct LogArgs {
    /// Where to start (default HEAD)
    pub rev: Option<String>,
    /// One line per commit
    #[arg(long)]
    pub oneline: bool,
}

/// Arguments of `relic show`.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// The commit (default HEAD)
    pub rev: Option<String>,
}

/// Arguments of `relic rev-parse`.
#[derive(Debug, Args)]
pub struct RevParseArgs {
    /// The revision
    pub rev: String,
}

/// Runs `relic status`.
pub fn status(env: &Env) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let head = repo.head()?;
    let c = repo.commit(&head.commit())?;
    let state = relic::store::read_state(repo.store(), &c.state)?;
    let base = relic::store::read_mesh_object(repo.store(), &state.base)?;
    let steps = relic::history::walk::first_parents(repo.store(), head.commit())?.len() as u64;
    let out = StatusOutput {
        branch: match &head {
            Head::Branch(b, _) => Some(b.clone()),
            Head::Detached(_) => None,
        },
        head: head.commit(),
        detached: matches!(head, Head::Detached(_)),
        conflicts: vec![],
        state: c.state,
        result: c.result,
        vertices: base.vertex_count,
        triangles: base.triangle_count,
        steps,
    };
    if env.json {
        return env.print_json(&out).map(|_| ExitCode::SUCCESS);
    }
    match &head {
        Head::Branch(b, _) => out!("On branch {b}"),
        Head::Detached(c) => out!("HEAD detached at {}", c.0.short(12)),
    }
    out!("HEAD     {} {}", head.commit().0.short(12), c.message);
    out!("step     {} of this line of history", steps);
    out!("base     {} vertices, {} triangles", base.vertex_count, base.triangle_count);
    out!("result   {}", c.result);
    out!("no conflicts");
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic log`.
pub fn log(env: &Env, args: LogArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let start = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    let commits = relic::history::walk::ancestors(repo.store(), &[start])?;
    if env.json {
        let entries: Vec<LogEntry> = commits.iter().map(|(id, c)| LogEntry::new(*id, c)).collect();
        return env.print_json(&entries).map(|_| ExitCode::SUCCESS);
    }
    let labels = ref_labels(&repo)?;
    for (id, c) in &commits {
        let label = labels.get(id).map(|l| format!(" ({})", l.join(", "))).unwrap_or_default();
        if args.oneline {
            out!("{}{} {}", id.0.short(12), label, c.message);
        } else {
            out!("commit {id}{label}");
            if c.parents.len() > 1 {
                out!("Merge:  {}", c.parents.iter().map(|p| p.0.short(12)).collect::<Vec<_>>().join(" "));
            }
            out!("Author: {}", c.author);
            out!("Date:   {}", format_time(c.time));
            out!("Step:   {}", c.op.summary());
            out!("Result: {}", c.result);
            out!();
            for line in c.message.lines() {
                out!("    {line}");
            }
            out!();
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Maps commits to the names of the refs at them (`HEAD -> main`, tags).
fn ref_labels(
    repo: &relic::repo::Repo,
) -> CliResult<std::collections::BTreeMap<relic::store::CommitId, Vec<String>>> {
    let mut labels: std::collections::BTreeMap<_, Vec<String>> = Default::default();
    let head = repo.head()?;
    let current = match &head {
        Head::Branch(b, _) => Some(b.clone()),
        Head::Detached(c) => {
            labels.entry(*c).or_default().push("HEAD".into());
            None
        }
    };
    for (name, c) in repo.list_refs("refs/heads/")? {
        let short = name.trim_start_matches("refs/heads/").to_string();
        let label =
            if current.as_deref() == Some(short.as_str()) { format!("HEAD -> {short}") } else { short };
        labels.entry(c).or_default().push(label);
    }
    for (name, c) in repo.list_refs("refs/tags/")? {
        labels.entry(c).or_default().push(format!("tag: {}", name.trim_start_matches("refs/tags/")));
    }
    Ok(labels)
}

/// Runs `relic show`.
pub fn show(env: &Env, args: ShowArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let id = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    let c = repo.commit(&id)?;
    let mesh = repo.evaluate(&c.state)?;
    let stats = relic::mesh::stats(&mesh);
    let out = ShowOutput {
        commit: LogEntry::new(id, &c),
        state: c.state,
        relic_version: c.relic_version.clone(),
        measurements: vec![],
        provenance: Provenance { original: stats.vertices, moved: 0, reconstructed: 0 },
        mesh: stats,
    };
    if env.json {
        return env.print_json(&out).map(|_| ExitCode::SUCCESS);
    }
    let s = &out.mesh;
    out!("commit  {id}");
    if !c.parents.is_empty() {
        out!("parents {}", c.parents.iter().map(|p| p.0.short(12)).collect::<Vec<_>>().join(" "));
    }
    out!("author  {}", c.author);
    out!("date    {}", format_time(c.time));
    out!("relic   {}", c.relic_version);
    out!();
    for line in c.message.lines() {
        out!("    {line}");
    }
    out!();
    out!("step    {}", c.op.summary());
    out!("result  {}", c.result);
    out!(
        "mesh    {} vertices ({} used), {} triangles, {} component(s)",
        s.vertices,
        s.used_vertices,
        s.triangles,
        s.components
    );
    out!(
        "bbox    [{:.3}, {:.3}, {:.3}] .. [{:.3}, {:.3}, {:.3}]  (size {:.3} x {:.3} x {:.3})",
        s.bbox[0][0],
        s.bbox[0][1],
        s.bbox[0][2],
        s.bbox[1][0],
        s.bbox[1][1],
        s.bbox[1][2],
        s.bbox[1][0] - s.bbox[0][0],
        s.bbox[1][1] - s.bbox[0][1],
        s.bbox[1][2] - s.bbox[0][2]
    );
    out!("area    {:.3}", s.area);
    match s.volume {
        Some(v) => out!("volume  {v:.3} (closed)"),
        None => out!(
            "volume  - (open: {} boundary edges, {} non-manifold edges)",
            s.boundary_edges,
            s.non_manifold_edges
        ),
    }
    out!(
        "vertices by provenance: {} original, {} moved, {} reconstructed",
        out.provenance.original,
        out.provenance.moved,
        out.provenance.reconstructed
    );
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic rev-parse`.
pub fn rev_parse(env: &Env, args: RevParseArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    out!("{}", repo.resolve(&args.rev)?);
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic oplog`.
pub fn oplog(env: &Env) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let show = |t: &Option<RefTarget>| match t {
        None => "-".to_string(),
        Some(RefTarget::Commit(c)) => c.0.short(12),
        Some(RefTarget::Symbolic(s)) => format!("ref: {s}"),
    };
    for (id, e) in repo.oplog()? {
        out!("{} {} {}", id.0.short(12), format_time(e.time), e.command);
        for u in &e.updates {
            out!("    {}: {} -> {}", u.name, show(&u.old), show(&u.new));
        }
    }
    Ok(ExitCode::SUCCESS)
}
