//! Validated ref names: the only way a branch, tag, remote or operation-log name becomes a path
//! below `.relic/`.
//!
//! The rules are git's `check-ref-format` rules, applied to every `/`-separated component, plus
//! length limits, so that a name can never climb out of its namespace (`..`), hide (`.x`), collide
//! with a lock or temporary file (`x.lock`), or reach a file that is not a ref (`oplog`, `lock`):
//! a full name is `HEAD` or lies below `refs/heads/`, `refs/tags/` or `refs/remotes/REMOTE/`.

use std::fmt;

/// Branch refs.
pub const HEADS: &str = "refs/heads/";
/// Tag refs.
pub const TAGS: &str = "refs/tags/";
/// Remote-tracking refs (`refs/remotes/REMOTE/BRANCH`).
pub const REMOTES: &str = "refs/remotes/";
/// The symbolic ref naming the current branch or commit.
pub const HEAD: &str = "HEAD";

/// The longest short name accepted, in bytes.
pub const MAX_NAME: usize = 200;
/// The longest component of a name, in bytes (well below every file system's 255).
pub const MAX_COMPONENT: usize = 100;

/// Why a name is refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RefNameError {
    /// What kind of name it was meant to be (`branch`, `tag`, `remote`, `ref`).
    pub kind: &'static str,
    /// The name as given.
    pub name: String,
    /// Why it is refused.
    pub reason: String,
}

impl fmt::Display for RefNameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?} is not a valid {} name: {}", self.name, self.kind, self.reason)
    }
}

impl std::error::Error for RefNameError {}

fn component_problem(c: &str) -> Option<String> {
    if c.is_empty() {
        return Some("it has an empty component ('//', or a leading or trailing '/')".into());
    }
    if c.starts_with('.') {
        return Some(format!("the component {c:?} starts with '.'"));
    }
    if c.ends_with(".lock") {
        return Some(format!("the component {c:?} ends with '.lock'"));
    }
    if c.len() > MAX_COMPONENT {
        return Some(format!("a component is longer than {MAX_COMPONENT} bytes"));
    }
    None
}

/// Checks a short name (`main`, `team-a/rib`, `v1.0`) by git's rules; returns why it is refused.
fn problem(name: &str) -> Option<String> {
    if name.is_empty() {
        return Some("it is empty".into());
    }
    if name.len() > MAX_NAME {
        return Some(format!("it is longer than {MAX_NAME} bytes"));
    }
    if name == HEAD || name == "@" {
        return Some(format!("{name:?} is reserved"));
    }
    if name == "refs" || name.starts_with("refs/") {
        // `refs/heads/main` as a branch's short name would read as the full name of another.
        return Some("it starts with 'refs/', which names a ref in full".into());
    }
    if name.starts_with('-') {
        return Some("it starts with '-'".into());
    }
    if name.starts_with('/') {
        return Some("it starts with '/'".into());
    }
    if name.ends_with('/') {
        return Some("it ends with '/'".into());
    }
    if name.ends_with('.') {
        return Some("it ends with '.'".into());
    }
    if name.contains("..") {
        return Some("it contains '..'".into());
    }
    if name.contains("//") {
        return Some("it contains '//'".into());
    }
    if name.contains("@{") {
        return Some("it contains '@{'".into());
    }
    if let Some(c) = name.chars().find(|c| c.is_control() || " ~^:?*[\\".contains(*c)) {
        return Some(format!("it contains {c:?} (no spaces, control characters or ~ ^ : ? * [ \\)"));
    }
    name.split('/').find_map(component_problem)
}

/// Checks a short branch or tag name; returns the sentence saying why it is refused.
pub fn check_name(name: &str) -> Result<(), String> {
    match problem(name) {
        None => Ok(()),
        Some(reason) => Err(RefNameError { kind: "branch or tag", name: name.into(), reason }.to_string()),
    }
}

fn short(kind: &'static str, name: &str) -> Result<(), RefNameError> {
    match problem(name) {
        None => Ok(()),
        Some(reason) => Err(RefNameError { kind, name: name.into(), reason }),
    }
}

/// Checks a single-component name: a remote (`origin`) or an operation-log author slug.
pub fn check_component(kind: &'static str, name: &str) -> Result<(), RefNameError> {
    short(kind, name)?;
    if name.contains('/') {
        return Err(RefNameError { kind, name: name.into(), reason: "it contains '/'".into() });
    }
    Ok(())
}

/// A full ref name that is safe to use as a path below `.relic/`: `HEAD`, `refs/heads/B`,
/// `refs/tags/T` or `refs/remotes/R/B`, every short part checked by git's rules.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RefName(String);

impl RefName {
    /// `HEAD`.
    pub fn head() -> RefName {
        RefName(HEAD.into())
    }

    /// The branch `refs/heads/NAME`.
    pub fn branch(name: &str) -> Result<RefName, RefNameError> {
        short("branch", name)?;
        Ok(RefName(format!("{HEADS}{name}")))
    }

    /// The tag `refs/tags/NAME`.
    pub fn tag(name: &str) -> Result<RefName, RefNameError> {
        short("tag", name)?;
        Ok(RefName(format!("{TAGS}{name}")))
    }

    /// The remote-tracking branch `refs/remotes/REMOTE/BRANCH`.
    pub fn remote_branch(remote: &str, branch: &str) -> Result<RefName, RefNameError> {
        check_component("remote", remote)?;
        short("branch", branch)?;
        Ok(RefName(format!("{REMOTES}{remote}/{branch}")))
    }

    /// Checks a full name.
    pub fn parse(full: &str) -> Result<RefName, RefNameError> {
        if full == HEAD {
            return Ok(RefName::head());
        }
        if let Some(b) = full.strip_prefix(HEADS) {
            return RefName::branch(b).map_err(|e| RefNameError { name: full.into(), kind: "ref", ..e });
        }
        if let Some(t) = full.strip_prefix(TAGS) {
            return RefName::tag(t).map_err(|e| RefNameError { name: full.into(), kind: "ref", ..e });
        }
        if let Some(rest) = full.strip_prefix(REMOTES) {
            let Some((remote, branch)) = rest.split_once('/') else {
                return Err(RefNameError {
                    kind: "ref",
                    name: full.into(),
                    reason: "a remote-tracking ref is refs/remotes/REMOTE/BRANCH".into(),
                });
            };
            return RefName::remote_branch(remote, branch).map_err(|e| RefNameError {
                name: full.into(),
                kind: "ref",
                ..e
            });
        }
        Err(RefNameError {
            kind: "ref",
            name: full.into(),
            reason: "a ref is HEAD or lies below refs/heads/, refs/tags/ or refs/remotes/".into(),
        })
    }

    /// The full name (`refs/heads/main`).
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The name without its namespace (`main`, `v1`, `origin/main`, `HEAD`).
    pub fn short(&self) -> &str {
        [HEADS, TAGS, REMOTES].iter().find_map(|p| self.0.strip_prefix(p)).unwrap_or(&self.0)
    }

    /// Whether it is a branch.
    pub fn is_branch(&self) -> bool {
        self.0.starts_with(HEADS)
    }
}

impl fmt::Display for RefName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl AsRef<str> for RefName {
    fn as_ref(&self) -> &str {
        &self.0
    }
}

impl From<RefName> for String {
    fn from(r: RefName) -> String {
        r.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_names() {
        for ok in ["main", "team-a/rib", "v1.0", "stage_B", "a@b", "x.lockx"] {
            assert!(check_name(ok).is_ok(), "{ok}");
        }
        let long = "a".repeat(MAX_NAME + 1);
        let comp = format!("{}/b", "a".repeat(MAX_COMPONENT + 1));
        for bad in [
            "",
            "HEAD",
            "@",
            "refs/heads/main",
            "refs",
            "-x",
            "/x",
            "x/",
            "x.",
            "a..b",
            "../x",
            "a//b",
            "a@{1}",
            "a b",
            "a\tb",
            "a\u{7f}",
            "x.lock",
            "a/x.lock/b",
            "a~1",
            "a^",
            "a:b",
            "a?",
            "a*",
            "a[",
            "a\\b",
            ".hidden",
            "a/.b",
            &long,
            &comp,
        ] {
            assert!(check_name(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn full_names() {
        assert_eq!(RefName::branch("main").expect("valid").as_str(), "refs/heads/main");
        assert_eq!(RefName::tag("v1").expect("valid").short(), "v1");
        assert_eq!(
            RefName::remote_branch("origin", "a/b").expect("valid").as_str(),
            "refs/remotes/origin/a/b"
        );
        assert!(RefName::remote_branch("a/b", "main").is_err());
        for ok in ["HEAD", "refs/heads/main", "refs/tags/v1", "refs/remotes/origin/main"] {
            assert_eq!(RefName::parse(ok).expect("valid").as_str(), ok);
        }
        for bad in [
            "oplog",
            "lock",
            "refs/heads/../../oplog",
            "refs/heads/../tags/v1",
            "refs/heads/../../../../a/b/c/victim",
            "refs/heads/../../HEAD",
            "refs/remotes/origin",
            "refs/other/x",
            "refs/heads/",
            "/etc/passwd",
        ] {
            assert!(RefName::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn messages_name_the_value_and_the_rule() {
        let e = RefName::branch("../../x").expect_err("invalid").to_string();
        assert_eq!(e, "\"../../x\" is not a valid branch name: it contains '..'");
    }
}
