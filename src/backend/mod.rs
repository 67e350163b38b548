//! Backends that run the fused act-and-step loop (design.md §Data flow): for each of N instances,
//! K steps: obs → MLP forward → strategy → env step → exploration update → auto-reset → transition
//! into a rollout buffer of K × N rows. The trainer holds a `Box<dyn Backend>` and does not know
//! which one it has.
//!
//! `cpu` is the plain-Rust engine, `wgpu` the WGSL one; [`create`] picks one from
//! `--backend auto|wgpu|cpu` (design.md §Backends and fallback).

pub mod actor_critic;
pub mod cpu;
pub mod group;
pub mod mlp;
pub mod select;
pub mod wgpu;

pub use select::create;

use crate::envs::{EnvId, EnvOptions};
use crate::explore::StrategyConfig;

/// Which backend computes the rollouts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BackendChoice {
    /// wgpu if an adapter exists, else CPU (with one line saying why).
    #[default]
    Auto,
    Wgpu,
    Cpu,
}

impl BackendChoice {
    /// The name `--backend` and the configs spell it with.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Wgpu => "wgpu",
            Self::Cpu => "cpu",
        }
    }
}

impl std::str::FromStr for BackendChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [Self::Auto, Self::Wgpu, Self::Cpu]
            .into_iter()
            .find(|b| b.as_str() == s)
            .ok_or_else(|| format!("unknown backend `{s}` (expected auto, wgpu or cpu)"))
    }
}

/// Layer sizes of the acting MLP, e.g. `[6, 64, 64, 3]`: ReLU on hidden layers, linear output.
///
/// Flat weight layout (shared by candle's parameters, the Rust forward and `shaders/mlp.wgsl`):
/// for each layer l in order, W_l as `[out][in]` row-major (candle `Linear`'s weight layout),
/// then b_l `[out]`.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct MlpShape {
    pub sizes: Vec<usize>,
}

impl MlpShape {
    pub fn new(sizes: Vec<usize>) -> Self {
        Self { sizes }
    }
    /// `input` → each of `hidden` → `output`.
    /// The check every hidden-layer list passes (a config's `hidden` fields, `bench --hidden`):
    /// at least one layer, no width 0. `label` names the field, e.g. `dqn.hidden =`.
    pub fn check_hidden(label: &str, hidden: &[usize]) -> Result<(), String> {
        if hidden.is_empty() || hidden.contains(&0) {
            return Err(format!(
                "{label} {hidden:?} must list at least one layer width, each ≥ 1"
            ));
        }
        Ok(())
    }
    pub fn with_hidden(input: usize, hidden: &[usize], output: usize) -> Self {
        let mut sizes = Vec::with_capacity(hidden.len() + 2);
        sizes.push(input);
        sizes.extend_from_slice(hidden);
        sizes.push(output);
        Self { sizes }
    }
    pub fn input(&self) -> usize {
        self.sizes[0]
    }
    pub fn output(&self) -> usize {
        *self.sizes.last().expect("MlpShape has at least two sizes")
    }
    pub fn num_layers(&self) -> usize {
        self.sizes.len() - 1
    }
    /// Total f32 count of the flat weight vector; saturating, so that an absurd width still
    /// compares as too large in the memory checks instead of wrapping.
    pub fn num_params(&self) -> usize {
        self.sizes
            .windows(2)
            .map(|w| w[0].saturating_mul(w[1]).saturating_add(w[1]))
            .fold(0, usize::saturating_add)
    }
    /// (weight offset, bias offset) of layer `l` in the flat vector.
    pub fn offsets(&self, l: usize) -> (usize, usize) {
        let before: usize = self.sizes[..=l]
            .windows(2)
            .take(l)
            .map(|w| w[0] * w[1] + w[1])
            .sum();
        (before, before + self.sizes[l] * self.sizes[l + 1])
    }
}

/// How actions are chosen inside the fused loop.
#[derive(Clone, Debug, PartialEq)]
pub enum Policy {
    /// Uniform random actions (env-only benchmark, random baseline).
    Random,
    /// The acting MLP's Q-values fed to the exploration strategy (DQN, discrete actions).
    Mlp {
        shape: MlpShape,
        strategy: StrategyConfig,
    },
    /// DDPG's actor μ(s) and the critic that scores Softmax candidates (continuous actions).
    ActorCritic(ActorCritic),
}

impl Policy {
    /// Length of the flat weight vector `Backend::set_weights` takes (0 for `Random`).
    pub fn num_params(&self) -> usize {
        match self {
            Policy::Random => 0,
            Policy::Mlp { shape, .. } => shape.num_params(),
            // Saturating as `MlpShape::num_params` is, for the memory checks.
            Policy::ActorCritic(ac) => ac.actor.num_params().saturating_add(ac.critic.num_params()),
        }
    }

    /// The same networks acting greedily (argmax Q, or μ(s)): what evaluation runs.
    pub fn greedy(&self) -> Policy {
        match self {
            Policy::Random => Policy::Random,
            Policy::Mlp { shape, .. } => Policy::Mlp {
                shape: shape.clone(),
                strategy: StrategyConfig::Greedy,
            },
            Policy::ActorCritic(ac) => Policy::ActorCritic(ActorCritic {
                strategy: StrategyConfig::Greedy,
                action_noise: 0.0,
                ..ac.clone()
            }),
        }
    }

    /// The exploration strategy, if the policy has one.
    pub fn strategy(&self) -> Option<&StrategyConfig> {
        match self {
            Policy::Random => None,
            Policy::Mlp { strategy, .. } => Some(strategy),
            Policy::ActorCritic(ac) => Some(&ac.strategy),
        }
    }
}

/// The acting side of DDPG (docs/method.md §2). The flat weights are the actor's followed by the
/// critic's, each in the [`MlpShape`] layout; the actor's output goes through tanh and is scaled
/// to the env's action box.
#[derive(Clone, Debug, PartialEq)]
pub struct ActorCritic {
    /// obs → … → action_dim.
    pub actor: MlpShape,
    /// (obs ++ action) → … → 1.
    pub critic: MlpShape,
    pub strategy: StrategyConfig,
    /// |C(s)|: μ(s) and `candidates − 1` perturbations.
    pub candidates: usize,
    /// σ_c of the candidates' perturbations.
    pub candidate_sigma: f32,
    /// σ of the optional Gaussian noise on every acting action (0 = off).
    pub action_noise: f32,
}

/// Everything a backend needs to build its instances.
#[derive(Clone, Debug)]
pub struct BackendConfig {
    pub env: EnvId,
    pub env_options: EnvOptions,
    pub num_envs: usize,
    pub seed: u64,
    pub policy: Policy,
    /// Discount used for the TD error that VDBE adapts to.
    pub gamma: f32,
}

/// K × N transitions from one `collect` call; row r = t·N + i (step t of instance i).
#[derive(Clone, Debug, Default)]
pub struct Rollout {
    pub k: usize,
    pub n: usize,
    pub obs_dim: usize,
    /// 0 for a discrete action space, else the width of a continuous action.
    pub action_dim: usize,
    /// `[K·N × obs_dim]` the observation the action was chosen from.
    pub obs: Vec<f32>,
    /// `[K·N]` discrete action (empty for continuous actions).
    pub actions: Vec<u32>,
    /// `[K·N × action_dim]` continuous action (empty for discrete actions).
    pub actions_f32: Vec<f32>,
    pub rewards: Vec<f32>,
    /// `[K·N × obs_dim]` the observation the step produced (before auto-reset): bootstrap target.
    pub next_obs: Vec<f32>,
    pub terminated: Vec<u32>,
    pub truncated: Vec<u32>,
    /// Return and length of the episode that ended at this row (valid where done).
    pub episode_return: Vec<f32>,
    pub episode_length: Vec<u32>,
    /// ε in force when the action was chosen.
    pub epsilon: Vec<f32>,
}

impl Rollout {
    pub fn rows(&self) -> usize {
        self.k * self.n
    }
    pub fn done(&self, row: usize) -> bool {
        self.terminated[row] != 0 || self.truncated[row] != 0
    }

    /// Size every field for `rows` rows (keeps `k`, `n`, `obs_dim`, `action_dim`).
    pub fn resize(&mut self, rows: usize) {
        let (od, ad) = (self.obs_dim, self.action_dim);
        self.obs.resize(rows * od, 0.0);
        self.next_obs.resize(rows * od, 0.0);
        self.actions.resize(if ad == 0 { rows } else { 0 }, 0);
        self.actions_f32.resize(rows * ad, 0.0);
        self.rewards.resize(rows, 0.0);
        self.terminated.resize(rows, 0);
        self.truncated.resize(rows, 0);
        self.episode_return.resize(rows, 0.0);
        self.episode_length.resize(rows, 0);
        self.epsilon.resize(rows, 0.0);
    }
}

/// Counters of a [`Backend::run_steps`] call (the env-only benchmark's result).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    /// Env steps taken (all instances together).
    pub steps: u64,
    /// Episodes that ended during the call.
    pub episodes: u64,
    /// Sum of the returns and lengths of those episodes.
    pub return_sum: f64,
    pub length_sum: u64,
}

impl StepStats {
    pub fn add(&self, o: &StepStats) -> StepStats {
        StepStats {
            steps: self.steps + o.steps,
            episodes: self.episodes + o.episodes,
            return_sum: self.return_sum + o.return_sum,
            length_sum: self.length_sum + o.length_sum,
        }
    }

    /// The counters of one rollout.
    pub fn of_rollout(r: &Rollout) -> StepStats {
        let mut s = StepStats {
            steps: r.rows() as u64,
            ..StepStats::default()
        };
        for row in 0..r.rows() {
            if r.done(row) {
                s.episodes += 1;
                s.return_sum += r.episode_return[row] as f64;
                s.length_sum += r.episode_length[row] as u64;
            }
        }
        s
    }
}

/// The fused act-and-step engine, on the CPU or in WGSL compute shaders.
pub trait Backend {
    /// `"cpu"` or `"wgpu"`.
    fn name(&self) -> &'static str;
    /// The device it runs on, e.g. "llvmpipe (LLVM 15.0.7, 256 bits) (Vulkan, Cpu)".
    fn adapter(&self) -> String;
    fn env_id(&self) -> EnvId;
    fn num_envs(&self) -> usize;
    /// Upload new acting weights (flat layout of [`MlpShape`]).
    fn set_weights(&mut self, flat: &[f32]) -> anyhow::Result<()>;
    /// Run K steps on every instance and return the transitions (one readback on the GPU).
    fn collect(&mut self, k: usize) -> anyhow::Result<&Rollout>;
    /// Mean ε and mean Δr over instances now.
    fn exploration_stats(&mut self) -> anyhow::Result<(f32, f32)>;
    /// Run K steps on every instance without recording transitions (only counters cross back):
    /// the env-only benchmark. The same streams and state evolution as `collect`.
    fn run_steps(&mut self, k: usize) -> anyhow::Result<StepStats> {
        let r = self.collect(k)?;
        Ok(StepStats::of_rollout(r))
    }
    /// Write every instance's env and exploration state and the step counters: what
    /// [`Backend::load_state`] needs to continue exactly (`vec-train --resume`, docs/design.md
    /// §S). The acting weights are not part of it: the learner pushes them.
    fn save_state(&mut self, _w: &mut crate::snapshot::Writer) -> anyhow::Result<()> {
        anyhow::bail!(
            "the {} backend cannot save its instances' state for --resume yet; train with \
             --backend cpu to get resumable runs",
            self.name()
        )
    }
    /// Restore what `save_state` wrote, into a backend built from the same config.
    fn load_state(&mut self, _r: &mut crate::snapshot::Reader<'_>) -> anyhow::Result<()> {
        anyhow::bail!("the {} backend cannot resume a run yet", self.name())
    }
    /// Whether `save_state` works here.
    fn can_save_state(&self) -> bool {
        false
    }

    // A backend may hold the instances of several runs that differ only in their seeds, side
    // by side (`sweep --batch-seeds`, docs/design.md §M); run r is then, instance for instance
    // and stream for stream, what a backend of its seed alone holds. The methods above speak of
    // a backend of one run; the ones below name the run, and their defaults serve a backend that
    // holds one.

    /// Runs whose instances this backend holds (`num_envs` each).
    fn runs(&self) -> usize {
        1
    }
    /// Upload run `run`'s acting weights.
    fn set_run_weights(&mut self, run: usize, flat: &[f32]) -> anyhow::Result<()> {
        only_run(self.name(), self.runs(), run)?;
        self.set_weights(flat)
    }
    /// K steps of every instance of every run: one rollout per run, in run order.
    fn collect_runs(&mut self, k: usize) -> anyhow::Result<&[Rollout]> {
        Ok(std::slice::from_ref(self.collect(k)?))
    }
    /// Mean ε and mean Δr over run `run`'s instances.
    fn run_exploration_stats(&mut self, run: usize) -> anyhow::Result<(f32, f32)> {
        only_run(self.name(), self.runs(), run)?;
        self.exploration_stats()
    }
    /// What [`Backend::save_state`] writes for a backend of run `run`'s seed alone.
    fn save_run_state(
        &mut self,
        run: usize,
        w: &mut crate::snapshot::Writer,
    ) -> anyhow::Result<()> {
        only_run(self.name(), self.runs(), run)?;
        self.save_state(w)
    }
    /// Restore what `save_run_state` (or a backend of that run alone) wrote into run `run`.
    fn load_run_state(
        &mut self,
        run: usize,
        r: &mut crate::snapshot::Reader<'_>,
    ) -> anyhow::Result<()> {
        only_run(self.name(), self.runs(), run)?;
        self.load_state(r)
    }
}

/// What every backend checks of its config and its runs' seeds before building them: at least
/// one instance per run, no more than the RNG counter's 2^32, at least one seed, valid env
/// options. Returns N, the instances of each run.
pub(crate) fn check_runs(config: &BackendConfig, seeds: &[u64]) -> anyhow::Result<usize> {
    let n = config.num_envs;
    if n == 0 {
        anyhow::bail!(crate::envs::EnvError::ZeroEnvs(0));
    }
    if u32::try_from(n).is_err() {
        anyhow::bail!("--envs {n} is more than the 2^32 instances the RNG counter can name");
    }
    if seeds.is_empty() {
        anyhow::bail!("a backend needs at least one run's seed");
    }
    config.env_options.validate()?;
    Ok(n)
}

/// That a backend of `runs` runs holds one, for `what`, one of the methods that name no run.
pub(crate) fn single_run(runs: usize, what: &str) -> anyhow::Result<()> {
    anyhow::ensure!(
        runs == 1,
        "{what}: this backend holds {runs} runs; name the run"
    );
    Ok(())
}

/// That `run` names one of a backend's `runs` runs.
pub(crate) fn check_run(runs: usize, run: usize) -> anyhow::Result<()> {
    anyhow::ensure!(
        run < runs,
        "run {run} asked of a backend holding {runs} run{}",
        if runs == 1 { "" } else { "s" }
    );
    Ok(())
}

/// The first section of each backend's saved state (`Backend::save_run_state`) and the
/// `backend` setting that reads it back.
const STATE_SECTIONS: [(&str, &str); 3] = [
    (cpu::STATE_SECTION, "cpu"),
    (wgpu::STATE_SECTION, "wgpu"),
    (wgpu::lunar::STATE_SECTION, "wgpu"),
];

/// The head of every backend's saved state: its section, the instance count and the env-step
/// counter; the instances' state follows.
pub(crate) fn write_state_head(
    w: &mut crate::snapshot::Writer,
    section: &str,
    n: usize,
    steps: u64,
) {
    w.section(section);
    w.put(&(n as u64));
    w.put(&steps);
}

/// Read what [`write_state_head`] wrote for a backend of `n` instances; the env-step counter.
pub(crate) fn read_state_head(
    r: &mut crate::snapshot::Reader<'_>,
    section: &str,
    n: usize,
) -> anyhow::Result<u64> {
    expect_state_section(r, section)?;
    let saved: u64 = r.get()?;
    if saved != n as u64 {
        anyhow::bail!(r.invalid(format!("{saved} instances saved, the config has {n}")));
    }
    Ok(r.get()?)
}

/// Expect a backend's saved state to start with section `want`; a state another backend saved
/// is named as such (a run resumed on another machine, docs/design.md §S).
pub(crate) fn expect_state_section(
    r: &mut crate::snapshot::Reader<'_>,
    want: &str,
) -> anyhow::Result<()> {
    let got = r.any_section()?;
    if got == want {
        return Ok(());
    }
    let mine = STATE_SECTIONS.iter().find(|(s, _)| *s == want).map(|x| x.1);
    match STATE_SECTIONS.iter().find(|(s, _)| *s == got) {
        Some((_, by)) if Some(*by) != mine => anyhow::bail!(
            "the instances' state was saved by the {by} backend and cannot continue on this one \
             ({}); resume the run where backend = \"{by}\" runs",
            mine.unwrap_or("?")
        ),
        _ => anyhow::bail!(r.invalid(format!(
            "expected the instances' state `{want}`, found {:?}",
            got.chars().take(40).collect::<String>()
        ))),
    }
}

/// What the run-naming defaults of [`Backend`] check: that the backend holds one run and `run`
/// is it.
fn only_run(name: &str, runs: usize, run: usize) -> anyhow::Result<()> {
    check_run(runs, run)?;
    anyhow::ensure!(
        runs == 1,
        "the {name} backend holds {runs} runs and cannot address run {run} alone here"
    );
    Ok(())
}

/// The backends this machine offers, each with a one-line status (adapter or why not).
pub fn available_backends() -> Vec<(&'static str, String)> {
    vec![
        (
            "cpu",
            format!("available ({} threads)", crate::parallel::max_threads()),
        ),
        (
            "wgpu",
            match wgpu::device::GpuContext::shared() {
                Ok(ctx) => format!("available: {}", ctx.describe()),
                Err(e) => format!("unavailable: {e}"),
            },
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::snapshot::{Reader, Writer};

    fn read_as(saved: &str, want: &str) -> anyhow::Result<()> {
        let mut w = Writer::default();
        w.section(saved);
        expect_state_section(&mut Reader::new(&w.buf), want)
    }

    #[test]
    fn a_state_of_another_backend_is_named_as_such() {
        read_as(cpu::STATE_SECTION, cpu::STATE_SECTION).unwrap();
        let e = read_as(cpu::STATE_SECTION, wgpu::STATE_SECTION).unwrap_err();
        assert!(
            e.to_string()
                .contains("saved by the cpu backend and cannot continue on this one (wgpu)"),
            "{e}"
        );
        let e = read_as(wgpu::lunar::STATE_SECTION, cpu::STATE_SECTION).unwrap_err();
        assert!(e.to_string().contains("saved by the wgpu backend"), "{e}");
        let e = read_as("something else", cpu::STATE_SECTION).unwrap_err();
        assert!(e.to_string().contains("damaged"), "{e}");
    }
}
