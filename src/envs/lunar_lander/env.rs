//! The batched LunarLander env: N instances, same-step auto-reset keeping `final_obs`,
//! TimeLimit(1000), random draws from Philox counters (design.md §Randomness):
//! - reset: `Purpose::Reset` (instance, global step, blocks 0..4): 12 terrain heights
//!   uniform(0, H/2), 2 initial-force draws uniform(−1000, 1000), 2 wind offsets;
//! - every step's two dispersion uniforms(−1, 1): `Purpose::Dispersion` (instance, global step,
//!   block 0); the hidden reset step uses block 1 of the reset's counter.

use super::consts::{CHUNKS, H, INITIAL_RANDOM, OBS_DIM};
use super::lander::{iterations, post_step, pre_step, Action, Lander, Powers};
use super::physics::{step_worlds, Model, Terrain, World};
use super::LunarOptions;
use crate::envs::{check_continuous, check_discrete, Actions, EnvError, EnvId, StepBatch, VecEnv};
use crate::rng::{u32_to_unit_f32, Philox, Purpose};
use crate::snapshot::{Reader, SnapshotError, Writer};

/// Instances per parallel work item.
const PAR_CHUNK: usize = 64;

/// Per-instance bookkeeping outside the world.
#[derive(Clone, Copy, Debug)]
struct Meta {
    prev_shaping: Option<f64>,
    wind: Option<(i32, i32)>,
    /// Steps taken since construction (the RNG step counter).
    global_step: u32,
    ep_step: u32,
    ep_return: f64,
    powers: Powers,
}

crate::snapshot_struct!(Meta {
    prev_shaping,
    wind,
    global_step,
    ep_step,
    ep_return,
    powers
});

/// Everything a reset draws (§B.4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResetDraws {
    pub heights: [f64; CHUNKS + 1],
    pub force: [f64; 2],
    pub wind: (i32, i32),
    pub dispersion: [f64; 2],
}

/// The reset draws of `instance` at RNG step `step`.
pub fn reset_draws(rng: &Philox, instance: u32, step: u32) -> ResetDraws {
    let mut u = [0u32; 16];
    for block in 0..4u32 {
        let x = rng.u32x4(instance, step, Purpose::Reset, block);
        u[block as usize * 4..block as usize * 4 + 4].copy_from_slice(&x);
    }
    let unit = |x: u32| u32_to_unit_f32(x) as f64;
    let heights = std::array::from_fn(|i| unit(u[i]) * (H / 2.0));
    let force = [
        -INITIAL_RANDOM + 2.0 * INITIAL_RANDOM * unit(u[12]),
        -INITIAL_RANDOM + 2.0 * INITIAL_RANDOM * unit(u[13]),
    ];
    // integers(−9999, 9999): the upper bound is exclusive.
    let wind = (
        (u[14] % 19_998) as i32 - 9_999,
        (u[15] % 19_998) as i32 - 9_999,
    );
    let d = rng.u32x4(instance, step, Purpose::Dispersion, 1);
    ResetDraws {
        heights,
        force,
        wind,
        dispersion: [-1.0 + 2.0 * unit(d[0]), -1.0 + 2.0 * unit(d[1])],
    }
}

/// The two dispersion uniforms(−1, 1) of an agent step.
#[inline]
pub fn step_dispersion(rng: &Philox, instance: u32, step: u32) -> [f64; 2] {
    let d = rng.u32x4(instance, step, Purpose::Dispersion, 0);
    let unit = |x: u32| u32_to_unit_f32(x) as f64;
    [-1.0 + 2.0 * unit(d[0]), -1.0 + 2.0 * unit(d[1])]
}

/// N LunarLander instances.
pub struct LunarLanderVec {
    continuous: bool,
    n: usize,
    rng: Philox,
    options: LunarOptions,
    model: Model,
    worlds: Vec<World>,
    meta: Vec<Meta>,
    out: StepBatch,
    /// Whether the last episode of each instance ended by landing (sleep), for statistics.
    landed: Vec<u8>,
    /// Same-step auto-reset (the default); off, a finished instance keeps its last world until
    /// `reset()` (`without_auto_reset`).
    auto_reset: bool,
}

fn env_name(continuous: bool) -> &'static str {
    if continuous {
        "LunarLanderContinuous-v3"
    } else {
        "LunarLander-v3"
    }
}

/// Reset one instance from its draws: new world, hidden no-op step; returns the first obs.
fn reset_one(
    model: &Model,
    opts: &LunarOptions,
    continuous: bool,
    rng: &Philox,
    instance: usize,
    world: &mut World,
    meta: &mut Meta,
) -> [f32; OBS_DIM] {
    let d = reset_draws(rng, instance as u32, meta.global_step);
    let terrain =
        Terrain::from_heights(&d.heights).expect("Philox heights lie in [0, H/2), always valid");
    let wind = opts.enable_wind.then_some(d.wind);
    let mut lander = Lander::new(model, terrain, d.force, wind);
    let obs = lander.reset_step(model, opts, continuous, d.dispersion);
    *world = lander.world;
    meta.prev_shaping = lander.prev_shaping;
    meta.wind = lander.wind;
    meta.ep_step = 0;
    meta.ep_return = 0.0;
    obs
}

/// Step a contiguous chunk of instances: engines, lock-step physics, results, auto-reset.
#[allow(clippy::too_many_arguments)]
fn step_chunk(
    model: &Model,
    opts: &LunarOptions,
    continuous: bool,
    rng: &Philox,
    first: usize,
    actions: ChunkActions<'_>,
    worlds: &mut [World],
    meta: &mut [Meta],
    out: ChunkOut<'_>,
    landed: &mut [u8],
    auto_reset: bool,
) {
    let n = worlds.len();
    for i in 0..n {
        let action = actions.get(i);
        let d = step_dispersion(rng, (first + i) as u32, meta[i].global_step);
        let m = &mut meta[i];
        m.powers = pre_step(model, opts, &mut worlds[i], &mut m.wind, action, d);
    }
    step_worlds(model, worlds, iterations(opts));
    for i in 0..n {
        let m = &mut meta[i];
        let r = post_step(model, &worlds[i], &mut m.prev_shaping, m.powers);
        m.global_step = m.global_step.wrapping_add(1);
        m.ep_step += 1;
        m.ep_return += r.reward;
        let truncated = !r.terminated && m.ep_step >= opts.max_episode_steps;
        let row = i * OBS_DIM..(i + 1) * OBS_DIM;
        out.final_obs[row.clone()].copy_from_slice(&r.obs);
        out.reward[i] = r.reward as f32;
        out.terminated[i] = r.terminated as u32;
        out.truncated[i] = truncated as u32;
        let ended = r.terminated || truncated;
        if ended {
            out.episode_return[i] = m.ep_return as f32;
            out.episode_length[i] = m.ep_step;
            landed[i] = r.landed as u8;
        }
        if ended && auto_reset {
            let obs = reset_one(model, opts, continuous, rng, first + i, &mut worlds[i], m);
            out.obs[row].copy_from_slice(&obs);
        } else {
            out.obs[row].copy_from_slice(&r.obs);
        }
    }
}

/// A chunk's view of the validated actions.
#[derive(Clone, Copy)]
enum ChunkActions<'a> {
    Discrete(&'a [u32]),
    Continuous(&'a [f32]),
}

impl ChunkActions<'_> {
    fn get(&self, i: usize) -> Action {
        match self {
            ChunkActions::Discrete(a) => Action::Discrete(a[i]),
            ChunkActions::Continuous(a) => {
                Action::Continuous([a[2 * i] as f64, a[2 * i + 1] as f64])
            }
        }
    }

    fn split(&self, per: usize) -> Vec<ChunkActions<'_>> {
        match self {
            ChunkActions::Discrete(a) => a.chunks(per).map(ChunkActions::Discrete).collect(),
            ChunkActions::Continuous(a) => {
                a.chunks(per * 2).map(ChunkActions::Continuous).collect()
            }
        }
    }
}

/// A chunk's slices of the output buffers.
struct ChunkOut<'a> {
    obs: &'a mut [f32],
    final_obs: &'a mut [f32],
    reward: &'a mut [f32],
    terminated: &'a mut [u32],
    truncated: &'a mut [u32],
    episode_return: &'a mut [f32],
    episode_length: &'a mut [u32],
}

impl LunarLanderVec {
    /// Bytes one instance holds at least: its world and episode state, and its observation.
    pub fn instance_bytes() -> usize {
        std::mem::size_of::<World>() + std::mem::size_of::<Meta>() + OBS_DIM * 4
    }

    pub fn new(
        continuous: bool,
        n: usize,
        seed: u64,
        options: LunarOptions,
    ) -> Result<Self, EnvError> {
        if n == 0 {
            return Err(EnvError::ZeroEnvs(0));
        }
        options.validate().map_err(EnvError::Invalid)?;
        let model = Model::new();
        let placeholder = World::new(&model, Terrain::default(), [0.0, 0.0]);
        let meta = Meta {
            prev_shaping: None,
            wind: None,
            global_step: 0,
            ep_step: 0,
            ep_return: 0.0,
            powers: Powers::default(),
        };
        let mut env = Self {
            continuous,
            n,
            rng: Philox::new(seed),
            options,
            model,
            worlds: vec![placeholder; n],
            meta: vec![meta; n],
            out: StepBatch::new(n, OBS_DIM),
            landed: vec![0; n],
            auto_reset: true,
        };
        env.reset();
        Ok(env)
    }

    /// 1 where the episode that ended at the last step ended by landing (valid where done).
    pub fn landed(&self) -> &[u8] {
        &self.landed
    }

    /// A finished episode's instance keeps the world it ended in (`obs` is then `final_obs`)
    /// until the caller's `reset()`, which draws what the auto-reset would have drawn: `render`
    /// draws that last world, as Gymnasium's `render()` after the final step shows it.
    pub fn without_auto_reset(mut self) -> Self {
        self.auto_reset = false;
        self
    }

    /// Instance `i`'s world (tests, diagnostics).
    pub fn world(&self, i: usize) -> &World {
        &self.worlds[i]
    }
}

impl VecEnv for LunarLanderVec {
    fn id(&self) -> EnvId {
        if self.continuous {
            EnvId::LunarLanderContinuous
        } else {
            EnvId::LunarLander
        }
    }

    fn num_envs(&self) -> usize {
        self.n
    }

    fn reset(&mut self) -> &[f32] {
        for i in 0..self.n {
            let obs = reset_one(
                &self.model,
                &self.options,
                self.continuous,
                &self.rng,
                i,
                &mut self.worlds[i],
                &mut self.meta[i],
            );
            self.out.obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&obs);
        }
        &self.out.obs
    }

    fn obs(&self) -> &[f32] {
        &self.out.obs
    }

    fn save_state(&self, w: &mut Writer) {
        w.section(env_name(self.continuous));
        w.put(&self.worlds);
        w.put(&self.meta);
        w.put(&self.out.obs);
        w.put(&self.landed);
    }

    fn load_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        r.section(env_name(self.continuous))?;
        let worlds: Vec<World> = r.get()?;
        let meta: Vec<Meta> = r.get()?;
        if worlds.len() != self.n || meta.len() != self.n {
            return Err(r.invalid(format!("{} worlds for {} instances", worlds.len(), self.n)));
        }
        r.fill(&mut self.out.obs, "the observations")?;
        r.fill(&mut self.landed, "the landed flags")?;
        self.worlds = worlds;
        self.meta = meta;
        Ok(())
    }

    fn step(&mut self, actions: Actions<'_>) -> Result<&StepBatch, EnvError> {
        let name = env_name(self.continuous);
        let acts = if self.continuous {
            ChunkActions::Continuous(check_continuous(name, actions, self.n, 2)?)
        } else {
            ChunkActions::Discrete(check_discrete(name, actions, self.n, 4)?)
        };
        let threads = crate::parallel::threads_for(self.n, PAR_CHUNK);
        let per = self.n.div_ceil(threads);
        let (model, opts, cont, rng) = (&self.model, &self.options, self.continuous, &self.rng);
        let auto_reset = self.auto_reset;
        let out = &mut self.out;
        let parts = self
            .worlds
            .chunks_mut(per)
            .zip(self.meta.chunks_mut(per))
            .zip(out.obs.chunks_mut(per * OBS_DIM))
            .zip(out.final_obs.chunks_mut(per * OBS_DIM))
            .zip(out.reward.chunks_mut(per))
            .zip(out.terminated.chunks_mut(per))
            .zip(out.truncated.chunks_mut(per))
            .zip(out.episode_return.chunks_mut(per))
            .zip(out.episode_length.chunks_mut(per))
            .zip(self.landed.chunks_mut(per))
            .zip(acts.split(per));
        // One job per chunk: the same work whether it runs inline or on a worker thread.
        let jobs = parts.enumerate().map(
            |(k, ((((((((((w, m), o), f), r), te), tr), er), el), la), a))| {
                let co = ChunkOut {
                    obs: o,
                    final_obs: f,
                    reward: r,
                    terminated: te,
                    truncated: tr,
                    episode_return: er,
                    episode_length: el,
                };
                move || step_chunk(model, opts, cont, rng, k * per, a, w, m, co, la, auto_reset)
            },
        );
        if threads <= 1 {
            jobs.for_each(|job| job());
        } else {
            std::thread::scope(|scope| {
                for job in jobs {
                    scope.spawn(job);
                }
            });
        }
        Ok(&self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::lunar_lander::physics::world::HULL;

    fn env(continuous: bool, n: usize) -> LunarLanderVec {
        LunarLanderVec::new(continuous, n, 7, LunarOptions::default()).unwrap()
    }

    #[test]
    fn nan_action_names_the_instance() {
        let mut e = env(true, 3);
        let a = [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0];
        assert_eq!(
            e.step(Actions::Continuous(&a)).unwrap_err(),
            EnvError::NanAction {
                env: "LunarLanderContinuous-v3",
                instance: 1
            }
        );
    }

    #[test]
    fn discrete_action_out_of_range_is_an_error() {
        let mut e = env(false, 2);
        assert!(matches!(
            e.step(Actions::Discrete(&[0, 4])),
            Err(EnvError::ActionOutOfRange {
                instance: 1,
                action: 4,
                ..
            })
        ));
        assert!(matches!(
            e.step(Actions::Continuous(&[0.0, 0.0, 0.0, 0.0])),
            Err(EnvError::ActionKind { .. })
        ));
        assert!(matches!(
            LunarLanderVec::new(false, 0, 1, LunarOptions::default()),
            Err(EnvError::ZeroEnvs(_))
        ));
    }

    /// Gymnasium clips continuous actions to [−1, 1] before using them (§B.5 step 2).
    #[test]
    fn continuous_actions_are_clipped() {
        let (mut a, mut b) = (env(true, 2), env(true, 2));
        for _ in 0..20 {
            let oa = a
                .step(Actions::Continuous(&[5.0, -7.0, 1.0, 0.6]))
                .unwrap()
                .obs
                .clone();
            let ob = b
                .step(Actions::Continuous(&[1.0, -1.0, 1.0, 0.6]))
                .unwrap()
                .obs
                .clone();
            assert_eq!(oa, ob);
        }
    }

    /// §B.4: the reset step snaps the legs 0.6 m into place through the position solver; the
    /// joints then hold them at their anchors.
    #[test]
    fn reset_snaps_legs_onto_the_joints() {
        let e = env(false, 4);
        let model = Model::new();
        for i in 0..4 {
            let w = e.world(i);
            let hull_xf = model.transform(HULL, &w.bodies[HULL]);
            for leg in 1..3 {
                let xf = model.transform(leg, &w.bodies[leg]);
                let anchor = xf.apply(model.shapes.anchor_b[leg - 1]);
                let d = ((anchor[0] - hull_xf.p[0]).powi(2) + (anchor[1] - hull_xf.p[1]).powi(2))
                    .sqrt();
                assert!(d < 0.005, "instance {i} leg {leg}: anchor gap {d}");
            }
        }
    }

    /// Without auto-reset a finished instance keeps the world it ended in (obs = final_obs)
    /// until `reset()`, which then draws the episode the auto-reset would have started.
    #[test]
    fn without_auto_reset_holds_the_last_world_until_reset() {
        let mut auto = env(false, 1);
        let mut held = env(false, 1).without_auto_reset();
        for t in 0..400 {
            let a = auto.step(Actions::Discrete(&[0])).unwrap().clone();
            let h = held.step(Actions::Discrete(&[0])).unwrap().clone();
            assert_eq!(a.final_obs, h.final_obs, "step {t}");
            if h.done(0) {
                assert_eq!(h.obs, h.final_obs, "held: the last world's observation");
                let hull = &held.world(0).bodies[HULL];
                assert!(
                    hull.c[1] < 8.0,
                    "near the ground, not back at the top: {}",
                    hull.c[1]
                );
                assert_eq!(
                    held.reset(),
                    &a.obs[..],
                    "reset draws the auto-reset's episode"
                );
                return;
            }
        }
        panic!("free fall never ended");
    }

    /// Same-step auto-reset: `final_obs` keeps the finished episode's last observation.
    #[test]
    fn auto_reset_keeps_final_obs() {
        let mut e = env(false, 2);
        let mut ended = false;
        for _ in 0..400 {
            let out = e.step(Actions::Discrete(&[0, 0])).unwrap();
            if out.done(0) {
                assert_eq!(out.terminated[0], 1);
                assert_eq!(out.reward[0], -100.0, "free fall ends in a crash");
                assert!(out.episode_length[0] > 10);
                assert_ne!(out.obs[..8], out.final_obs[..8]);
                // The new episode starts near the top of the screen.
                assert!(out.obs[1] > 1.2, "{}", out.obs[1]);
                ended = true;
                break;
            }
            for i in 0..2 {
                if !out.done(i) {
                    assert_eq!(out.obs[i * 8..i * 8 + 8], out.final_obs[i * 8..i * 8 + 8]);
                }
            }
        }
        assert!(ended);
    }
}
