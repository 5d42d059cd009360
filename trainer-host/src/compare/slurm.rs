//! The Slurm executor: the unfinished runs of the matrix become one `sbatch --array` job (one
//! task per run), the unfinished transfer runs a second array with `--dependency=afterok` on the
//! first; `compare` then polls `squeue` and feeds each task that leaves the queue to
//! [`Progress::record`], as the local executor does.
//!
//! A task is one `trainer-host compare-task --plan FILE --index N` call: [`run_task`] reads the
//! plan (the comparison's arguments and the array's runs) and brings run N to finished with the
//! same [`run_one`] as the local executor, so a run's files, its resume from a checkpoint and the
//! report are the same whichever executor ran it. A task's outcome is read from its run directory
//! (`compare.json` written = finished), never from Slurm's accounting, which a cluster may not
//! have.
//!
//! Files, in `--out/slurm/`: `matrix.sbatch` / `transfer.sbatch` (the batch scripts),
//! `matrix.plan.json` / `transfer.plan.json` (the tasks' plans), `logs/NAME-JOB_INDEX.log` (each
//! task's output), `jobs.json` (the jobs submitted and not yet seen to end) and `submitted.csv`
//! (every job ever submitted for this `--out`, one row per array, never rewritten). Resuming: a call
//! that finds jobs of an earlier call still queued or running (that call was killed) waits for
//! them first, then submits only what is still unfinished. Ctrl-C or SIGTERM cancels the jobs
//! this call is waiting for (`scancel`).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::args::{CompareArgs, CompareError, file_err};
use super::job::{Progress, RunStart, run_one};
use super::runs::{RunResult, RunSpec, finished_result};
use crate::checkpoint::write_atomically;
use crate::csvio;

/// Directory in `--out` with the batch scripts, the tasks' plans, their logs and `jobs.json`.
pub const SLURM_DIR: &str = "slurm";
/// File in [`SLURM_DIR`] with the jobs submitted and not yet seen to end.
pub const JOBS_FILE: &str = "jobs.json";
/// File in [`SLURM_DIR`] with every job submitted for this `--out` ([`SubmittedJob`] rows, header
/// `id,name,tasks`), appended as each array is submitted: what scripts read job ids from.
pub const SUBMITTED_FILE: &str = "submitted.csv";
/// `squeue` failures in a row before `compare` gives up on the cluster.
const SQUEUE_TRIES: u32 = 5;

/// What a task reads: the comparison's arguments and the runs of its array, in task order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskPlan {
    /// The comparison's arguments.
    pub args: CompareArgs,
    /// The array's runs: task N runs `runs[N]`.
    pub runs: Vec<RunSpec>,
}

/// A submitted job array, as `jobs.json` and `submitted.csv` record it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SubmittedJob {
    /// Slurm's job id.
    pub id: String,
    /// `matrix` or `transfer`.
    pub name: String,
    /// Tasks in the array.
    pub tasks: usize,
}

/// One array of this call: its name, runs and files.
struct Array {
    name: &'static str,
    runs: Vec<RunSpec>,
    script: PathBuf,
    plan: PathBuf,
    log_dir: PathBuf,
}

impl Array {
    fn log(&self, job: &str, index: usize) -> PathBuf {
        self.log_dir
            .join(format!("{}-{job}_{index}.log", self.name))
    }
}

/// The batch script of an array of `tasks` tasks: each task runs `bin compare-task` on `plan`,
/// in `chdir` (where `compare` was called, so `--out` means the same), its output in `log_dir`.
pub fn batch_script(
    name: &str,
    tasks: usize,
    plan: &Path,
    log_dir: &Path,
    chdir: &Path,
    bin: &Path,
    partition: Option<&str>,
) -> String {
    let mut s = format!(
        "#!/bin/bash\n\
         # trainer-host compare: the {name} runs, one array task each (written by compare; \
         resubmitting it by hand is safe: a finished run is skipped)\n\
         #SBATCH --job-name=turtlenav-{name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --chdir={chdir}\n\
         #SBATCH --output={log}\n",
        last = tasks.saturating_sub(1),
        chdir = chdir.display(),
        log = log_dir.join(format!("{name}-%A_%a.log")).display(),
    );
    if let Some(p) = partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    s.push_str(&format!(
        "set -euo pipefail\n\
         exec {bin} compare-task --plan {plan} --index \"$SLURM_ARRAY_TASK_ID\"\n",
        bin = shell_quote(&bin.display().to_string()),
        plan = shell_quote(&plan.display().to_string()),
    ));
    s
}

/// `word` as one shell word.
fn shell_quote(word: &str) -> String {
    if !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c))
    {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

/// `sbatch`'s arguments for `script`, after `dependency` (a job id) if any.
fn sbatch_args(args: &CompareArgs, dependency: Option<&str>, script: &Path) -> Vec<String> {
    let mut out = vec!["--parsable".to_string()];
    out.extend(
        args.slurm
            .slurm_args
            .iter()
            .flat_map(|s| s.split_whitespace().map(str::to_string)),
    );
    if let Some(job) = dependency {
        // A failed matrix task can never satisfy afterok: let Slurm cancel the transfer array
        // rather than leave it pending forever.
        out.push(format!("--dependency=afterok:{job}"));
        out.push("--kill-on-invalid-dep=yes".into());
    }
    out.push(script.display().to_string());
    out
}

/// Runs a Slurm command; its stdout, or one line saying what failed.
fn slurm_command(program: &str, args: &[String]) -> Result<String, CompareError> {
    let output = Command::new(program).args(args).output().map_err(|e| {
        CompareError::Slurm(format!(
            "cannot run `{program}`: {e} (is Slurm's client installed and on PATH? Debian: \
             slurm-client)"
        ))
    })?;
    if output.status.success() {
        return Ok(String::from_utf8_lossy(&output.stdout).into_owned());
    }
    let stderr = String::from_utf8_lossy(&output.stderr);
    Err(CompareError::Slurm(format!(
        "`{program} {}` failed ({}): {}",
        args.join(" "),
        output.status,
        crate::config::one_line(stderr.trim())
    )))
}

/// Submits `array`; its job id.
fn submit(
    args: &CompareArgs,
    array: &Array,
    dependency: Option<&str>,
) -> Result<String, CompareError> {
    let out = slurm_command("sbatch", &sbatch_args(args, dependency, &array.script)).map_err(
        |e| match e {
            CompareError::Slurm(why) => CompareError::Slurm(format!(
                "submitting the {} array ({} runs, {}): {why}",
                array.name,
                array.runs.len(),
                array.script.display()
            )),
            other => other,
        },
    )?;
    // `--parsable` prints `ID` or `ID;CLUSTER`.
    let id = out.trim().split(';').next().unwrap_or_default().to_string();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(CompareError::Slurm(format!(
            "sbatch printed no job id for the {} array: {:?}",
            array.name,
            out.trim()
        )));
    }
    Ok(id)
}

/// The tasks of job `id` that `squeue` still lists (running, pending or recently ended), by
/// array index, with their state. Empty when Slurm no longer knows the job.
fn query(id: &str) -> Result<HashMap<usize, String>, CompareError> {
    let args: Vec<String> = ["-h", "-r", "--states=all", "-j", id, "-o", "%i|%T"]
        .map(String::from)
        .to_vec();
    match slurm_command("squeue", &args) {
        Ok(out) => Ok(parse_squeue(id, &out)),
        // A job purged from the controller (MinJobAge after it ended) is no longer valid.
        Err(CompareError::Slurm(why)) if why.contains("Invalid job id") => Ok(HashMap::new()),
        Err(e) => Err(e),
    }
}

/// `squeue -o '%i|%T'` lines of job `id` (`ID_INDEX|STATE`, or `ID_[A-B,C]|STATE` for tasks not
/// yet split off) by index.
pub fn parse_squeue(id: &str, out: &str) -> HashMap<usize, String> {
    let mut tasks = HashMap::new();
    for line in out.lines() {
        let Some((task, state)) = line.trim().split_once('|') else {
            continue;
        };
        let Some(index) = task
            .strip_prefix(id)
            .and_then(|rest| rest.strip_prefix('_'))
        else {
            continue;
        };
        let index = index.trim_start_matches('[');
        let index = index.split('%').next().unwrap_or_default();
        let index = index.trim_end_matches(']');
        for part in index.split(',') {
            let (a, b) = part.split_once('-').unwrap_or((part, part));
            if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                for i in a..=b {
                    tasks.insert(i, state.trim().to_string());
                }
            }
        }
    }
    tasks
}

/// Whether a task in `state` may still run (everything else has ended).
pub fn is_live(state: &str) -> bool {
    matches!(
        state,
        "PENDING"
            | "CONFIGURING"
            | "RUNNING"
            | "COMPLETING"
            | "SUSPENDED"
            | "REQUEUED"
            | "REQUEUE_HOLD"
            | "REQUEUE_FED"
            | "RESIZING"
            | "SIGNALING"
            | "STAGE_OUT"
            | "STOPPED"
            | "RESV_DEL_HOLD"
            | "POWER_UP_NODE"
    )
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// From now on Ctrl-C and SIGTERM set a flag that the waiting loops see, instead of killing the
/// process with its jobs left on the cluster.
fn catch_interrupts() {
    static INSTALLED: OnceLock<()> = OnceLock::new();
    INSTALLED.get_or_init(|| {
        if let Err(e) = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst)) {
            eprintln!("[compare] warning: Ctrl-C will not cancel the Slurm jobs: {e}");
        }
    });
}

/// Sleeps `seconds`; true if interrupted meanwhile.
fn sleep_interruptibly(seconds: f64) -> bool {
    let until = Instant::now() + Duration::from_secs_f64(seconds.max(0.05));
    while Instant::now() < until {
        if INTERRUPTED.load(Ordering::SeqCst) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Cancels `jobs`; the error to return.
fn cancel(jobs: &[String]) -> CompareError {
    if let Err(e) = slurm_command("scancel", jobs) {
        eprintln!("[compare] {e}");
    }
    CompareError::Interrupted {
        jobs: jobs.join(","),
    }
}

fn slurm_dir(args: &CompareArgs) -> Result<PathBuf, CompareError> {
    std::path::absolute(args.out.join(SLURM_DIR)).map_err(|e| file_err(&args.out, e))
}

fn read_jobs(path: &Path) -> Vec<SubmittedJob> {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

fn write_jobs(path: &Path, jobs: &[SubmittedJob]) -> Result<(), CompareError> {
    let json = serde_json::to_string_pretty(jobs).expect("jobs serialise");
    write_atomically(path, json.as_bytes()).map_err(|e| file_err(path, e))
}

/// Appends `job` to `submitted.csv` at `path`, with the header first when the file is new.
fn record_submitted(path: &Path, job: &SubmittedJob) -> Result<(), CompareError> {
    use std::io::Write as _;
    let mut bytes = if path.exists() {
        Vec::new()
    } else {
        csvio::header::<SubmittedJob>()
    };
    bytes.extend(csvio::rows([job]));
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .and_then(|mut f| f.write_all(&bytes))
        .map_err(|e| file_err(path, e))
}

/// `squeue` of `id`, retried: one failure (a controller restarting) is not the end.
fn query_patiently(id: &str, poll_s: f64) -> Result<HashMap<usize, String>, CompareError> {
    let mut tries = 0;
    loop {
        match query(id) {
            Ok(tasks) => return Ok(tasks),
            Err(e) if tries + 1 < SQUEUE_TRIES => {
                tries += 1;
                eprintln!("[compare] {e} (try {tries} of {SQUEUE_TRIES})");
                if sleep_interruptibly(poll_s) {
                    return Ok(HashMap::new());
                }
            }
            Err(e) => return Err(e),
        }
    }
}

/// Waits for the tasks of jobs an earlier, killed call left queued or running.
fn wait_for_earlier_jobs(args: &CompareArgs, jobs_file: &Path) -> Result<(), CompareError> {
    let earlier = read_jobs(jobs_file);
    let mut said = None;
    loop {
        let mut live = 0;
        let mut live_jobs = Vec::new();
        for job in &earlier {
            let n = query_patiently(&job.id, args.slurm.poll_s)?
                .values()
                .filter(|s| is_live(s))
                .count();
            if n > 0 {
                live += n;
                live_jobs.push(job.id.clone());
            }
        }
        if live == 0 {
            return Ok(());
        }
        if said != Some(live) {
            println!(
                "[compare] waiting for {live} task(s) of Slurm job(s) {} submitted by an earlier \
                 call",
                live_jobs.join(",")
            );
            said = Some(live);
        }
        if sleep_interruptibly(args.slurm.poll_s) {
            return Err(cancel(&live_jobs));
        }
    }
}

/// The arrays of this call (the unfinished runs), with their files' paths.
fn arrays(
    args: &CompareArgs,
    matrix: &[RunSpec],
    transfer: &[RunSpec],
) -> Result<Vec<Array>, CompareError> {
    let dir = slurm_dir(args)?;
    let unfinished = |specs: &[RunSpec]| -> Vec<RunSpec> {
        specs
            .iter()
            .filter(|s| finished_result(&s.dir, args.base.episodes).is_none())
            .cloned()
            .collect()
    };
    Ok([
        ("matrix", unfinished(matrix)),
        ("transfer", unfinished(transfer)),
    ]
    .into_iter()
    .filter(|(_, runs)| !runs.is_empty())
    .map(|(name, runs)| Array {
        name,
        runs,
        script: dir.join(format!("{name}.sbatch")),
        plan: dir.join(format!("{name}.plan.json")),
        log_dir: dir.join("logs"),
    })
    .collect())
}

fn script_of(args: &CompareArgs, array: &Array) -> Result<String, CompareError> {
    let chdir = std::env::current_dir().map_err(|e| file_err(Path::new("."), e))?;
    let bin = match &args.slurm.slurm_bin {
        Some(b) => b.clone(),
        None => std::env::current_exe().map_err(|e| file_err(Path::new("trainer-host"), e))?,
    };
    Ok(batch_script(
        array.name,
        array.runs.len(),
        &array.plan,
        &array.log_dir,
        &chdir,
        &bin,
        args.slurm.partition.as_deref(),
    ))
}

/// `--dry-run`: the batch scripts and `sbatch` calls this call would make.
pub fn dry_run(
    args: &CompareArgs,
    matrix: &[RunSpec],
    transfer: &[RunSpec],
) -> Result<(), CompareError> {
    let arrays = arrays(args, matrix, transfer)?;
    if arrays.is_empty() {
        println!("[compare] dry run: every run is finished; nothing to submit");
    }
    let mut previous = None;
    for array in &arrays {
        println!(
            "[compare] dry run: the {} array, {} task(s): {}",
            array.name,
            array.runs.len(),
            array
                .runs
                .iter()
                .enumerate()
                .map(|(i, r)| format!("{i}={}", r.label()))
                .collect::<Vec<_>>()
                .join(" ")
        );
        println!(
            "--- {} ---\n{}---",
            array.script.display(),
            script_of(args, array)?
        );
        let sbatch = sbatch_args(args, previous, &array.script);
        println!("sbatch {}\n", sbatch.join(" "));
        previous = Some("<the matrix job's id>");
    }
    Ok(())
}

/// Brings the unfinished runs of `matrix` and then `transfer` to finished on Slurm, reporting
/// each task's outcome to `progress`. Errors: a Slurm command that failed or refused, or an
/// interrupt (the jobs cancelled); a task that fails is a failure in `progress`, not an error.
pub fn run(
    args: &CompareArgs,
    matrix: &[RunSpec],
    transfer: &[RunSpec],
    progress: &mut Progress,
) -> Result<(), CompareError> {
    catch_interrupts();
    let dir = slurm_dir(args)?;
    let jobs_file = dir.join(JOBS_FILE);
    wait_for_earlier_jobs(args, &jobs_file)?;
    // Runs finished before (or by the earlier jobs just waited for) are skipped.
    for spec in matrix.iter().chain(transfer) {
        if let Some(result) = finished_result(&spec.dir, args.base.episodes) {
            progress.record(spec, Ok((result, RunStart::Skipped)), 0.0);
        }
    }
    let arrays = arrays(args, matrix, transfer)?;
    if arrays.is_empty() {
        let _ = std::fs::remove_file(&jobs_file);
        return Ok(());
    }
    std::fs::create_dir_all(&arrays[0].log_dir).map_err(|e| file_err(&arrays[0].log_dir, e))?;
    let mut submitted: Vec<SubmittedJob> = Vec::new();
    for array in &arrays {
        let plan = TaskPlan {
            args: args.clone(),
            runs: array.runs.clone(),
        };
        let json = serde_json::to_string_pretty(&plan).expect("a plan serialises");
        write_atomically(&array.plan, json.as_bytes()).map_err(|e| file_err(&array.plan, e))?;
        let script = script_of(args, array)?;
        write_atomically(&array.script, script.as_bytes())
            .map_err(|e| file_err(&array.script, e))?;
        let dependency = submitted.last().map(|j| j.id.clone());
        let id = match submit(args, array, dependency.as_deref()) {
            Ok(id) => id,
            Err(e) => {
                // Nothing half-submitted is left behind.
                let ids: Vec<String> = submitted.iter().map(|j| j.id.clone()).collect();
                if !ids.is_empty() {
                    let _ = slurm_command("scancel", &ids);
                }
                return Err(e);
            }
        };
        println!(
            "[compare] submitted the {} array as Slurm job {id}: {} task(s){}; logs in {}",
            array.name,
            array.runs.len(),
            dependency.map_or(String::new(), |d| format!(", after job {d} (afterok)")),
            array.log_dir.display()
        );
        submitted.push(SubmittedJob {
            id,
            name: array.name.to_string(),
            tasks: array.runs.len(),
        });
        write_jobs(&jobs_file, &submitted)?;
        record_submitted(
            &dir.join(SUBMITTED_FILE),
            submitted.last().expect("just pushed"),
        )?;
    }
    wait_for(args, &arrays, &submitted, progress)?;
    let _ = std::fs::remove_file(&jobs_file);
    Ok(())
}

/// Polls the submitted arrays until every task has ended, reporting each to `progress`.
fn wait_for(
    args: &CompareArgs,
    arrays: &[Array],
    jobs: &[SubmittedJob],
    progress: &mut Progress,
) -> Result<(), CompareError> {
    let mut reported: Vec<Vec<bool>> = arrays.iter().map(|a| vec![false; a.runs.len()]).collect();
    let mut last_line = String::new();
    let mut most_running = 1;
    loop {
        let (mut pending, mut running) = (0, 0);
        for ((array, job), done) in arrays.iter().zip(jobs).zip(&mut reported) {
            if done.iter().all(|&d| d) {
                continue;
            }
            let tasks = query_patiently(&job.id, args.slurm.poll_s)?;
            for (index, spec) in array.runs.iter().enumerate() {
                if done[index] {
                    continue;
                }
                match tasks.get(&index).map(String::as_str) {
                    Some("PENDING") => pending += 1,
                    Some(state) if is_live(state) => running += 1,
                    state => {
                        done[index] = true;
                        let state = state.unwrap_or("(gone from the queue)");
                        let (outcome, wall) =
                            task_outcome(args, array, &job.id, index, spec, state);
                        progress.record(spec, outcome, wall);
                    }
                }
            }
        }
        if reported.iter().flatten().all(|&d| d) {
            return Ok(());
        }
        most_running = most_running.max(running);
        progress.jobs = most_running;
        let line = format!(
            "[compare] Slurm job(s) {}: {pending} task(s) pending, {running} running",
            jobs.iter()
                .map(|j| j.id.as_str())
                .collect::<Vec<_>>()
                .join(",")
        );
        if line != last_line {
            println!("{line}");
            last_line = line;
        }
        if sleep_interruptibly(args.slurm.poll_s) {
            return Err(cancel(
                &jobs.iter().map(|j| j.id.clone()).collect::<Vec<_>>(),
            ));
        }
    }
}

/// What a task that left the queue in `state` did: its run's result if it finished it.
fn task_outcome(
    args: &CompareArgs,
    array: &Array,
    job: &str,
    index: usize,
    spec: &RunSpec,
    state: &str,
) -> (Result<(RunResult, RunStart), CompareError>, f64) {
    let task = format!("{job}_{index}");
    match finished_result(&spec.dir, args.base.episodes) {
        Some(result) => {
            let wall = result.train_wall_s + result.export_eval_wall_s;
            (Ok((result, RunStart::OnSlurm(task))), wall)
        }
        None => {
            let log = array.log(job, index);
            let detail = match std::fs::read_to_string(&log) {
                Ok(text) => text
                    .lines()
                    .rev()
                    .find(|l| !l.trim().is_empty())
                    .map_or(String::new(), |l| {
                        format!(": {}", crate::config::one_line(l))
                    }),
                Err(_) => " (none: the task never started)".into(),
            };
            let error = CompareError::Task {
                task,
                state: state.to_string(),
                log: log.display().to_string(),
                detail,
            };
            (Err(error), 0.0)
        }
    }
}

/// `trainer-host compare-task`: brings run `index` of the plan at `plan` to finished (`index`
/// default: `$SLURM_ARRAY_TASK_ID`); the line to print.
pub fn run_task(plan: &Path, index: Option<usize>) -> Result<String, CompareError> {
    let index = match index {
        Some(i) => i,
        None => std::env::var("SLURM_ARRAY_TASK_ID")
            .ok()
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| {
                CompareError::Args("compare-task needs --index or SLURM_ARRAY_TASK_ID".into())
            })?,
    };
    let text = std::fs::read_to_string(plan).map_err(|e| file_err(plan, e))?;
    let plan_data: TaskPlan = serde_json::from_str(&text).map_err(|e| file_err(plan, e))?;
    let spec = plan_data.runs.get(index).ok_or_else(|| {
        CompareError::Args(format!(
            "{}: no task {index} (the plan has {} runs)",
            plan.display(),
            plan_data.runs.len()
        ))
    })?;
    let started = Instant::now();
    let (result, start) = run_one(&plan_data.args, spec)?;
    let how = match start {
        RunStart::Skipped => "finished before, skipped".to_string(),
        RunStart::Resumed(e) => format!("resumed at episode {e}, finished"),
        _ => "trained, exported and evaluated".to_string(),
    };
    Ok(format!(
        "[compare-task] {}: {how} in {:.1} s, greedy success int8 {:.0}% f32 {:.0}%",
        spec.label(),
        started.elapsed().as_secs_f64(),
        100.0 * result.eval_int8.success_rate,
        100.0 * result.eval_f32.success_rate
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squeue_lines_by_index_split_ranges_and_skip_other_jobs() {
        let out = "12_0|COMPLETED\n12_3|RUNNING\n12_[4-6,9%2]|PENDING\n13_0|RUNNING\nbad\n";
        let tasks = parse_squeue("12", out);
        assert_eq!(tasks.len(), 6);
        assert_eq!(tasks[&0], "COMPLETED");
        assert_eq!(tasks[&3], "RUNNING");
        for i in [4, 5, 6, 9] {
            assert_eq!(tasks[&i], "PENDING");
        }
        assert!(parse_squeue("1", out).is_empty(), "job 1 is not job 12");
    }

    #[test]
    fn live_and_ended_states() {
        for s in ["PENDING", "RUNNING", "COMPLETING", "REQUEUED"] {
            assert!(is_live(s), "{s}");
        }
        for s in [
            "COMPLETED",
            "FAILED",
            "CANCELLED",
            "TIMEOUT",
            "OUT_OF_MEMORY",
            "NODE_FAIL",
        ] {
            assert!(!is_live(s), "{s}");
        }
    }

    #[test]
    fn batch_script_runs_compare_task_per_array_index() {
        let s = batch_script(
            "matrix",
            4,
            Path::new("/shared/cmp/slurm/matrix.plan.json"),
            Path::new("/shared/cmp/slurm/logs"),
            Path::new("/home/me/my runs"),
            Path::new("/opt/turtlenav/trainer-host"),
            Some("gpu"),
        );
        assert!(s.starts_with("#!/bin/bash\n"), "{s}");
        for line in [
            "#SBATCH --array=0-3",
            "#SBATCH --cpus-per-task=1",
            "#SBATCH --chdir=/home/me/my runs",
            "#SBATCH --output=/shared/cmp/slurm/logs/matrix-%A_%a.log",
            "#SBATCH --partition=gpu",
            "exec /opt/turtlenav/trainer-host compare-task --plan \
             /shared/cmp/slurm/matrix.plan.json --index \"$SLURM_ARRAY_TASK_ID\"",
        ] {
            assert!(s.lines().any(|l| l == line), "no line {line:?} in\n{s}");
        }
        assert_eq!(shell_quote("it's here"), r"'it'\''s here'");
    }

    #[test]
    fn sbatch_arguments_carry_options_and_the_dependency() {
        let args = CompareArgs {
            slurm: super::super::args::SlurmArgs {
                slurm_args: Some(" --time=1:00:00  --mem=2G ".into()),
                ..CompareArgs::default().slurm
            },
            ..CompareArgs::default()
        };
        assert_eq!(
            sbatch_args(&args, Some("41"), Path::new("t.sbatch")),
            [
                "--parsable",
                "--time=1:00:00",
                "--mem=2G",
                "--dependency=afterok:41",
                "--kill-on-invalid-dep=yes",
                "t.sbatch"
            ]
        );
    }

    #[test]
    fn a_missing_command_is_one_clear_line() {
        let e = slurm_command("sbatch-that-is-not-installed", &[]).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("compare --executor slurm: cannot run `sbatch-that-is-not-installed`")
                && msg.contains("slurm-client")
                && !msg.contains('\n'),
            "{msg}"
        );
    }

    #[test]
    fn a_plan_round_trips_and_a_bad_index_is_refused() {
        let args = CompareArgs::default();
        let (matrix, _) = super::super::runs::plan(&args);
        let plan = TaskPlan {
            args: args.clone(),
            runs: matrix[..2].to_vec(),
        };
        let dir = std::env::temp_dir().join(format!("slurm-plan-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("matrix.plan.json");
        std::fs::write(&path, serde_json::to_string(&plan).unwrap()).unwrap();
        let back: TaskPlan =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(back, plan);
        let e = run_task(&path, Some(2)).unwrap_err().to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.contains("no task 2 (the plan has 2 runs)"), "{e}");
    }
}
