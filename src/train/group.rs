//! One group of runs through the loop of docs/design.md §D: a run alone, or the `--batch-seeds`
//! seeds of one config moving in step. [`Group`] holds what the loop steers (backends, learner,
//! replay buffers, one [`Slot`] per run); [`run_group`] drives it: updates beside the collect,
//! the rollouts into the buffers, weights to the backends, evaluations and metrics, the files
//! at an evaluation or a signal, and each run's summary at the end.

use super::learner::{build_learner, policy_of, Learner};
use super::progress::{Progress, Reporter};
use super::run_dir::{
    lock_run_dir, prepare_run_dir, write_atomic, Interrupted, MetricRow, Record, RunFailure,
    Summary, CHECKPOINT_FILE,
};
use super::{interrupt, resume};
use crate::agents::replay_buffer::{Batch, ReplayBuffer};
use crate::agents::slots::UpdateError;
use crate::backend::group::RunGroup;
use crate::backend::{Backend, BackendChoice, BackendConfig, Policy, Rollout};
use crate::config::{LoopParams, TrainConfig};
use crate::eval::{EvalResult, Evaluator};
use crate::rng::Philox;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Sub-stream tags of the run seed (`Philox::derive`).
const INIT_TAG: u32 = 0x1A17_0000;
const REPLAY_TAG: u32 = 0x4E91_0000;

/// How [`run_group`] begins.
pub(super) enum Start {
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
    /// This process's lock on `dir` (`run_dir::lock_run_dir`), held until the slot is dropped.
    lock: Option<std::fs::File>,
}

impl Slot {
    fn wall(&self, start: Instant) -> f64 {
        self.wall_before + start.elapsed().as_secs_f64()
    }

    fn live(&self, total_steps: u64) -> bool {
        self.end.is_none() && self.st.env_steps < total_steps
    }

    /// What a failed run leaves behind: its checkpoint is the last one saved (parameters that
    /// passed a finite loss), if one was saved before the failure.
    fn kept(&self) -> &'static str {
        if self.dir.join(CHECKPOINT_FILE).is_file() {
            "the metrics and the last good checkpoint are kept"
        } else {
            "the metrics are kept (it failed before its first checkpoint)"
        }
    }

    fn fail(&mut self, message: String, updates: u64, start: Instant) {
        self.ended_at = Some((updates, self.wall(start)));
        self.end = Some(End::Failed(message));
    }

    /// Score slot `i`'s evaluated weights greedily and record the evaluation.
    fn evaluate(
        &mut self,
        policy: &Policy,
        learner: &dyn Learner,
        i: usize,
        start: Instant,
    ) -> anyhow::Result<()> {
        let w = learner.eval_weights(i)?;
        let e = self.evaluator.evaluate(policy, &w, self.eval_round())?;
        self.record_eval(e, learner.updates(), start);
        Ok(())
    }

    /// The number of the run's next evaluation (its evaluator's round).
    fn eval_round(&self) -> u32 {
        self.rec.results.len() as u32
    }

    /// Record `e`, the evaluation of the run's networks after `updates` gradient updates.
    fn record_eval(&mut self, e: EvalResult, updates: u64, start: Instant) {
        let wall = self.wall(start);
        let mean = e.mean;
        let env = self.cfg.env_id();
        let solves = e.solves(
            env.reward_threshold(),
            self.cfg.env_options().time_limit(env),
        );
        let st = &mut self.st;
        if st.first_solved.is_none() && solves {
            st.first_solved = Some((st.env_steps, wall));
        }
        st.best = Some(st.best.map_or(mean, |b: f64| b.max(mean)));
        st.last_eval = mean;
        self.rec.eval(st.env_steps, wall, updates, e);
    }

    /// The checkpoint (always parameters that passed a finite loss: the last good ones), the
    /// CSVs, and with `with_state` the resume state beside them, for the same moment of the run;
    /// the bytes of the state written.
    fn save(
        &mut self,
        learner: &mut dyn Learner,
        i: usize,
        replay: &mut ReplayBuffer,
        (backend, run): (&mut dyn Backend, usize),
        with_state: bool,
        start: Instant,
    ) -> anyhow::Result<u64> {
        learner.save_checkpoint(i, &self.dir.join(CHECKPOINT_FILE))?;
        self.rec.flush()?;
        let mut bytes = 0;
        if with_state && backend.can_save_state() {
            self.st.wall = self.wall(start);
            bytes = resume::save(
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
        Ok(bytes)
    }
}

/// The backend whose state `dir/resume.bin` holds, as the run's `summary.json` names it (CPU
/// when it names none: the only backend that saved states before the WGSL ones did).
fn saved_backend(dir: &Path) -> BackendChoice {
    let named = super::run_dir::read_summary(dir).map(|s| s.backend);
    match named.as_deref() {
        Some("wgpu") => BackendChoice::Wgpu,
        _ => BackendChoice::Cpu,
    }
}

/// Each given rollout into its run's buffer, the runs split over the cores: between the collect
/// and the next updates nothing else runs, and a batch's copies would keep one core busy and the
/// others idle.
fn insert_rollouts(replays: &mut [ReplayBuffer], rollouts: &[Option<&Rollout>]) {
    let mut work: Vec<(&mut ReplayBuffer, &Rollout)> = replays
        .iter_mut()
        .zip(rollouts)
        .filter_map(|(b, r)| r.map(|r| (b, r)))
        .collect();
    crate::parallel::map_chunked(&mut work, |(b, r)| b.insert(r));
}

/// The evaluations of several runs (evaluator, round, weights), split over the cores. The runs of
/// a batch evaluate at the same iteration, and each evaluation steps its few instances on one
/// thread while nothing else runs: one after another they would leave the other cores idle.
fn evaluate_all(
    policy: &Policy,
    jobs: &mut [(&Evaluator, u32, Vec<f32>)],
) -> Vec<anyhow::Result<EvalResult>> {
    crate::parallel::map_chunked(jobs, |(ev, round, w)| ev.evaluate(policy, w, *round))
}

/// What the loop of a group steers: the runs' backends, their stacked learner, a replay buffer,
/// a minibatch and a [`Slot`] per run, and the loop sizes the runs share (one config but the
/// seed).
struct Group {
    /// The first run's config: every run of a group has the same but for the seed.
    cfg: TrainConfig,
    lp: LoopParams,
    policy: Policy,
    backends: RunGroup,
    learner: Box<dyn Learner>,
    replays: Vec<ReplayBuffer>,
    batches: Vec<Batch>,
    slots: Vec<Slot>,
    /// When this process took the group up (a slot's clock adds its `wall_before`).
    start: Instant,
    /// Transitions per collect (K·N), and the updates they earn once learning has started.
    rows: usize,
    u_per: usize,
    /// A metrics row every `metric_every` iterations (about 1000 rows a run) and at every
    /// evaluation: counted in iterations, not seconds, so the same run writes the same rows.
    metric_every: u64,
    /// How often the runs' resume states are written (`resume::StateCadence`).
    cadence: resume::StateCadence,
}

impl Group {
    /// The backends, learner, buffers and slots of `runs`; fresh run folders, or the runs'
    /// resume states loaded. Also the line that names the backend.
    fn open(
        runs: Vec<(TrainConfig, PathBuf)>,
        start_how: &Start,
    ) -> anyhow::Result<(Group, String)> {
        let start = Instant::now();
        let Some((cfg, _)) = runs.first() else {
            anyhow::bail!("no runs to train");
        };
        let cfg = cfg.clone();
        let env = cfg.env_id();
        let lp = cfg.loop_params();
        let policy = policy_of(&cfg)?;
        // The backends first: a missing adapter is bad input and must leave nothing behind. A
        // resume state holds the instances of the backend that saved it, so `auto` resumes on
        // the one the run's summary names.
        let choice = match (start_how, cfg.backend) {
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
        let backends = RunGroup::new(parts);
        let roots: Vec<Philox> = runs.iter().map(|(c, _)| Philox::new(c.seed)).collect();
        let inits: Vec<Philox> = roots.iter().map(|r| r.derive(INIT_TAG)).collect();
        let learner = build_learner(&cfg, &inits)?;
        let action_dim = env.action_space().as_box().map_or(0, |b| b.dim);
        let replays: Vec<ReplayBuffer> = roots
            .iter()
            .map(|r| {
                ReplayBuffer::new(
                    cfg.replay_capacity(),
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
                lock: None,
            });
        }
        let rows = lp.rollout_steps * cfg.num_envs;
        let mut g = Group {
            u_per: cfg.updates_for(rows),
            metric_every: (cfg.total_steps.div_ceil(rows as u64) / 1000).max(1),
            rows,
            batches: vec![Batch::default(); slots.len()],
            cfg,
            lp,
            policy,
            backends,
            learner,
            replays,
            slots,
            start,
            cadence: resume::StateCadence::default(),
        };
        match start_how {
            Start::Fresh { force } => {
                for s in &mut g.slots {
                    s.lock = Some(prepare_run_dir(&s.dir, *force)?);
                    write_atomic(&s.dir.join("config.toml"), s.config_text.as_bytes())?;
                }
            }
            Start::Resume => g.load_states()?,
        }
        Ok((g, line))
    }

    /// Every run's resume state into its slot, buffer, learner slot and backend; the states
    /// must be of one iteration (the runs of a batch share the loop's counters).
    fn load_states(&mut self) -> anyhow::Result<()> {
        let Group {
            slots,
            replays,
            backends,
            learner,
            ..
        } = self;
        for (i, (s, replay)) in slots.iter_mut().zip(replays.iter_mut()).enumerate() {
            s.lock = Some(lock_run_dir(&s.dir)?);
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
        // As a batch writes them (docs/design.md §S).
        let at = |s: &Slot| (s.st.env_steps, s.st.pending_updates);
        if let Some(s) = slots.iter().find(|s| at(s) != at(&slots[0])) {
            anyhow::bail!(
                "cannot resume {} and {} as one batch: their states are of env steps {} and {}",
                slots[0].dir.display(),
                s.dir.display(),
                slots[0].st.env_steps,
                s.st.env_steps
            );
        }
        Ok(())
    }

    /// The line a run or batch opens with: algorithm, strategy, env, backend, seeds, folders.
    fn opening_line(&self, backend_line: &str, resumed: bool, resumable: bool) -> String {
        let slots = &self.slots;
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
        format!(
            "vec-train: {} + {} on {}, {backend_line}, {} instances, {what}, run folder {folders}{}",
            self.learner.algorithm(),
            self.cfg.strategy.name(),
            self.cfg.env_id(),
            self.cfg.num_envs,
            if resumed {
                format!(", resumed at env step {}", slots[0].st.env_steps)
            } else if !resumable {
                " (not resumable: this backend does not save its state)".into()
            } else {
                String::new()
            }
        )
    }

    /// Which runs still train (not ended, budget not spent).
    fn live(&self) -> Vec<bool> {
        let total = self.cfg.total_steps;
        self.slots.iter().map(|s| s.live(total)).collect()
    }

    /// One iteration's two halves: the `u` updates decided last iteration (beside this collect
    /// on a second thread, or before it unpipelined), then each live run's rollout into its
    /// buffer, its counters, and the updates it earns for the next iteration. A non-finite loss
    /// or a failed collect ends that run only.
    fn update_and_collect(&mut self, u: usize, live: &[bool]) -> anyhow::Result<()> {
        let k = self.lp.rollout_steps;
        let Group {
            learner,
            replays,
            batches,
            backends,
            slots,
            start,
            ..
        } = self;
        let (collected, upd) = if self.cfg.pipeline && u > 0 {
            let learner_ref: &mut dyn Learner = learner.as_mut();
            let (replays_ref, batches_ref) = (&mut *replays, &mut *batches);
            std::thread::scope(|s| {
                let h = s.spawn(move || learner_ref.run_updates(replays_ref, batches_ref, u, live));
                let c = backends.collect(k, live);
                let upd = h.join().unwrap_or_else(|_| {
                    Err(candle_core::Error::Msg(
                        "the learner thread panicked".into(),
                    ))
                });
                (c, upd)
            })
        } else {
            let upd = learner.run_updates(replays, batches, u, live);
            (backends.collect(k, live), upd)
        };
        let upd = upd?;
        // The rollouts that go into their buffers: a live run's whose updates did not fail.
        let rollouts: Vec<Option<&Rollout>> = (0..live.len())
            .map(|i| match (&upd[i], &collected[i]) {
                (Ok(_), Some(Ok(r))) if live[i] => Some(*r),
                _ => None,
            })
            .collect();
        insert_rollouts(replays, &rollouts);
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
                         training stopped, {}",
                        slot.st.env_steps,
                        slot.kept()
                    );
                    slot.fail(msg, step - 1, *start);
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
            let st = &mut slot.st;
            st.env_steps += self.rows as u64;
            st.steps_since_eval += self.rows as u64;
            for row in 0..r.rows() {
                if r.done(row) {
                    st.episodes += 1;
                    st.eps_since_eval += 1;
                    st.recent.push(r.episode_return[row]);
                }
            }
            st.pending_updates = if replays[i].len() >= self.lp.learning_starts.max(1) {
                self.u_per
            } else {
                0
            };
        }
        Ok(())
    }

    /// After the collect, per live run: the new acting weights to its backend (after `u > 0`
    /// updates), an evaluation when one is due (the due runs' together, `evaluate_all`), and a
    /// metrics row. Whether any run evaluated, and each live run's mean ε of this iteration
    /// (read once: a device readback on wgpu).
    fn push_evaluate_record(
        &mut self,
        u: usize,
        live: &[bool],
    ) -> anyhow::Result<(bool, Vec<Option<f32>>)> {
        let Group {
            cfg,
            policy,
            backends,
            learner,
            slots,
            start,
            rows,
            metric_every,
            ..
        } = self;
        let (start, rows) = (*start, *rows as u64);
        // The new acting weights, and which runs evaluate now.
        let mut due = vec![false; slots.len()];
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
                         stopped, {}",
                        learner.updates(),
                        slot.kept()
                    );
                    slot.fail(msg, learner.updates(), start);
                    continue;
                }
            }
            let st = &slot.st;
            due[i] = learner.updates() > 0
                && ((cfg.eval_every_episodes > 0 && st.eps_since_eval >= cfg.eval_every_episodes)
                    || (cfg.eval_every_steps > 0 && st.steps_since_eval >= cfg.eval_every_steps));
        }
        let mut jobs = Vec::new();
        for (i, slot) in slots.iter().enumerate().filter(|(i, _)| due[*i]) {
            jobs.push((&slot.evaluator, slot.eval_round(), learner.eval_weights(i)?));
        }
        let results = evaluate_all(policy, &mut jobs);
        drop(jobs);
        let evaluated = !results.is_empty();
        let ran = (0..slots.len()).filter(|&i| due[i]);
        for (i, e) in ran.zip(results) {
            let slot = &mut slots[i];
            slot.record_eval(e?, learner.updates(), start);
            slot.st.eps_since_eval = 0;
            slot.st.steps_since_eval = 0;
        }
        let mut eps_now: Vec<Option<f32>> = vec![None; slots.len()];
        for (i, slot) in slots.iter_mut().enumerate() {
            if !live[i] || slot.end.is_some() {
                continue;
            }
            let wall = slot.wall(start);
            let st = &slot.st;
            let (mean_eps, mean_dr) = backends.exploration_stats(i)?;
            eps_now[i] = Some(mean_eps);
            if due[i] || (st.env_steps / rows).is_multiple_of(*metric_every) {
                slot.rec.metric(&MetricRow {
                    env_steps: st.env_steps,
                    episodes: st.episodes,
                    wall,
                    steps_per_s: st.env_steps as f64 / wall.max(1e-9),
                    updates: learner.updates(),
                    train_return: st.recent.mean(),
                    eval_return: st.last_eval,
                    mean_eps,
                    mean_dr,
                    loss: st.last_loss,
                });
            }
        }
        Ok((evaluated, eps_now))
    }

    /// Every live run's checkpoint and CSVs, and its resume state when `interrupted` or when
    /// the lead run's last one is old enough for the states' size (`resume::StateCadence`): one
    /// decision for the group, so that the runs of a batch keep states of the same iteration
    /// and resume as one batch.
    fn save(&mut self, live: &[bool], lead: usize, interrupted: bool) -> anyhow::Result<()> {
        let Group {
            learner,
            replays,
            backends,
            slots,
            start,
            cadence,
            ..
        } = self;
        let saving: Vec<bool> = (0..slots.len())
            .map(|i| live[i] && slots[i].end.is_none())
            .collect();
        // The replay buffers' rows are nearly all of a state's bytes.
        let state_bytes: u64 = (0..slots.len())
            .filter(|&i| saving[i])
            .map(|i| replays[i].filled_bytes())
            .sum();
        let l = &slots[lead];
        let with_state = interrupted
            || l.last_state
                .is_none_or(|t| l.wall(*start) - t >= cadence.interval(state_bytes));
        let (t0, mut written) = (Instant::now(), 0);
        for (i, slot) in slots.iter_mut().enumerate() {
            if !saving[i] {
                continue;
            }
            written += slot.save(
                learner.as_mut(),
                i,
                &mut replays[i],
                backends.of(i),
                with_state,
                *start,
            )?;
        }
        if written > 0 {
            cadence.measured(written, t0.elapsed().as_secs_f64());
        }
        Ok(())
    }
}

/// The loop of docs/design.md §D for a group of runs of one config (one run, or `--batch-seeds`
/// seeds); one result per run.
pub(super) fn run_group(
    runs: Vec<(TrainConfig, PathBuf)>,
    progress: Progress,
    start_how: Start,
) -> anyhow::Result<Vec<anyhow::Result<Summary>>> {
    if let Some((cfg, _)) = runs.first() {
        for w in cfg.warnings() {
            eprintln!("warning: {w}");
        }
    }
    let (mut g, backend_line) = Group::open(runs, &start_how)?;
    let resumable = g.backends.first().can_save_state();
    if progress.opening_line() {
        let resumed = matches!(start_how, Start::Resume);
        crate::say!("{}", g.opening_line(&backend_line, resumed, resumable));
    }
    for i in 0..g.slots.len() {
        g.backends.set_weights(i, &g.learner.acting_weights(i)?)?;
    }
    let total = g.cfg.total_steps;
    let mut reporter = Reporter::new(progress, total);
    let mut interrupted: Option<i32> = None;
    loop {
        let live = g.live();
        // The live runs move in step: they share the counters that steer the loop.
        let Some(lead) = live.iter().position(|&l| l) else {
            break;
        };
        let u = g.slots[lead].st.pending_updates;
        g.learner
            .set_progress(g.slots[lead].st.env_steps as f64 / total as f64);
        g.update_and_collect(u, &live)?;
        let (evaluated, eps_now) = g.push_evaluate_record(u, &live)?;
        interrupted = interrupt::requested();
        if evaluated || interrupted.is_some() {
            g.save(&live, lead, interrupted.is_some())?;
        }
        let status = group_status(&g.slots, &eps_now, g.learner.updates());
        let lead = &g.slots[lead];
        let wall = lead.wall(g.start);
        reporter.update(
            lead.st.env_steps.min(total),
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

    let Group {
        slots,
        mut learner,
        policy,
        backends,
        start,
        ..
    } = g;
    let mut ending = Ending {
        learner: learner.as_mut(),
        policy: &policy,
        backend: backends.first(),
        interrupted,
        resumable,
        start,
    };
    Ok(slots
        .into_iter()
        .enumerate()
        .map(|(i, slot)| ending.finish(slot, i))
        .collect())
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

/// What the runs of a group share once its loop has ended: the learner and backend they ran on,
/// why the loop stopped, and the group's clock.
struct Ending<'a> {
    learner: &'a mut dyn Learner,
    policy: &'a Policy,
    backend: &'a dyn Backend,
    /// The signal that stopped the loop, if one did.
    interrupted: Option<i32>,
    resumable: bool,
    start: Instant,
}

impl Ending<'_> {
    /// After the loop, for run `i`: the final evaluation (the parameters training ended with,
    /// unless the last iteration just evaluated them, or training failed or was interrupted),
    /// the files, `summary.json`, and the run's result.
    fn finish(&mut self, mut slot: Slot, i: usize) -> anyhow::Result<Summary> {
        let learner: &mut dyn Learner = &mut *self.learner;
        let (policy, backend, start) = (self.policy, self.backend, self.start);
        let failure = match slot.end.take() {
            Some(End::Error(e)) => return Err(e),
            Some(End::Failed(m)) => Some(m),
            None => None,
        };
        let interrupted = self.interrupted.filter(|_| failure.is_none());
        let finished = failure.is_none() && interrupted.is_none();
        let last_eval_steps = slot.rec.results.last().map(|(s, _, _)| *s);
        if finished && last_eval_steps != Some(slot.st.env_steps) && learner.updates() > 0 {
            slot.evaluate(policy, learner, i, start)?;
            let mean = slot.st.last_eval;
            slot.rec.set_last_eval_return(mean);
            learner.save_checkpoint(i, &slot.dir.join(CHECKPOINT_FILE))?;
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
                continue_with: self
                    .resumable
                    .then(|| format!("vec-train --resume {}", dir.display())),
            }
            .into());
        }
        Ok(summary)
    }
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
