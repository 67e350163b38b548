//! A run's folder and its files (docs/design.md §O): `config.toml`, `metrics.csv`, `eval.csv`,
//! `checkpoint.safetensors`, `summary.json`, each written to a temporary name and renamed, so a
//! reader never sees half a file.

use crate::eval::EvalResult;
use crate::snapshot::{Reader, SnapshotError, Writer};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The file a run saves its networks in (`eval`, `render` and resume read it).
pub const CHECKPOINT_FILE: &str = "checkpoint.safetensors";

/// The files a completed run leaves (`--force` removes them and the resume state first).
pub const RUN_FILES: [&str; 5] = [
    "config.toml",
    "metrics.csv",
    "eval.csv",
    CHECKPOINT_FILE,
    "summary.json",
];

/// A run that started but failed (exit code 1), as opposed to bad input (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct RunFailure(pub String);

/// A run stopped by SIGINT / SIGTERM after writing its outputs (exit code 128 + signal).
#[derive(Debug, thiserror::Error)]
#[error(
    "interrupted by {} at env step {env_steps}; checkpoint, CSVs and summary.json are in {dir}{}",
    super::interrupt::signal_name(*signal),
    continue_with.as_ref().map_or(String::new(), |c| format!("; continue with: {c}"))
)]
pub struct Interrupted {
    pub signal: i32,
    pub env_steps: u64,
    pub dir: String,
    /// The command that continues the work (None: the run cannot be resumed).
    pub continue_with: Option<String>,
}

/// Errors before anything is written (bad input: exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error(
        "run folder `{0}` already exists; pass --force to overwrite it or --name to pick another"
    )]
    Exists(String),
    #[error(
        "--name `{0}` is not a folder name: a run's name is one path component (no `/`, not \
         empty, `.` or `..`, no control characters); --out picks the folder it goes in"
    )]
    BadName(String),
    #[error("cannot create run folder `{path}`: {cause}")]
    Create { path: String, cause: std::io::Error },
    #[error(
        "run folder `{0}` is in use by another vec-train process (training or resuming it); \
         let it finish or stop it first, or use another --name / --out"
    )]
    InUse(String),
}

/// The file a process holds locked while it writes a run folder.
pub const LOCK_FILE: &str = ".vec-train.lock";

/// Lock the run folder `dir` (which exists) for this process: two processes writing one run's
/// files would each leave the other's half (the first then failing on a file the second
/// removed). The lock lasts as long as the returned file is open, and the kernel drops it when
/// the process ends however it ends, so a killed run leaves no stale lock.
pub fn lock_run_dir(dir: &Path) -> Result<std::fs::File, RunDirError> {
    let p = dir.display().to_string();
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(dir.join(LOCK_FILE))
        .map_err(|cause| RunDirError::Create {
            path: p.clone(),
            cause,
        })?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(RunDirError::InUse(p)),
        // A file system without locks (some network mounts answer ENOLCK): the run goes on
        // unguarded rather than not at all.
        Err(std::fs::TryLockError::Error(_)) => Ok(file),
    }
}

/// The `summary.json` of the run folder `dir`, if it has one that reads.
pub fn read_summary(dir: &Path) -> Option<Summary> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// `summary.json`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    pub status: String,
    /// `dqn` or `ddpg`.
    #[serde(default = "default_algorithm")]
    pub algorithm: String,
    pub env: String,
    pub strategy: String,
    pub seed: u64,
    pub num_envs: usize,
    pub env_steps: u64,
    pub gradient_updates: u64,
    pub episodes: u64,
    pub wall_seconds: f64,
    pub evaluations: usize,
    pub eval_cadence: String,
    pub final_eval_mean: Option<f64>,
    pub final_eval_std: Option<f64>,
    pub best_eval_mean: Option<f64>,
    /// Mean of the last `converged_evals` evaluations (docs/method.md §4).
    pub converged_eval_mean: Option<f64>,
    pub solved_threshold: f64,
    pub first_solved_env_steps: Option<u64>,
    pub first_solved_wall_seconds: Option<f64>,
    pub backend: String,
    pub adapter: String,
    pub run_dir: String,
}

fn default_algorithm() -> String {
    "dqn".into()
}

/// Write `contents` to `path` via a temp file and a rename (never a half-written file).
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, contents)?;
    std::fs::rename(&tmp, path)
}

/// Create (or with `force`, empty) the run folder, locked for this process (`lock_run_dir`)
/// before anything in it is removed.
pub fn prepare_run_dir(dir: &Path, force: bool) -> Result<std::fs::File, RunDirError> {
    let p = dir.display().to_string();
    if dir.exists() {
        if !force {
            return Err(RunDirError::Exists(p));
        }
        let lock = lock_run_dir(dir)?;
        for f in RUN_FILES.iter().chain(&[super::resume::STATE_FILE]) {
            let _ = std::fs::remove_file(dir.join(f));
        }
        return Ok(lock);
    }
    std::fs::create_dir_all(dir).map_err(|cause| RunDirError::Create { path: p, cause })?;
    lock_run_dir(dir)
}

/// One row of `metrics.csv`.
pub(crate) struct MetricRow {
    pub env_steps: u64,
    pub episodes: u64,
    pub wall: f64,
    pub steps_per_s: f64,
    pub updates: u64,
    pub train_return: f64,
    pub eval_return: f64,
    pub mean_eps: f32,
    pub mean_dr: f32,
    pub loss: f64,
}

/// `metrics.csv`'s columns, in the order [`Record::metric`] writes them.
const METRICS_HEADER: &str = "env_steps,episodes,wall_seconds,steps_per_second,\
                              gradient_updates,train_return,eval_return,mean_epsilon,\
                              mean_delta_r,loss";

/// The run's in-memory record, flushed to disk at every evaluation and at the end.
pub(crate) struct Record {
    pub dir: PathBuf,
    metrics: String,
    evals: String,
    /// (env steps, wall seconds, result) of every evaluation so far.
    pub results: Vec<(u64, f64, EvalResult)>,
}

impl Record {
    pub(crate) fn new(dir: PathBuf) -> Self {
        Self {
            dir,
            metrics: format!("{METRICS_HEADER}\n"),
            evals: "eval,env_steps,wall_seconds,gradient_updates,mean,std,min,max,mean_length,episodes\n"
                .into(),
            results: Vec::new(),
        }
    }

    pub(crate) fn metric(&mut self, m: &MetricRow) {
        let _ = writeln!(
            self.metrics,
            "{},{},{:.3},{:.0},{},{},{},{:.5},{:.5},{}",
            m.env_steps,
            m.episodes,
            m.wall,
            m.steps_per_s,
            m.updates,
            fmt_opt(m.train_return),
            fmt_opt(m.eval_return),
            m.mean_eps,
            m.mean_dr,
            fmt_opt(m.loss)
        );
    }

    /// The final evaluation, made after the last row of `metrics.csv` at the same env step:
    /// that row's `eval_return` becomes its mean (it held the evaluation before).
    pub(crate) fn set_last_eval_return(&mut self, mean: f64) {
        let columns: Vec<&str> = METRICS_HEADER.split(',').collect();
        let Some(at) = columns.iter().position(|c| *c == "eval_return") else {
            return;
        };
        let body = self.metrics.trim_end_matches('\n');
        // The header alone has no row to amend.
        let Some(start) = body.rfind('\n').map(|i| i + 1) else {
            return;
        };
        let mut cells: Vec<String> = body[start..].split(',').map(str::to_string).collect();
        if cells.len() != columns.len() {
            return;
        }
        cells[at] = fmt_opt(mean);
        self.metrics.truncate(start);
        self.metrics.push_str(&cells.join(","));
        self.metrics.push('\n');
    }

    pub(crate) fn eval(&mut self, steps: u64, wall: f64, updates: u64, e: EvalResult) {
        // min and max are single episodes' f32 returns: written as the f32 they are.
        let _ = writeln!(
            self.evals,
            "{},{steps},{wall:.3},{updates},{:.3},{:.3},{},{},{:.2},{}",
            self.results.len(),
            e.mean,
            e.std,
            e.min as f32,
            e.max as f32,
            e.mean_length,
            e.episodes
        );
        self.results.push((steps, wall, e));
    }

    pub(crate) fn flush(&self) -> std::io::Result<()> {
        write_atomic(&self.dir.join("metrics.csv"), self.metrics.as_bytes())?;
        write_atomic(&self.dir.join("eval.csv"), self.evals.as_bytes())
    }

    /// The CSV text and the evaluations so far (`--resume`).
    pub(crate) fn save_state(&self, w: &mut Writer) {
        w.section("record");
        w.put(&self.metrics);
        w.put(&self.evals);
        w.put(&self.results);
    }

    pub(crate) fn load_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        r.section("record")?;
        self.metrics = r.get()?;
        self.evals = r.get()?;
        self.results = r.get()?;
        Ok(())
    }

    /// Mean of the last `n` evaluations' means (the converged score), if any.
    pub(crate) fn converged(&self, n: usize) -> Option<f64> {
        let n = n.min(self.results.len());
        (n > 0).then(|| {
            self.results[self.results.len() - n..]
                .iter()
                .map(|(_, _, e)| e.mean)
                .sum::<f64>()
                / n as f64
        })
    }
}

fn fmt_opt(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        String::new()
    }
}
