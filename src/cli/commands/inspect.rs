//! `relic status`, `log`, `show`, `rev-parse`, `oplog`: reading history.

use crate::cli::Env;
use crate::cli::error::CliResult;
use clap::Args;
use relic::json::{LogEntry, ShowOutput, StatusOutput, format_time};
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
    /// Only the steps that touched this segment: the rig import or `rig add` that defined it,
    /// splits, pose steps
    #[arg(long)]
    pub segment: Option<String>,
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
    let chain = relic::history::walk::first_parents(repo.store(), head.commit())?;
    let steps = chain.len() as u64;
    let partial = relic::history::walk::partial_history_note(&relic::history::walk::unfetched_parents(
        repo.store(),
        chain.last().map(std::slice::from_ref).unwrap_or_default(),
    ));
    drop(chain);
    let arm = relic::ops::retro::armature(repo.store(), &state)
        .map_err(|e| crate::cli::error::CliError::internal(e.into()))?;
    let (segments, posed_segments) = match &arm {
        Some(a) => (
            a.rig.segments.iter().map(|s| s.name.clone()).collect(),
            a.pose
                .channels
                .iter()
                .filter(|c| !c.same_motion(&relic::rig::Channel::rest(&c.segment)))
                .map(|c| c.segment.clone())
                .collect(),
        ),
        None => (vec![], vec![]),
    };
    let weight_groups = match state.weights {
        Some(w) => relic::store::read_weights_object(repo.store(), &w)?.groups.len() as u64,
        None => 0,
    };
    let out = StatusOutput {
        branch: match &head {
            Head::Branch(b, _) => Some(b.clone()),
            Head::Detached(_) => None,
        },
        head: head.commit(),
        detached: matches!(head, Head::Detached(_)),
        conflicts: super::merge::read_pending(&repo)?
            .map(|p| {
                p.conflicts
                    .iter()
                    .map(|c| relic::json::Conflict {
                        path: c.path.clone(),
                        description: c.description.clone(),
                    })
                    .collect()
            })
            .unwrap_or_default(),
        state: c.state,
        result: c.result,
        vertices: base.vertex_count,
        triangles: base.triangle_count,
        steps,
        partial: partial.is_some(),
        segments,
        weight_groups,
        posed_segments,
    };
    if env.json {
        return env.print_json(&out).map(|_| ExitCode::SUCCESS);
    }
    match &head {
        Head::Branch(b, _) => out!("On branch {b}"),
        Head::Detached(c) => out!("HEAD detached at {}", c.0.short(12)),
    }
    out!("HEAD     {} {}", head.commit().0.short(12), c.message);
    match &partial {
        None => out!("step     {} of this line of history", steps),
        Some(note) => {
            out!("step     {} of this line of history as fetched", steps);
            env.note(note);
        }
    }
    out!("base     {} vertices, {} triangles", base.vertex_count, base.triangle_count);
    out!("result   {}", c.result);
    if out.segments.is_empty() {
        out!("armature none (`relic rig import` or `relic rig add`)");
    } else {
        out!("armature {} segments: {}", out.segments.len(), out.segments.join(", "));
        out!("weights  {} groups", out.weight_groups);
        if out.posed_segments.is_empty() {
            out!("pose     rest");
        } else {
            out!("pose     moved: {}", out.posed_segments.join(", "));
        }
    }
    if out.conflicts.is_empty() {
        out!("no conflicts");
    } else {
        out!("merge in progress, {} conflict(s):", out.conflicts.len());
        for c in &out.conflicts {
            out!("  {:<24} {}", c.path, c.description);
        }
        out!("resolve with `relic resolve PATH --ours|--theirs|--base|--value V`, or `relic merge --abort`");
    }
    if let Some(b) = repo.bisection()? {
        match b.finished() {
            Some(id) => out!(
                "bisection finished: {} is the first bad commit (`relic bisect log`, `relic bisect reset`)",
                id.0.short(12)
            ),
            None => out!("bisecting (`relic bisect good|bad|skip|reset`)"),
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic log`.
pub fn log(env: &Env, args: LogArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let start = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    let mut commits = relic::history::walk::ancestors(repo.store(), &[start])?;
    let partial = relic::history::walk::partial_history_note(&relic::history::walk::unfetched_parents(
        repo.store(),
        &commits,
    ));
    if let Some(seg) = &args.segment {
        commits = relic::history::walk::touching_segment(repo.store(), commits, seg)?;
    }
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
    if let Some(note) = partial {
        env.note(note);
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
    let internal = |e: relic::ops::retro::StepError| crate::cli::error::CliError::internal(e.into());
    let parent = relic::history::describe::parent(repo.store(), &c).map_err(internal)?;
    let facts = relic::history::describe::describe(repo.store(), &c, &parent).map_err(internal)?;
    let stats = relic::mesh::stats(&facts.traced.result);
    let arm = facts.armature;
    let segments = arm
        .as_ref()
        .map(|a| {
            a.rig
                .segments
                .iter()
                .enumerate()
                .map(|(i, s)| relic::json::SegmentMatrices {
                    segment: s.name.clone(),
                    pose_matrix: relic::rig::math::m4_to_rows(&a.pose.pose[i]),
                    deform_matrix: relic::rig::math::m4_to_rows(&a.pose.deform[i]),
                })
                .collect()
        })
        .unwrap_or_default();
    let out = ShowOutput {
        commit: LogEntry::new(id, &c),
        state: c.state,
        relic_version: c.relic_version.clone(),
        measurements: facts.measurements,
        parent_not_fetched: facts.unmeasured,
        provenance: facts.provenance,
        mesh: stats,
        tension: facts.tension,
        segments,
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
        "mesh    {} ({} used), {}, {}",
        relic::ops::plural(s.vertices, "vertex"),
        s.used_vertices,
        relic::ops::plural(s.triangles, "triangle"),
        relic::ops::plural(s.components, "component")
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
    out!("area    {}", relic::history::describe::square_millimetres(s.area));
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
    if let Some(p) = &out.parent_not_fetched {
        out!();
        let note = relic::history::describe::unmeasured_note(p);
        out!("measurements  {note} (`relic fetch --deepen 1` brings it)");
    }
    for m in &out.measurements {
        out!();
        out!("segment {}", m.segment);
        use relic::history::describe::{rotation_text, scale_text, translation_text};
        if let Some(r) = rotation_text(m) {
            out!("  rotation     {r} (armature axes)");
        }
        out!("  translation  {} (head, armature axes)", translation_text(m));
        if let Some(s) = scale_text(m) {
            out!("  scale        {s}");
        }
        if let Some(w) = &m.anatomical {
            out!("  in words     {w}");
        }
    }
    if let Some(t) = &out.tension {
        out!();
        out!(
            "tension  edge length ratio {:.5} .. {:.5} (mean {:.5}); {} stretched, {} shrunk of {} edges (> 0.1 %)",
            t.min_ratio,
            t.max_ratio,
            t.mean_ratio,
            t.stretched_edges,
            t.shrunk_edges,
            t.edges
        );
        out!(
            "         the map covers {} of {} vertices{}",
            t.covered_vertices,
            t.vertices,
            if t.covered_vertices < t.vertices {
                " (the others have no original edge: added by reconstruction, or every edge of theirs was replaced by one; gray)"
            } else {
                ""
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic rev-parse`.
pub fn rev_parse(env: &Env, args: RevParseArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let id = repo.resolve(&args.rev)?;
    if env.json {
        return env.print_json(&relic::json::RevParseOutput { rev: args.rev, id }).map(|_| ExitCode::SUCCESS);
    }
    out!("{id}");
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
    let log = repo.oplog()?;
    if env.json {
        let entries: Vec<_> = log.iter().map(|(id, e)| relic::json::OplogEntry::new(*id, e)).collect();
        return env.print_json(&entries).map(|_| ExitCode::SUCCESS);
    }
    for (id, e) in log {
        out!("{} {} {}", id.0.short(12), format_time(e.time), e.command);
        for u in &e.updates {
            out!("    {}: {} -> {}", u.name, show(&u.old), show(&u.new));
        }
    }
    Ok(ExitCode::SUCCESS)
}
