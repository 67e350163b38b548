//! A host-side actor: N CPU environment instances (`make_cpu_env`), the plain-Rust MLP forward
//! ([`HostMlp`]) and the batched [`Explorer`], driven step by step in the order of design.md's
//! data flow (obs → Q → strategy → env step → exploration update → auto-reset → transition).
//!
//! It implements [`Backend`], so the trainer can use it like any backend, and it is what the
//! greedy evaluation (`eval.rs`) runs on: evaluation needs its own instances and seeds, and a
//! small N (50 episodes) where a device round trip would cost more than it saves.

use super::nets::HostMlp;
use crate::backend::{Backend, BackendConfig, MlpShape, Policy, Rollout};
use crate::envs::registry::make_cpu_env;
use crate::envs::{ActionSpace, Actions, EnvId, VecEnv};
use crate::explore::{Explorer, StrategyConfig};
use crate::rng::{Philox, Purpose};

pub struct HostActor {
    env: Box<dyn VecEnv>,
    env_id: EnvId,
    n: usize,
    obs_dim: usize,
    n_actions: usize,
    policy: PolicyState,
    rng: Philox,
    gamma: f32,
    /// Collective step counter: the Philox `step` word of the action draws.
    step: u32,
    /// Env steps of all instances together (the ε-greedy schedule's clock).
    total_steps: u64,
    rollout: Rollout,
    q: Vec<f32>,
    q_next: Vec<f32>,
    actions: Vec<u32>,
}

// One value per actor, never in a collection: boxing the big variant would buy nothing.
#[allow(clippy::large_enum_variant)]
enum PolicyState {
    Random,
    Mlp { mlp: HostMlp, explorer: Explorer },
}

impl HostActor {
    pub fn new(cfg: &BackendConfig) -> anyhow::Result<Self> {
        let env = make_cpu_env(cfg.env, cfg.num_envs, cfg.seed, &cfg.env_options)?;
        let n_actions = match cfg.env.action_space() {
            ActionSpace::Discrete(n) => n,
            other => anyhow::bail!(
                "{} has a continuous action space ({}); the DQN actor needs discrete actions",
                cfg.env,
                other.describe()
            ),
        };
        let policy = match &cfg.policy {
            Policy::Random => PolicyState::Random,
            Policy::Mlp { shape, strategy } => {
                anyhow::ensure!(
                    shape.input() == cfg.env.obs_dim() && shape.output() == n_actions,
                    "network {:?} does not fit {} (obs {}, actions {})",
                    shape.sizes,
                    cfg.env,
                    cfg.env.obs_dim(),
                    n_actions
                );
                let zeros = vec![0.0; shape.num_params()];
                PolicyState::Mlp {
                    mlp: HostMlp::new(shape.clone(), &zeros)?,
                    explorer: Explorer::new(strategy.clone(), cfg.num_envs, n_actions),
                }
            }
        };
        Ok(Self {
            obs_dim: cfg.env.obs_dim(),
            env_id: cfg.env,
            n: cfg.num_envs,
            n_actions,
            policy,
            // Action draws get their own sub-stream so they never share counters with resets.
            rng: Philox::new(cfg.seed).derive(Purpose::ExploreTest as u32),
            gamma: cfg.gamma,
            step: 0,
            total_steps: 0,
            rollout: Rollout::default(),
            q: Vec::new(),
            q_next: Vec::new(),
            actions: vec![0; cfg.num_envs],
            env,
        })
    }

    /// A greedy actor for scoring a network (evaluation).
    pub fn greedy(
        env: EnvId,
        env_options: crate::envs::EnvOptions,
        num_envs: usize,
        seed: u64,
        shape: MlpShape,
        weights: &[f32],
    ) -> anyhow::Result<Self> {
        let mut a = Self::new(&BackendConfig {
            env,
            env_options,
            num_envs,
            seed,
            policy: Policy::Mlp {
                shape,
                strategy: StrategyConfig::Greedy,
            },
            gamma: 0.0,
        })?;
        a.set_weights(weights)?;
        Ok(a)
    }

    fn resize_rollout(&mut self, k: usize) {
        let (n, d) = (self.n, self.obs_dim);
        let r = &mut self.rollout;
        r.k = k;
        r.n = n;
        r.obs_dim = d;
        r.resize(k * n);
    }

    /// One step of every instance, written into rollout row block `t`.
    fn step_once(&mut self, t: usize) -> anyhow::Result<()> {
        let (n, d, na) = (self.n, self.obs_dim, self.n_actions);
        let rows = t * n..(t + 1) * n;
        let obs_rows = t * n * d..(t + 1) * n * d;
        self.rollout.obs[obs_rows.clone()].copy_from_slice(self.env.obs());
        match &mut self.policy {
            PolicyState::Random => {
                for (i, a) in self.actions.iter_mut().enumerate() {
                    *a = self
                        .rng
                        .random_discrete_action(i as u32, self.step, na as u32);
                }
                self.rollout.epsilon[rows.clone()].fill(1.0);
            }
            PolicyState::Mlp { mlp, explorer } => {
                mlp.forward(&self.rollout.obs[obs_rows.clone()], n, &mut self.q);
                for (i, a) in self.actions.iter_mut().enumerate() {
                    // One Philox call per instance and step: ξ for the ε test, u for the draw.
                    let (xi, u) = self.rng.explore_uniforms(i as u32, self.step);
                    *a = explorer.select_one(i, &self.q[i * na..(i + 1) * na], xi, u);
                }
                self.rollout.epsilon[rows.clone()].copy_from_slice(&explorer.epsilon);
            }
        }
        let out = self.env.step(Actions::Discrete(&self.actions))?;
        let r = &mut self.rollout;
        r.actions[rows.clone()].copy_from_slice(&self.actions);
        r.rewards[rows.clone()].copy_from_slice(&out.reward);
        r.terminated[rows.clone()].copy_from_slice(&out.terminated);
        r.truncated[rows.clone()].copy_from_slice(&out.truncated);
        r.next_obs[obs_rows].copy_from_slice(&out.final_obs);
        r.episode_return[rows.clone()].copy_from_slice(&out.episode_return);
        r.episode_length[rows.clone()].copy_from_slice(&out.episode_length);
        self.total_steps += n as u64;
        self.step = self.step.wrapping_add(1);
        if let PolicyState::Mlp { mlp, explorer } = &mut self.policy {
            let vdbe = matches!(explorer.config, StrategyConfig::VdbeSoftmax(_));
            if vdbe {
                // VDBE's TD error δ = r + γ(1 − term)·max Q(s') − Q(s, a) needs Q(s').
                mlp.forward(&r.next_obs[t * n * d..(t + 1) * n * d], n, &mut self.q_next);
            }
            for i in 0..n {
                let row = t * n + i;
                let td = if vdbe {
                    let qn = &self.q_next[i * na..(i + 1) * na];
                    let boot = if r.terminated[row] != 0 {
                        0.0
                    } else {
                        qn.iter().copied().fold(f32::NEG_INFINITY, f32::max)
                    };
                    r.rewards[row] + self.gamma * boot - self.q[i * na + r.actions[row] as usize]
                } else {
                    0.0
                };
                explorer.update_one(
                    i,
                    r.rewards[row],
                    r.done(row),
                    r.episode_return[row],
                    td,
                    self.total_steps,
                );
            }
        }
        Ok(())
    }
}

impl Backend for HostActor {
    fn name(&self) -> &'static str {
        "cpu"
    }
    fn adapter(&self) -> String {
        "host (plain Rust, vec_train::agents::actor)".into()
    }
    fn env_id(&self) -> EnvId {
        self.env_id
    }
    fn num_envs(&self) -> usize {
        self.n
    }
    fn set_weights(&mut self, flat: &[f32]) -> anyhow::Result<()> {
        match &mut self.policy {
            PolicyState::Random => Ok(()),
            PolicyState::Mlp { mlp, .. } => Ok(mlp.set_weights(flat)?),
        }
    }
    fn collect(&mut self, k: usize) -> anyhow::Result<&Rollout> {
        self.resize_rollout(k);
        for t in 0..k {
            self.step_once(t)?;
        }
        Ok(&self.rollout)
    }
    fn exploration_stats(&mut self) -> anyhow::Result<(f32, f32)> {
        Ok(match &self.policy {
            PolicyState::Random => (1.0, 0.0),
            PolicyState::Mlp { explorer, .. } => (explorer.mean_epsilon(), explorer.mean_delta_r()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::EnvOptions;

    #[test]
    fn rollout_rows_are_consistent_transitions() {
        let shape = MlpShape::new(vec![6, 8, 3]);
        let w = super::super::nets::init_flat(&shape, &Philox::new(0));
        let mut a = HostActor::new(&BackendConfig {
            env: EnvId::Acrobot,
            env_options: EnvOptions::default(),
            num_envs: 4,
            seed: 9,
            policy: Policy::Mlp {
                shape,
                strategy: StrategyConfig::paper_default("rbe-softmax").unwrap(),
            },
            gamma: 0.99,
        })
        .unwrap();
        a.set_weights(&w).unwrap();
        let r = a.collect(600).unwrap().clone();
        assert_eq!(r.rows(), 2400);
        let d = 6;
        let mut dones = 0;
        for t in 1..600 {
            for i in 0..4 {
                let (prev, row) = ((t - 1) * 4 + i, t * 4 + i);
                if !r.done(prev) {
                    // Without a reset, this step starts where the previous one ended.
                    assert_eq!(
                        r.obs[row * d..(row + 1) * d],
                        r.next_obs[prev * d..(prev + 1) * d]
                    );
                } else {
                    dones += 1;
                    assert!(r.episode_length[prev] <= 500);
                }
            }
        }
        assert!(dones >= 4, "every instance is truncated by step 500");
        // RBE ε moved away from ε_0 = 1 (Eq. 7) and towards the −1-reward steady state.
        let (eps, _) = a.exploration_stats().unwrap();
        assert!(eps < 0.5, "{eps}");
    }
}
