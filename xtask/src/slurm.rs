//! `slurm`: a sweep as a Slurm job array. Writes two sbatch scripts into `OUT/slurm/`:
//! `NAME.array.sbatch` (tasks `0…N−1`, task `K` runs `sweep --shard K/N`) and
//! `NAME.merge.sbatch` (`sweep merge OUT`), and with `--submit` submits the array, then the merge
//! job with `--dependency=afterok:ARRAY_ID`, and prints both job ids.
//!
//! The shard count `N` is written into the array script rather than read from
//! `SLURM_ARRAY_TASK_COUNT`, so that resubmitting a few tasks (`sbatch --array=3,5 …`) runs the
//! same shards as the first submission.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use clap::Args;
use phs_pipeline::grid::SweepSpace;
use phs_pipeline::io::write_atomic;

use crate::error::{slurm, CliError};
use crate::load;

/// `cargo xtask slurm`.
#[derive(Args)]
pub(crate) struct SlurmArgs {
    /// Config file (TOML).
    #[arg(long)]
    config: PathBuf,
    /// The `[sweep.NAME]` to run.
    #[arg(long)]
    name: String,
    /// Number of array tasks (shards).
    #[arg(long)]
    array: usize,
    /// CPUs per task (the sweep's --jobs inside each task).
    #[arg(long, default_value_t = 1)]
    cpus_per_task: usize,
    /// Memory per task (sbatch --mem).
    #[arg(long, default_value = "1G")]
    mem: String,
    /// Time limit per task (sbatch --time).
    #[arg(long, default_value = "02:00:00")]
    time: String,
    /// Partition (sbatch --partition; default: the cluster's default).
    #[arg(long)]
    partition: Option<String>,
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

/// What goes into the scripts, with absolute paths.
struct Job {
    name: String,
    slug: String,
    points: usize,
    config: PathBuf,
    out: PathBuf,
    xtask: PathBuf,
}

pub(crate) fn cmd_slurm(a: &SlurmArgs) -> Result<ExitCode, CliError> {
    let job = check(a)?;
    let dir = job.out.join("slurm");
    let array = dir.join(format!("{}.array.sbatch", job.name));
    let merge = dir.join(format!("{}.merge.sbatch", job.name));
    write_script(&array, &array_script(a, &job, &dir))?;
    write_script(&merge, &merge_script(a, &job, &dir))?;
    println!(
        "{} points in {} task(s) ({}–{} per task): wrote {} and {}",
        job.points,
        a.array,
        job.points / a.array,
        job.points.div_ceil(a.array),
        array.display(),
        merge.display()
    );
    if a.submit {
        let id = sbatch(&[], &array)?;
        println!("submitted array job {id} ({} tasks)", a.array);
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

/// Validates the arguments against the config before anything is written.
fn check(a: &SlurmArgs) -> Result<Job, CliError> {
    let setup = load(&a.config)?;
    let space = SweepSpace::of_config(&setup.loaded, &a.name)?;
    if a.array == 0 {
        return Err(slurm("--array must be at least 1"));
    }
    if a.array > space.len() {
        return Err(slurm(format!(
            "--array {} exceeds the {} point(s) of sweep `{}`: some tasks would have nothing to do",
            a.array,
            space.len(),
            a.name
        )));
    }
    if a.cpus_per_task == 0 {
        return Err(slurm("--cpus-per-task must be at least 1"));
    }
    let xtask = match &a.xtask {
        Some(p) => p.clone(),
        None => {
            std::env::current_exe().map_err(|e| slurm(format!("cannot locate this binary: {e}")))?
        }
    };
    let config = absolute(&a.config)?;
    let out = absolute(&a.out)?;
    let xtask = absolute(&xtask)?;
    if !xtask.is_file() {
        return Err(slurm(format!("--xtask {}: no such file", xtask.display())));
    }
    Ok(Job {
        name: a.name.clone(),
        slug: space.slug(&a.name),
        points: space.len(),
        config,
        out,
        xtask,
    })
}

fn absolute(p: &Path) -> Result<PathBuf, CliError> {
    std::path::absolute(p).map_err(|e| slurm(format!("{}: {e}", p.display())))
}

/// The `#SBATCH` lines shared by both scripts.
fn header(a: &SlurmArgs, job_name: &str, cpus: usize, log: &Path) -> String {
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!("#SBATCH --job-name={job_name}\n"));
    s.push_str(&format!("#SBATCH --cpus-per-task={cpus}\n"));
    s.push_str(&format!("#SBATCH --mem={}\n", a.mem));
    s.push_str(&format!("#SBATCH --time={}\n", a.time));
    if let Some(p) = &a.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    s.push_str(&format!("#SBATCH --output={}\n", log.display()));
    s
}

fn array_script(a: &SlurmArgs, job: &Job, dir: &Path) -> String {
    let mut s = header(
        a,
        &format!("phs-{}", job.name),
        a.cpus_per_task,
        &dir.join(format!("{}-%A_%a.out", job.name)),
    );
    s.push_str(&format!("#SBATCH --array=0-{}\n", a.array - 1));
    s.push_str(&format!(
        "# {} points of sweep `{}`, shard K = SLURM_ARRAY_TASK_ID of N = {} (points i with i mod N = K).\n\
         # Resubmitting some tasks (sbatch --array=3,5 THIS_FILE) resumes their shards.\n",
        job.points, job.name, a.array
    ));
    s.push_str("set -u\nexport OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1\n");
    s.push_str(&format!(
        "{} sweep --config {} --name {} --shard \"${{SLURM_ARRAY_TASK_ID}}/{}\" --jobs \"${{SLURM_CPUS_PER_TASK:-{}}}\" --out {}\n",
        sh_quote(&job.xtask),
        sh_quote(&job.config),
        sh_quote(Path::new(&job.name)),
        a.array,
        a.cpus_per_task,
        sh_quote(&job.out)
    ));
    s.push_str(RC_TAIL);
    s
}

fn merge_script(a: &SlurmArgs, job: &Job, dir: &Path) -> String {
    let mut s = header(
        a,
        &format!("phs-{}-merge", job.name),
        1,
        &dir.join(format!("{}-merge-%j.out", job.name)),
    );
    s.push_str("set -u\n");
    s.push_str(&format!(
        "{} sweep merge {} --sweep {}\n",
        sh_quote(&job.xtask),
        sh_quote(&job.out),
        sh_quote(Path::new(&job.slug))
    ));
    s.push_str(RC_TAIL);
    s
}

/// Exit status 2 means "every point is recorded, some failed": a result, not a crashed task.
const RC_TAIL: &str =
    "rc=$?\n# 2: every point was recorded and some of them failed (a result, not a crash)\n\
                       if [ \"$rc\" -eq 2 ]; then rc=0; fi\nexit \"$rc\"\n";

/// Single-quoted for sh (`'` written as `'\''`).
fn sh_quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotes_for_sh() {
        assert_eq!(sh_quote(Path::new("/a b/c")), "'/a b/c'");
        assert_eq!(sh_quote(Path::new("it's")), r"'it'\''s'");
    }
}
