//! DDPG's acting step on the CPU (docs/method.md §2): the actor μ(s) for every instance, the
//! strategy's branch per instance (`explore::continuous`), and for the instances that take the
//! Softmax branch their candidate set, scored by the critic in one batched forward and sampled
//! with Eq. 2. The flat weights are actor ++ critic ([`ActorCritic`]).

use super::mlp::{init_weights, MlpCpu, Scratch};
use super::{ActorCritic, MlpShape};
use crate::envs::ActionBox;
use crate::explore::continuous::{add_action_noise, candidate_set, uniform_box_action, Choice};
use crate::explore::{softmax_sample, Explorer, StrategyConfig};
use crate::rng::Philox;
use anyhow::{bail, ensure};

/// The two networks in the blocked CPU layout, and the buffers of one acting step.
pub struct ActorCriticCpu {
    pub spec: ActorCritic,
    pub bounds: ActionBox,
    obs_dim: usize,
    actor: MlpCpu,
    critic: MlpCpu,
    scratch: Scratch,
    z: Vec<f32>,
    /// Instances that take the Softmax branch this step, and their critic inputs and scores.
    exploring: Vec<usize>,
    /// The u of each exploring instance's categorical draw.
    us: Vec<f32>,
    cand: Vec<f32>,
    critic_in: Vec<f32>,
    scores: Vec<f32>,
}

impl ActorCriticCpu {
    /// Check the shapes against the env and start from the seed's initial weights.
    pub fn new(
        spec: &ActorCritic,
        obs_dim: usize,
        bounds: ActionBox,
        seed: u64,
    ) -> anyhow::Result<Self> {
        validate(spec, obs_dim, bounds)?;
        let w = initial_weights(spec, seed);
        let (actor, critic) = Self::nets(spec, &w)?;
        Ok(Self {
            spec: spec.clone(),
            bounds,
            obs_dim,
            actor,
            critic,
            scratch: Scratch::default(),
            z: Vec::new(),
            exploring: Vec::new(),
            us: Vec::new(),
            cand: Vec::new(),
            critic_in: Vec::new(),
            scores: Vec::new(),
        })
    }

    fn nets(spec: &ActorCritic, flat: &[f32]) -> anyhow::Result<(MlpCpu, MlpCpu)> {
        let (actor, critic) = split_weights(spec, flat)?;
        Ok((
            MlpCpu::new(&spec.actor, actor)?,
            MlpCpu::new(&spec.critic, critic)?,
        ))
    }

    /// New acting weights (actor ++ critic).
    pub fn set_weights(&mut self, flat: &[f32]) -> anyhow::Result<()> {
        let (a, c) = Self::nets(&self.spec, flat)?;
        self.actor = a;
        self.critic = c;
        Ok(())
    }

    /// The actor's shape (for messages).
    pub fn actor_shape(&self) -> &MlpShape {
        &self.spec.actor
    }

    /// μ(s) of `rows` observations `obs` into `out` `[rows × d]`: the scaled tanh of the
    /// actor's output.
    pub fn mu(&mut self, obs: &[f32], rows: usize, out: &mut [f32]) {
        let d = self.bounds.dim;
        self.actor
            .forward(obs, rows, &mut out[..rows * d], &mut self.scratch);
        let (mul, add) = self.bounds.tanh_scale();
        for a in &mut out[..rows * d] {
            *a = mul * a.tanh() + add;
        }
    }

    /// One acting step of `n` instances: observations `obs` `[n × obs_dim]`, each instance's RNG
    /// step counter `step[i]`; writes the actions `[n × d]` and the ε each decision used.
    pub fn act(
        &mut self,
        rng: &Philox,
        explorer: &Explorer,
        obs: &[f32],
        step: &[u32],
        actions: &mut [f32],
        eps_used: &mut [f32],
    ) {
        let n = step.len();
        let (d, od, k) = (self.bounds.dim, self.obs_dim, self.spec.candidates);
        let mut z = std::mem::take(&mut self.z);
        z.resize(n * d, 0.0);
        self.mu(obs, n, &mut z);
        self.exploring.clear();
        self.us.clear();
        for i in 0..n {
            let (xi, u) = rng.explore_uniforms(i as u32, step[i]);
            eps_used[i] = explorer.epsilon[i];
            let a = &mut actions[i * d..(i + 1) * d];
            match explorer.continuous_choice(i, xi) {
                Choice::Greedy => a.copy_from_slice(&z[i * d..(i + 1) * d]),
                Choice::Uniform => uniform_box_action(rng, i as u32, step[i], self.bounds, a),
                Choice::Candidates => {
                    self.exploring.push(i);
                    self.us.push(u);
                }
            }
        }
        if !self.exploring.is_empty() {
            let m = self.exploring.len();
            self.cand.resize(m * k * d, 0.0);
            self.critic_in.resize(m * k * (od + d), 0.0);
            for (e, &i) in self.exploring.iter().enumerate() {
                let c = &mut self.cand[e * k * d..(e + 1) * k * d];
                candidate_set(
                    rng,
                    i as u32,
                    step[i],
                    &z[i * d..(i + 1) * d],
                    self.spec.candidate_sigma,
                    self.bounds,
                    c,
                );
                for j in 0..k {
                    let row = (e * k + j) * (od + d);
                    self.critic_in[row..row + od].copy_from_slice(&obs[i * od..(i + 1) * od]);
                    self.critic_in[row + od..row + od + d].copy_from_slice(&c[j * d..(j + 1) * d]);
                }
            }
            self.scores.resize(m * k, 0.0);
            self.critic
                .forward(&self.critic_in, m * k, &mut self.scores, &mut self.scratch);
            let inv_tau = 1.0 / self.spec.strategy.tau().unwrap_or(1.0);
            for (e, &i) in self.exploring.iter().enumerate() {
                let pick =
                    softmax_sample(&self.scores[e * k..(e + 1) * k], inv_tau, self.us[e]) as usize;
                let c = &self.cand[(e * k + pick) * d..(e * k + pick + 1) * d];
                actions[i * d..(i + 1) * d].copy_from_slice(c);
            }
        }
        if self.spec.action_noise > 0.0 {
            for i in 0..n {
                let a = &mut actions[i * d..(i + 1) * d];
                add_action_noise(
                    rng,
                    i as u32,
                    step[i],
                    self.spec.action_noise,
                    self.bounds,
                    a,
                );
            }
        }
        self.z = z;
    }
}

/// Check an actor-critic spec against the env (shapes, candidate count, strategy): what every
/// backend that acts with it checks first.
pub fn validate(spec: &ActorCritic, obs_dim: usize, bounds: ActionBox) -> anyhow::Result<()> {
    let ad = bounds.dim;
    ensure!(
        spec.actor.input() == obs_dim && spec.actor.output() == ad,
        "actor shape {:?} does not fit the env (obs {obs_dim}, action {ad})",
        spec.actor.sizes
    );
    ensure!(
        spec.critic.input() == obs_dim + ad && spec.critic.output() == 1,
        "critic shape {:?} does not fit the env (input obs {obs_dim} + action {ad}, output 1)",
        spec.critic.sizes
    );
    ensure!(
        (1..=256).contains(&spec.candidates),
        "candidates = {} is outside 1..=256",
        spec.candidates
    );
    ensure!(
        ad <= 4,
        "continuous actions of more than 4 dimensions are not supported"
    );
    if matches!(spec.strategy, StrategyConfig::VdbeSoftmax(_)) {
        bail!("vdbe-softmax adapts ε from the TD error of discrete Q-values; DDPG takes epsilon-greedy, softmax or rbe-softmax");
    }
    spec.strategy.validate().map_err(anyhow::Error::msg)?;
    Ok(())
}

/// The seed's initial acting weights, actor ++ critic (until the learner's first push).
pub fn initial_weights(spec: &ActorCritic, seed: u64) -> Vec<f32> {
    let mut w = init_weights(&spec.actor, &Philox::new(seed));
    w.extend(init_weights(&spec.critic, &Philox::new(seed)));
    w
}

/// The actor's and the critic's parts of a flat actor ++ critic vector, its length checked.
pub fn split_weights<'a>(
    spec: &ActorCritic,
    flat: &'a [f32],
) -> anyhow::Result<(&'a [f32], &'a [f32])> {
    let na = spec.actor.num_params();
    let want = na + spec.critic.num_params();
    ensure!(
        flat.len() == want,
        "weight vector has {} values but actor {:?} + critic {:?} need {want}",
        flat.len(),
        spec.actor.sizes,
        spec.critic.sizes
    );
    Ok(flat.split_at(na))
}
