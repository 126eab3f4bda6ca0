//! A sweep on a real one-node Slurm cluster that the test starts by itself: `munged`,
//! `slurmctld -D` and `slurmd -D` on 127.0.0.1 with a `slurm.conf` written into a temporary
//! directory (proctrack/linuxproc, task/none, no cgroups, no systemd). `cargo xtask slurm
//! --submit` submits the 8-point coarse-beam sweep as 4 array tasks plus the merge job; the
//! merged outputs must equal those of the same sweep run locally, byte for byte.
//!
//! Ignored by default (it needs Slurm and munge, and root): `.ci/run` installs Debian's
//! `slurm-wlm` and `munge` and runs it with `cargo test -p xtask --test slurm -- --ignored`.
//! Without Slurm it fails, saying what is missing; a plain `cargo test` reports it as ignored.

mod common;

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{assert_same_outputs, coarse_beam, run, text, tmpdir, xtask};

const PROGRAMS: [&str; 6] = [
    "munged",
    "slurmctld",
    "slurmd",
    "sbatch",
    "sinfo",
    "scontrol",
];

/// The daemons of the test cluster, stopped by their PIDs when dropped (also when the test
/// fails).
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<(&'static str, Child)>,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for (name, child) in self.daemons.iter_mut().rev() {
            let pid = child.id().to_string();
            let _ = Command::new("kill").args(["-TERM", &pid]).status();
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(10) {
                if let Ok(Some(_)) = child.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            if let Ok(None) = child.try_wait() {
                eprintln!("{name} (pid {pid}) ignored SIGTERM: killing it");
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

impl Cluster {
    /// A command of the cluster's Slurm (`SLURM_CONF` set).
    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn spawn(&mut self, name: &'static str, cmd: &mut Command) {
        let log = std::fs::File::create(self.dir.join(format!("{name}.console"))).unwrap();
        let child = cmd
            .env("SLURM_CONF", &self.conf)
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        self.daemons.push((name, child));
    }

    /// Starts munged, slurmctld and slurmd in `dir` and waits until the node is idle.
    fn start(dir: &Path) -> Cluster {
        let dir = dir.to_path_buf();
        std::fs::create_dir_all(&dir).unwrap();
        chmod(&dir, 0o700);
        let key = dir.join("munge.key");
        let mut bytes = vec![0u8; 1024];
        use std::io::Read;
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut bytes))
            .expect("random key");
        std::fs::write(&key, &bytes).unwrap();
        chmod(&key, 0o400);
        let socket = dir.join("munge.sock");
        let conf = dir.join("slurm.conf");
        std::fs::write(&conf, slurm_conf(&dir, &socket)).unwrap();
        for sub in ["state", "spool"] {
            std::fs::create_dir_all(dir.join(sub)).unwrap();
        }
        let mut c = Cluster {
            dir: dir.clone(),
            conf: conf.clone(),
            daemons: Vec::new(),
        };
        let p = |f: &str| format!("{}", dir.join(f).display());
        c.spawn(
            "munged",
            Command::new("munged").args([
                "-F".to_string(),
                "-f".to_string(),
                format!("--socket={}", socket.display()),
                format!("--key-file={}", key.display()),
                format!("--log-file={}", p("munged.log")),
                format!("--pid-file={}", p("munged.pid")),
                format!("--seed-file={}", p("munged.seed")),
            ]),
        );
        wait_for("the munge socket", Duration::from_secs(20), || {
            socket.exists()
        });
        let conf_s = conf.display().to_string();
        c.spawn(
            "slurmctld",
            Command::new("slurmctld").args(["-D", "-f", &conf_s]),
        );
        c.spawn(
            "slurmd",
            Command::new("slurmd").args(["-D", "-f", &conf_s, "-N", "localhost"]),
        );
        let ok = wait_until(Duration::from_secs(60), || {
            let o = c.cmd("sinfo").args(["-h", "-o", "%T"]).output();
            o.is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
        });
        assert!(ok, "the node did not become idle within 60 s\n{}", c.logs());
        c
    }

    /// The daemons' logs, for failure messages.
    fn logs(&self) -> String {
        let mut s = String::new();
        for f in [
            "munged.console",
            "munged.log",
            "slurmctld.console",
            "slurmctld.log",
            "slurmd.console",
            "slurmd.log",
        ] {
            let t = std::fs::read_to_string(self.dir.join(f)).unwrap_or_default();
            let tail: Vec<&str> = t.lines().rev().take(15).collect();
            s.push_str(&format!("--- {f} (last lines)\n"));
            for l in tail.into_iter().rev() {
                s.push_str(l);
                s.push('\n');
            }
        }
        s
    }

    /// `JobState` of every line of `scontrol show job -o ID` (an array: one per task).
    fn states(&self, id: &str) -> Vec<(String, String)> {
        let o = self
            .cmd("scontrol")
            .args(["show", "job", "-o", id])
            .output();
        let Ok(o) = o else { return Vec::new() };
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| (field(l, "JobState"), field(l, "Reason")))
            .collect()
    }
}

fn field(line: &str, key: &str) -> String {
    line.split_whitespace()
        .find_map(|kv| kv.strip_prefix(&format!("{key}=")))
        .unwrap_or_default()
        .to_string()
}

fn chmod(p: &Path, mode: u32) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
}

fn wait_until(limit: Duration, mut ok: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(250));
    }
    false
}

fn wait_for(what: &str, limit: Duration, ok: impl FnMut() -> bool) {
    assert!(wait_until(limit, ok), "{what}: not ready within {limit:?}");
}

/// A free TCP port on 127.0.0.1.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn slurm_conf(dir: &Path, socket: &Path) -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "localhost".into());
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (ctl, slurmd) = loop {
        let (a, b) = (free_port(), free_port());
        if a != b {
            break (a, b);
        }
    };
    let d = dir.display();
    format!(
        "ClusterName=phstest\n\
         SlurmctldHost=localhost(127.0.0.1)\n\
         SlurmctldPort={ctl}\n\
         SlurmdPort={slurmd}\n\
         SlurmUser=root\n\
         SlurmdUser=root\n\
         AuthType=auth/munge\n\
         AuthInfo=socket={sock}\n\
         CredType=cred/munge\n\
         StateSaveLocation={d}/state\n\
         SlurmdSpoolDir={d}/spool\n\
         SlurmctldPidFile={d}/slurmctld.pid\n\
         SlurmdPidFile={d}/slurmd.pid\n\
         SlurmctldLogFile={d}/slurmctld.log\n\
         SlurmdLogFile={d}/slurmd.log\n\
         ProctrackType=proctrack/linuxproc\n\
         TaskPlugin=task/none\n\
         JobAcctGatherType=jobacct_gather/none\n\
         AccountingStorageType=accounting_storage/none\n\
         SchedulerType=sched/builtin\n\
         SelectType=select/cons_tres\n\
         SelectTypeParameters=CR_CPU\n\
         MpiDefault=none\n\
         ReturnToService=2\n\
         MailProg=/bin/true\n\
         NodeName=localhost NodeHostname={host} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory=4000\n\
         PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP\n",
        sock = socket.display()
    )
}

/// The value of `key=` on a line of `out`.
fn printed(out: &str, key: &str) -> String {
    out.lines()
        .find_map(|l| l.strip_prefix(&format!("{key}=")))
        .unwrap_or_else(|| panic!("no `{key}=` in\n{out}"))
        .trim()
        .to_string()
}

/// Whether a job state is final.
fn finished(state: &str) -> bool {
    !matches!(
        state,
        "PENDING" | "RUNNING" | "CONFIGURING" | "COMPLETING" | "SUSPENDED" | "REQUEUED" | ""
    )
}

#[test]
#[ignore = "needs Slurm (slurm-wlm) and munge, as root: .ci/run runs it with -- --ignored"]
fn sweep_on_a_slurm_job_array_matches_a_local_run() {
    require_slurm();
    let dir = tmpdir("slurm");
    let cfg = coarse_beam(&dir);
    let cluster = Cluster::start(&dir.join("cluster"));

    let out = dir.join("cluster-run");
    let o = run(cluster
        .cmd(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "slurm", "--name", "grid", "--array", "4", "--mem", "500M", "--time", "00:20:00",
        ])
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .arg("--submit"));
    assert!(o.status.success(), "{}\n{}", text(&o), cluster.logs());
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let array = printed(&stdout, "array_job_id");
    let merge = printed(&stdout, "merge_job_id");

    let merge_state = wait_finished(&cluster, &merge, &out);
    assert_eq!(
        merge_state,
        "COMPLETED",
        "array {:?}\n{}",
        cluster.states(&array),
        job_logs(&out)
    );
    for k in 0..4 {
        let f = out.join(format!("sweep_grid.shard-{k}-of-4.jsonl"));
        let n = std::fs::read_to_string(&f).map_or(0, |t| t.lines().count());
        assert_eq!(n, 2, "{} should hold 2 points", f.display());
    }
    drop(cluster);

    let local = dir.join("local");
    let o = run(xtask()
        .args(["sweep", "--name", "grid", "--jobs", "2", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&local)
        .env_remove("SLURM_ARRAY_TASK_ID"));
    assert!(o.status.success(), "{}", text(&o));
    assert_same_outputs(&local, &out, "timoshenko");
    std::fs::remove_dir_all(&dir).ok();
}

/// Fails, saying what to install, when a Slurm program is missing.
fn require_slurm() {
    let missing: Vec<&str> = PROGRAMS
        .iter()
        .copied()
        .filter(|p| {
            !Command::new("sh")
                .args(["-c", &format!("command -v {p}")])
                .stdout(Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        })
        .collect();
    assert!(
        missing.is_empty(),
        "Slurm is not installed (missing: {}); install Debian's slurm-wlm and munge \
         (apt-get install -y slurm-wlm munge) to run this test",
        missing.join(", ")
    );
}

/// Waits until job `id` has finished (failing on a dependency that can never be satisfied)
/// and returns its state.
fn wait_finished(cluster: &Cluster, id: &str, out: &Path) -> String {
    let limit = Duration::from_secs(900);
    let t0 = Instant::now();
    loop {
        let st = cluster.states(id);
        if let Some((s, reason)) = st.first() {
            if finished(s) {
                return s.clone();
            }
            assert!(
                reason != "DependencyNeverSatisfied",
                "an earlier job failed\n{}",
                job_logs(out)
            );
        }
        assert!(
            t0.elapsed() < limit,
            "job {id} did not finish within {limit:?}: {st:?}\n{}",
            cluster.logs()
        );
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// A tune's evaluations CSV without the `seconds` column (wall time of each evaluation).
fn without_seconds(csv: &str) -> Vec<String> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let k = header
        .iter()
        .position(|h| *h == "seconds")
        .expect("a seconds column");
    std::iter::once(header.join(","))
        .chain(lines.map(|l| {
            // The reason (last column) may hold commas; `seconds` comes before it.
            let mut f: Vec<&str> = l.splitn(header.len(), ',').collect();
            f.remove(k);
            f.join(",")
        }))
        .collect()
}

#[test]
#[ignore = "needs Slurm (slurm-wlm) and munge, as root: .ci/run runs it with -- --ignored"]
fn tune_on_chained_slurm_job_arrays_matches_a_local_run() {
    require_slurm();
    let dir = tmpdir("slurm-tune");
    let cfg = coarse_beam(&dir);
    let mut text_cfg = std::fs::read_to_string(&cfg).unwrap();
    text_cfg.push_str(
        "\n[tune.t]\nscenario = \"obsf_lmi\"\n\
         params = [{ path = \"feedback.lmi.Delta1.identity\", range = [1e-4, 1e-2] }]\n\
         budget = 17\n",
    );
    std::fs::write(&cfg, text_cfg).unwrap();
    let cluster = Cluster::start(&dir.join("cluster"));
    let out = dir.join("cluster-run");
    let o = run(cluster
        .cmd(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "slurm", "--tune", "t", "--array", "3", "--mem", "500M", "--time", "00:20:00",
        ])
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .arg("--submit"));
    assert!(o.status.success(), "{}\n{}", text(&o), cluster.logs());
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    let merge = printed(&stdout, "merge_job_id");
    // One array per round, each after the previous one.
    assert!(
        stdout.contains("round_0_job_id=") && stdout.contains("round_1_job_id="),
        "{stdout}"
    );
    let state = wait_finished(&cluster, &merge, &out);
    assert_eq!(state, "COMPLETED", "{}", job_logs(&out));
    // Round 0 (the 9-point grid) in 3 shard files of 3 evaluations each.
    for k in 0..3 {
        let f = out.join(format!("tune_t.round-0.shard-{k}-of-3.jsonl"));
        let n = std::fs::read_to_string(&f).map_or(0, |t| t.lines().count());
        assert_eq!(n, 3, "{} should hold 3 evaluations", f.display());
    }
    drop(cluster);

    let local = dir.join("local");
    let o = run(xtask()
        .args(["tune", "--name", "t", "--jobs", "2", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&local));
    assert!(o.status.success(), "{}", text(&o));
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(
        without_seconds(&read(&local, "tune_t.csv")),
        without_seconds(&read(&out, "tune_t.csv"))
    );
    // The design files agree but for the solver's wall times.
    let design = |d: &Path| -> Vec<String> {
        read(d, "tune_t_design.json")
            .lines()
            .filter(|l| !l.trim_start().starts_with("\"seconds\":"))
            .map(String::from)
            .collect()
    };
    assert_eq!(design(&local), design(&out));
    // The summaries agree but for the paths and the merge's note that it took every
    // evaluation from the files.
    let md = |d: &Path| {
        read(d, "tune_t.md")
            .replace(&d.display().to_string(), "DIR")
            .lines()
            .filter(|l| !l.is_empty() && !l.contains("resumed from the JSON-lines file"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(md(&local), md(&out));
    std::fs::remove_dir_all(&dir).ok();
}

/// The Slurm logs of the jobs (`OUT/slurm/*.out`).
fn job_logs(out: &Path) -> String {
    let mut s = String::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.join("slurm"))
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.sort();
    for f in files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "out"))
    {
        s.push_str(&format!(
            "--- {}\n{}\n",
            f.display(),
            std::fs::read_to_string(f).unwrap_or_default()
        ));
    }
    s
}
