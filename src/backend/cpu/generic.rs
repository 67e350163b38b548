//! The generic path of the CPU backend: any [`VecEnv`] (the landers, Acrobot in f64), batched over
//! all instances per step, with the same per-instance RNG streams as the fused path; discrete
//! actions from the Q-network and the four strategies, continuous ones from DDPG's actor and the
//! continuous strategies ([`super::super::actor_critic`]).

use super::StepCtx;
use crate::backend::actor_critic::ActorCriticCpu;
use crate::backend::mlp::Scratch;
use crate::backend::{BackendConfig, Rollout, StepStats};
use crate::envs::{ActionBox, ActionSpace, Actions, VecEnv};
use crate::explore::continuous::uniform_box_action;
use crate::explore::{Explorer, StrategyConfig};
use crate::snapshot::{Reader, SnapshotError, Writer};

/// The generic path: any [`VecEnv`], batched over all instances per step.
pub(super) struct Generic {
    env: Box<dyn VecEnv>,
    global_step: Vec<u32>,
    pub(super) explorer: Option<Explorer>,
    /// DDPG's actor and critic (continuous actions).
    pub(super) ac: Option<ActorCriticCpu>,
    scratch: Scratch,
    q: Vec<f32>,
    qn: Vec<f32>,
    act_u32: Vec<u32>,
    act_f32: Vec<f32>,
    eps_used: Vec<f32>,
}

impl Generic {
    /// The path over `env`'s instances, exploring with `explorer` (none: the random policy),
    /// with DDPG's `ac` where the actions are continuous, `action_width` values each.
    pub(super) fn new(
        env: Box<dyn VecEnv>,
        explorer: Option<Explorer>,
        ac: Option<ActorCriticCpu>,
        action_width: usize,
    ) -> Self {
        let n = env.num_envs();
        Self {
            env,
            global_step: vec![0; n],
            explorer,
            ac,
            scratch: Scratch::default(),
            q: Vec::new(),
            qn: Vec::new(),
            act_u32: vec![0; n],
            act_f32: vec![0.0; n * action_width],
            eps_used: vec![1.0; n],
        }
    }

    pub(super) fn run(
        &mut self,
        k: usize,
        ctx: &StepCtx<'_>,
        config: &BackendConfig,
        r: &mut Rollout,
    ) -> anyhow::Result<StepStats> {
        let n = config.num_envs;
        let od = config.env.obs_dim();
        let space = config.env.action_space();
        let mut stats = StepStats::default();
        for t in 0..k {
            let obs = self.env.obs().to_vec();
            let total_steps = ctx.total_before + ((t + 1) * n) as u64;
            match (&self.explorer, ctx.net, self.ac.as_mut()) {
                (Some(ex), _, Some(ac)) => {
                    ac.act(
                        &ctx.rng,
                        ex,
                        &obs,
                        &self.global_step,
                        &mut self.act_f32,
                        &mut self.eps_used,
                    );
                }
                (Some(ex), Some(net), None) => {
                    let na = ex.n_actions;
                    self.q.resize(n * na, 0.0);
                    net.forward(&obs, n, &mut self.q, &mut self.scratch);
                    for i in 0..n {
                        let gs = self.global_step[i];
                        let (xi, u) = ctx.rng.explore_uniforms(i as u32, gs);
                        self.eps_used[i] = ex.epsilon[i];
                        self.act_u32[i] = ex.select_one(i, &self.q[i * na..(i + 1) * na], xi, u);
                    }
                }
                _ => {
                    for i in 0..n {
                        let gs = self.global_step[i];
                        match space {
                            ActionSpace::Discrete(na) => {
                                self.act_u32[i] =
                                    ctx.rng.random_discrete_action(i as u32, gs, na as u32);
                            }
                            ActionSpace::Box { dim, low, high } => {
                                let row = &mut self.act_f32[i * dim..(i + 1) * dim];
                                let b = ActionBox { dim, low, high };
                                uniform_box_action(&ctx.rng, i as u32, gs, b, row);
                            }
                        }
                    }
                }
            }
            let actions = match space {
                ActionSpace::Discrete(_) => Actions::Discrete(&self.act_u32),
                ActionSpace::Box { .. } => Actions::Continuous(&self.act_f32),
            };
            let out = self.env.step(actions)?;
            let vdbe = matches!(
                self.explorer.as_ref().map(|e| &e.config),
                Some(StrategyConfig::VdbeSoftmax(_))
            );
            if let (true, Some(net), Some(ex)) = (vdbe, ctx.net, self.explorer.as_ref()) {
                self.qn.resize(n * ex.n_actions, 0.0);
                net.forward(&out.final_obs, n, &mut self.qn, &mut self.scratch);
            }
            for i in 0..n {
                self.global_step[i] = self.global_step[i].wrapping_add(1);
                let done = out.done(i);
                let ep_ret = if done { out.episode_return[i] } else { 0.0 };
                if let Some(ex) = self.explorer.as_mut() {
                    let na = ex.n_actions;
                    let td = if vdbe {
                        let qb = &self.qn[i * na..(i + 1) * na];
                        let mx = qb.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                        let not_term = if out.terminated[i] != 0 { 0.0 } else { 1.0 };
                        out.reward[i] + ctx.gamma * not_term * mx
                            - self.q[i * na + self.act_u32[i] as usize]
                    } else {
                        0.0
                    };
                    ex.update_one(i, out.reward[i], done, ep_ret, td, total_steps);
                }
                if done {
                    stats.episodes += 1;
                    stats.return_sum += out.episode_return[i] as f64;
                    stats.length_sum += out.episode_length[i] as u64;
                }
                if ctx.record {
                    let row = t * n + i;
                    r.obs[row * od..(row + 1) * od].copy_from_slice(&obs[i * od..(i + 1) * od]);
                    r.next_obs[row * od..(row + 1) * od]
                        .copy_from_slice(&out.final_obs[i * od..(i + 1) * od]);
                    match space {
                        ActionSpace::Discrete(_) => r.actions[row] = self.act_u32[i],
                        ActionSpace::Box { dim, .. } => r.actions_f32[row * dim..(row + 1) * dim]
                            .copy_from_slice(&self.act_f32[i * dim..(i + 1) * dim]),
                    }
                    r.rewards[row] = out.reward[i];
                    r.terminated[row] = out.terminated[i];
                    r.truncated[row] = out.truncated[i];
                    r.episode_return[row] = ep_ret;
                    r.episode_length[row] = if done { out.episode_length[i] } else { 0 };
                    r.epsilon[row] = self.eps_used[i];
                }
            }
            stats.steps += n as u64;
        }
        Ok(stats)
    }

    /// The env's state, the step counters and the ε in use; the exploration state goes to `ex`.
    pub(super) fn save_state(&self, w: &mut Writer, ex: &mut [Vec<f32>; 3]) {
        w.section("generic");
        self.env.save_state(w);
        w.put(&self.global_step);
        w.put(&self.eps_used);
        if let Some(e) = &self.explorer {
            e.append_state(ex);
        }
    }

    /// What [`Generic::save_state`] wrote; whether this path explores.
    pub(super) fn load_state(&mut self, r: &mut Reader<'_>) -> Result<bool, SnapshotError> {
        r.section("generic")?;
        self.env.load_state(r)?;
        r.fill(&mut self.global_step, "the step counters")?;
        r.fill(&mut self.eps_used, "the ε in use")?;
        Ok(self.explorer.is_some())
    }

    /// The exploration state of every instance (`Explorer::restore_state`).
    pub(super) fn restore_explorer(&mut self, ex: &[Vec<f32>; 3]) {
        if let Some(e) = self.explorer.as_mut() {
            e.restore_state(ex, 0);
        }
    }
}
