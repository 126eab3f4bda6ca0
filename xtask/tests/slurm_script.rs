//! `xtask slurm` (a sweep's `--name` or a tune's `--tune`) with arbitrary strings in every option (newlines, quotes, `$(…)`, backticks,
//! `;`, `#`, `%`, unicode, bidirectional overrides, control characters): either the tool refuses
//! with status 1 and an error naming one of the options, writing nothing, or both job scripts
//! (all job scripts: one per round and a merge for a tune) pass `bash -n`, carry the `#SBATCH` values verbatim, and, run by bash with stand-ins for
//! `sbatch`, `srun` and the xtask binary on `PATH` (each logs its argv), execute nothing but the
//! xtask binary, with exactly the intended argv; no file appears but the logs.
//!
//! NUL cannot be passed in an argv (the OS takes C strings), so it is left to the unit property
//! test of the checks (`slurm::values`).

mod common;

use std::collections::BTreeSet;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;

use proptest::prelude::*;

/// Pieces of hostile strings: what bash, sbatch or a terminal act on, and ordinary characters.
const PIECES: [&str; 44] = [
    "\n",
    "\r",
    "\t",
    "\u{b}",
    "\u{1b}[2J",
    " ",
    "'",
    "\"",
    "\\",
    "$(touch INJECTED)",
    "`touch INJECTED`",
    "; touch INJECTED",
    "\ntouch INJECTED\n",
    "&",
    "|",
    "#",
    "%j",
    "%",
    "*",
    "?",
    "<",
    ">",
    "!",
    "{a,b}",
    "~",
    "=",
    ",",
    "-",
    ":",
    "é",
    "日本",
    "\u{202E}",
    "\u{200B}",
    "\u{7F}",
    "\u{85}",
    "\u{a0}",
    "a",
    "Z",
    "0",
    "12",
    "G",
    "_",
    ".",
    "/",
];

fn hostile() -> impl Strategy<Value = String> {
    prop::collection::vec(prop::sample::select(PIECES.to_vec()), 0..8).prop_map(|v| v.concat())
}

/// A hostile string without control or format characters: what single quotes must hold.
fn printable() -> impl Strategy<Value = String> {
    hostile().prop_map(|s| {
        s.chars()
            .filter(|c| !c.is_control() && !matches!(c, '\u{200B}' | '\u{202E}'))
            .collect()
    })
}

/// Mostly a value the option accepts (so that a good share of the cases pass every check and
/// get their scripts run), otherwise a hostile string.
fn value(valid: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop_oneof![
        12 => prop::sample::select(valid.to_vec()).prop_map(String::from),
        1 => hostile(),
    ]
}

/// A file or directory name (a hostile string half of the time, most of them accepted inside
/// single quotes), its `/` replaced, after a fixed letter (so never `.` or `..`, and the file
/// stays inside the test's directory).
fn file_name(valid: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop_oneof![
        4 => prop::sample::select(valid.to_vec()).prop_map(String::from),
        3 => printable(),
        1 => hostile(),
    ]
    .prop_map(|s| format!("f{}", s.replace('/', "_")))
}

const NAMES: &[&str] = &["delta1", "grid", "a.b-c_9", "9lives"];
const NUMBERS: &[&str] = &["1", "2", "4"];
const MEMS: &[&str] = &["1G", "500M", "4096", "2t"];
const TIMES: &[&str] = &["02:00:00", "90", "30:30", "1-12", "4-12:15", "4-12:15:30"];
const PARTITIONS: &[&str] = &["compute", "short,long", "gpu-a100"];
const ACCOUNTS: &[&str] = &["proj42", "a.b"];
const QOSES: &[&str] = &["normal", "high-prio"];
const CONSTRAINTS: &[&str] = &["avx2", "avx2&fma", "[rack1|rack2]"];
const FILES: &[&str] = &["cfg.toml", "x", "with space", "it's"];

/// One invocation of `xtask slurm`.
#[derive(Debug, Clone)]
struct Case {
    name: String,
    array: String,
    cpus: String,
    mem: String,
    time: String,
    partition: Option<String>,
    account: Option<String>,
    qos: Option<String>,
    constraint: Option<String>,
    config: String,
    out: String,
    xtask: String,
    submit: bool,
    rc: u8,
    /// `--tune NAME` (a `[tune.NAME]` of the config) instead of `--name NAME`.
    tune: bool,
}

fn case() -> impl Strategy<Value = Case> {
    (
        (
            value(NAMES),
            value(NUMBERS),
            value(NUMBERS),
            value(MEMS),
            value(TIMES),
            prop::option::of(value(PARTITIONS)),
            prop::option::of(value(ACCOUNTS)),
        ),
        (
            prop::option::of(value(QOSES)),
            prop::option::of(value(CONSTRAINTS)),
            file_name(FILES),
            file_name(&["out", "results"]),
            file_name(&["xtask", "phs obsf"]),
            any::<bool>(),
            prop::sample::select(vec![0u8, 2, 3]),
            any::<bool>(),
        ),
    )
        .prop_map(
            |(
                (name, array, cpus, mem, time, partition, account),
                (qos, constraint, config, out, xtask, submit, rc, tune),
            )| Case {
                name,
                array,
                cpus,
                mem,
                time,
                partition,
                account,
                qos,
                constraint,
                config,
                out,
                xtask,
                submit,
                rc,
                tune,
            },
        )
}

/// The directories of one case, all under `root`.
struct Sandbox {
    root: PathBuf,
    config: PathBuf,
    out: PathBuf,
    xtask: PathBuf,
    /// The stand-ins for `sbatch` and `srun`.
    path: PathBuf,
    logs: PathBuf,
    /// The working directory of every process (a relative `touch` would land here).
    work: PathBuf,
}

/// A stand-in that appends `$#`, `$0` and its arguments, NUL-terminated, to `LOG` and exits
/// with `RC`.
fn logger(log: &Path, rc: &str, print: &str) -> String {
    format!(
        "#!/bin/sh\nprintf '%s\\0' \"$#\" \"$0\" \"$@\" >> '{}'\n{print}exit {rc}\n",
        log.display()
    )
}

fn executable(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).unwrap();
}

impl Sandbox {
    fn new(n: usize, c: &Case) -> Sandbox {
        let root = common::tmpdir(&format!("slurm-script-{n}"));
        let logs = root.join("logs");
        let path = root.join("path");
        let work = root.join("work");
        let cfg_dir = root.join("cfg");
        let bin = root.join("bin");
        for d in [&logs, &path, &work, &cfg_dir, &bin] {
            std::fs::create_dir_all(d).unwrap();
        }
        let config = cfg_dir.join(&c.config);
        std::fs::write(&config, config_text(&c.name)).unwrap();
        let xtask = bin.join(&c.xtask);
        executable(
            &xtask,
            &logger(&logs.join("xtask.log"), "\"${FAKE_RC:-0}\"", ""),
        );
        executable(
            &path.join("sbatch"),
            &logger(&logs.join("sbatch.log"), "0", "echo 4242\n"),
        );
        executable(&path.join("srun"), &logger(&logs.join("srun.log"), "0", ""));
        Sandbox {
            out: root.join(&c.out),
            root,
            config,
            xtask,
            path,
            logs,
            work,
        }
    }

    fn cmd(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut cmd = Command::new(program);
        cmd.current_dir(&self.work)
            .env_clear()
            .env("PATH", format!("{}:/usr/bin:/bin", self.path.display()))
            .env("HOME", &self.work);
        cmd
    }

    /// The argv of each call of a stand-in (`$0` first).
    fn calls(&self, log: &str) -> Vec<Vec<String>> {
        let bytes = std::fs::read(self.logs.join(log)).unwrap_or_default();
        let mut words = bytes
            .split(|&b| b == 0)
            .map(|w| String::from_utf8(w.to_vec()).expect("UTF-8 argv"));
        let mut calls = Vec::new();
        while let Some(n) = words.next().filter(|n| !n.is_empty()) {
            let n: usize = n.parse().expect("argument count");
            calls.push(words.by_ref().take(n + 1).collect());
        }
        calls
    }
}

/// `tests/data/small.toml` with its sweep named `name` (a TOML-quoted key, whatever `name` is)
/// and a one-parameter `[tune.NAME]` of the same parameter.
fn config_text(name: &str) -> String {
    let text = std::fs::read_to_string(common::root().join("tests/data/small.toml")).unwrap();
    let key = toml::Value::String(name.to_string()).to_string();
    let mut out = text.replace("[sweep.delta1]", &format!("[sweep.{key}]"));
    assert_ne!(out, text);
    out.push_str(&format!(
        "\n[tune.{key}]\nscenario = \"obsf_lmi\"\n\
         params = [{{ path = \"feedback.lmi.Delta1\", range = [0.001, 0.03] }}]\n"
    ));
    out
}

/// Every file under `dir`, recursively, relative to it.
fn files(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if e.file_type().unwrap().is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out
}

/// The options a case passes, with their values.
fn options(c: &Case, s: &Sandbox) -> Vec<(&'static str, std::ffi::OsString)> {
    let mut v: Vec<(&str, std::ffi::OsString)> = vec![
        ("--config", s.config.clone().into()),
        (
            if c.tune { "--tune" } else { "--name" },
            c.name.clone().into(),
        ),
        ("--array", c.array.clone().into()),
        ("--cpus-per-task", c.cpus.clone().into()),
        ("--mem", c.mem.clone().into()),
        ("--time", c.time.clone().into()),
        ("--out", s.out.clone().into()),
        ("--xtask", s.xtask.clone().into()),
    ];
    for (opt, val) in [
        ("--partition", &c.partition),
        ("--account", &c.account),
        ("--qos", &c.qos),
        ("--constraint", &c.constraint),
    ] {
        if let Some(val) = val {
            v.push((opt, val.clone().into()));
        }
    }
    v
}

/// Whether the case gives `opt` one of the values listed as valid for it.
fn known_good(c: &Case, opt: &str) -> bool {
    let (value, valid): (Option<&String>, &[&str]) = match opt {
        "--name" | "--tune" => (Some(&c.name), NAMES),
        "--array" => (Some(&c.array), NUMBERS),
        "--cpus-per-task" => (Some(&c.cpus), NUMBERS),
        "--mem" => (Some(&c.mem), MEMS),
        "--time" => (Some(&c.time), TIMES),
        "--partition" => (c.partition.as_ref(), PARTITIONS),
        "--account" => (c.account.as_ref(), ACCOUNTS),
        "--qos" => (c.qos.as_ref(), QOSES),
        "--constraint" => (c.constraint.as_ref(), CONSTRAINTS),
        _ => (None, &[]),
    };
    value.is_some_and(|v| valid.contains(&v.as_str()))
}

/// Runs one case; whether the tool accepted it.
fn run_case(n: usize, c: &Case) -> Result<bool, TestCaseError> {
    let s = Sandbox::new(n, c);
    let before = files(&s.root);
    let opts = options(c, &s);
    let mut cmd = s.cmd(env!("CARGO_BIN_EXE_xtask"));
    cmd.arg("-q").arg("slurm");
    for (opt, val) in &opts {
        // `--opt=VALUE`, so that a value starting with `-` is a value, not an option.
        let mut arg = std::ffi::OsString::from(format!("{opt}="));
        arg.push(val);
        cmd.arg(arg);
    }
    if c.submit {
        cmd.arg("--submit");
    }
    let o = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    if !o.status.success() {
        prop_assert_eq!(o.status.code(), Some(1), "{}", stderr);
        // The tool's own errors start with the option; clap's quote it with its value name
        // (and the value as given, newlines included).
        let named: Vec<&str> = opts
            .iter()
            .map(|(opt, _)| *opt)
            .filter(|opt| {
                stderr.starts_with(&format!("error: {opt}"))
                    || stderr.contains(&format!("' for '{opt} <"))
            })
            .collect();
        prop_assert_eq!(named.len(), 1, "the error names no option: {}", stderr);
        prop_assert!(
            !known_good(c, named[0]),
            "{} was refused with a valid value: {}",
            named[0],
            stderr
        );
        prop_assert_eq!(
            files(&s.root),
            before,
            "a refused call wrote files: {}",
            stderr
        );
        prop_assert!(!s.out.exists(), "{}", stderr);
        std::fs::remove_dir_all(&s.root).ok();
        return Ok(false);
    }
    if c.tune {
        check_tune_scripts(c, &s)?;
    } else {
        check_scripts(c, &s)?;
    }
    std::fs::remove_dir_all(&s.root).ok();
    Ok(true)
}

/// The scripts of an accepted case: syntax, `#SBATCH` values, what runs.
fn check_scripts(c: &Case, s: &Sandbox) -> Result<(), TestCaseError> {
    let text = |p: &Path| p.to_str().expect("accepted paths are UTF-8").to_string();
    let (config, out, xtask) = (text(&s.config), text(&s.out), text(&s.xtask));
    let array = s.out.join(format!("slurm/{}.array.sbatch", c.name));
    let merge = s.out.join(format!("slurm/{}.merge.sbatch", c.name));
    let sbatch_lines = sbatch_lines(c);
    for script in [&array, &merge] {
        let body = std::fs::read_to_string(script).unwrap();
        let n = s.cmd("bash").arg("-n").arg(script).output().unwrap();
        prop_assert!(
            n.status.success(),
            "bash -n {}:\n{}",
            script.display(),
            body
        );
        let lines: Vec<&str> = body.lines().collect();
        for want in &sbatch_lines {
            prop_assert!(lines.contains(&want.as_str()), "no `{}` in\n{}", want, body);
        }
    }
    let expected_rc = if c.rc == 2 { 0 } else { i32::from(c.rc) };
    let run = |script: &Path| {
        s.cmd("bash")
            .arg(script)
            .env("SLURM_ARRAY_TASK_ID", "0")
            .env("FAKE_RC", c.rc.to_string())
            .output()
            .unwrap()
    };
    let a = run(&array);
    prop_assert_eq!(a.status.code(), Some(expected_rc), "{:?}", a);
    let m = run(&merge);
    prop_assert_eq!(m.status.code(), Some(expected_rc), "{:?}", m);
    let argv = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let shard = format!("0/{}", c.array);
    let cpus = c.cpus.clone();
    prop_assert_eq!(
        s.calls("xtask.log"),
        vec![
            argv(&[
                &xtask, "sweep", "--config", &config, "--name", &c.name, "--shard", &shard,
                "--jobs", &cpus, "--out", &out,
            ]),
            // The sweep's only parameter names the shard files (its slug).
            argv(&[
                &xtask,
                "sweep",
                "merge",
                &out,
                "--sweep",
                "feedback.lmi.Delta1"
            ]),
        ]
    );
    prop_assert_eq!(s.calls("srun.log"), Vec::<Vec<String>>::new());
    let sbatch = s.path.join("sbatch");
    let want_sbatch = if c.submit {
        vec![
            argv(&[&text(&sbatch), "--parsable", &text(&array)]),
            argv(&[
                &text(&sbatch),
                "--parsable",
                "--dependency=afterok:4242",
                &text(&merge),
            ]),
        ]
    } else {
        Vec::new()
    };
    prop_assert_eq!(s.calls("sbatch.log"), want_sbatch);
    let mut want_files = files_before(s);
    for f in [&array, &merge] {
        want_files.insert(f.strip_prefix(&s.root).unwrap().to_path_buf());
    }
    for log in ["xtask.log"]
        .iter()
        .chain(if c.submit { &["sbatch.log"][..] } else { &[] })
    {
        want_files.insert(PathBuf::from("logs").join(log));
    }
    prop_assert_eq!(files(&s.root), want_files);
    Ok(())
}

/// The `#SBATCH` lines every script of a case carries.
fn sbatch_lines(c: &Case) -> Vec<String> {
    let mut v = vec![
        format!("#SBATCH --mem={}", c.mem),
        format!("#SBATCH --time={}", c.time),
    ];
    for (key, val) in [
        ("partition", &c.partition),
        ("account", &c.account),
        ("qos", &c.qos),
        ("constraint", &c.constraint),
    ] {
        if let Some(val) = val {
            v.push(format!("#SBATCH --{key}={val}"));
        }
    }
    v
}

/// The scripts of an accepted tune case: one per round (the rounds' bound of one parameter)
/// and the merge; syntax, `#SBATCH` values, what runs, what sbatch is given.
fn check_tune_scripts(c: &Case, s: &Sandbox) -> Result<(), TestCaseError> {
    let text = |p: &Path| p.to_str().expect("accepted paths are UTF-8").to_string();
    let (config, out, xtask) = (text(&s.config), text(&s.out), text(&s.xtask));
    let rounds = phs_pipeline::tune::max_rounds(1);
    let mut scripts: Vec<PathBuf> = (0..rounds)
        .map(|r| {
            s.out
                .join(format!("slurm/{}.tune-round-{r}.sbatch", c.name))
        })
        .collect();
    scripts.push(s.out.join(format!("slurm/{}.tune-merge.sbatch", c.name)));
    let expected_rc = if c.rc == 2 { 0 } else { i32::from(c.rc) };
    let shard = format!("0/{}", c.array);
    let mut want_calls = Vec::new();
    for (r, script) in scripts.iter().enumerate() {
        let body = std::fs::read_to_string(script).unwrap();
        let n = s.cmd("bash").arg("-n").arg(script).output().unwrap();
        prop_assert!(
            n.status.success(),
            "bash -n {}:\n{}",
            script.display(),
            body
        );
        let lines: Vec<&str> = body.lines().collect();
        for want in &sbatch_lines(c) {
            prop_assert!(lines.contains(&want.as_str()), "no `{}` in\n{}", want, body);
        }
        let o = s
            .cmd("bash")
            .arg(script)
            .env("SLURM_ARRAY_TASK_ID", "0")
            .env("FAKE_RC", c.rc.to_string())
            .output()
            .unwrap();
        prop_assert_eq!(o.status.code(), Some(expected_rc), "{:?}", o);
        let round = r.to_string();
        let tail: Vec<&str> = if r < rounds {
            vec!["--round", &round, "--shard", &shard]
        } else {
            vec!["--merge-shards", &c.array]
        };
        let mut argv: Vec<String> = [&xtask, "tune", "--config", &config, "--name", &c.name]
            .iter()
            .chain(&tail)
            .map(|w| w.to_string())
            .collect();
        argv.extend(["--jobs", &c.cpus, "--out", &out].map(String::from));
        want_calls.push(argv);
    }
    prop_assert_eq!(s.calls("xtask.log"), want_calls);
    prop_assert_eq!(s.calls("srun.log"), Vec::<Vec<String>>::new());
    let sbatch = text(&s.path.join("sbatch"));
    let want_sbatch: Vec<Vec<String>> = if c.submit {
        scripts
            .iter()
            .enumerate()
            .map(|(r, p)| {
                let mut v = vec![sbatch.clone(), "--parsable".to_string()];
                if r > 0 {
                    v.push("--dependency=afterok:4242".into());
                }
                v.push(text(p));
                v
            })
            .collect()
    } else {
        Vec::new()
    };
    prop_assert_eq!(s.calls("sbatch.log"), want_sbatch);
    let mut want_files = files_before(s);
    for f in &scripts {
        want_files.insert(f.strip_prefix(&s.root).unwrap().to_path_buf());
    }
    want_files.insert(PathBuf::from("logs/xtask.log"));
    if c.submit {
        want_files.insert(PathBuf::from("logs/sbatch.log"));
    }
    prop_assert_eq!(files(&s.root), want_files);
    Ok(())
}

/// The files a sandbox starts with.
fn files_before(s: &Sandbox) -> BTreeSet<PathBuf> {
    [
        &s.config,
        &s.xtask,
        &s.path.join("sbatch"),
        &s.path.join("srun"),
    ]
    .iter()
    .map(|p| p.strip_prefix(&s.root).unwrap().to_path_buf())
    .collect()
}

#[test]
fn job_scripts_run_nothing_but_the_tool_whatever_the_options() {
    const CASES: u32 = 96;
    let n = std::cell::Cell::new(0);
    let accepted = std::cell::Cell::new(0);
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases: CASES,
        failure_persistence: None,
        ..ProptestConfig::default()
    });
    runner
        .run(&case(), |c| {
            n.set(n.get() + 1);
            if run_case(n.get(), &c)? {
                accepted.set(accepted.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    // Each option is hostile in 1 case of 13 (file names more often, mostly accepted): about a
    // third of the cases pass every check. Both outcomes must be exercised.
    let ok = accepted.get();
    assert!(
        (8..=CASES - 8).contains(&ok),
        "{ok} of {CASES} cases accepted"
    );
}
