//! Bisection along first parents: which step first made a result bad.

use crate::mesh::Mesh;
use crate::store::{CommitId, ObjectStore, RefTarget, StoreResult};
use serde::{Deserialize, Serialize};

/// A bisection in progress (`.relic/BISECT`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bisect {
    /// The first-parent chain from the good commit (first) to the bad one (last).
    pub chain: Vec<CommitId>,
    /// What is known: per chain position, `Some(true)` bad, `Some(false)` good, none untested.
    pub verdicts: Vec<Option<bool>>,
    /// Positions skipped (untestable).
    pub skipped: Vec<usize>,
    /// `HEAD` before the bisection.
    pub original: RefTarget,
    /// What happened, one line each.
    pub log: Vec<String>,
}

/// Where a bisection stands.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Next {
    /// Test this commit.
    Test(CommitId),
    /// Found it.
    FirstBad(CommitId),
    /// Only skipped commits are left between good and bad: one of them is the first bad.
    OnlySkipped(Vec<CommitId>),
}

impl Bisect {
    /// Starts between `bad` and `good`, which must be a first-parent ancestor of it.
    pub fn start(
        store: &dyn ObjectStore,
        bad: CommitId,
        good: CommitId,
        original: RefTarget,
    ) -> StoreResult<Result<Bisect, String>> {
        let mut chain = Vec::new();
        for (id, _) in crate::history::walk::first_parents(store, bad)? {
            chain.push(id);
            if id == good {
                chain.reverse();
                let n = chain.len();
                let mut verdicts = vec![None; n];
                verdicts[0] = Some(false);
                verdicts[n - 1] = Some(true);
                let log = vec![format!("bad {bad}"), format!("good {good}")];
                return Ok(Ok(Bisect { chain, verdicts, skipped: vec![], original, log }));
            }
        }
        Ok(Err(format!(
            "the good commit {} is not a first-parent ancestor of the bad one {}",
            good.0.short(12),
            bad.0.short(12)
        )))
    }

    fn bounds(&self) -> (usize, usize) {
        let hi =
            (0..self.chain.len()).find(|&i| self.verdicts[i] == Some(true)).unwrap_or(self.chain.len() - 1);
        let lo = (0..hi).rev().find(|&i| self.verdicts[i] == Some(false)).unwrap_or(0);
        (lo, hi)
    }

    /// What to do next.
    pub fn next(&self) -> Next {
        let (lo, hi) = self.bounds();
        let open: Vec<usize> = (lo + 1..hi).filter(|i| !self.skipped.contains(i)).collect();
        if open.is_empty() {
            if hi - lo == 1 {
                return Next::FirstBad(self.chain[hi]);
            }
            return Next::OnlySkipped((lo + 1..=hi).map(|i| self.chain[i]).collect());
        }
        // The untested position nearest the middle (ties: the older one).
        let mid = (lo + hi) / 2;
        let best = open.iter().copied().min_by_key(|&i| (i.abs_diff(mid), i)).unwrap_or(mid);
        Next::Test(self.chain[best])
    }

    /// Records a verdict for `id`: bad, good, or skipped (`None`).
    pub fn mark(&mut self, id: CommitId, bad: Option<bool>) -> Result<(), String> {
        let i = self
            .chain
            .iter()
            .position(|c| *c == id)
            .ok_or("that commit is not between the good and the bad one")?;
        match bad {
            Some(b) => self.verdicts[i] = Some(b),
            None => self.skipped.push(i),
        }
        self.log.push(format!(
            "{} {id}",
            match bad {
                Some(true) => "bad",
                Some(false) => "good",
                None => "skip",
            }
        ));
        Ok(())
    }

    /// Steps between good and bad.
    pub fn steps(&self) -> usize {
        self.chain.len() - 1
    }
}

/// A built-in predicate of `relic bisect run --check`: true means bad.
#[derive(Debug, Clone, PartialEq)]
pub enum Check {
    /// The largest edge-length ratio against the delineated mesh exceeds X.
    Tension(f64),
    /// The Hausdorff distance to a mesh file exceeds MM.
    Hausdorff(std::path::PathBuf, f64),
    /// The volume differs from the delineated mesh's by more than PCT percent.
    VolumeChange(f64),
    /// Some triangles intersect.
    SelfIntersections,
    /// More than N boundary edges.
    BoundaryEdges(u64),
}

/// Parses `tension>1.2`, `hausdorff(ref.ply)>0.5`, `volume-change>2`, `self-intersections>0`,
/// `boundary-edges>10`.
pub fn parse_check(s: &str) -> Result<Check, String> {
    let bad = || {
        format!(
            "--check {s:?}: use tension>X, hausdorff(FILE)>MM, volume-change>PCT, self-intersections>0 or boundary-edges>N"
        )
    };
    let (lhs, rhs) = s.split_once('>').ok_or_else(bad)?;
    let v: f64 = rhs.trim().parse().map_err(|_| bad())?;
    if !v.is_finite() {
        return Err(bad());
    }
    let lhs = lhs.trim();
    Ok(match lhs {
        "tension" => Check::Tension(v),
        "volume-change" => Check::VolumeChange(v),
        "self-intersections" if v == 0.0 => Check::SelfIntersections,
        "boundary-edges" if v >= 0.0 => Check::BoundaryEdges(v as u64),
        _ => match lhs.strip_prefix("hausdorff(").and_then(|r| r.strip_suffix(')')) {
            Some(f) if !f.is_empty() => Check::Hausdorff(f.into(), v),
            _ => return Err(bad()),
        },
    })
}

/// Evaluates a predicate on a traced result; `reference` is the mesh of a Hausdorff check.
pub fn is_bad(check: &Check, traced: &crate::ops::Traced, reference: Option<&Mesh>) -> bool {
    let (base, result) = (&traced.base, &traced.result);
    match check {
        Check::Tension(x) => traced.tension().1.max_ratio > *x,
        Check::Hausdorff(_, mm) => {
            reference.is_some_and(|r| crate::history::diff::surface_distances(r, result).0 > *mm)
        }
        Check::VolumeChange(pct) => {
            let (a, b) = (crate::mesh::stats(base).volume, crate::mesh::stats(result).volume);
            match (a, b) {
                (Some(a), Some(b)) if a != 0.0 => ((b - a) / a).abs() * 100.0 > *pct,
                _ => true,
            }
        }
        Check::SelfIntersections => crate::mesh::intersect::self_intersections(result, 1) > 0,
        Check::BoundaryEdges(n) => crate::mesh::stats(result).boundary_edges > *n,
    }
}
