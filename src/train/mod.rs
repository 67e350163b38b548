//! The training loop of docs/design.md §D, for every algorithm:
//!
//! ```text
//! loop: collect K steps from N instances (acting weights w) → insert the K·N transitions
//!       → U gradient updates (once the buffer holds `learning_starts`) → push w' to the backend
//! ```
//! The learner is DQN or DDPG behind [`learner::Learner`]. With `pipeline = true` (default) the
//! U updates of iteration i run on a second thread while the backend collects rollout i+1 with
//! the weights of iteration i−1: the two halves use the machine's two cores at once, and the
//! acting weights are one iteration old (as in any actor–learner split). Evaluation (greedy, own
//! instances, `eval.rs`) runs every `eval_every_episodes` completed training episodes and/or
//! `eval_every_steps` env steps.
//!
//! Outputs (`runs/<name>/`, docs/design.md §O) are written by [`run_dir`]; progress by
//! [`progress`].

pub mod interrupt;
pub mod learner;
pub mod progress;
pub mod resume;
pub mod run_dir;

pub use learner::{build_learner, policy_of, Learner};
pub use progress::Progress;
pub use run_dir::{prepare_run_dir, write_atomic, Interrupted, RunDirError, RunFailure, Summary};

use crate::agents::replay_buffer::{Batch, ReplayBuffer};
use crate::agents::slots::{UpdateError, UpdateStats};
use crate::backend::group::RunGroup;
use crate::backend::{Backend, BackendChoice, BackendConfig};
use crate::config::TrainConfig;
use crate::eval::Evaluator;
use crate::rng::Philox;
use progress::Reporter;
use run_dir::{MetricRow, Record};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Sub-stream tags of the run seed (`Philox::derive`).
const INIT_TAG: u32 = 0x1A17_0000;
const REPLAY_TAG: u32 = 0x4E91_0000;

/// Where and how a run writes.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// `runs/` by default; the run goes to `<out>/<name>/`.
    pub out: PathBuf,
    pub name: Option<String>,
    pub force: bool,
    pub progress: Progress,
    /// Where the config came from (named in messages).
    pub config_path: String,
}

/// Set the thread count of candle's CPU matmuls (they read `RAYON_NUM_THREADS` per call). On a
/// 2-core machine one learner thread leaves the other core to the env collection, and for a
/// 6→64→64→3 MLP two threads were no faster (brief, "This machine"). Call before any thread
/// starts; a user's own RAYON_NUM_THREADS wins.
pub fn set_learner_threads(n: usize) {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY-free in edition 2021; called from the CLI before any other thread exists.
        std::env::set_var("RAYON_NUM_THREADS", n.to_string());
    }
}

/// Default run name: `<strategy>-<env>-s<seed>-<UTC yyyymmddThhmmss>`.
pub fn default_run_name(cfg: &TrainConfig) -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (y, m, d) = civil_from_days(days as i64);
    format!(
        "{}-{}-s{}-{y:04}{m:02}{d:02}T{:02}{:02}{:02}",
        cfg.strategy.name(),
        cfg.env.to_lowercase(),
        cfg.seed,
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Days since 1970-01-01 → (year, month, day) (H. Hinnant's `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + (m <= 2) as i64, m, d)
}

/// Run U updates of every live slot, each on a fresh minibatch of its own replay buffer. Per
/// slot: the mean stats (None when U = 0), or its first failure. A slot that has ended keeps its
/// last minibatch: the stacked learner computes its row, and nothing reads it.
fn run_updates(
    learner: &mut dyn Learner,
    replays: &mut [ReplayBuffer],
    batches: &mut [Batch],
    u: usize,
    live: &[bool],
) -> Result<SlotOutcomes, candle_core::Error> {
    let n = replays.len();
    let mut sums = vec![UpdateStats::default(); n];
    let mut failed: Vec<Option<UpdateError>> = (0..n).map(|_| None).collect();
    let mut alive = live.to_vec();
    for _ in 0..u {
        let Some(first) = alive.iter().position(|&a| a) else {
            break;
        };
        for i in 0..n {
            if alive[i] {
                replays[i].sample(learner.batch_size(), &mut batches[i]);
            }
        }
        for i in 0..n {
            if !alive[i] && batches[i].size != batches[first].size {
                batches[i] = batches[first].clone();
            }
        }
        for (i, r) in learner.update(batches)?.into_iter().enumerate() {
            if !alive[i] {
                continue;
            }
            match r {
                Ok(s) => {
                    sums[i].loss += s.loss;
                    sums[i].grad_norm += s.grad_norm;
                    sums[i].q_mean += s.q_mean;
                }
                Err(e) => {
                    failed[i] = Some(e);
                    alive[i] = false;
                }
            }
        }
    }
    Ok(failed
        .into_iter()
        .zip(sums)
        .map(|(f, sum)| match f {
            Some(e) => Err(e),
            None => Ok((u > 0).then(|| UpdateStats {
                loss: sum.loss / u as f32,
                grad_norm: sum.grad_norm / u as f32,
                q_mean: sum.q_mean / u as f32,
            })),
        })
        .collect())
}

/// Per slot, what its U updates gave.
type SlotOutcomes = Vec<Result<Option<UpdateStats>, UpdateError>>;

/// Train with a validated config; writes `runs/<name>/`. A non-finite loss ends the run with
/// [`RunFailure`] after saving the metrics (the checkpoint stays the last good one); a signal
/// ends it with [`Interrupted`] after saving everything `--resume` needs.
pub fn train(cfg: &TrainConfig, opts: &RunOptions) -> anyhow::Result<Summary> {
    cfg.validate(&opts.config_path)?;
    let name = opts.name.clone().unwrap_or_else(|| default_run_name(cfg));
    let dir = opts.out.join(&name);
    if dir.exists() && !opts.force {
        return Err(RunDirError::Exists(dir.display().to_string()).into());
    }
    one(run_group(
        vec![(cfg.clone(), dir)],
        opts.progress,
        Start::Fresh { force: opts.force },
    )?)
}

/// Train runs of one config that differ only in their seeds side by side (`sweep
/// --batch-seeds`, docs/design.md §M): one learner holds their networks stacked, each run has
/// its own backend, replay buffer and folder (overwritten: the caller decides what to keep), and
/// every run's outputs are what it would write alone. Bad input (configs that differ in more
/// than the seed, an algorithm that does not batch) is the outer error, before anything is
/// written; then one result per run.
pub fn train_batch(
    runs: Vec<(TrainConfig, PathBuf)>,
    config_path: &str,
    progress: Progress,
) -> anyhow::Result<Vec<anyhow::Result<Summary>>> {
    check_batch(&runs, config_path)?;
    run_group(runs, progress, Start::Fresh { force: true })
}

/// Continue interrupted runs of a batch together from their `resume.bin` states (`sweep
/// --batch-seeds` rerun, docs/design.md §S): `runs` are the configs [`resumable_config`] read,
/// with their folders, and their states must be of one iteration, as an interrupted batch leaves
/// them. Each run continues exactly as it would alone.
pub fn resume_batch(
    runs: Vec<(TrainConfig, PathBuf)>,
    progress: Progress,
) -> anyhow::Result<Vec<anyhow::Result<Summary>>> {
    let Some((_, dir)) = runs.first() else {
        anyhow::bail!("--batch-seeds: no runs to resume");
    };
    check_batch(&runs, &dir.join("config.toml").display().to_string())?;
    run_group(runs, progress, Start::Resume)
}

/// What a batch must be: runs of one config that differ only in the seed, whose S replay buffers
/// fit in memory (refused before anything is written, rather than have the kernel kill the
/// process mid-sweep).
fn check_batch(runs: &[(TrainConfig, PathBuf)], config_path: &str) -> anyhow::Result<()> {
    let Some((first, _)) = runs.first() else {
        anyhow::bail!("--batch-seeds: no runs to train");
    };
    let unseeded = |c: &TrainConfig| -> anyhow::Result<String> {
        let mut c = c.clone();
        c.seed = 0;
        c.to_toml()
    };
    let want = unseeded(first)?;
    for (cfg, dir) in runs {
        cfg.validate(config_path)?;
        anyhow::ensure!(
            unseeded(cfg)? == want,
            "--batch-seeds trains runs of one config that differ only in the seed; {} differs \
             in more",
            dir.display()
        );
    }
    let (env, lp) = (first.env_id(), first.loop_params());
    let action_dim = env.action_space().as_box().map_or(0, |b| b.dim);
    let need = runs.len() as u64
        * ReplayBuffer::bytes_for(lp.buffer_size, env.obs_dim(), action_dim, lp.n_step);
    if let Some(avail) = crate::memory::available_bytes() {
        let gb = |b: u64| b as f64 / 1e9;
        anyhow::ensure!(
            need <= avail / 10 * 9,
            "--batch-seeds {}: {} replay buffers of {} transitions need {:.1} GB, more than the \
             {:.1} GB of memory available; use a smaller --batch-seeds",
            runs.len(),
            runs.len(),
            lp.buffer_size,
            gb(need),
            gb(avail)
        );
    }
    Ok(())
}

/// The config of the run in `dir`, if it can be resumed: the folder exists, the run did not
/// complete, and it has a `resume.bin` (bad input otherwise).
pub fn resumable_config(dir: &std::path::Path) -> anyhow::Result<TrainConfig> {
    let d = dir.display();
    if !dir.is_dir() {
        anyhow::bail!("cannot resume {d}: no such run folder");
    }
    if let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) {
        if let Ok(s) = serde_json::from_str::<Summary>(&text) {
            if s.status == "completed" {
                anyhow::bail!(
                    "cannot resume {d}: the run completed ({} env steps)",
                    s.env_steps
                );
            }
        }
    }
    let path = dir.join("config.toml");
    let cfg = TrainConfig::load(&path)?;
    cfg.validate(&path.display().to_string())?;
    if !dir.join(resume::STATE_FILE).is_file() {
        anyhow::bail!(
            "cannot resume {d}: it has no {} (the run stopped before its first evaluation, or \
             its backend cannot save state)",
            resume::STATE_FILE
        );
    }
    Ok(cfg)
}

/// Continue the run in `dir` from its `resume.bin` (docs/design.md §S) with `cfg`, the config
/// [`resumable_config`] read from it, exactly where its last state left it.
pub fn resume(
    dir: &std::path::Path,
    cfg: &TrainConfig,
    progress: Progress,
) -> anyhow::Result<Summary> {
    one(run_group(
        vec![(cfg.clone(), dir.to_path_buf())],
        progress,
        Start::Resume,
    )?)
}

/// The result of a group of one run.
fn one(mut results: Vec<anyhow::Result<Summary>>) -> anyhow::Result<Summary> {
    results
        .pop()
        .unwrap_or_else(|| Err(anyhow::anyhow!("the run produced no result")))
}

/// How [`run_group`] begins.
enum Start {
    Fresh { force: bool },
    Resume,
}

/// How a run of a group ended before its budget.
enum End {
    /// Loss or weights not finite: the message (the run fails, its files are kept).
    Failed(String),
    /// A hard error (the run's result).
    Error(anyhow::Error),
}

/// One run of a group: its config, folder, loop counters and records.
struct Slot {
    cfg: TrainConfig,
    dir: PathBuf,
    config_text: String,
    rec: Record,
    st: resume::LoopState,
    evaluator: Evaluator,
    /// Wall seconds of the run before this process (a resumed run's clock continues).
    wall_before: f64,
    /// Wall time of the last resume state written (the first evaluation always writes one).
    last_state: Option<f64>,
    end: Option<End>,
    /// Gradient updates and wall time when the run ended early.
    ended_at: Option<(u64, f64)>,
}

impl Slot {
    fn wall(&self, start: Instant) -> f64 {
        self.wall_before + start.elapsed().as_secs_f64()
    }

    fn live(&self, total_steps: u64) -> bool {
        self.end.is_none() && self.st.env_steps < total_steps
    }

    fn fail(&mut self, message: String, updates: u64, start: Instant) {
        self.ended_at = Some((updates, self.wall(start)));
        self.end = Some(End::Failed(message));
    }

    /// Score slot `i`'s acting weights greedily and record the evaluation.
    fn evaluate(
        &mut self,
        policy: &crate::backend::Policy,
        learner: &dyn Learner,
        i: usize,
        start: Instant,
    ) -> anyhow::Result<()> {
        let w = learner.acting_weights(i)?;
        let e = self
            .evaluator
            .evaluate(policy, &w, self.rec.results.len() as u32)?;
        let wall = self.wall(start);
        let mean = e.mean;
        let st = &mut self.st;
        if st.first_solved.is_none() && mean >= self.cfg.env_id().reward_threshold() {
            st.first_solved = Some((st.env_steps, wall));
        }
        st.best = Some(st.best.map_or(mean, |b: f64| b.max(mean)));
        st.last_eval = mean;
        self.rec.eval(st.env_steps, wall, learner.updates(), e);
        Ok(())
    }

    /// The checkpoint (always parameters that passed a finite loss: the last good ones), the
    /// CSVs, and with `with_state` the resume state beside them, for the same moment of the run.
    fn save(
        &mut self,
        learner: &mut dyn Learner,
        i: usize,
        replay: &mut ReplayBuffer,
        (backend, run): (&mut dyn Backend, usize),
        with_state: bool,
        start: Instant,
    ) -> anyhow::Result<()> {
        learner.save_checkpoint(i, &self.dir.join("checkpoint.safetensors"))?;
        self.rec.flush()?;
        if with_state && backend.can_save_state() {
            self.st.wall = self.wall(start);
            resume::save(
                &self.dir,
                resume::Parts {
                    config: &self.config_text,
                    state: &mut self.st,
                    record: &mut self.rec,
                    learner,
                    slot: i,
                    replay,
                    backend,
                    run,
                },
            )?;
            self.last_state = Some(self.wall(start));
        }
        Ok(())
    }
}

/// The backend whose state `dir/resume.bin` holds, as the run's `summary.json` names it (CPU
/// when it names none: the only backend that saved states before the WGSL ones did).
fn saved_backend(dir: &Path) -> BackendChoice {
    let named = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Summary>(&t).ok())
        .map(|s| s.backend);
    match named.as_deref() {
        Some("wgpu") => BackendChoice::Wgpu,
        _ => BackendChoice::Cpu,
    }
}

/// The loop of docs/design.md §D for a group of runs of one config (one run, or `--batch-seeds`
/// seeds); one result per run.
fn run_group(
    runs: Vec<(TrainConfig, PathBuf)>,
    progress: Progress,
    start_how: Start,
) -> anyhow::Result<Vec<anyhow::Result<Summary>>> {
    let start = Instant::now();
    let Some((cfg, _)) = runs.first() else {
        anyhow::bail!("no runs to train");
    };
    let cfg = cfg.clone();
    let env = cfg.env_id();
    let lp = cfg.loop_params();
    let policy = policy_of(&cfg)?;
    // The backends first: a missing adapter is bad input and must leave nothing behind. A
    // resume state holds the instances of the backend that saved it, so `auto` resumes on the
    // one the run's summary names.
    let choice = match (&start_how, cfg.backend) {
        (Start::Resume, BackendChoice::Auto) => saved_backend(&runs[0].1),
        (_, c) => c,
    };
    let bcfg = BackendConfig {
        env,
        env_options: cfg.env_options(),
        num_envs: cfg.num_envs,
        seed: cfg.seed,
        policy: policy.clone(),
        gamma: lp.gamma,
    };
    let seeds: Vec<u64> = runs.iter().map(|(c, _)| c.seed).collect();
    let (parts, line) = crate::backend::select::create_for_seeds(&bcfg, &seeds, choice)?;
    let mut backends = RunGroup::new(parts);
    let roots: Vec<Philox> = runs.iter().map(|(c, _)| Philox::new(c.seed)).collect();
    let inits: Vec<Philox> = roots.iter().map(|r| r.derive(INIT_TAG)).collect();
    let mut learner = build_learner(&cfg, &inits)?;
    let action_dim = env.action_space().as_box().map_or(0, |b| b.dim);
    let mut replays: Vec<ReplayBuffer> = roots
        .iter()
        .map(|r| {
            ReplayBuffer::new(
                lp.buffer_size,
                env.obs_dim(),
                action_dim,
                r.derive(REPLAY_TAG),
            )
            .with_n_step(lp.n_step, lp.gamma, cfg.num_envs)
        })
        .collect();
    let mut slots = Vec::with_capacity(runs.len());
    for (c, dir) in runs {
        slots.push(Slot {
            config_text: c.to_toml()?,
            rec: Record::new(dir.clone()),
            st: resume::LoopState {
                last_eval: f64::NAN,
                last_loss: f64::NAN,
                ..Default::default()
            },
            evaluator: Evaluator::new(env, c.env_options(), c.eval_episodes, c.seed),
            cfg: c,
            dir,
            wall_before: 0.0,
            last_state: None,
            end: None,
            ended_at: None,
        });
    }
    let resumed = matches!(start_how, Start::Resume);
    match start_how {
        Start::Fresh { force } => {
            for s in &slots {
                prepare_run_dir(&s.dir, force)?;
                write_atomic(&s.dir.join("config.toml"), s.config_text.as_bytes())?;
            }
        }
        Start::Resume => {
            for (i, (s, replay)) in slots.iter_mut().zip(&mut replays).enumerate() {
                let (backend, run) = backends.of(i);
                resume::load(
                    &s.dir.clone(),
                    resume::Parts {
                        config: &s.config_text,
                        state: &mut s.st,
                        record: &mut s.rec,
                        learner: learner.as_mut(),
                        slot: i,
                        replay,
                        backend,
                        run,
                    },
                )?;
                s.wall_before = s.st.wall;
            }
            // The runs of a batch move in step (they share the loop's counters): their states
            // must be of one iteration, as a batch writes them (docs/design.md §S).
            let at = |s: &Slot| (s.st.env_steps, s.st.pending_updates);
            if let Some(s) = slots.iter().find(|s| at(s) != at(&slots[0])) {
                anyhow::bail!(
                    "cannot resume {} and {} as one batch: their states are of env steps {} and                      {}",
                    slots[0].dir.display(),
                    s.dir.display(),
                    slots[0].st.env_steps,
                    s.st.env_steps
                );
            }
        }
    }
    let resumable = backends.first().can_save_state();
    if progress.opening_line() {
        let seeds: Vec<String> = slots.iter().map(|s| s.cfg.seed.to_string()).collect();
        let (what, folders) = match &slots[..] {
            [s] => (format!("seed {}", s.cfg.seed), s.dir.display().to_string()),
            _ => (
                format!("{} seeds batched ({})", slots.len(), seeds.join(", ")),
                format!(
                    "{} folders in {}",
                    slots.len(),
                    slots[0].dir.parent().unwrap_or(Path::new(".")).display()
                ),
            ),
        };
        println!(
            "vec-train: {} + {} on {}, {line}, {} instances, {what}, run folder {folders}{}",
            learner.algorithm(),
            cfg.strategy.name(),
            env,
            cfg.num_envs,
            if resumed {
                format!(", resumed at env step {}", slots[0].st.env_steps)
            } else if !resumable {
                " (not resumable: this backend does not save its state)".into()
            } else {
                String::new()
            }
        );
    }
    for i in 0..slots.len() {
        backends.set_weights(i, &learner.acting_weights(i)?)?;
    }
    let mut batches = vec![Batch::default(); slots.len()];

    let k = lp.rollout_steps;
    let rows = k * cfg.num_envs;
    let u_per = cfg.updates_for(rows);
    // A metrics row every `metric_every` iterations (about 1000 rows a run) and at every
    // evaluation: counted in iterations, not seconds, so the same run writes the same rows.
    let metric_every = (cfg.total_steps.div_ceil(rows as u64) / 1000).max(1);
    let mut reporter = Reporter::new(progress, cfg.total_steps);
    let mut interrupted: Option<i32> = None;

    loop {
        let live: Vec<bool> = slots.iter().map(|s| s.live(cfg.total_steps)).collect();
        // The live runs move in step: they share the counters that steer the loop.
        let Some(lead) = live.iter().position(|&l| l) else {
            break;
        };
        // Updates decided last iteration run now, beside this collect (or after it, unpipelined).
        let u = slots[lead].st.pending_updates;
        learner.set_progress(slots[lead].st.env_steps as f64 / cfg.total_steps as f64);
        let (collected, upd) = if cfg.pipeline && u > 0 {
            let learner_ref: &mut dyn Learner = learner.as_mut();
            let (replays_ref, batches_ref, live_ref) = (&mut replays, &mut batches, &live);
            let backends_ref = &mut backends;
            std::thread::scope(|s| {
                let h = s
                    .spawn(move || run_updates(learner_ref, replays_ref, batches_ref, u, live_ref));
                let c = backends_ref.collect(k, &live);
                let upd = h.join().unwrap_or_else(|_| {
                    Err(candle_core::Error::Msg(
                        "the learner thread panicked".into(),
                    ))
                });
                (c, upd)
            })
        } else {
            let upd = run_updates(learner.as_mut(), &mut replays, &mut batches, u, &live);
            (backends.collect(k, &live), upd)
        };
        let upd = upd?;
        for (i, (outcome, c)) in upd.into_iter().zip(collected).enumerate() {
            if !live[i] {
                continue;
            }
            let slot = &mut slots[i];
            match outcome {
                Ok(Some(s)) => slot.st.last_loss = s.loss as f64,
                Ok(None) => {}
                Err(UpdateError::NonFinite { step, value }) => {
                    let msg = format!(
                        "the loss became {value} at gradient update {step} (env step {}); \
                         training stopped, the metrics and the last good checkpoint are kept",
                        slot.st.env_steps
                    );
                    slot.fail(msg, step - 1, start);
                    continue;
                }
                Err(UpdateError::Candle(e)) => return Err(e.into()),
            }
            let r = match c {
                Some(Ok(r)) => r,
                Some(Err(e)) => {
                    slot.end = Some(End::Error(e));
                    continue;
                }
                None => continue,
            };
            replays[i].insert(r);
            let st = &mut slot.st;
            st.env_steps += rows as u64;
            st.steps_since_eval += rows as u64;
            for row in 0..r.rows() {
                if r.done(row) {
                    st.episodes += 1;
                    st.eps_since_eval += 1;
                    st.recent.push(r.episode_return[row]);
                }
            }
            st.pending_updates = if replays[i].len() >= lp.learning_starts {
                u_per
            } else {
                0
            };
        }
        let mut evaluated = false;
        // Each live run's mean ε of this iteration, read once (a device readback on wgpu) for
        // its metrics row and the progress line.
        let mut eps_now: Vec<Option<f32>> = vec![None; slots.len()];
        for (i, slot) in slots.iter_mut().enumerate() {
            if !live[i] || slot.end.is_some() {
                continue;
            }
            if u > 0 {
                // Finite losses can still leave weights the backends refuse (e.g. an overflow
                // to infinity): a failed run, not bad input.
                if let Err(e) = backends.set_weights(i, &learner.acting_weights(i)?) {
                    let msg = format!(
                        "the weights after gradient update {} cannot act: {e:#}; training \
                         stopped, the metrics and the last good checkpoint are kept",
                        learner.updates()
                    );
                    slot.fail(msg, learner.updates(), start);
                    continue;
                }
            }
            let st = &slot.st;
            let due = (cfg.eval_every_episodes > 0 && st.eps_since_eval >= cfg.eval_every_episodes)
                || (cfg.eval_every_steps > 0 && st.steps_since_eval >= cfg.eval_every_steps);
            let eval_now = due && learner.updates() > 0;
            if eval_now {
                slot.evaluate(&policy, learner.as_ref(), i, start)?;
                slot.st.eps_since_eval = 0;
                slot.st.steps_since_eval = 0;
                evaluated = true;
            }
            let wall = slot.wall(start);
            let st = &slot.st;
            let sps = st.env_steps as f64 / wall.max(1e-9);
            let (mean_eps, mean_dr) = backends.exploration_stats(i)?;
            eps_now[i] = Some(mean_eps);
            let iteration = st.env_steps / rows as u64;
            if eval_now || iteration.is_multiple_of(metric_every) {
                slot.rec.metric(&MetricRow {
                    env_steps: st.env_steps,
                    episodes: st.episodes,
                    wall,
                    steps_per_s: sps,
                    updates: learner.updates(),
                    train_return: st.recent.mean(),
                    eval_return: st.last_eval,
                    mean_eps,
                    mean_dr,
                    loss: st.last_loss,
                });
            }
        }
        interrupted = interrupt::requested();
        if evaluated || interrupted.is_some() {
            // One decision for the group, so that the runs of a batch keep states of the same
            // iteration and resume as one batch.
            let lead = &slots[lead];
            let with_state = interrupted.is_some()
                || lead
                    .last_state
                    .is_none_or(|t| lead.wall(start) - t >= resume::STATE_EVERY_S);
            for (i, slot) in slots.iter_mut().enumerate() {
                if !live[i] || slot.end.is_some() {
                    continue;
                }
                slot.save(
                    learner.as_mut(),
                    i,
                    &mut replays[i],
                    backends.of(i),
                    with_state,
                    start,
                )?;
            }
        }
        let status = group_status(&slots, &eps_now, learner.updates());
        let lead = &slots[lead];
        let wall = lead.wall(start);
        reporter.update(
            lead.st.env_steps.min(cfg.total_steps),
            lead.st.env_steps as f64 / wall.max(1e-9),
            wall,
            &status,
            evaluated,
        );
        if interrupted.is_some() {
            break;
        }
    }
    reporter.finish();

    let mut results = Vec::with_capacity(slots.len());
    for (i, slot) in slots.into_iter().enumerate() {
        results.push(finish(
            slot,
            learner.as_mut(),
            i,
            &policy,
            backends.first(),
            interrupted,
            resumable,
            start,
        ));
    }
    Ok(results)
}

/// The progress line of a group: one run's episodes, last evaluation, mean ε and updates, or
/// their sums and means over the runs still training (those with an `eps_now` this iteration).
fn group_status(slots: &[Slot], eps_now: &[Option<f32>], updates: u64) -> String {
    let (mut episodes, mut evals, mut eps, mut n) = (0u64, Vec::new(), 0f32, 0usize);
    for (s, e) in slots.iter().zip(eps_now) {
        if let Some(e) = e {
            episodes += s.st.episodes;
            if s.st.last_eval.is_finite() {
                evals.push(s.st.last_eval);
            }
            eps += e;
            n += 1;
        }
    }
    let eval = if evals.is_empty() {
        "–".to_string()
    } else {
        format!("{:.1}", evals.iter().sum::<f64>() / evals.len() as f64)
    };
    let runs = if slots.len() > 1 {
        format!("{n}/{} runs, mean ", slots.len())
    } else {
        String::new()
    };
    format!(
        "{runs}ep {episodes} eval {eval} ε {:.3} upd {updates}",
        eps / n.max(1) as f32
    )
}

/// After the loop, for one run: the final evaluation (the parameters training ended with,
/// unless the last iteration just evaluated them, or training failed or was interrupted), the
/// files, `summary.json`, and the run's result.
#[allow(clippy::too_many_arguments)]
fn finish(
    mut slot: Slot,
    learner: &mut dyn Learner,
    i: usize,
    policy: &crate::backend::Policy,
    backend: &dyn Backend,
    interrupted: Option<i32>,
    resumable: bool,
    start: Instant,
) -> anyhow::Result<Summary> {
    let failure = match slot.end.take() {
        Some(End::Error(e)) => return Err(e),
        Some(End::Failed(m)) => Some(m),
        None => None,
    };
    let interrupted = interrupted.filter(|_| failure.is_none());
    let finished = failure.is_none() && interrupted.is_none();
    let last_eval_steps = slot.rec.results.last().map(|(s, _, _)| *s);
    if finished && last_eval_steps != Some(slot.st.env_steps) && learner.updates() > 0 {
        slot.evaluate(policy, learner, i, start)?;
        learner.save_checkpoint(i, &slot.dir.join("checkpoint.safetensors"))?;
    }
    let (updates, wall) = slot
        .ended_at
        .unwrap_or_else(|| (learner.updates(), slot.wall(start)));
    slot.rec.flush()?;
    let dir = &slot.dir;
    if finished {
        // A completed run has nothing to resume; the state file would only take disk space.
        let _ = std::fs::remove_file(dir.join(resume::STATE_FILE));
    }
    let (cfg, st) = (&slot.cfg, &slot.st);
    let env = cfg.env_id();
    let last = slot.rec.results.last().map(|(_, _, e)| e);
    let summary = Summary {
        status: match (&failure, interrupted) {
            (Some(f), _) => format!("failed: {f}"),
            (None, Some(_)) => "interrupted".into(),
            (None, None) => "completed".into(),
        },
        algorithm: learner.algorithm().to_string(),
        env: env.to_string(),
        strategy: cfg.strategy.name().into(),
        seed: cfg.seed,
        num_envs: cfg.num_envs,
        env_steps: st.env_steps,
        gradient_updates: updates,
        episodes: st.episodes,
        wall_seconds: wall,
        evaluations: slot.rec.results.len(),
        eval_cadence: eval_cadence(cfg),
        final_eval_mean: last.map(|e| e.mean),
        final_eval_std: last.map(|e| e.std),
        best_eval_mean: st.best,
        converged_eval_mean: slot.rec.converged(cfg.converged_evals),
        solved_threshold: env.reward_threshold(),
        first_solved_env_steps: st.first_solved.map(|(s, _)| s),
        first_solved_wall_seconds: st.first_solved.map(|(_, w)| w),
        backend: backend.name().into(),
        adapter: backend.adapter(),
        run_dir: dir.display().to_string(),
    };
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if let Some(f) = failure {
        return Err(RunFailure(format!("{f} (run folder {})", dir.display())).into());
    }
    if let Some(signal) = interrupted {
        return Err(Interrupted {
            signal,
            env_steps: st.env_steps,
            dir: dir.display().to_string(),
            continue_with: resumable.then(|| format!("vec-train --resume {}", dir.display())),
        }
        .into());
    }
    Ok(summary)
}

fn eval_cadence(cfg: &TrainConfig) -> String {
    let mut parts = Vec::new();
    if cfg.eval_every_episodes > 0 {
        parts.push(format!(
            "every {} completed training episodes",
            cfg.eval_every_episodes
        ));
    }
    if cfg.eval_every_steps > 0 {
        parts.push(format!("every {} env steps", cfg.eval_every_steps));
    }
    if parts.is_empty() {
        parts.push("at the end only".into());
    }
    format!(
        "{} greedy episodes {}",
        cfg.eval_episodes,
        parts.join(" or ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_800), (2026, 12, 13));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }
}
