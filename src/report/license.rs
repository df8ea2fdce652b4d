//! The license a report states (`relic report --license ID-OR-URL`): an SPDX License List
//! identifier, which names the SPDX license URL, or the URL of a license.
//!
//! The license is the publication's, not the history's: relic keeps none in the repository, and
//! the same history may be published under different licenses, so each report is told it.

/// The identifiers of the SPDX License List, current and deprecated, one a line.
const SPDX_IDS: &str = include_str!("spdx-ids.txt");

/// Where the SPDX License List's licenses are named: `http://spdx.org/licenses/ID`, the
/// form RO-Crate's examples use.
const SPDX_BASE: &str = "http://spdx.org/licenses/";

/// A license the user states for a report.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum License {
    /// An SPDX License List identifier, spelt as the list spells it (`CC-BY-4.0`).
    Spdx(String),
    /// The URL of a license, as given.
    Url(String),
}

impl License {
    /// Reads `--license`'s value: an SPDX identifier (matched regardless of case, as SPDX
    /// matches them) or an `http://` or `https://` URL. Anything else is an error that names
    /// the value.
    pub fn parse(value: &str) -> Result<License, String> {
        if let Some(id) = SPDX_IDS.lines().find(|id| id.eq_ignore_ascii_case(value)) {
            return Ok(License::Spdx(id.to_string()));
        }
        if is_url(value) {
            return Ok(License::Url(value.to_string()));
        }
        Err(format!(
            "{value:?} is neither an SPDX license identifier (such as CC-BY-4.0, CC-BY-NC-4.0 or CC0-1.0) nor \
             the http:// or https:// URL of a license"
        ))
    }

    /// The license's URL: the SPDX one for an identifier.
    pub fn url(&self) -> String {
        match self {
            License::Spdx(id) => format!("{SPDX_BASE}{id}"),
            License::Url(u) => u.clone(),
        }
    }

    /// The SPDX identifier, when it is one.
    pub fn spdx(&self) -> Option<&str> {
        match self {
            License::Spdx(id) => Some(id),
            License::Url(_) => None,
        }
    }

    /// The license in words: `CC-BY-4.0 (http://spdx.org/licenses/CC-BY-4.0)` or the URL.
    pub fn text(&self) -> String {
        match self {
            License::Spdx(id) => format!("{id} ({})", self.url()),
            License::Url(u) => u.clone(),
        }
    }
}

/// Whether `s` is an absolute `http://` or `https://` URL with a host, and nothing in it that a
/// URL cannot hold unescaped (spaces, control characters, quotes, angle brackets…).
fn is_url(s: &str) -> bool {
    let lower = s.to_ascii_lowercase();
    let Some(rest) = lower.strip_prefix("https://").or_else(|| lower.strip_prefix("http://")) else {
        return false;
    };
    let host = rest.split(['/', '?', '#']).next().unwrap_or("");
    let host = host.rsplit('@').next().unwrap_or("");
    let name = host.split(':').next().unwrap_or("");
    !name.is_empty()
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '.' || c == '-')
        && s.chars().all(|c| c.is_ascii_graphic() && !"\"<>\\^`{|}".contains(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spdx_identifiers_and_urls() {
        assert_eq!(License::parse("CC-BY-4.0"), Ok(License::Spdx("CC-BY-4.0".into())));
        assert_eq!(License::parse("cc0-1.0"), Ok(License::Spdx("CC0-1.0".into())));
        assert_eq!(
            License::parse("GPL-2.0-or-later").map(|l| l.url()).as_deref(),
            Ok("http://spdx.org/licenses/GPL-2.0-or-later")
        );
        let u = "https://creativecommons.org/licenses/by/4.0/";
        assert_eq!(License::parse(u), Ok(License::Url(u.into())));
        assert_eq!(License::parse(u).map(|l| l.text()).as_deref(), Ok(u));
        for bad in [
            "",
            "CC-BY-5.0",
            "MIT OR Apache-2.0",
            "ftp://example.org/license",
            "https://",
            "https:///path",
            "https://exa mple.org/",
            "https://example.org/<x>",
            "creativecommons.org/licenses/by/4.0/",
        ] {
            let e = License::parse(bad).expect_err(bad);
            assert!(e.contains(&format!("{bad:?}")), "{e}");
        }
    }

    #[test]
    fn the_list_is_sorted_and_clean() {
        let ids: Vec<&str> = SPDX_IDS.lines().collect();
        assert!(ids.len() > 600);
        assert!(
            ids.iter()
                .all(|i| !i.is_empty() && i.chars().all(|c| c.is_ascii_alphanumeric() || ".-+".contains(c)))
        );
        assert!(ids.windows(2).all(|w| w[0].to_ascii_lowercase() < w[1].to_ascii_lowercase()));
    }
}
