//! Training configs: TOML files (`configs/*.toml`), strict. An unknown key, a wrong type or an
//! out-of-range value is one message naming the field, the allowed range and the file (CLI exit
//! code 2), before anything is written.

use crate::agents::ddpg::DdpgConfig;
use crate::agents::dqn::DqnConfig;
use crate::agents::Algorithm;
use crate::backend::BackendChoice;
use crate::envs::{acrobot::RewardKind, EnvId, EnvOptions, Precision};
use crate::explore::StrategyConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Why a config could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config `{path}`: {cause}")]
    Io { path: String, cause: std::io::Error },
    /// Unknown key, wrong type, malformed TOML (the message names the key and its line).
    #[error("config `{path}`: {message}")]
    Parse { path: String, message: String },
    /// A value outside its allowed range.
    #[error("config `{path}`: {message}")]
    Invalid { path: String, message: String },
}

/// The first line where two config texts differ, as `(line of a, line of b)` trimmed; `None`
/// when one is the other's start (or they are equal).
pub fn first_difference<'a>(a: &'a str, b: &'a str) -> Option<(&'a str, &'a str)> {
    a.lines()
        .zip(b.lines())
        .find(|(x, y)| x != y)
        .map(|(x, y)| (x.trim(), y.trim()))
}

/// A TOML error as one line, `line L, column C: message` (toml's own text draws the offending
/// line across several lines).
pub fn toml_error_line(text: &str, e: &toml::de::Error) -> String {
    let mut message = e.message().trim_end().replace('\n', " ");
    // The text the error points at, where the message does not already quote it: a duplicate
    // key's message is only "duplicate key".
    if let Some(at) = e.span().and_then(|span| text.get(span)) {
        let at = at.trim();
        let bare = at.trim_matches(|c| c == '"' || c == '\'');
        if !at.is_empty() && at.len() <= 60 && !at.contains('\n') && !message.contains(bare) {
            message = format!("{message} `{at}`");
        }
    }
    match error_place(text, e) {
        Some((line, column)) => format!("line {line}, column {column}: {message}"),
        None => message,
    }
}

/// The line and column (from 1) where a TOML error points, if it does.
fn error_place(text: &str, e: &toml::de::Error) -> Option<(usize, usize)> {
    let before = e.span().and_then(|span| text.get(..span.start))?;
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    Some((line, column))
}

/// The `[strategy]` key an error is about, where toml can only point at the table: the table is
/// an internally tagged enum, which serde reads as a whole, so its errors lose the key and its
/// line. Each key is tried alone beside `strategy = "…"` (the variant's defaults fill the rest), in
/// the order the file writes them; the first that fails is named, with its line.
fn strategy_key_error(text: &str, file: &toml::Table, e: &toml::de::Error) -> Option<String> {
    let table = file.get("strategy")?.as_table()?;
    let header = text
        .lines()
        .position(|l| l.trim_start().starts_with("[strategy]"))?;
    if error_place(text, e)?.0 != header + 1 {
        return None;
    }
    let name = table.get("strategy")?.clone();
    let line_of = |key: &str| {
        text.lines()
            .enumerate()
            .skip(header + 1)
            .take_while(|(_, l)| !l.trim_start().starts_with('['))
            .find(|(_, l)| {
                l.trim_start()
                    .strip_prefix(key)
                    .is_some_and(|rest| rest.trim_start().starts_with('='))
            })
            .map(|(i, _)| i + 1)
    };
    let mut keys: Vec<(Option<usize>, &String)> = table
        .keys()
        .filter(|k| k.as_str() != "strategy")
        .map(|k| (line_of(k), k))
        .collect();
    keys.sort_by_key(|(line, _)| line.unwrap_or(usize::MAX));
    keys.into_iter().find_map(|(line, key)| {
        let mut alone = toml::Table::new();
        alone.insert("strategy".into(), name.clone());
        alone.insert(key.clone(), table[key].clone());
        let why = toml::Value::Table(alone)
            .try_into::<crate::explore::StrategyConfig>()
            .err()?;
        let message = why.message().trim_end().replace('\n', " ");
        Some(match line {
            Some(l) => format!("line {l}: [strategy] {key}: {message}"),
            None => format!("[strategy] {key}: {message}"),
        })
    })
}

/// A config file's path as messages name it, and its text.
fn read_config_file(path: &Path) -> Result<(String, String), ConfigError> {
    let p = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((p, text)),
        Err(cause) => Err(ConfigError::Io { path: p, cause }),
    }
}

/// ε-greedy keys of which one would be ignored: `epsilon` is the fixed ε and `epsilon_start` /
/// `epsilon_end` the schedule's ends, and `decay_steps` picks one of the two (Eq. 1's ε fixed or
/// decayed), so a file that sets the other side meant something it would not get. A key at its
/// default value sets nothing: a run folder's `config.toml` writes every key, the unused side at
/// its default, and is a config a user may train from again.
fn epsilon_schedule_conflict(file: &toml::Table) -> Option<String> {
    use crate::explore::defaults;
    let s = file.get("strategy")?.as_table()?;
    if s.get("strategy")?.as_str()? != "epsilon-greedy" {
        return None;
    }
    let decays = s
        .get("decay_steps")
        .and_then(|v| v.as_integer())
        .is_some_and(|d| d > 0);
    let set = |key: &str, default: f32| {
        s.get(key).is_some_and(|v| {
            let x = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
            x.is_none_or(|x| x as f32 != default)
        })
    };
    let ends: Vec<&str> = [
        ("epsilon_start", defaults::one()),
        ("epsilon_end", defaults::epsilon_end()),
    ]
    .into_iter()
    .filter(|(k, d)| set(k, *d))
    .map(|(k, _)| k)
    .collect();
    if !decays && !ends.is_empty() {
        return Some(format!(
            "[strategy] {} set the ε schedule, which runs only with decay_steps > 0; set \
             decay_steps, or leave them out for the fixed `epsilon`",
            ends.join(" and ")
        ));
    }
    if decays && set("epsilon", defaults::epsilon()) {
        return Some(
            "[strategy] epsilon is the fixed ε, and decay_steps > 0 runs the schedule \
             epsilon_start → epsilon_end instead; give one of the two"
                .into(),
        );
    }
    None
}

/// One training run, as a TOML file describes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Gymnasium id (`Acrobot-v1`, `LunarLander-v3`).
    pub env: String,
    /// Acrobot reward (method.md §4): `gymnasium` (default) or `paper-height`.
    #[serde(default)]
    pub reward: RewardKind,
    /// TimeLimit: truncate an episode after this many steps (Gymnasium's `max_episode_steps`);
    /// absent: the env's registered limit (Acrobot-v1 500, LunarLander-v3 1000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_episode_steps: Option<u32>,
    /// Env arithmetic on the CPU backend: `f32` (the shader's) or `f64` (Gymnasium's).
    #[serde(default = "default_precision")]
    pub precision: String,
    /// Parallel training instances (default 1024).
    #[serde(default = "default_num_envs")]
    pub num_envs: usize,
    /// Master seed of every random stream (default 0).
    #[serde(default)]
    pub seed: u64,
    /// Env steps of all instances together. Left out: the budget of the env's shipped configs
    /// ([`default_total_steps`]).
    #[serde(default)]
    pub total_steps: u64,
    #[serde(default)]
    pub backend: BackendChoice,
    /// Threads candle's matmuls use (RAYON_NUM_THREADS); the env collection runs beside them.
    #[serde(default = "default_learner_threads")]
    pub learner_threads: usize,
    /// Overlap the next collect with the current updates (acting weights one iteration old).
    #[serde(default = "default_true")]
    pub pipeline: bool,
    /// Greedy evaluation: episodes per evaluation (paper: 50).
    #[serde(default = "default_eval_episodes")]
    pub eval_episodes: usize,
    /// Evaluate after this many completed training episodes (all instances; paper: 100).
    #[serde(default = "default_eval_every_episodes")]
    pub eval_every_episodes: u64,
    /// Also (or instead, with `eval_every_episodes = 0`) evaluate every this many env steps.
    #[serde(default)]
    pub eval_every_steps: u64,
    /// "Converged score" = mean of the last this many evaluations (method.md §4).
    #[serde(default = "default_converged_evals")]
    pub converged_evals: usize,
    /// Exploration strategy and its parameters (`strategy = "rbe-softmax"`, …). Left out:
    /// RBE-Softmax with the paper's parameters.
    #[serde(default = "default_strategy")]
    pub strategy: StrategyConfig,
    /// `dqn` (discrete actions) or `ddpg` (continuous). Absent: `ddpg` if the file has a
    /// `[ddpg]` table or the env's actions are continuous, else `dqn`; [`TrainConfig::parse`]
    /// fills it in.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub algorithm: Option<Algorithm>,
    /// The DQN learner's table (absent: its defaults, when the algorithm is DQN).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dqn: Option<DqnConfig>,
    /// The DDPG learner's table (absent: its defaults, when the algorithm is DDPG).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ddpg: Option<DdpgConfig>,
}

/// The largest n of n-step returns: each instance queues n steps, and a longer sum of rewards is
/// mostly the behaviour policy's, not a TD target.
pub const MAX_N_STEP: usize = 100;

/// Whether a value is its type's default (0, 0.0, false): for a key that is off at that value, left
/// out of a written config, so configs and resume states written before it existed read the same.
pub fn is_default<T: Default + PartialEq>(x: &T) -> bool {
    *x == T::default()
}

/// Whether a count whose default is 1 (`n_step`, `policy_delay`) is at it: such a key is left out
/// of a written config, so configs and resume states written before it existed read the same.
pub fn is_one(n: &usize) -> bool {
    *n == 1
}

/// How a learning rate with an `_end` value moves from its start to its end over a run
/// (`learning_rate_schedule` in `[dqn]` and `[ddpg]`; docs/method.md §3, "Learning-rate
/// schedule").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LrSchedule {
    /// lr0 + f·(end − lr0) at run progress f.
    #[default]
    Linear,
    /// end + (lr0 − end)·(1 + cos πf)/2 (Loshchilov & Hutter 2017 without restarts): near lr0
    /// for longer at the start and near `end` for longer at the finish.
    Cosine,
}

/// A schedule other than the linear default shapes the decay to an `_end` rate; without one
/// the rate is constant and the key would be left unused (refused, as ε-greedy's unused keys are).
pub fn check_schedule_has_end(
    table: &str,
    schedule: LrSchedule,
    has_end: bool,
) -> Result<(), String> {
    match schedule {
        LrSchedule::Cosine if !has_end => Err(format!(
            "{table}.learning_rate_schedule = \"cosine\" shapes the decay to a learning_rate_end, \
             and none is set (the rate stays constant); set an end rate, or leave the schedule out"
        )),
        _ => Ok(()),
    }
}

impl LrSchedule {
    /// Whether this is the linear default (left out of a written config, so configs and resume
    /// states written before the key existed read the same).
    pub fn is_linear(&self) -> bool {
        *self == LrSchedule::Linear
    }

    /// The rate at run progress `frac` (clamped to [0, 1]) from `lr0` to `end`; `lr0` throughout
    /// without an end.
    pub fn at(self, lr0: f64, end: Option<f64>, frac: f64) -> f64 {
        let Some(end) = end else { return lr0 };
        let f = frac.clamp(0.0, 1.0);
        match self {
            LrSchedule::Linear => (1.0 - f) * lr0 + f * end,
            LrSchedule::Cosine => {
                end + (lr0 - end) * 0.5 * (1.0 + (std::f64::consts::PI * f).cos())
            }
        }
    }
}

/// The network whose argmax acts and is evaluated (docs/method.md §3, "Acting network").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActingNetwork {
    #[default]
    Online,
    /// The Polyak-averaged target: the minibatch noise of single updates averaged out, so near-tied
    /// actions do not flip the greedy policy from one update to the next.
    Target,
}

impl ActingNetwork {
    /// The checkpoint entry holding these weights (`eval.rs: save_checkpoint`).
    pub fn checkpoint_prefix(self) -> &'static str {
        match self {
            ActingNetwork::Online => "q",
            ActingNetwork::Target => "target",
        }
    }

    /// DDPG's checkpoint entries of the actor and the critic these are.
    pub fn actor_critic_prefixes(self) -> (&'static str, &'static str) {
        match self {
            ActingNetwork::Online => ("actor", "critic"),
            ActingNetwork::Target => ("actor_target", "critic_target"),
        }
    }

    /// Whether this is the default (left out of a written `[ddpg]` table, so configs and resume
    /// states written before DDPG had the choice read the same).
    pub fn is_online(&self) -> bool {
        *self == ActingNetwork::Online
    }
}

/// What the training loop needs from either learner's table: the keys `[dqn]` and `[ddpg]` share,
/// checked and turned into U here for both.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopParams {
    pub rollout_steps: usize,
    pub buffer_size: usize,
    pub learning_starts: usize,
    pub batch_size: usize,
    pub gamma: f32,
    /// n of the n-step returns (1: one-step TD targets; docs/method.md §3, "n-step returns").
    pub n_step: usize,
    /// The table's `updates_per_collect` (exclusive with `replay_ratio`).
    pub updates_per_collect: Option<usize>,
    /// The table's `replay_ratio`: sampled transitions per collected transition.
    pub replay_ratio: Option<f64>,
    /// U when the table sets neither.
    pub default_updates: Updates,
}

/// U, the gradient updates after each collect.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Updates {
    /// A fixed number per collect.
    PerCollect(usize),
    /// round(ratio · rows / batch), at least 1: each collected transition sampled `ratio` times
    /// on average.
    Ratio(f64),
}

impl LoopParams {
    /// Range checks of the shared keys; the message names the field as `<table>.<field>`.
    pub fn validate(&self, table: &str) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(format!("{table}.gamma = {} is outside [0, 1]", self.gamma));
        }
        if !(1..=MAX_N_STEP).contains(&self.n_step) {
            return Err(format!(
                "{table}.n_step = {} is outside 1..={MAX_N_STEP} (1 = one-step TD targets)",
                self.n_step
            ));
        }
        for (name, v) in [
            ("batch_size", Some(self.batch_size)),
            ("buffer_size", Some(self.buffer_size)),
            ("rollout_steps", Some(self.rollout_steps)),
            ("updates_per_collect", self.updates_per_collect),
        ] {
            if v == Some(0) {
                return Err(format!("{table}.{name} = 0 must be ≥ 1"));
            }
        }
        if self.buffer_size < self.batch_size {
            return Err(format!(
                "{table}.buffer_size = {} is smaller than {table}.batch_size = {}; it must be ≥ \
                 batch_size",
                self.buffer_size, self.batch_size
            ));
        }
        // Updates wait for the buffer to hold `learning_starts` rows, which it never does past
        // its capacity: the run would only collect.
        if self.learning_starts > self.buffer_size {
            return Err(format!(
                "{table}.learning_starts = {} is more than {table}.buffer_size = {}: the buffer \
                 never holds that many rows, so no update would run",
                self.learning_starts, self.buffer_size
            ));
        }
        match (self.updates_per_collect, self.replay_ratio) {
            (Some(_), Some(_)) => Err(format!(
                "{table}.updates_per_collect and {table}.replay_ratio are exclusive; set one"
            )),
            (None, Some(r)) if !(r > 0.0 && r.is_finite()) => Err(format!(
                "{table}.replay_ratio = {r} must be a finite number > 0"
            )),
            _ => Ok(()),
        }
    }

    /// U for a collect of `rows` transitions.
    pub fn updates_for(&self, rows: usize) -> usize {
        let how = match (self.updates_per_collect, self.replay_ratio) {
            (Some(u), _) => Updates::PerCollect(u),
            (None, Some(r)) => Updates::Ratio(r),
            (None, None) => self.default_updates,
        };
        match how {
            Updates::PerCollect(u) => u,
            Updates::Ratio(r) => {
                ((r * rows as f64 / self.batch_size as f64).round() as usize).max(1)
            }
        }
    }
}

/// A learner setting written as a TOML float (f64) that the learner computes with in f32 (a
/// learning rate, a Huber δ, Adam's ε): a finite number > 0 whose f32 is neither 0 nor infinite,
/// since one that rounds to 0 or overflows turns the first update's loss into NaN.
pub fn check_positive_f32(name: &str, v: f64) -> Result<(), String> {
    if !(v > 0.0 && v.is_finite()) {
        return Err(format!("{name} = {v} must be a finite number > 0"));
    }
    let x = v as f32;
    if x.is_infinite() || x < f32::MIN_POSITIVE {
        return Err(format!(
            "{name} = {v:e} is outside the learner's f32 range ({:e} to {:e})",
            f32::MIN_POSITIVE,
            f32::MAX
        ));
    }
    Ok(())
}

/// The largest run seed: 2^63 − 1, the largest integer TOML holds, so that the run's own
/// `config.toml` reads back (a larger u64 was written and then refused by `report`).
pub const MAX_SEED: u64 = i64::MAX as u64;

/// The most gradient updates one collect may ask for (`TrainConfig::validate`).
pub const MAX_UPDATES_PER_COLLECT: usize = 1 << 16;

/// The longest time limit a run may set: 200 times Acrobot-v1's, 100 times the landers'. An
/// evaluation of episodes that long takes seconds on the CPU; the wait of a signal is bounded.
pub const MAX_EPISODE_STEPS: u32 = 100_000;

/// The most candle threads a learner may ask for.
pub const MAX_LEARNER_THREADS: usize = 256;

fn default_num_envs() -> usize {
    1024
}

fn default_strategy() -> StrategyConfig {
    StrategyConfig::RbeSoftmax(Default::default())
}

/// The env-step budget a config without `total_steps` gets: that of the env's shipped configs
/// (Acrobot-v1 12 M as Table 1's, the landers 30 M as Table 2's; docs/method.md §4).
pub fn default_total_steps(env: EnvId) -> u64 {
    match env {
        EnvId::Acrobot => 12_000_000,
        EnvId::LunarLander | EnvId::LunarLanderContinuous => 30_000_000,
    }
}

fn default_precision() -> String {
    "f32".into()
}
fn default_learner_threads() -> usize {
    1
}
fn default_true() -> bool {
    true
}
fn default_eval_episodes() -> usize {
    50
}
fn default_eval_every_episodes() -> u64 {
    100
}
fn default_converged_evals() -> usize {
    5
}

/// The CLI's overrides (`None` = keep the config's value).
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    pub envs: Option<usize>,
    pub seed: Option<u64>,
    pub total_steps: Option<u64>,
    pub strategy: Option<String>,
    pub backend: Option<BackendChoice>,
}

impl TrainConfig {
    /// Read and parse a TOML file (not yet validated).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let (p, text) = read_config_file(path)?;
        Self::parse(&p, &text)
    }

    /// `load` for a file a user wrote (`--config`, `--configs`), which is also refused where it
    /// sets keys the run would leave unused (`epsilon_schedule_conflict`). A run folder's
    /// `config.toml` writes every key out, the unused ones too, and is read with `load`.
    pub fn load_user(path: &Path) -> Result<Self, ConfigError> {
        let (p, text) = read_config_file(path)?;
        Self::parse_user(&p, &text)
    }

    /// `parse` with `load_user`'s check.
    pub fn parse_user(path: &str, text: &str) -> Result<Self, ConfigError> {
        let c = Self::parse(path, text)?;
        let table = text.parse::<toml::Table>().ok();
        if let Some(message) = table.as_ref().and_then(epsilon_schedule_conflict) {
            return Err(ConfigError::Invalid {
                path: path.to_string(),
                message,
            });
        }
        Ok(c)
    }

    /// Parse TOML text and fill in the algorithm and its table where the file leaves them out.
    pub fn parse(path: &str, text: &str) -> Result<Self, ConfigError> {
        let table = text.parse::<toml::Table>().ok();
        // serde's words for a `strategy = "…"` at the top ("internally tagged enum") name a
        // Rust type; say where the key goes instead.
        if table
            .as_ref()
            .and_then(|t| t.get("strategy"))
            .is_some_and(|v| !v.is_table())
        {
            return Err(ConfigError::Parse {
                path: path.to_string(),
                message: "`strategy` is a table: write `[strategy]` on a line of its own and \
                          `strategy = \"…\"` under it, with the strategy's other keys"
                    .into(),
            });
        }
        let mut c: Self = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_string(),
            message: table
                .as_ref()
                .and_then(|t| strategy_key_error(text, t, &e))
                .unwrap_or_else(|| toml_error_line(text, &e)),
        })?;
        // `total_steps` has a per-env default; an explicit 0 stays 0 (and `validate` names it).
        let left_out = c.total_steps == 0
            && !table
                .as_ref()
                .is_some_and(|t| t.contains_key("total_steps"));
        if left_out {
            if let Ok(env) = EnvId::parse(&c.env) {
                c.total_steps = default_total_steps(env);
            }
        }
        let algorithm = c.algorithm.unwrap_or_else(|| {
            let continuous = EnvId::parse(&c.env)
                .map(|e| e.action_space().as_box().is_some())
                .unwrap_or(false);
            if c.ddpg.is_some() || (continuous && c.dqn.is_none()) {
                Algorithm::Ddpg
            } else {
                Algorithm::Dqn
            }
        });
        c.algorithm = Some(algorithm);
        match algorithm {
            Algorithm::Dqn if c.ddpg.is_none() => {
                c.dqn.get_or_insert_with(DqnConfig::default);
            }
            Algorithm::Ddpg if c.dqn.is_none() => {
                c.ddpg.get_or_insert_with(DdpgConfig::default);
            }
            _ => {} // both tables: an error `validate` names
        }
        Ok(c)
    }

    /// The learner that trains this config.
    pub fn algorithm(&self) -> Algorithm {
        self.algorithm.unwrap_or(Algorithm::Dqn)
    }

    /// The `[dqn]` table (its defaults where the file has none).
    pub fn dqn(&self) -> DqnConfig {
        self.dqn.clone().unwrap_or_default()
    }

    /// The `[ddpg]` table (its defaults where the file has none).
    pub fn ddpg(&self) -> DdpgConfig {
        self.ddpg.clone().unwrap_or_default()
    }

    /// The loop's parameters from the active learner's table.
    pub fn loop_params(&self) -> LoopParams {
        match self.algorithm() {
            Algorithm::Dqn => self.dqn().loop_params(),
            Algorithm::Ddpg => self.ddpg().loop_params(),
        }
    }

    /// What a valid config will not do that its user may expect, one line each (printed before
    /// the run starts): a budget that never reaches `learning_starts`, or that ends with the
    /// collect which reaches it, collects only.
    pub fn warnings(&self) -> Vec<String> {
        let table = self.algorithm().name();
        let lp = self.loop_params();
        let starts = lp.learning_starts as u64;
        let mut w = Vec::new();
        let per_collect = self.steps_per_collect().max(1);
        let collects = self.total_steps.div_ceil(per_collect);
        // The updates a collect earns run beside the next collect (docs/design.md §D), once
        // the buffer holds `learning_starts` rows (at least one).
        let filled_by = starts.max(1).div_ceil(per_collect);
        if self.total_steps <= starts {
            w.push(format!(
                "total_steps = {} is not more than {table}.learning_starts = {starts}: the run \
                 only collects, with no gradient update and no evaluation",
                self.total_steps
            ));
        } else if collects <= filled_by {
            w.push(format!(
                "total_steps = {} is {collects} collect(s) of num_envs × rollout_steps = \
                 {per_collect} env steps, and the updates a collect earns run beside the next \
                 one: the run only collects, with no gradient update and no evaluation (it \
                 needs at least {} env steps)",
                self.total_steps,
                (filled_by + 1) * per_collect
            ));
        }
        w
    }

    /// Env steps of one collect, all instances: `num_envs × rollout_steps`.
    pub fn steps_per_collect(&self) -> u64 {
        (self.num_envs as u64).saturating_mul(self.loop_params().rollout_steps as u64)
    }

    /// Rows the replay buffer holds: `buffer_size`, or fewer where the run collects fewer
    /// (`total_steps` rounded up to whole collects of `rollout_steps` steps of every instance):
    /// a buffer that never wraps samples the same, and memory is not reserved for rows that
    /// never come.
    pub fn replay_capacity(&self) -> usize {
        let lp = self.loop_params();
        let per_collect = self.steps_per_collect();
        let collected = self
            .total_steps
            .div_ceil(per_collect.max(1))
            .saturating_mul(per_collect);
        usize::try_from(collected).map_or(lp.buffer_size, |c| lp.buffer_size.min(c))
    }

    /// U, the gradient updates after a collect of `rows` transitions.
    pub fn updates_for(&self, rows: usize) -> usize {
        self.loop_params().updates_for(rows)
    }

    /// The resolved config as TOML (written to `runs/<name>/config.toml`).
    pub fn to_toml(&self) -> anyhow::Result<String> {
        Ok(toml::to_string(self)?)
    }

    /// Apply CLI flags. `--strategy NAME` keeps the config's parameters when the names agree,
    /// and takes the paper's parameters for NAME otherwise.
    pub fn apply(&mut self, o: &Overrides, path: &str) -> Result<(), ConfigError> {
        if let Some(n) = o.envs {
            self.num_envs = n;
        }
        if let Some(s) = o.seed {
            self.seed = s;
        }
        if let Some(t) = o.total_steps {
            self.total_steps = t;
        }
        if let Some(b) = o.backend {
            self.backend = b;
        }
        if let Some(name) = &o.strategy {
            if name != self.strategy.name() {
                self.strategy = StrategyConfig::paper_default(name).map_err(|message| {
                    ConfigError::Invalid {
                        path: path.to_string(),
                        message: format!("--strategy: {message}"),
                    }
                })?;
            }
        }
        Ok(())
    }

    /// Range checks over every field; the first problem is the message.
    pub fn validate(&self, path: &str) -> Result<(), ConfigError> {
        let invalid = |message: String| ConfigError::Invalid {
            path: path.to_string(),
            message,
        };
        let env = EnvId::parse(&self.env).map_err(|e| invalid(format!("env: {e}")))?;
        if self.seed > MAX_SEED {
            return Err(invalid(format!(
                "seed = {} is above {MAX_SEED} (2^63 − 1), the largest integer a TOML file \
                 holds: the run's config.toml could not be read back",
                self.seed
            )));
        }
        if self.reward == RewardKind::PaperHeight && env != EnvId::Acrobot {
            return Err(invalid(format!(
                "reward = \"paper-height\" is the paper's Acrobot reward; {env} has only its \
                 own (leave `reward` out)"
            )));
        }
        let continuous = env.action_space().as_box().is_some();
        let algorithm = self.algorithm();
        match (algorithm, continuous) {
            (Algorithm::Dqn, true) => {
                return Err(invalid(format!(
                    "algorithm = \"dqn\" needs a discrete env (Acrobot-v1, LunarLander-v3), but env = {env} has continuous actions; use algorithm = \"ddpg\""
                )))
            }
            (Algorithm::Ddpg, false) => {
                return Err(invalid(format!(
                    "algorithm = \"ddpg\" needs a continuous env (LunarLanderContinuous-v3), but env = {env} has discrete actions; use algorithm = \"dqn\""
                )))
            }
            _ => {}
        }
        match (algorithm, self.dqn.is_some(), self.ddpg.is_some()) {
            (Algorithm::Dqn, _, true) => {
                return Err(invalid(
                    "a [ddpg] table is given but algorithm = \"dqn\"; remove one".into(),
                ))
            }
            (Algorithm::Ddpg, true, _) => {
                return Err(invalid(
                    "a [dqn] table is given but algorithm = \"ddpg\"; remove one".into(),
                ))
            }
            _ => {}
        }
        let precision = self
            .precision
            .parse::<Precision>()
            .map_err(|e| invalid(format!("precision: {e}")))?;
        env.check_precision(precision)
            .map_err(|m| invalid(format!("precision = \"f64\": {m}; leave `precision` out")))?;
        if self.num_envs == 0 {
            return Err(invalid("num_envs = 0 must be ≥ 1 (--envs)".into()));
        }
        if self.max_episode_steps == Some(0) {
            return Err(invalid("max_episode_steps = 0 must be ≥ 1".into()));
        }
        if let Some(limit) = self.max_episode_steps.filter(|&l| l > MAX_EPISODE_STEPS) {
            return Err(invalid(format!(
                "max_episode_steps = {limit} is more than {MAX_EPISODE_STEPS}: an evaluation \
                 plays its episodes to their end, and a stop signal (Ctrl-C, Slurm's SIGTERM) \
                 waits for it"
            )));
        }
        if self.total_steps == 0 {
            return Err(invalid("total_steps = 0 must be ≥ 1".into()));
        }
        if !(1..=MAX_LEARNER_THREADS).contains(&self.learner_threads) {
            return Err(invalid(format!(
                "learner_threads = {} is outside 1..={MAX_LEARNER_THREADS}",
                self.learner_threads
            )));
        }
        if !(1..=crate::eval::MAX_EVAL_EPISODES).contains(&self.eval_episodes) {
            return Err(invalid(format!(
                "eval_episodes = {} is outside 1..={} (an evaluation plays its episodes at once, \
                 one instance each)",
                self.eval_episodes,
                crate::eval::MAX_EVAL_EPISODES
            )));
        }
        if self.converged_evals == 0 {
            return Err(invalid("converged_evals = 0 must be ≥ 1".into()));
        }
        if matches!(self.strategy, StrategyConfig::Greedy) {
            return Err(invalid(
                "strategy = \"greedy\" does not explore; training needs epsilon-greedy, softmax, rbe-softmax or vdbe-softmax".into(),
            ));
        }
        if algorithm == Algorithm::Ddpg && matches!(self.strategy, StrategyConfig::VdbeSoftmax(_)) {
            return Err(invalid(
                "strategy = \"vdbe-softmax\" is not defined for DDPG (it adapts ε from discrete Q-values); use epsilon-greedy, softmax or rbe-softmax".into(),
            ));
        }
        self.strategy
            .validate()
            .map_err(|m| invalid(format!("strategy.{m}")))?;
        match algorithm {
            Algorithm::Dqn => self.dqn().validate().map_err(invalid)?,
            Algorithm::Ddpg => self.ddpg().validate().map_err(invalid)?,
        }
        if algorithm == Algorithm::Ddpg && self.strategy.tau().is_some() {
            // DDPG's Softmax picks among μ(s) and its perturbations (docs/method.md §2): with
            // no perturbation it only ever takes μ(s), which `greedy` is refused for above.
            let d = self.ddpg();
            if d.candidates < 2 || d.candidate_sigma == 0.0 {
                return Err(invalid(format!(
                    "ddpg.candidates = {} and candidate_sigma = {} leave the Softmax no action \
                     but μ(s), so the run would not explore; give at least 2 candidates and \
                     candidate_sigma > 0",
                    d.candidates, d.candidate_sigma
                )));
            }
        }
        // A stop signal (Ctrl-C, Slurm's SIGTERM before the time limit) is answered between
        // collects, after the collect's updates: a U far past any run's would keep it waiting.
        let lp = self.loop_params();
        let u = lp.updates_for(self.num_envs.saturating_mul(lp.rollout_steps));
        if u > MAX_UPDATES_PER_COLLECT {
            return Err(invalid(format!(
                "{}.updates_per_collect (or replay_ratio) gives {u} gradient updates per collect, \
                 more than {MAX_UPDATES_PER_COLLECT}: a stop signal waits for a collect's updates \
                 to end, so set fewer",
                algorithm.name()
            )));
        }
        Ok(())
    }

    pub fn env_id(&self) -> EnvId {
        EnvId::parse(&self.env).unwrap_or(EnvId::Acrobot)
    }

    pub fn env_options(&self) -> EnvOptions {
        EnvOptions {
            precision: self.precision.parse().unwrap_or_default(),
            acrobot_reward: self.reward,
            max_episode_steps: self.max_episode_steps,
            ..EnvOptions::default()
        }
    }
}

/// `configs/default.toml`, found beside the executable's crate or in the working directory.
pub fn default_config_path() -> PathBuf {
    let cwd = PathBuf::from("configs/default.toml");
    if cwd.exists() {
        return cwd;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/default.toml")
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = r#"
env = "Acrobot-v1"
num_envs = 8
seed = 1
total_steps = 1000
[strategy]
strategy = "rbe-softmax"
tau = 5.0
[dqn]
hidden = [64, 64]
learning_rate = 1e-3
gamma = 0.99
batch_size = 64
buffer_size = 1000
learning_starts = 100
rollout_steps = 4
updates_per_collect = 2
target_update = 100
huber_delta = 1.0
max_grad_norm = 10.0
double_dqn = false
"#;

    /// Both schedules start at lr0 and end at `end`, meet halfway; cosine stays above the line
    /// in the first half and below it in the second; no end, no schedule.
    #[test]
    fn learning_rate_schedules_run_from_the_start_rate_to_the_end_rate() {
        let (lr0, end) = (1e-3, 1e-5);
        for s in [LrSchedule::Linear, LrSchedule::Cosine] {
            assert_eq!(s.at(lr0, Some(end), 0.0), lr0);
            assert!((s.at(lr0, Some(end), 1.0) - end).abs() < 1e-18);
            assert_eq!(s.at(lr0, Some(end), 2.0), s.at(lr0, Some(end), 1.0));
            assert!((s.at(lr0, Some(end), 0.5) - (lr0 + end) / 2.0).abs() < 1e-15);
            assert_eq!(s.at(lr0, None, 0.7), lr0);
        }
        let (lin, cos) = (LrSchedule::Linear, LrSchedule::Cosine);
        assert!(cos.at(lr0, Some(end), 0.25) > lin.at(lr0, Some(end), 0.25));
        assert!(cos.at(lr0, Some(end), 0.9) < lin.at(lr0, Some(end), 0.9) / 3.0);

        let with =
            |v: &str| MIN.replace("[dqn]\n", &format!("[dqn]\nlearning_rate_schedule = {v}\n"));
        let c = TrainConfig::parse("c.toml", &with("\"cosine\"")).unwrap();
        assert_eq!(c.dqn().learning_rate_schedule, LrSchedule::Cosine);
        let e = TrainConfig::parse("c.toml", &with("\"step\""))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("learning_rate_schedule") || e.contains("step"),
            "{e}"
        );
        assert!(!e.contains('\n'), "one line: {e}");
    }

    #[test]
    fn minimal_config_parses_with_defaults_and_round_trips() {
        let c = TrainConfig::parse("min.toml", MIN).unwrap();
        c.validate("min.toml").unwrap();
        assert_eq!(c.eval_episodes, 50);
        assert_eq!(c.eval_every_episodes, 100);
        match &c.strategy {
            StrategyConfig::RbeSoftmax(p) => {
                assert_eq!((p.tau, p.tau_mt, p.tau_lt, p.theta), (5.0, 2.0, 2.0, 0.1))
            }
            o => panic!("{o:?}"),
        }
        let back = TrainConfig::parse("back", &c.to_toml().unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn strategy_override_takes_paper_defaults_for_another_name() {
        let mut c = TrainConfig::parse("min.toml", MIN).unwrap();
        let o = Overrides {
            strategy: Some("softmax".into()),
            envs: Some(3),
            ..Overrides::default()
        };
        c.apply(&o, "min.toml").unwrap();
        assert_eq!(c.strategy, StrategyConfig::Softmax { tau: 5.0 });
        assert_eq!(c.num_envs, 3);
        let bad = Overrides {
            strategy: Some("boltzmann".into()),
            ..Overrides::default()
        };
        let e = c.apply(&bad, "min.toml").unwrap_err().to_string();
        assert!(e.contains("unknown strategy `boltzmann`"), "{e}");
    }
}
