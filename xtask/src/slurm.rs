//! `slurm`: a sweep as a Slurm job array. Writes two sbatch scripts into `OUT/slurm/`:
//! `NAME.array.sbatch` (tasks `0…N−1`, task `K` runs `sweep --shard K/N`) and
//! `NAME.merge.sbatch` (`sweep merge OUT`), and with `--submit` submits the array, then the merge
//! job with `--dependency=afterok:ARRAY_ID`, and prints both job ids.
//!
//! With `--tune NAME` instead of `--name`, the rounds of a `[tune.NAME]` (see [`tune`]).
//!
//! The shard count `N` is written into the array script rather than read from
//! `SLURM_ARRAY_TASK_COUNT`, so that resubmitting a few tasks (`sbatch --array=3,5 …`) runs the
//! same shards as the first submission.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use clap::Args;
use phs_pipeline::grid::SweepSpace;
use phs_pipeline::io::write_atomic;

use crate::common::load;
use crate::error::{slurm, CliError};

mod tune;

use crate::script_values::{self as values, sh_quote, BadValue};

/// `cargo xtask slurm`.
#[derive(Args)]
pub(crate) struct SlurmArgs {
    /// Config file (TOML).
    #[arg(long)]
    config: PathBuf,
    /// The `[sweep.NAME]` to run.
    #[arg(long, required_unless_present = "tune", conflicts_with = "tune")]
    name: Option<String>,
    /// The `[tune.NAME]` to run instead: one job array per round, chained with afterok, and a
    /// merge job.
    #[arg(long)]
    tune: Option<String>,
    /// Number of array tasks (shards).
    #[arg(long)]
    array: usize,
    /// CPUs per task (the sweep's --jobs inside each task).
    #[arg(long, default_value_t = 1)]
    cpus_per_task: usize,
    /// Memory per task (sbatch --mem: a whole number of megabytes, or with a unit K, M, G, T).
    #[arg(long, default_value = "1G")]
    mem: String,
    /// Time limit per task (sbatch --time: minutes, minutes:seconds, hours:minutes:seconds,
    /// days-hours, days-hours:minutes or days-hours:minutes:seconds).
    #[arg(long, default_value = "02:00:00")]
    time: String,
    /// Partition(s), comma-separated (sbatch --partition; default: the cluster's default).
    #[arg(long)]
    partition: Option<String>,
    /// Account charged for the jobs (sbatch --account; default: the user's default).
    #[arg(long)]
    account: Option<String>,
    /// Quality of service (sbatch --qos; default: the account's default).
    #[arg(long)]
    qos: Option<String>,
    /// Node features the tasks need (sbatch --constraint, e.g. `avx2`), to keep a sweep on one
    /// node type.
    #[arg(long)]
    constraint: Option<String>,
    /// Output directory of the shards and of the merged results.
    #[arg(long, default_value = "results/sweep")]
    out: PathBuf,
    /// The xtask binary the jobs run (default: this one); it must be reachable from the nodes.
    #[arg(long)]
    xtask: Option<PathBuf>,
    /// Submit with sbatch and print the job ids.
    #[arg(long)]
    submit: bool,
}

/// The `#SBATCH` values of both scripts, each checked against the syntax sbatch accepts.
struct Resources {
    mem: String,
    time: String,
    partition: Option<String>,
    account: Option<String>,
    qos: Option<String>,
    constraint: Option<String>,
}

/// What goes into the scripts: checked values and absolute UTF-8 paths.
struct Job {
    name: String,
    slug: String,
    points: usize,
    tasks: usize,
    cpus: usize,
    config: String,
    out: String,
    xtask: String,
    resources: Resources,
}

pub(crate) fn cmd_slurm(a: &SlurmArgs) -> Result<ExitCode, CliError> {
    if let Some(t) = &a.tune {
        return tune::cmd_slurm_tune(a, t);
    }
    let job = check(a)?;
    let dir = Path::new(&job.out).join("slurm");
    let array = dir.join(format!("{}.array.sbatch", job.name));
    let merge = dir.join(format!("{}.merge.sbatch", job.name));
    write_script(&array, &array_script(&job))?;
    write_script(&merge, &merge_script(&job))?;
    println!(
        "{} points in {} task(s) ({}–{} per task): wrote {} and {}",
        job.points,
        job.tasks,
        job.points / job.tasks,
        job.points.div_ceil(job.tasks),
        array.display(),
        merge.display()
    );
    if a.submit {
        let id = sbatch(&[], &array)?;
        println!("submitted array job {id} ({} tasks)", job.tasks);
        let mid = sbatch(&[format!("--dependency=afterok:{id}")], &merge).map_err(|e| {
            slurm(format!(
                "{e} (the array job {id} is submitted; merge by hand later)"
            ))
        })?;
        println!("submitted merge job {mid} (runs after {id} succeeds)");
        println!("array_job_id={id}");
        println!("merge_job_id={mid}");
    }
    Ok(ExitCode::SUCCESS)
}

/// The `#SBATCH` values, checked (no file is read).
fn resources(a: &SlurmArgs) -> Result<Resources, BadValue> {
    Ok(Resources {
        mem: values::mem(&a.mem)?,
        time: values::time(&a.time)?,
        partition: a.partition.as_deref().map(values::partition).transpose()?,
        account: a.account.as_deref().map(values::account).transpose()?,
        qos: a.qos.as_deref().map(values::qos).transpose()?,
        constraint: a
            .constraint
            .as_deref()
            .map(values::constraint)
            .transpose()?,
    })
}

/// Validates the arguments, then checks them against the config, before anything is written.
/// The values both kinds of jobs share: resources, the config, out and xtask paths (absolute,
/// checked), and the task counts.
struct Common {
    resources: Resources,
    config: String,
    out: String,
    xtask: String,
}

fn check_common(a: &SlurmArgs) -> Result<Common, CliError> {
    let resources = resources(a)?;
    let xtask = match &a.xtask {
        Some(p) => p.clone(),
        None => {
            std::env::current_exe().map_err(|e| slurm(format!("cannot locate this binary: {e}")))?
        }
    };
    let config = values::command_path("--config", &absolute("--config", &a.config)?)?;
    let out = values::log_dir("--out", &absolute("--out", &a.out)?)?;
    let xtask = values::command_path("--xtask", &absolute("--xtask", &xtask)?)?;
    if a.array == 0 {
        return Err(slurm("--array must be at least 1"));
    }
    if a.cpus_per_task == 0 {
        return Err(slurm("--cpus-per-task must be at least 1"));
    }
    if !Path::new(&xtask).is_file() {
        return Err(slurm(format!("--xtask {xtask}: no such file")));
    }
    Ok(Common {
        resources,
        config,
        out,
        xtask,
    })
}

fn check(a: &SlurmArgs) -> Result<Job, CliError> {
    let name = values::sweep_name(a.name.as_deref().unwrap_or_default())?;
    let Common {
        resources,
        config,
        out,
        xtask,
    } = check_common(a)?;
    let setup = load(&a.config)?;
    let space = SweepSpace::of_config(&setup.loaded, &name)?;
    if a.array > space.len() {
        return Err(slurm(format!(
            "--array {} exceeds the {} point(s) of sweep `{name}`: some tasks would have nothing \
             to do",
            a.array,
            space.len(),
        )));
    }
    let slug = space.slug(&name);
    // The slug is made of the config's names and paths (ASCII letters, digits, `.` and `_`);
    // checked all the same, since it becomes a word of the merge command.
    values::command_path("--name", Path::new(&slug))?;
    Ok(Job {
        slug,
        points: space.len(),
        tasks: a.array,
        cpus: a.cpus_per_task,
        name,
        config,
        out,
        xtask,
        resources,
    })
}

fn absolute(option: &str, p: &Path) -> Result<PathBuf, CliError> {
    std::path::absolute(p).map_err(|e| slurm(format!("{option} {}: {e}", p.display())))
}

/// The `#SBATCH` lines shared by both scripts.
fn header(r: &Resources, job_name: &str, cpus: usize, log: &str) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!("#SBATCH --job-name={job_name}\n"));
    s.push_str(&format!("#SBATCH --cpus-per-task={cpus}\n"));
    s.push_str(&format!("#SBATCH --mem={}\n", r.mem));
    s.push_str(&format!("#SBATCH --time={}\n", r.time));
    for (key, v) in [
        ("partition", &r.partition),
        ("account", &r.account),
        ("qos", &r.qos),
        ("constraint", &r.constraint),
    ] {
        if let Some(v) = v {
            s.push_str(&format!("#SBATCH --{key}={v}\n"));
        }
    }
    s.push_str(&format!("#SBATCH --output={log}\n"));
    s
}

fn array_script(job: &Job) -> String {
    let log = format!("{}/slurm/{}-%A_%a.out", job.out, job.name);
    let mut s = header(&job.resources, &format!("phs-{}", job.name), job.cpus, &log);
    s.push_str(&format!("#SBATCH --array=0-{}\n", job.tasks - 1));
    s.push_str(&format!(
        "# {} points of sweep `{}`, shard K = SLURM_ARRAY_TASK_ID of N = {} (points i with i mod N = K).\n\
         # Resubmitting some tasks (sbatch --array=3,5 THIS_FILE) resumes their shards.\n",
        job.points, job.name, job.tasks
    ));
    s.push_str("set -u\nexport OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1\n");
    s.push_str(&format!(
        "{} sweep --config {} --name {} --shard \"${{SLURM_ARRAY_TASK_ID}}/{}\" --jobs \"${{SLURM_CPUS_PER_TASK:-{}}}\" --out {}\n",
        sh_quote(&job.xtask),
        sh_quote(&job.config),
        sh_quote(&job.name),
        job.tasks,
        job.cpus,
        sh_quote(&job.out)
    ));
    s.push_str(RC_TAIL);
    s
}

fn merge_script(job: &Job) -> String {
    let log = format!("{}/slurm/{}-merge-%j.out", job.out, job.name);
    let mut s = header(&job.resources, &format!("phs-{}-merge", job.name), 1, &log);
    s.push_str("set -u\n");
    s.push_str(&format!(
        "{} sweep merge {} --sweep {}\n",
        sh_quote(&job.xtask),
        sh_quote(&job.out),
        sh_quote(&job.slug)
    ));
    s.push_str(RC_TAIL);
    s
}

/// Exit status 2 of xtask means "every point is recorded, some failed": a result, not a crashed
/// task (usage errors exit 1).
const RC_TAIL: &str =
    "rc=$?\n# 2: every point was recorded and some of them failed (a result, not a crash)\n\
                       if [ \"$rc\" -eq 2 ]; then rc=0; fi\nexit \"$rc\"\n";

fn write_script(path: &Path, text: &str) -> Result<(), CliError> {
    write_atomic(path, text.as_bytes())?;
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
        .map_err(|e| slurm(format!("cannot make {} executable: {e}", path.display())))
}

/// `sbatch --parsable ARGS SCRIPT`; returns the job id.
fn sbatch(args: &[String], script: &Path) -> Result<String, CliError> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .arg(script)
        .output()
        .map_err(|e| slurm(format!("cannot run sbatch (is Slurm installed?): {e}")))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(slurm(format!(
            "sbatch {} failed ({}): {}",
            script.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    // `--parsable` prints `ID` or `ID;CLUSTER`.
    let id = stdout
        .trim()
        .split(';')
        .next()
        .unwrap_or_default()
        .to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(slurm(format!(
            "sbatch printed no job id: `{}`",
            stdout.trim()
        )));
    }
    Ok(id)
}
