//! `slurm --tune NAME`: the rounds of a `[tune.NAME]` as a chain of job arrays. Round `R`'s
//! script `NAME.tune-round-R.sbatch` (tasks `0…N−1`) runs `tune --name NAME --round R --shard
//! K/N`: each task replays the earlier rounds from their shard files (read, never written) and
//! evaluates its share of round `R` into `tune_NAME.round-R.shard-K-of-N.jsonl`. Round `R + 1`
//! is submitted with `--dependency=afterok` on round `R`, and `NAME.tune-merge.sbatch` (`tune
//! --name NAME --merge-shards N`) after the last round: it replays every round from the files
//! and writes the outputs of a one-machine run.
//!
//! How many rounds a search takes depends on its results; the chain has
//! [`phs_pipeline::tune::max_rounds`] arrays (an upper bound), and a task of a round past the
//! end of the search exits at once. Resuming: resubmit a round's failed tasks (`sbatch
//! --array=3,5 NAME.tune-round-R.sbatch`), then the later rounds and the merge; finished
//! evaluations are taken from the shard files.

use std::path::Path;
use std::process::ExitCode;

use phs_pipeline::loaded::named;
use phs_pipeline::tune::max_rounds;

use super::RC_TAIL;
use super::{check_common, header, sbatch, sh_quote, values, write_script, Common, SlurmArgs};
use crate::common::load;
use crate::error::{slurm, CliError};

/// What goes into the scripts of a tune: checked values and absolute UTF-8 paths.
struct TuneJob {
    name: String,
    rounds: usize,
    tasks: usize,
    cpus: usize,
    common: Common,
}

pub(crate) fn cmd_slurm_tune(a: &SlurmArgs, tune: &str) -> Result<ExitCode, CliError> {
    let job = check_tune(a, tune)?;
    let dir = Path::new(&job.common.out).join("slurm");
    let mut scripts = Vec::new();
    for r in 0..job.rounds {
        let p = dir.join(format!("{}.tune-round-{r}.sbatch", job.name));
        write_script(&p, &round_script(&job, r))?;
        scripts.push(p);
    }
    let merge = dir.join(format!("{}.tune-merge.sbatch", job.name));
    write_script(&merge, &merge_script(&job))?;
    println!(
        "tune `{}`: {} round(s) of {} task(s) and a merge: wrote {} … {} and {}",
        job.name,
        job.rounds,
        job.tasks,
        scripts[0].display(),
        scripts[job.rounds - 1].display(),
        merge.display()
    );
    if a.submit {
        submit(&scripts, &merge)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Submits the rounds in a chain (each after the previous one succeeded), then the merge.
fn submit(scripts: &[std::path::PathBuf], merge: &Path) -> Result<(), CliError> {
    let mut prev: Option<String> = None;
    for (r, p) in scripts.iter().enumerate() {
        let dep: Vec<String> = prev
            .iter()
            .map(|id| format!("--dependency=afterok:{id}"))
            .collect();
        let id = sbatch(&dep, p).map_err(|e| {
            slurm(format!(
                "{e} (rounds 0…{} are submitted; submit the rest by hand)",
                r.saturating_sub(1)
            ))
        })?;
        println!("submitted round {r}: array job {id}");
        println!("round_{r}_job_id={id}");
        prev = Some(id);
    }
    let last = prev.unwrap_or_default();
    let mid = sbatch(&[format!("--dependency=afterok:{last}")], merge)?;
    println!("submitted merge job {mid} (runs after {last} succeeds)");
    println!("merge_job_id={mid}");
    Ok(())
}

/// Validates the arguments, then checks the tune against the config, before anything is
/// written.
fn check_tune(a: &SlurmArgs, tune: &str) -> Result<TuneJob, CliError> {
    let name = values::tune_name(tune)?;
    let common = check_common(a)?;
    let setup = load(&a.config)?;
    let tc = named(
        &setup.loaded,
        &setup.loaded.config.tune,
        &name,
        "tune",
        "tune",
    )?;
    let spec = phs_pipeline::tune::TuneSpec::resolve(&setup, &name, tc)?;
    Ok(TuneJob {
        rounds: max_rounds(spec.params.len()),
        tasks: a.array,
        cpus: a.cpus_per_task,
        name,
        common,
    })
}

fn round_script(job: &TuneJob, round: usize) -> String {
    let c = &job.common;
    let log = format!("{}/slurm/{}-round-{round}-%A_%a.out", c.out, job.name);
    let mut s = header(
        &c.resources,
        &format!("phs-tune-{}-{round}", job.name),
        job.cpus,
        &log,
    );
    s.push_str(&format!("#SBATCH --array=0-{}\n", job.tasks - 1));
    s.push_str(&format!(
        "# Round {round} of tune `{}`: shard K = SLURM_ARRAY_TASK_ID of N = {} of the round's new points.\n\
         # Resubmitting some tasks (sbatch --array=3,5 THIS_FILE) resumes their shards.\n",
        job.name, job.tasks
    ));
    s.push_str("set -u\nexport OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1\n");
    s.push_str(&format!(
        "{} tune --config {} --name {} --round {round} --shard \"${{SLURM_ARRAY_TASK_ID}}/{}\" --jobs \"${{SLURM_CPUS_PER_TASK:-{}}}\" --out {}\n",
        sh_quote(&c.xtask),
        sh_quote(&c.config),
        sh_quote(&job.name),
        job.tasks,
        job.cpus,
        sh_quote(&c.out)
    ));
    s.push_str(RC_TAIL);
    s
}

fn merge_script(job: &TuneJob) -> String {
    let c = &job.common;
    let log = format!("{}/slurm/{}-tune-merge-%j.out", c.out, job.name);
    let mut s = header(
        &c.resources,
        &format!("phs-tune-{}-merge", job.name),
        job.cpus,
        &log,
    );
    s.push_str("set -u\nexport OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1\n");
    s.push_str(&format!(
        "{} tune --config {} --name {} --merge-shards {} --jobs \"${{SLURM_CPUS_PER_TASK:-{}}}\" --out {}\n",
        sh_quote(&c.xtask),
        sh_quote(&c.config),
        sh_quote(&job.name),
        job.tasks,
        job.cpus,
        sh_quote(&c.out)
    ));
    s.push_str(RC_TAIL);
    s
}
