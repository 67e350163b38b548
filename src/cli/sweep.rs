//! `vec-train sweep`: the paper's experiment in one command — every (variant, seed) pair
//! trained one after another into `<out>/<variant>-s<seed>/` (the variant is the config file's
//! stem with `--configs`, the strategy with `--strategies`), then `vec-train report`'s tables
//! over them. A sweep that is interrupted resumes: runs whose `summary.json` says `completed`
//! are kept, not trained again. `--task I` trains plan entry I alone (a Slurm array task);
//! `--emit slurm DIR` writes the sweep as a Slurm job array instead (`cli::slurm`).

use crate::cli::slurm::{self, JobSpec, SlurmArgs};
use crate::cli::train::{resolve, TrainArgs};
use crate::config::{TrainConfig, MAX_SEED};
use crate::report::runs;
use crate::train::resume::STATE_FILE;
use crate::train::{train, Interrupted, Progress, RunOptions};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug, Clone)]
pub struct SweepArgs {
    /// One config per variant (e.g. the three of the paper's Table 1), comma-separated.
    #[arg(long, value_delimiter = ',', conflicts_with = "strategies")]
    pub configs: Vec<PathBuf>,
    /// Or one config (default configs/default.toml) run with each of these strategies.
    #[arg(long, value_delimiter = ',')]
    pub strategies: Vec<String>,
    /// The config used with --strategies.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Number of seeds (runs per variant); the paper used 20.
    #[arg(long, default_value_t = 20)]
    pub seeds: u64,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    pub seed_start: u64,
    /// Override every run's number of instances.
    #[arg(long)]
    pub envs: Option<usize>,
    /// Override every run's env-step budget.
    #[arg(long)]
    pub total_steps: Option<u64>,
    /// auto | wgpu | cpu.
    #[arg(long)]
    pub backend: Option<crate::backend::BackendChoice>,
    /// Folder of the sweep (one sub-folder per run, plus report.md / report.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Train again runs that already completed.
    #[arg(long)]
    pub force: bool,
    /// The strategy compared against the others in the report (one of the sweep's; default
    /// rbe-softmax, whose absence leaves the comparisons out).
    #[arg(long)]
    pub ours: Option<String>,
    /// Train only entry I of the plan (0-based: the variants in the order given, each with its
    /// seeds in turn), and write no report: what one Slurm array task runs.
    #[arg(long, value_name = "I", conflicts_with = "emit")]
    pub task: Option<usize>,
    /// `--emit slurm DIR`: write the sweep as a Slurm job array into DIR (new or empty) instead
    /// of training here — one task per (variant, seed) into --out, then a report job
    /// (docs/design.md §T). Resources from the --slurm-* flags.
    #[arg(long, num_args = 2, value_names = ["ENGINE", "DIR"])]
    pub emit: Vec<String>,
    /// Train S seeds of a variant at once (DQN or DDPG): their learners stacked into one (one
    /// batched matmul per layer for all S), their instances in one backend (the WGSL lander:
    /// one per run), each run's files as if it had run alone (docs/design.md §M). Memory grows
    /// with S (S replay buffers).
    #[arg(long, value_name = "S", conflicts_with_all = ["task", "emit"])]
    pub batch_seeds: Option<usize>,
    #[command(flatten)]
    pub slurm: SlurmArgs,
}

/// The flags that make an array task's `vec-train sweep` plan this same sweep: paths absolute,
/// `--task` / `--emit` / `--force` / the Slurm resources left out.
fn task_flags(args: &SweepArgs, cwd: &Path) -> Vec<String> {
    let abs = |p: &Path| cwd.join(p).to_string_lossy().into_owned();
    let mut f = Vec::new();
    if !args.configs.is_empty() {
        let c: Vec<String> = args.configs.iter().map(|c| abs(c)).collect();
        f.extend(["--configs".to_string(), c.join(",")]);
    } else {
        f.extend(["--strategies".to_string(), args.strategies.join(",")]);
        if let Some(c) = &args.config {
            f.extend(["--config".to_string(), abs(c)]);
        }
    }
    f.extend([
        "--seeds".to_string(),
        args.seeds.to_string(),
        "--seed-start".to_string(),
        args.seed_start.to_string(),
    ]);
    if let Some(n) = args.envs {
        f.extend(["--envs".to_string(), n.to_string()]);
    }
    if let Some(t) = args.total_steps {
        f.extend(["--total-steps".to_string(), t.to_string()]);
    }
    if let Some(b) = args.backend {
        f.extend(["--backend".to_string(), b.as_str().to_string()]);
    }
    f.extend(["--out".to_string(), abs(&args.out)]);
    if let Some(o) = &args.ours {
        f.extend(["--ours".to_string(), o.clone()]);
    }
    f
}

/// Whether `dir` holds a completed run.
fn completed(dir: &Path) -> bool {
    crate::train::run_dir::read_summary(dir).is_some_and(|s| s.status == "completed")
}

/// A run folder of the plan that holds a run (completed or interrupted) of another config than
/// the plan's is refused before anything is trained: a completed run would be kept and pooled
/// into the report as if of this config, an interrupted one trained anew over its results.
fn check_same_config(dir: &Path, cfg: &TrainConfig, path: &str) -> anyhow::Result<()> {
    let Ok(there) = std::fs::read_to_string(dir.join("config.toml")) else {
        return Ok(());
    };
    let here = cfg.to_toml()?;
    if there == here {
        return Ok(());
    }
    let first = crate::config::first_difference(&there, &here)
        .map(|(x, y)| format!(" (`{x}` there, `{y}` in the plan)"))
        .unwrap_or_default();
    anyhow::bail!(
        "{} holds a run of another config than {} with seed {}{first}; rerun with the config it \
         was trained with, or use another --out, or --force to train it anew",
        dir.display(),
        path,
        cfg.seed
    )
}

/// The sweep ends with a report over every run in `out` (`runs::collect`), which takes the
/// completed runs of one env only: refuse, before anything trains, variants of more than one env
/// and an `out` whose runs from outside this plan that report would refuse.
fn check_report_inputs(
    out: &Path,
    plan: &[(TrainConfig, String, String)],
    ours: Option<&str>,
) -> anyhow::Result<()> {
    let mut envs: Vec<&str> = plan.iter().map(|(c, _, _)| c.env_id().as_str()).collect();
    envs.sort_unstable();
    envs.dedup();
    anyhow::ensure!(
        envs.len() == 1,
        "the sweep's variants are of more than one env ({}); a report compares the variants of \
         one env, so sweep each env into its own --out",
        envs.join(", ")
    );
    let mut strategies: Vec<String> = plan
        .iter()
        .map(|(c, _, _)| c.strategy.name().to_string())
        .collect();
    let planned: std::collections::HashSet<PathBuf> =
        plan.iter().map(|(_, _, name)| out.join(name)).collect();
    let existing = if out.is_dir() {
        runs::run_folders(out)?
    } else {
        Vec::new()
    };
    for dir in existing {
        if planned.contains(&dir) {
            continue;
        }
        let own_out = || {
            format!(
                "the sweep's report reads every run in `{}`: give this sweep its own --out",
                out.display()
            )
        };
        let r = runs::read_run(&dir).map_err(|e| anyhow::anyhow!("{e:#}; {}", own_out()))?;
        anyhow::ensure!(
            r.env == envs[0],
            "`{}` holds a run of {}, and this sweep's runs are of {}; {}",
            dir.display(),
            r.env,
            envs[0],
            own_out()
        );
        strategies.push(r.strategy);
    }
    let strategies: Vec<&str> = strategies.iter().map(String::as_str).collect();
    runs::resolve_ours(ours, &strategies)?;
    Ok(())
}

/// The most seeds per variant one sweep plans.
pub const MAX_SEEDS: u64 = 100_000;

pub fn run(args: SweepArgs) -> anyhow::Result<i32> {
    anyhow::ensure!(args.seeds > 0, "--seeds must be at least 1 (got 0)");
    anyhow::ensure!(
        args.config.is_none() || args.configs.is_empty(),
        "--config is the one config --strategies runs; with --configs each variant is its own \
         file, so name `{}` in --configs or leave it out",
        args.config.as_deref().unwrap_or(Path::new("")).display()
    );
    anyhow::ensure!(
        !args.out.exists() || args.out.is_dir(),
        "--out `{}` is a file; the sweep writes its runs and report into a folder",
        args.out.display()
    );
    // The plan holds every (variant, seed) before anything starts: a count no sweep means
    // (a typo of a few digits) would fill the memory instead.
    anyhow::ensure!(
        args.seeds <= MAX_SEEDS,
        "--seeds {} is more than the {MAX_SEEDS} a sweep plans",
        args.seeds
    );
    // Every variant's config is loaded and validated before anything is trained or written.
    let base = |config: Option<PathBuf>, strategy: Option<String>| TrainArgs {
        config,
        envs: args.envs,
        total_steps: args.total_steps,
        strategy,
        backend: args.backend,
        ..TrainArgs::default()
    };
    let variants: Vec<(String, TrainArgs)> = if !args.configs.is_empty() {
        args.configs
            .iter()
            .map(|c| {
                let stem = c
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| c.display().to_string());
                (stem, base(Some(c.clone()), None))
            })
            .collect()
    } else {
        anyhow::ensure!(
            !args.strategies.is_empty(),
            "give --configs A.toml,B.toml,… or --strategies a,b,…"
        );
        args.strategies
            .iter()
            .map(|s| (s.clone(), base(args.config.clone(), Some(s.clone()))))
            .collect()
    };
    let mut stems: Vec<&String> = variants.iter().map(|(n, _)| n).collect();
    stems.sort();
    if let Some(w) = stems.windows(2).find(|w| w[0] == w[1]) {
        let fix = if args.configs.is_empty() {
            "--strategies names it twice; name each strategy once"
        } else {
            "give the configs different file names"
        };
        anyhow::bail!(
            "two variants would share the run folders `{}-s*`; {fix}",
            w[0]
        );
    }
    let mut plan = Vec::new();
    for (variant, v) in &variants {
        let (cfg, path) = resolve(v)?;
        // The last seed, not one past it: seed MAX_SEED is a seed like any other.
        let last = args
            .seed_start
            .checked_add(args.seeds - 1)
            .filter(|&l| l <= MAX_SEED)
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "--seed-start {} with --seeds {} runs past the largest seed, {MAX_SEED} \
                     (2^63 − 1, the largest integer a run's config.toml holds)",
                    args.seed_start,
                    args.seeds,
                )
            })?;
        for seed in args.seed_start..=last {
            let mut cfg = cfg.clone();
            cfg.seed = seed;
            plan.push((cfg, path.clone(), format!("{variant}-s{seed}")));
        }
    }
    check_report_inputs(&args.out, &plan, args.ours.as_deref())?;
    // A folder of this plan holding another config's run: refused here, not by every array
    // task of an emitted job (`--emit` goes without --force).
    if !args.force {
        for (i, (cfg, path, name)) in plan.iter().enumerate() {
            if args.task.is_none_or(|t| t == i) {
                check_same_config(&args.out.join(name), cfg, path)?;
            }
        }
    }
    if !args.emit.is_empty() {
        return emit(&args, &plan);
    }
    if let Some(t) = args.task {
        anyhow::ensure!(
            t < plan.len(),
            "--task {t} is past the plan's last entry {} ({} variant(s) × {} seed(s))",
            plan.len() - 1,
            variants.len(),
            args.seeds
        );
    }
    let batch = args.batch_seeds.unwrap_or(1);
    anyhow::ensure!(batch >= 1, "--batch-seeds must be at least 1 (got 0)");
    // Each group of S runs must fit in memory (`train::check_memory`), before `--out` is made.
    for variant in plan.chunks(args.seeds as usize) {
        let group: Vec<_> = variant
            .iter()
            .take(batch)
            .map(|(cfg, _, name)| (cfg.clone(), args.out.join(name)))
            .collect();
        crate::train::check_memory(&group)?;
    }
    std::fs::create_dir_all(&args.out)
        .map_err(|e| anyhow::anyhow!("cannot create `{}`: {e}", args.out.display()))?;
    let total = plan.len();
    super::train::install_signal_handlers()?;
    let per_variant = args.seeds as usize;
    let mut failed = Failures::default();
    for (v, variant) in plan.chunks(per_variant).enumerate() {
        // Runs of this variant still to train from the start: `--batch-seeds` trains them in
        // groups of S; without it, one by one. Interrupted runs likewise continue in groups
        // (those stopped at one iteration, as a batch stops), or one by one.
        let mut fresh = Vec::new();
        let mut interrupted = Vec::new();
        for (j, (cfg, path, name)) in variant.iter().enumerate() {
            let i = v * per_variant + j;
            if args.task.is_some_and(|t| t != i) {
                continue;
            }
            let dir = args.out.join(name);
            if !args.force && completed(&dir) {
                crate::say!("[{}/{total}] {name}: completed earlier, kept", i + 1);
                continue;
            }
            crate::train::set_learner_threads(cfg.learner_threads);
            // An interrupted run continues where it stopped: `check_same_config` has already
            // refused a folder of another config, so a state beside a config is this plan's.
            let interrupted_here =
                dir.join("config.toml").is_file() && dir.join(STATE_FILE).is_file();
            if !args.force && interrupted_here {
                let saved = crate::train::resumable_config(&dir)?;
                if batch == 1 {
                    resume_one(i, total, name, &dir, &saved)?;
                } else {
                    let at = crate::train::resume::saved_env_steps(&dir)?;
                    interrupted.push((at, i, saved, dir, name));
                }
            } else if batch == 1 {
                let opts = RunOptions {
                    out: args.out.clone(),
                    name: Some(name.clone()),
                    force: true,
                    progress: Progress::Sweep,
                    config_path: path.clone(),
                };
                let s = train(cfg, &opts).map_err(sweep_hint)?;
                print_run(i, total, name, &s);
            } else {
                fresh.push((i, cfg, path, name));
            }
        }
        // Plan order within each iteration (the sort is stable).
        interrupted.sort_by_key(|r| r.0);
        for same in interrupted.chunk_by(|a, b| a.0 == b.0) {
            for group in same.chunks(batch) {
                if let [(_, i, saved, dir, name)] = group {
                    resume_one(*i, total, name, dir, saved)?;
                    continue;
                }
                let names: Vec<&str> = group.iter().map(|r| r.4.as_str()).collect();
                crate::say!(
                    "[{}–{}/{total}] {}: {} resumed batched at env step {}",
                    group[0].1 + 1,
                    group[group.len() - 1].1 + 1,
                    names.join(", "),
                    seeds(group.len()),
                    group[0].0
                );
                let runs = group
                    .iter()
                    .map(|(_, _, cfg, dir, _)| (cfg.clone(), dir.clone()))
                    .collect();
                let results = crate::train::resume_batch(runs, Progress::Sweep)?;
                for ((_, i, _, _, name), r) in group.iter().zip(results) {
                    report_run(*i, total, name, r, &mut failed);
                }
                failed.stop_if_signalled(&args.out)?;
            }
        }
        for group in fresh.chunks(batch) {
            let names: Vec<&str> = group.iter().map(|(_, _, _, n)| n.as_str()).collect();
            crate::say!(
                "[{}–{}/{total}] {}: {} batched",
                group[0].0 + 1,
                group[group.len() - 1].0 + 1,
                names.join(", "),
                seeds(group.len())
            );
            let runs = group
                .iter()
                .map(|(_, cfg, _, name)| ((*cfg).clone(), args.out.join(name)))
                .collect();
            let results = crate::train::train_batch(runs, group[0].2, Progress::Sweep)?;
            for ((i, _, _, name), r) in group.iter().zip(results) {
                report_run(*i, total, name, r, &mut failed);
            }
            failed.stop_if_signalled(&args.out)?;
        }
        if let Some(e) = failed.first.take() {
            return Err(name_every_interrupted_run(e, failed.interrupted, &args.out));
        }
    }
    if args.task.is_some() {
        // One array task: the report job reads every task's run once all have ended.
        return Ok(0);
    }
    let records = runs::collect(std::slice::from_ref(&args.out))?;
    let (report, md) =
        crate::report::document(&records, args.ours.as_deref(), 0.05, Some(&args.out))?;
    let write = |file: &str, bytes: &[u8]| {
        let p = args.out.join(file);
        crate::train::write_atomic(&p, bytes)
            .map_err(|e| anyhow::anyhow!("cannot write `{}`: {e}", p.display()))
    };
    write("report.md", md.as_bytes())?;
    write(
        "report.json",
        serde_json::to_string_pretty(&serde_json::json!({"report": report, "runs": records}))?
            .as_bytes(),
    )?;
    crate::say_raw!("{md}");
    crate::say!(
        "wrote {0}/report.md, {0}/report.json and the figures in {0}/figures/",
        args.out.display()
    );
    Ok(0)
}

/// Continue the interrupted run `name` in `dir` alone.
fn resume_one(
    i: usize,
    total: usize,
    name: &str,
    dir: &Path,
    saved: &TrainConfig,
) -> anyhow::Result<()> {
    crate::say!("[{}/{total}] {name}: resuming", i + 1);
    let s = crate::train::resume(dir, saved, Progress::Sweep).map_err(sweep_hint)?;
    print_run(i, total, name, &s);
    Ok(())
}

/// The line of a run of a batch; a failure is kept in `failed`.
fn report_run(
    i: usize,
    total: usize,
    name: &str,
    r: anyhow::Result<crate::train::Summary>,
    failed: &mut Failures,
) {
    match r {
        Ok(s) => print_run(i, total, name, &s),
        Err(e) => {
            let e = sweep_hint(e);
            if e.downcast_ref::<Interrupted>().is_some() {
                failed.interrupted += 1;
            }
            crate::say!("[{}/{total}] {name}: {e:#}", i + 1);
            failed.first.get_or_insert(e);
        }
    }
}

/// A batch stops all its runs at once, and each says where its files are; the sweep's last
/// line names the first and counts the others, which the lines above it list.
fn name_every_interrupted_run(e: anyhow::Error, stopped: usize, out: &Path) -> anyhow::Error {
    match e.downcast::<Interrupted>() {
        Ok(mut i) if stopped > 1 => {
            i.dir = format!(
                "{} and the {} other interrupted runs' folders in {}",
                i.dir,
                stopped - 1,
                out.display()
            );
            i.into()
        }
        Ok(i) => i.into(),
        Err(e) => e,
    }
}

/// The batches' runs that did not complete: the first error, kept for the sweep's exit, and how
/// many runs stopped on a signal.
#[derive(Default)]
struct Failures {
    first: Option<anyhow::Error>,
    interrupted: usize,
}

impl Failures {
    /// After a batch that a signal stopped, no further batch starts: the sweep ends as a run
    /// alone does, naming the stopped runs (a rerun continues them and trains the rest).
    fn stop_if_signalled(&mut self, out: &Path) -> anyhow::Result<()> {
        if self.interrupted == 0 {
            return Ok(());
        }
        match self.first.take() {
            Some(e) => Err(name_every_interrupted_run(e, self.interrupted, out)),
            None => Ok(()),
        }
    }
}

/// "1 seed", "N seeds".
fn seeds(n: usize) -> String {
    if n == 1 {
        "1 seed".into()
    } else {
        format!("{n} seeds")
    }
}

/// One line per trained run.
fn print_run(i: usize, total: usize, name: &str, s: &crate::train::Summary) {
    let f = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.1}"));
    crate::say!(
        "[{}/{total}] {name}: final eval {}, converged {}, first ≥ {} at {} s, {:.1} s",
        i + 1,
        f(s.final_eval_mean),
        f(s.converged_eval_mean),
        s.solved_threshold,
        f(s.first_solved_wall_seconds),
        s.wall_seconds
    );
}

/// `--emit slurm DIR`: the job files, nothing trained.
fn emit(args: &SweepArgs, plan: &[(TrainConfig, String, String)]) -> anyhow::Result<i32> {
    let (engine, dir) = (&args.emit[0], PathBuf::from(&args.emit[1]));
    anyhow::ensure!(
        engine == "slurm",
        "--emit {engine}: the engine must be `slurm` (the only one written)"
    );
    slurm::validate(&args.slurm)?;
    anyhow::ensure!(!args.force, "--force does not go with --emit (each task keeps its completed run; delete a run folder to train it again)");
    let cwd = std::env::current_dir()
        .map_err(|e| anyhow::anyhow!("cannot read the current folder: {e}"))?;
    let binary = std::env::current_exe()
        .map_err(|e| anyhow::anyhow!("cannot find the vec-train binary's path: {e}"))?;
    let runs: Vec<String> = plan.iter().map(|(_, _, name)| name.clone()).collect();
    let flags = task_flags(args, &cwd);
    let out = cwd.join(&args.out);
    let dir = cwd.join(dir);
    let spec = JobSpec {
        binary: &binary,
        workdir: &cwd,
        sweep_args: &flags,
        out: &out,
        runs: &runs,
        ours: args.ours.as_deref(),
        resources: &args.slurm,
    };
    let submit = slurm::write(&spec, &dir)?;
    crate::say!(
        "wrote a Slurm job array of {} tasks (one per variant and seed) and its report job into `{}`; submit with: {}",
        runs.len(),
        dir.display(),
        submit.display()
    );
    Ok(0)
}

/// An interrupted run of a sweep is continued by rerunning the sweep (it resumes that run and
/// goes on with the plan), not by resuming the one run.
fn sweep_hint(e: anyhow::Error) -> anyhow::Error {
    match e.downcast::<Interrupted>() {
        Ok(mut i) => {
            if i.continue_with.is_some() {
                i.continue_with = Some("the same `vec-train sweep` command".into());
            }
            i.into()
        }
        Err(e) => e,
    }
}
