//! Names that become parts of file paths (the config's `name`, scenario, design, observer,
//! feedback, sweep and figure names) are restricted to a safe alphabet:
//!
//! * ASCII letters, digits, `_`, `-` and `.`;
//! * 1 to 64 characters, starting with a letter or a digit (so never `.`, `..` or `-flag`).
//!
//! A name with `/`, `\`, a space, a leading dot or any other character is an error when the
//! config is read, so nothing derived from a name can point outside the output directory.
//! [`slug`] turns any other text (a parameter path, the name of a check) into a compact
//! identifier for file names and metric keys.

/// Longest accepted name.
pub const MAX_NAME_LEN: usize = 64;

/// Why a name is not accepted (`None` when it is).
pub fn name_problem(name: &str) -> Option<String> {
    if name.is_empty() {
        return Some("is empty".into());
    }
    if name.len() > MAX_NAME_LEN {
        return Some(format!(
            "has {} bytes, at most {MAX_NAME_LEN} are allowed",
            name.len()
        ));
    }
    if !name.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Some("must start with an ASCII letter or digit".into());
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')))
    {
        return Some(format!(
            "contains {c:?}; allowed are ASCII letters, digits, `_`, `-` and `.`"
        ));
    }
    None
}

/// A name outside the alphabet of names.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("name {name:?} {problem} (names become file names)")]
pub struct BadName {
    /// The name.
    pub name: String,
    /// What is wrong with it.
    pub problem: String,
}

/// `Err` for a name outside the alphabet.
pub fn check_name(name: &str) -> Result<(), BadName> {
    match name_problem(name) {
        None => Ok(()),
        Some(problem) => Err(BadName {
            name: name.to_string(),
            problem,
        }),
    }
}

/// A compact ASCII identifier (`closed loop (A_D − BK, …)` → `closed_loop_A_D_BK`): runs of
/// other characters become one `_`, trimmed at both ends.
pub fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() || c == '.' {
            out.push(c);
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    out.trim_matches('_').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_identifiers_and_rejects_paths() {
        for ok in ["obsf_lmi", "a", "Delta1-0.5", "x2", "9lives"] {
            assert!(check_name(ok).is_ok(), "{ok}");
        }
        for bad in [
            "", "../../x", "..", ".hidden", "a/b", "a\\b", "a b", "-rf", "é", "a\0", "_x",
        ] {
            assert!(check_name(bad).is_err(), "{bad:?}");
        }
        assert!(check_name(&"a".repeat(65)).is_err());
        assert!(check_name(&"a".repeat(64)).is_ok());
    }
}
