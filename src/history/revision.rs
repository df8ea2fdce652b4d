//! Revision syntax: `HEAD`, branch and tag names, full or unique-prefix ids, then any number
//! of `~N` (N-th first-parent ancestor, `~` alone = `~1`) and `^N` (N-th parent, `^` = `^1`).

/// One navigation step after the base of a revision.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// `^N`: the N-th parent (1-based; `^0` is the commit itself).
    Parent(usize),
    /// `~N`: N generations back along first parents.
    Ancestor(usize),
}

/// A parsed revision: its base name and the steps after it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Revision<'a> {
    /// `HEAD`, a ref name or an id prefix.
    pub base: &'a str,
    /// The steps, in order.
    pub steps: Vec<Step>,
}

/// Parses a revision; the error says what is wrong.
pub fn parse(rev: &str) -> Result<Revision<'_>, String> {
    let cut = rev.find(['~', '^']).unwrap_or(rev.len());
    let base = &rev[..cut];
    if base.is_empty() {
        return Err(format!("{rev:?} has no commit before its ~ or ^"));
    }
    let mut steps = Vec::new();
    let b = rev.as_bytes();
    let mut i = cut;
    while i < b.len() {
        let op = b[i];
        i += 1;
        let start = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        let n = if start == i {
            1
        } else {
            rev[start..i].parse::<usize>().map_err(|_| format!("{:?} is not a count", &rev[start..i]))?
        };
        match op {
            b'~' => steps.push(Step::Ancestor(n)),
            b'^' => steps.push(Step::Parent(n)),
            _ => return Err(format!("unexpected {:?} in revision {rev:?}", op as char)),
        }
    }
    Ok(Revision { base, steps })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grammar() {
        assert_eq!(parse("HEAD").expect("ok"), Revision { base: "HEAD", steps: vec![] });
        assert_eq!(
            parse("main~2^2^").expect("ok").steps,
            vec![Step::Ancestor(2), Step::Parent(2), Step::Parent(1)]
        );
        assert_eq!(parse("abc~").expect("ok").steps, vec![Step::Ancestor(1)]);
        assert!(parse("~1").is_err());
        assert!(parse("a~x").is_err());
    }
}
