//! The values of `cargo xtask slurm` that reach the job scripts, each checked before anything is
//! written.
//!
//! * On `#SBATCH` lines (partition, account, QoS, constraint, memory, time, the log path) no
//!   shell parses the value, so it cannot be quoted: sbatch splits such a line at whitespace,
//!   takes `'` and `"` as quotes and `\` as an escape, and ends it at an unquoted `#`. These
//!   values are therefore checked against the syntax Slurm accepts for them, whose alphabets hold
//!   none of those characters.
//! * In the commands of the scripts (the xtask binary, the config, the output directory, the
//!   sweep's name and slug) a value is one bash word, single-quoted by [`sh_quote`]; the value
//!   must be UTF-8 so that the word is exactly the path.
//! * Everywhere, a control character (a newline would start a script line of its own), NUL, or an
//!   invisible format character (bidirectional overrides, zero-width spaces, which make a script
//!   read differently from what runs) is refused, naming the option, the character and its byte.

use std::fmt;
use std::os::unix::ffi::OsStrExt;
use std::path::Path;

/// Longest accepted path, in bytes (Linux `PATH_MAX`).
pub(crate) const MAX_PATH: usize = 4096;
/// Longest accepted value of an `#SBATCH` option, in bytes.
pub(crate) const MAX_VALUE: usize = 256;
/// Longest accepted sweep name, in bytes (as in the config's names).
pub(crate) const MAX_NAME: usize = phs_pipeline::names::MAX_NAME_LEN;
/// Longest excerpt of a refused value quoted in a message, in characters.
const QUOTE_CHARS: usize = 40;
/// Longest excerpt of a refused path shown in a message, in characters.
const SHOWN_PATH_CHARS: usize = 200;

/// What `--partition` may hold.
pub(crate) const PARTITION_RULE: &str = "Slurm partition names are ASCII letters, digits, `_`, \
    `-` and `.`, several separated by commas (e.g. `compute` or `short,long`)";
/// What `--account` may hold.
pub(crate) const ACCOUNT_RULE: &str =
    "Slurm account names are ASCII letters, digits, `_`, `-` and `.` (e.g. `proj42`)";
/// What `--qos` may hold.
pub(crate) const QOS_RULE: &str =
    "Slurm QOS names are ASCII letters, digits, `_`, `-` and `.` (e.g. `normal`)";
/// What `--constraint` may hold.
pub(crate) const CONSTRAINT_RULE: &str = "node features are ASCII letters, digits, `_`, `-` and \
    `.`, combined with `&`, `|`, `,`, `*`, `[ ]` and `( )` (e.g. `avx2&ib` or `[rack1|rack2]`)";
/// What `--mem` may hold.
pub(crate) const MEM_RULE: &str = "sbatch --mem takes a whole number of megabytes, optionally \
    with a unit K, M, G or T (e.g. `4096`, `500M`, `4G`)";
/// What `--time` may hold.
pub(crate) const TIME_RULE: &str = "sbatch --time takes whole numbers as minutes, \
    minutes:seconds, hours:minutes:seconds, days-hours, days-hours:minutes or \
    days-hours:minutes:seconds (e.g. `90`, `02:00:00`, `1-12`), or UNLIMITED";
/// What `--name` may hold.
pub(crate) const NAME_RULE: &str = "sweep names are 1 to 64 ASCII letters, digits, `_`, `-` and \
    `.`, starting with a letter or a digit (as in the config)";
/// What a path in the scripts' commands may hold.
pub(crate) const PATH_RULE: &str = "the path is an argument of a command in the job script \
    (single-quoted for bash), which needs it as UTF-8 text without control characters";
/// What the output directory may hold besides [`PATH_RULE`].
pub(crate) const OUT_RULE: &str = "the job logs go to `#SBATCH --output=OUT/slurm/…`, a line \
    that sbatch splits at whitespace, reads `'`, `\"` and `\\` in as quotes and escapes, cuts at \
    `#`, and in which it replaces `%` patterns: choose an --out directory without these \
    characters";

/// A command-line value that cannot go into a job script.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{option}{}: {problem}; {rule}", .path.as_ref().map(|p| format!(" {p}")).unwrap_or_default())]
pub(crate) struct BadValue {
    /// The option, e.g. `--partition`.
    pub option: &'static str,
    /// For a path, the absolute path the byte offsets refer to (escaped, shortened).
    pub path: Option<String>,
    /// What is wrong.
    pub problem: Problem,
    /// What the option accepts.
    pub rule: &'static str,
}

/// What is wrong with a [`BadValue`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Problem {
    /// A character outside the option's alphabet (a control character, anywhere).
    Char {
        /// The character.
        ch: char,
        /// Its byte offset in the value.
        at: usize,
    },
    /// A path that is not UTF-8.
    NotUtf8 {
        /// The offset of the first byte that is not.
        at: usize,
    },
    /// Nothing given.
    Empty,
    /// Longer than accepted.
    TooLong {
        /// Its length in bytes.
        len: usize,
        /// The longest accepted.
        max: usize,
    },
    /// Allowed characters, but not in a form the option accepts.
    Form {
        /// The value (an excerpt, escaped).
        value: String,
    },
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::Char { ch, at } => write!(f, "contains {} at byte {at}", char_name(*ch)),
            Problem::NotUtf8 { at } => write!(f, "is not valid UTF-8 (from byte {at})"),
            Problem::Empty => write!(f, "is empty"),
            Problem::TooLong { len, max } => {
                write!(f, "has {len} bytes, at most {max} are allowed")
            }
            Problem::Form { value } => write!(f, "{value} is not of the accepted form"),
        }
    }
}

/// `a newline (U+000A)`, `` `$` (U+0024) ``: how a message names a refused character.
pub(crate) fn char_name(c: char) -> String {
    let name = match c {
        '\0' => "NUL".to_string(),
        '\n' => "a newline".to_string(),
        '\r' => "a carriage return".to_string(),
        '\t' => "a tab".to_string(),
        ' ' => "a space".to_string(),
        '`' => "a backtick".to_string(),
        c if c.is_control() => "a control character".to_string(),
        c if is_format(c) => "an invisible format character".to_string(),
        c if c.is_whitespace() => "a whitespace character".to_string(),
        c => format!("`{c}`"),
    };
    format!("{name} (U+{:04X})", u32::from(c))
}

/// Invisible characters that change how text reads (bidirectional embeddings, overrides and
/// isolates, zero-width characters, the byte-order mark).
fn is_format(c: char) -> bool {
    matches!(c,
        '\u{AD}' | '\u{61C}' | '\u{180E}' | '\u{200B}'..='\u{200F}' | '\u{2028}'..='\u{202E}'
        | '\u{2060}'..='\u{206F}' | '\u{FEFF}' | '\u{FFF9}'..='\u{FFFB}')
}

/// A character no value may hold.
fn forbidden_everywhere(c: char) -> bool {
    c.is_control() || is_format(c)
}

fn bad(option: &'static str, rule: &'static str, problem: Problem) -> BadValue {
    BadValue {
        option,
        path: None,
        problem,
        rule,
    }
}

/// The first character of `v` that is forbidden everywhere or not `allowed`, as an error.
fn scan(
    option: &'static str,
    rule: &'static str,
    v: &str,
    allowed: impl Fn(char) -> bool,
) -> Result<(), BadValue> {
    match v
        .char_indices()
        .find(|&(_, c)| forbidden_everywhere(c) || !allowed(c))
    {
        Some((at, ch)) => Err(bad(option, rule, Problem::Char { ch, at })),
        None => Ok(()),
    }
}

/// Empty and too-long values, then [`scan`].
fn checked(
    option: &'static str,
    rule: &'static str,
    v: &str,
    max: usize,
    allowed: impl Fn(char) -> bool,
) -> Result<(), BadValue> {
    scan(option, rule, v, allowed)?;
    if v.is_empty() {
        return Err(bad(option, rule, Problem::Empty));
    }
    if v.len() > max {
        return Err(bad(option, rule, Problem::TooLong { len: v.len(), max }));
    }
    Ok(())
}

/// An excerpt of `v` for a message, escaped (`"1.5G"`).
fn excerpt(v: &str) -> String {
    excerpt_of(v, QUOTE_CHARS)
}

/// The first `n` characters of `v`, escaped.
fn excerpt_of(v: &str, n: usize) -> String {
    let mut s: String = v.chars().take(n).collect();
    if s.len() < v.len() {
        s.push('…');
    }
    format!("{s:?}")
}

fn form(option: &'static str, rule: &'static str, v: &str) -> BadValue {
    bad(option, rule, Problem::Form { value: excerpt(v) })
}

fn name_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')
}

/// A Slurm name (account, QOS).
fn slurm_name(option: &'static str, rule: &'static str, v: &str) -> Result<String, BadValue> {
    checked(option, rule, v, MAX_VALUE, name_char)?;
    Ok(v.to_string())
}

/// `--partition`: one or more partition names separated by commas.
pub(crate) fn partition(v: &str) -> Result<String, BadValue> {
    const OPT: &str = "--partition";
    checked(OPT, PARTITION_RULE, v, MAX_VALUE, |c| {
        name_char(c) || c == ','
    })?;
    if v.split(',').any(str::is_empty) {
        return Err(form(OPT, PARTITION_RULE, v));
    }
    Ok(v.to_string())
}

/// `--account`.
pub(crate) fn account(v: &str) -> Result<String, BadValue> {
    slurm_name("--account", ACCOUNT_RULE, v)
}

/// `--qos`.
pub(crate) fn qos(v: &str) -> Result<String, BadValue> {
    slurm_name("--qos", QOS_RULE, v)
}

/// `--constraint`: features and the operators of sbatch's `--constraint`.
pub(crate) fn constraint(v: &str) -> Result<String, BadValue> {
    checked("--constraint", CONSTRAINT_RULE, v, MAX_VALUE, |c| {
        name_char(c) || "&|,*[]()".contains(c)
    })?;
    Ok(v.to_string())
}

/// `--mem`: digits and an optional unit (`K`, `M`, `G`, `T`, either case).
pub(crate) fn mem(v: &str) -> Result<String, BadValue> {
    const OPT: &str = "--mem";
    checked(OPT, MEM_RULE, v, MAX_VALUE, |c| !c.is_whitespace())?;
    let digits = v
        .strip_suffix(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't'])
        .unwrap_or(v);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(form(OPT, MEM_RULE, v));
    }
    Ok(v.to_string())
}

/// `--time`: sbatch's six forms of a time limit, or `UNLIMITED` / `INFINITE`.
pub(crate) fn time(v: &str) -> Result<String, BadValue> {
    const OPT: &str = "--time";
    checked(OPT, TIME_RULE, v, MAX_VALUE, |c| !c.is_whitespace())?;
    if v.eq_ignore_ascii_case("unlimited") || v.eq_ignore_ascii_case("infinite") {
        return Ok(v.to_string());
    }
    let number = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let clock = |s: &str, most: usize| {
        let parts: Vec<&str> = s.split(':').collect();
        parts.len() <= most && parts.iter().all(|p| number(p))
    };
    let ok = match v.split_once('-') {
        // days-hours, days-hours:minutes, days-hours:minutes:seconds
        Some((days, rest)) => number(days) && clock(rest, 3),
        // minutes, minutes:seconds, hours:minutes:seconds
        None => clock(v, 3),
    };
    if !ok {
        return Err(form(OPT, TIME_RULE, v));
    }
    Ok(v.to_string())
}

/// `--name`: the alphabet of the config's names.
pub(crate) fn sweep_name(v: &str) -> Result<String, BadValue> {
    config_name("--name", v)
}

/// `--tune`: the alphabet of the config's names.
pub(crate) fn tune_name(v: &str) -> Result<String, BadValue> {
    config_name("--tune", v)
}

fn config_name(option: &'static str, v: &str) -> Result<String, BadValue> {
    checked(option, NAME_RULE, v, MAX_NAME, name_char)?;
    if !v.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Err(form(option, NAME_RULE, v));
    }
    Ok(v.to_string())
}

/// A path that becomes one (single-quoted) word of a command: UTF-8, no control or format
/// characters, at most [`MAX_PATH`] bytes.
pub(crate) fn command_path(option: &'static str, p: &Path) -> Result<String, BadValue> {
    let shown = || Some(excerpt_of(&p.to_string_lossy(), SHOWN_PATH_CHARS));
    let bytes = p.as_os_str().as_bytes();
    let s = std::str::from_utf8(bytes).map_err(|e| BadValue {
        path: shown(),
        ..bad(
            option,
            PATH_RULE,
            Problem::NotUtf8 {
                at: e.valid_up_to(),
            },
        )
    })?;
    checked(option, PATH_RULE, s, MAX_PATH, |_| true)
        .map_err(|e| BadValue { path: shown(), ..e })?;
    Ok(s.to_string())
}

/// The output directory: a [`command_path`] that can also stand in `#SBATCH --output=`.
pub(crate) fn log_dir(option: &'static str, p: &Path) -> Result<String, BadValue> {
    let s = command_path(option, p)?;
    scan(option, OUT_RULE, &s, |c| {
        !(c.is_whitespace() || matches!(c, '\'' | '"' | '\\' | '#' | '%'))
    })
    .map_err(|e| BadValue {
        path: Some(excerpt_of(&s, SHOWN_PATH_CHARS)),
        ..e
    })?;
    Ok(s)
}

/// `s` as one bash word: single-quoted, each `'` written as `'\''`.
pub(crate) fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn quotes_for_sh() {
        assert_eq!(sh_quote("/a b/c"), "'/a b/c'");
        assert_eq!(sh_quote("it's"), r"'it'\''s'");
        assert_eq!(sh_quote(""), "''");
    }

    #[test]
    fn accepts_what_sbatch_accepts() {
        for t in [
            "90",
            "0",
            "30:30",
            "02:00:00",
            "4-12",
            "4-12:15",
            "4-12:15:30",
            "UNLIMITED",
            "infinite",
        ] {
            assert_eq!(time(t).as_deref(), Ok(t), "{t}");
        }
        for m in ["4096", "500M", "1G", "2t", "64k", "0"] {
            assert_eq!(mem(m).as_deref(), Ok(m), "{m}");
        }
        for p in ["compute", "short,long", "gpu-a100", "p_1.x"] {
            assert_eq!(partition(p).as_deref(), Ok(p), "{p}");
        }
        assert!(constraint("[rack1*2&rack2*4]").is_ok());
        assert!(constraint("avx2&(ib|eth)").is_ok());
        assert!(account("proj-42").is_ok() && qos("normal").is_ok());
        assert!(sweep_name("delta1").is_ok() && sweep_name("9lives.v2").is_ok());
        assert!(log_dir("--out", Path::new("/scratch/é/run-1_x")).is_ok());
        assert!(command_path("--config", Path::new("/a b/it's $(x) `y`;")).is_ok());
    }

    #[test]
    fn refuses_what_sbatch_misreads_with_the_option_and_the_byte() {
        let e = partition("p\ntouch INJECTED").unwrap_err();
        assert_eq!(e.option, "--partition");
        assert!(
            e.to_string().starts_with(
                "--partition: contains a newline (U+000A) at byte 1; Slurm partition names are"
            ),
            "{e}"
        );
        let cases: [(Result<String, BadValue>, &str); 22] = [
            (
                time("1:2:3:4"),
                "--time: \"1:2:3:4\" is not of the accepted form",
            ),
            (time("1-2-3"), "--time: \"1-2-3\" is not"),
            (time("-1"), "--time: \"-1\" is not"),
            (time("1:"), "--time: \"1:\" is not"),
            (time("2 h"), "--time: contains a space (U+0020) at byte 1"),
            (
                time("02:00:00\r"),
                "--time: contains a carriage return (U+000D) at byte 8",
            ),
            (mem("1.5G"), "--mem: \"1.5G\" is not"),
            (mem("G"), "--mem: \"G\" is not"),
            (mem("1GB"), "--mem: \"1GB\" is not"),
            (mem("1G\0"), "--mem: contains NUL (U+0000) at byte 2"),
            (mem(""), "--mem: is empty"),
            (partition("a,,b"), "--partition: \"a,,b\" is not"),
            (
                partition("a b"),
                "--partition: contains a space (U+0020) at byte 1",
            ),
            (
                partition("a#b"),
                "--partition: contains `#` (U+0023) at byte 1",
            ),
            (account("a'b"), "--account: contains `'` (U+0027) at byte 1"),
            (
                qos("q\u{202E}"),
                "--qos: contains an invisible format character (U+202E) at byte 1",
            ),
            (
                constraint("a;b"),
                "--constraint: contains `;` (U+003B) at byte 1",
            ),
            (sweep_name("-x"), "--name: \"-x\" is not"),
            (sweep_name("a/b"), "--name: contains `/` (U+002F) at byte 1"),
            (
                log_dir("--out", Path::new("/a b")),
                "--out \"/a b\": contains a space (U+0020) at byte 2",
            ),
            (
                log_dir("--out", Path::new("/a%j")),
                "--out \"/a%j\": contains `%` (U+0025) at byte 2",
            ),
            (
                command_path("--config", Path::new("/a\tb")),
                "--config \"/a\\tb\": contains a tab (U+0009) at byte 2",
            ),
        ];
        for (r, want) in cases {
            let e = r.expect_err(want).to_string();
            assert!(e.starts_with(want), "{e}\n  wanted: {want}");
        }
        let long = partition(&"p".repeat(300)).unwrap_err();
        assert!(
            long.to_string().contains("has 300 bytes, at most 256"),
            "{long}"
        );
        let not_utf8 = std::ffi::OsStr::from_bytes(b"/tmp/\xff");
        let e = command_path("--xtask", Path::new(not_utf8)).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("--xtask \"/tmp/\u{fffd}\": is not valid UTF-8 (from byte 5)"),
            "{e}"
        );
        let e = time(&"9".repeat(1000)).unwrap_err().to_string();
        assert!(e.len() < 600, "a long value is quoted in part: {e}");
    }

    /// One of the checks of an `#SBATCH` value.
    type Check = fn(&str) -> Result<String, BadValue>;

    /// Characters that mean something to bash or to sbatch, and ordinary ones.
    fn hostile() -> impl Strategy<Value = String> {
        let pieces = prop::sample::select(vec![
            "\n", "\r", "\0", "\t", " ", "'", "\"", "\\", "$(", ")", "`", ";", "&", "|", "#", "%",
            "*", "?", "<", ">", "!", "{", "}", "~", "=", ",", "-", ":", "é", "\u{202E}",
            "\u{200B}", "\u{7F}", "\u{85}", "a", "Z", "0", "9", "G", "_", ".", "/",
        ]);
        prop::collection::vec(pieces, 0..12).prop_map(|v| v.concat())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// Whatever a checker accepts holds no character a shell or sbatch would act on; what it
        /// refuses is named by its option.
        #[test]
        fn sbatch_values_are_safe_or_refused(v in prop_oneof![hostile(), any::<String>()]) {
            let checks: [(&str, Check); 7] = [
                ("--partition", partition), ("--account", account), ("--qos", qos),
                ("--constraint", constraint), ("--mem", mem), ("--time", time),
                ("--name", sweep_name),
            ];
            for (opt, check) in checks {
                match check(&v) {
                    Ok(s) => {
                        prop_assert_eq!(&s, &v);
                        prop_assert!(!s.is_empty());
                        prop_assert!(s.chars().all(|c| c.is_ascii_graphic()
                            && !"'\"\\#$`;<>{}~!?= %/".contains(c)), "{} accepted {:?}", opt, s);
                    }
                    Err(e) => {
                        prop_assert_eq!(e.option, opt);
                        let msg = e.to_string();
                        prop_assert!(msg.starts_with(&format!("{opt}: ")), "{}", msg);
                        prop_assert!(!msg.contains('\n') && !msg.contains('\0'), "{:?}", msg);
                    }
                }
            }
            match log_dir("--out", Path::new(&v)) {
                Ok(s) => prop_assert!(!s.chars().any(|c| c.is_control() || c.is_whitespace()
                    || "'\"\\#%".contains(c))),
                Err(e) => prop_assert!(e.to_string().starts_with("--out "), "{}", e),
            }
        }
    }
}
