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
    /// Per chain position, whether its result hash equals the one before it (its first
    /// parent's): such a commit did not change the result, so it is judged with its parent and
    /// is never the first bad commit.
    #[serde(default)]
    pub unchanged: Vec<bool>,
}

/// Why `relic bisect run` refuses to bisect: an end of the range does not judge as it should.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EndsError {
    /// The good end is already bad.
    GoodIsBad(CommitId),
    /// The bad end is good.
    BadIsGood(CommitId),
    /// The check could not judge this end (a command's exit 125).
    Unjudged(CommitId),
}

impl std::fmt::Display for EndsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EndsError::GoodIsBad(id) => write!(
                f,
                "the good end {} already fails the check: bisect from an older good commit \
                 (`relic bisect reset`, then `relic bisect start BAD GOOD`)",
                id.0.short(12)
            ),
            EndsError::BadIsGood(id) => write!(
                f,
                "the bad end {} passes the check: nothing between good and bad fails it",
                id.0.short(12)
            ),
            EndsError::Unjudged(id) => {
                write!(f, "the check cannot judge the end {} (it skipped it)", id.0.short(12))
            }
        }
    }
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

/// The word for a verdict: `bad`, `good` or `skip` (`None`), as `relic bisect log` writes it.
pub fn verdict_word(bad: Option<bool>) -> &'static str {
    match bad {
        Some(true) => "bad",
        Some(false) => "good",
        None => "skip",
    }
}

/// What [`Bisect::mark`] did with a verdict it accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marked {
    /// The verdict is new and recorded (one line more in the log).
    Recorded,
    /// The commit already had this verdict: nothing changed.
    AlreadyKnown,
}

/// Why [`Bisect::mark`] refuses a verdict.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MarkError {
    /// The first bad commit is already known: the bisection takes no more verdicts.
    Finished(CommitId),
    /// The commit is not on the chain between the good and the bad end.
    NotInRange(CommitId),
    /// The commit already has a different verdict (`earlier`); `now` would contradict it.
    Contradicts {
        /// The commit.
        id: CommitId,
        /// Its verdict so far (`None` skipped).
        earlier: Option<bool>,
        /// The verdict refused.
        now: Option<bool>,
    },
    /// The verdict disagrees with one on another commit: good after a bad one, or bad before
    /// a good one, along first parents.
    OutOfOrder {
        /// The commit.
        id: CommitId,
        /// The verdict refused: bad (`true`) or good.
        now: bool,
        /// The commit with the opposite verdict it disagrees with.
        other: CommitId,
    },
}

impl std::fmt::Display for MarkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MarkError::Finished(id) => write!(
                f,
                "the bisection has finished: {id} is the first bad commit; it takes no more \
                 verdicts (`relic bisect log` shows them, `relic bisect reset` ends the bisection)"
            ),
            MarkError::NotInRange(id) => {
                write!(f, "{} is not between the good and the bad commit", id.0.short(12))
            }
            MarkError::Contradicts { id, earlier, now } => write!(
                f,
                "{} is already marked {}; {} would contradict that (`relic bisect log` shows the \
                 verdicts; `relic bisect reset` and start again to change one)",
                id.0.short(12),
                verdict_word(*earlier),
                match now {
                    None => "skipping it".to_string(),
                    Some(b) => format!("marking it {}", verdict_word(Some(*b))),
                }
            ),
            MarkError::OutOfOrder { id, now, other } => write!(
                f,
                "marking {} {} contradicts its first-parent {} {} being {}",
                id.0.short(12),
                verdict_word(Some(*now)),
                if *now { "descendant" } else { "ancestor" },
                other.0.short(12),
                verdict_word(Some(!*now))
            ),
        }
    }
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
        let mut results = Vec::new();
        for (id, c) in crate::history::walk::first_parents(store, bad)? {
            chain.push(id);
            results.push(c.result);
            if id == good {
                chain.reverse();
                results.reverse();
                if results[0] == results[results.len() - 1] {
                    return Ok(Err(format!(
                        "the bad commit {} has the same result as the good one {} ({}): \
                         a deterministic check judges them alike",
                        bad.0.short(12),
                        good.0.short(12),
                        results[0]
                    )));
                }
                let n = chain.len();
                let unchanged = (0..n).map(|i| i > 0 && results[i] == results[i - 1]).collect();
                let log = vec![format!("bad {bad}"), format!("good {good}")];
                let mut b =
                    Bisect { chain, verdicts: vec![None; n], skipped: vec![], original, log, unchanged };
                b.set(0, Some(false));
                b.set(n - 1, Some(true));
                return Ok(Ok(b));
            }
        }
        Ok(Err(format!(
            "the good commit {} is not a first-parent ancestor of the bad one {}",
            good.0.short(12),
            bad.0.short(12)
        )))
    }

    fn is_unchanged(&self, i: usize) -> bool {
        self.unchanged.get(i).copied().unwrap_or(false)
    }

    /// The positions with the same result as `i` around it (consecutive unchanged commits).
    fn run_of(&self, i: usize) -> std::ops::RangeInclusive<usize> {
        let mut start = i;
        while start > 0 && self.is_unchanged(start) {
            start -= 1;
        }
        let mut end = i;
        while end + 1 < self.chain.len() && self.is_unchanged(end + 1) {
            end += 1;
        }
        start..=end
    }

    /// Records a verdict at position `i` and on every commit with the same result next to it.
    fn set(&mut self, i: usize, bad: Option<bool>) {
        for j in self.run_of(i) {
            match bad {
                Some(b) => {
                    self.verdicts[j] = Some(b);
                    self.skipped.retain(|&k| k != j);
                }
                None => {
                    if !self.skipped.contains(&j) {
                        self.skipped.push(j);
                    }
                }
            }
        }
    }

    /// The good end (oldest) and the bad end of the range.
    pub fn ends(&self) -> (CommitId, CommitId) {
        (self.chain[0], self.chain[self.chain.len() - 1])
    }

    /// The commits between the ends whose result hash equals their parent's, oldest first:
    /// bisection passes over them.
    pub fn unchanged_commits(&self) -> Vec<CommitId> {
        (1..self.chain.len()).filter(|&i| self.is_unchanged(i)).map(|i| self.chain[i]).collect()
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
        let open: Vec<usize> =
            (lo + 1..hi).filter(|&i| !self.skipped.contains(&i) && !self.is_unchanged(i)).collect();
        if open.is_empty() {
            let candidates: Vec<usize> = (lo + 1..=hi).filter(|&i| !self.is_unchanged(i)).collect();
            if let [only] = candidates[..] {
                return Next::FirstBad(self.chain[only]);
            }
            return Next::OnlySkipped(candidates.into_iter().map(|i| self.chain[i]).collect());
        }
        // The untested position nearest the middle (ties: the older one).
        let mid = (lo + hi) / 2;
        let best = open.iter().copied().min_by_key(|&i| (i.abs_diff(mid), i)).unwrap_or(mid);
        Next::Test(self.chain[best])
    }

    /// The first bad commit once it is known: then the bisection has finished.
    pub fn finished(&self) -> Option<CommitId> {
        match self.next() {
            Next::FirstBad(id) => Some(id),
            _ => None,
        }
    }

    /// Whether the bisection still takes verdicts: refused once it has finished.
    fn accepting(&self) -> Result<(), MarkError> {
        match self.finished() {
            Some(id) => Err(MarkError::Finished(id)),
            None => Ok(()),
        }
    }

    /// What is known of position `i`: `Some(verdict)` when judged or skipped, `None` untested.
    fn known(&self, i: usize) -> Option<Option<bool>> {
        match self.verdicts[i] {
            Some(b) => Some(Some(b)),
            None if self.skipped.contains(&i) => Some(None),
            None => None,
        }
    }

    /// Records a verdict for `id`: bad, good, or skipped (`None`). Refused once the bisection
    /// has finished, and when it contradicts what is known: another verdict on the same commit
    /// (skipping one already judged included), a good commit after a bad one or a bad one
    /// before a good one. A verdict the commit already has changes nothing (and logs nothing);
    /// a skipped commit may still be judged good or bad.
    pub fn mark(&mut self, id: CommitId, bad: Option<bool>) -> Result<Marked, MarkError> {
        self.accepting()?;
        let i = self.chain.iter().position(|c| *c == id).ok_or(MarkError::NotInRange(id))?;
        match self.known(i) {
            Some(earlier) if earlier == bad => return Ok(Marked::AlreadyKnown),
            Some(Some(earlier)) => {
                return Err(MarkError::Contradicts { id, earlier: Some(earlier), now: bad });
            }
            _ => {}
        }
        let (lo, hi) = self.bounds();
        match bad {
            Some(false) if i > hi => {
                return Err(MarkError::OutOfOrder { id, now: false, other: self.chain[hi] });
            }
            Some(true) if i < lo => {
                return Err(MarkError::OutOfOrder { id, now: true, other: self.chain[lo] });
            }
            _ => {}
        }
        self.record(i, bad);
        Ok(Marked::Recorded)
    }

    fn record(&mut self, i: usize, bad: Option<bool>) {
        self.set(i, bad);
        self.log.push(format!("{} {}", verdict_word(bad), self.chain[i]));
    }

    /// Steps between good and bad.
    pub fn steps(&self) -> usize {
        self.chain.len() - 1
    }

    /// How many commits could still be the first bad one: those after the newest good commit
    /// up to the oldest bad one, skipped ones included, commits whose result equals their
    /// parent's not (they never are).
    pub fn remaining(&self) -> usize {
        let (lo, hi) = self.bounds();
        (lo + 1..=hi).filter(|&i| !self.is_unchanged(i)).count()
    }

    /// Roughly how many more verdicts name the first bad commit: the base-2 logarithm of
    /// [`Bisect::remaining`], rounded up (skips aside; 0 once it is known).
    pub fn tests_left(&self) -> u32 {
        self.remaining().max(1).next_power_of_two().trailing_zeros()
    }

    /// Runs the bisection with `judge` (bad, good or `None` for untestable): first the two
    /// ends, which must judge good and bad, then commit by commit until the first bad one is
    /// known. `judged` hears of every verdict (after it is recorded) and may save the state.
    /// Returns how it ended and the number of commits judged.
    pub fn run<E>(
        &mut self,
        mut judge: impl FnMut(CommitId) -> Result<Option<bool>, E>,
        mut judged: impl FnMut(&Bisect, CommitId, Option<bool>) -> Result<(), E>,
    ) -> Result<Result<(Next, usize), EndsError>, E> {
        let (good, bad) = self.ends();
        match judge(good)? {
            Some(false) => {}
            Some(true) => return Ok(Err(EndsError::GoodIsBad(good))),
            None => return Ok(Err(EndsError::Unjudged(good))),
        }
        match judge(bad)? {
            Some(true) => {}
            Some(false) => return Ok(Err(EndsError::BadIsGood(bad))),
            None => return Ok(Err(EndsError::Unjudged(bad))),
        }
        let mut evaluations = 2;
        while let Next::Test(id) = self.next() {
            let verdict = judge(id)?;
            evaluations += 1;
            if let Some(i) = self.chain.iter().position(|c| *c == id) {
                self.record(i, verdict);
            }
            judged(self, id, verdict)?;
        }
        Ok(Ok((self.next(), evaluations)))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::ObjectId;

    fn id(n: u8) -> CommitId {
        CommitId(ObjectId([n; 32]))
    }

    /// A bisection over `n` commits, good first and bad last, each changing the result.
    fn bisect(n: u8) -> Bisect {
        let chain: Vec<CommitId> = (0..n).map(id).collect();
        let len = chain.len();
        let mut verdicts = vec![None; len];
        verdicts[0] = Some(false);
        verdicts[len - 1] = Some(true);
        Bisect {
            chain,
            verdicts,
            skipped: vec![],
            original: RefTarget::Commit(id(0)),
            log: vec![],
            unchanged: vec![false; len],
        }
    }

    fn tested(b: &Bisect) -> CommitId {
        match b.next() {
            Next::Test(id) => id,
            other => panic!("expected a commit to test, got {other:?}"),
        }
    }

    #[test]
    fn a_finished_bisection_takes_no_more_verdicts() {
        let mut b = bisect(12);
        let mut left = vec![(b.remaining(), b.tests_left())];
        let mut last = None;
        while let Next::Test(c) = b.next() {
            assert_eq!(b.mark(c, Some(false)), Ok(Marked::Recorded));
            left.push((b.remaining(), b.tests_left()));
            last = Some(c);
        }
        // 11 candidates, then 6, 3, 2, 1: it counts down, and the estimate holds.
        assert_eq!(left, vec![(11, 4), (6, 3), (3, 2), (2, 1), (1, 0)]);
        assert_eq!(b.next(), Next::FirstBad(id(11)));
        let log = b.log.clone();
        let last = last.expect("tested");
        for verdict in [Some(true), Some(false), None] {
            assert_eq!(b.mark(last, verdict), Err(MarkError::Finished(id(11))));
            assert_eq!(b.mark(id(11), verdict), Err(MarkError::Finished(id(11))));
        }
        assert_eq!(b.accepting(), Err(MarkError::Finished(id(11))));
        assert_eq!(b.log, log, "a refused verdict is not logged");
        assert_eq!(b.next(), Next::FirstBad(id(11)));
        let msg = MarkError::Finished(id(11)).to_string();
        assert!(msg.contains("has finished") && msg.contains(&id(11).to_string()), "{msg}");
        assert!(msg.contains("relic bisect reset"), "{msg}");
    }

    #[test]
    fn a_repeated_verdict_changes_nothing_and_a_contradicting_one_is_refused() {
        // 0 good … 4 bad: 2 is skipped, 1 good, 3 bad; only the skipped 2 is left.
        let mut b = bisect(5);
        assert_eq!(tested(&b), id(2));
        assert_eq!(b.mark(id(2), None), Ok(Marked::Recorded));
        assert_eq!(tested(&b), id(1));
        assert_eq!(b.mark(id(1), Some(false)), Ok(Marked::Recorded));
        assert_eq!(tested(&b), id(3));
        assert_eq!(b.mark(id(3), Some(true)), Ok(Marked::Recorded));
        assert_eq!(b.next(), Next::OnlySkipped(vec![id(2), id(3)]));
        let log = b.log.clone();
        assert_eq!(log.len(), 3);
        assert_eq!(b.mark(id(3), Some(true)), Ok(Marked::AlreadyKnown));
        assert_eq!(b.mark(id(2), None), Ok(Marked::AlreadyKnown));
        assert_eq!(b.log, log, "a repeated verdict adds no line");
        assert_eq!(
            b.mark(id(3), Some(false)),
            Err(MarkError::Contradicts { id: id(3), earlier: Some(true), now: Some(false) })
        );
        assert_eq!(
            b.mark(id(1), None),
            Err(MarkError::Contradicts { id: id(1), earlier: Some(false), now: None })
        );
        assert_eq!(
            b.mark(id(4), Some(false)),
            Err(MarkError::Contradicts { id: id(4), earlier: Some(true), now: Some(false) })
        );
        assert_eq!(b.mark(id(9), Some(false)), Err(MarkError::NotInRange(id(9))));
        assert_eq!(b.log, log, "a refused verdict adds no line");
        // A skipped commit can still be judged: that names the first bad commit.
        assert_eq!(b.mark(id(2), Some(false)), Ok(Marked::Recorded));
        assert_eq!(b.next(), Next::FirstBad(id(3)));
    }

    #[test]
    fn a_verdict_against_the_order_of_the_chain_is_refused() {
        let mut b = bisect(9);
        let mid = tested(&b);
        assert_eq!(mid, id(4));
        assert_eq!(b.mark(mid, Some(true)), Ok(Marked::Recorded));
        // A good commit after the bad one.
        assert_eq!(
            b.mark(id(6), Some(false)),
            Err(MarkError::OutOfOrder { id: id(6), now: false, other: id(4) })
        );
        assert_eq!(b.mark(id(2), Some(false)), Ok(Marked::Recorded));
        // A bad commit before the good one.
        assert_eq!(
            b.mark(id(1), Some(true)),
            Err(MarkError::OutOfOrder { id: id(1), now: true, other: id(2) })
        );
        assert_eq!(b.remaining(), 2);
    }
}
