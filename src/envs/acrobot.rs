//! Acrobot-v1 exactly as Gymnasium (envs.md §A): "book" dynamics, one RK4 step of dt = 0.2,
//! wrap and clip, observation, reward, termination, TimeLimit(500), reset uniform(−0.1, 0.1)
//! rounded to f32.
//!
//! The per-instance step (`step_state`) is generic over [`Real`]: in f64 with libm it reproduces
//! Gymnasium (trace parity ≤ 1e-9), in f32 it is the same arithmetic as `shaders/acrobot.wgsl`,
//! which mirrors it line for line.

use super::{check_discrete, Actions, EnvError, EnvId, Precision, StepBatch, VecEnv};
use crate::math::Real;
use crate::rng::{Philox, Purpose};
use crate::snapshot::{Reader, SnapshotError, Writer};

pub const DT: f64 = 0.2;
pub const MAX_VEL_1: f64 = 4.0 * std::f64::consts::PI;
pub const MAX_VEL_2: f64 = 9.0 * std::f64::consts::PI;
pub const AVAIL_TORQUE: [f64; 3] = [-1.0, 0.0, 1.0];
pub const MAX_EPISODE_STEPS: u32 = 500;
pub const OBS_DIM: usize = 6;
pub const N_ACTIONS: usize = 3;
const ENV_NAME: &str = "Acrobot-v1";

/// Which reward the env returns (method.md §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardKind {
    /// Gymnasium's Acrobot-v1: −1 per step, 0 on the terminating step.
    #[default]
    Gymnasium,
    /// The paper's r = −1 − cos θ1 − cos(θ1 + θ2), on every step.
    PaperHeight,
}

impl std::str::FromStr for RewardKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "gymnasium" => Ok(RewardKind::Gymnasium),
            "paper-height" => Ok(RewardKind::PaperHeight),
            o => Err(format!(
                "unknown Acrobot reward `{o}` (expected gymnasium or paper-height)"
            )),
        }
    }
}

/// §A.5 "book" dynamics: derivatives of [θ1, θ2, θ̇1, θ̇2] under torque `a`.
/// The constants are written out as Gymnasium does (m = l = 1, lc = 0.5, I = 1, g = 9.8);
/// The gravity terms `cos(x − π/2)` are Gymnasium's form in f64 and, in f32, sin θ1 and the
/// angle-sum identity for θ1 + θ2 (see `Real::gravity_terms`).
#[inline(always)]
fn dsdt<R: Real>(s: [R; 4], a: R) -> [R; 4] {
    let [theta1, theta2, dtheta1, dtheta2] = s;
    let (m1, m2, l1, lc1, lc2, i1, i2, g) = (
        R::lit(1.0),
        R::lit(1.0),
        R::lit(1.0),
        R::lit(0.5),
        R::lit(0.5),
        R::lit(1.0),
        R::lit(1.0),
        R::lit(9.8),
    );
    let (sin_t2, cos_t2) = theta2.sin_cos();
    let d1 =
        m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + R::lit(2.0) * l1 * lc2 * cos_t2) + i1 + i2;
    let d2 = m2 * (lc2 * lc2 + l1 * lc2 * cos_t2) + i2;
    let (grav1, grav12) = R::gravity_terms(theta1, theta2, sin_t2, cos_t2);
    let phi2 = m2 * lc2 * g * grav12;
    let phi1 = -m2 * l1 * lc2 * dtheta2.square() * sin_t2
        - R::lit(2.0) * m2 * l1 * lc2 * dtheta2 * dtheta1 * sin_t2
        + (m1 * lc1 + m2 * l1) * g * grav1
        + phi2;
    // The divisions by d1 (`Real::div_by`: f64 divides, f32 multiplies by 1/d1).
    let inv_d1 = R::lit(1.0) / d1;
    let ddtheta2 =
        (a + R::div_by(d2, d1, inv_d1) * phi1 - m2 * l1 * lc2 * dtheta1.square() * sin_t2 - phi2)
            / (m2 * lc2 * lc2 + i2 - R::div_by(d2.square(), d1, inv_d1));
    let ddtheta1 = R::div_by(-(d2 * ddtheta2 + phi1), d1, inv_d1);
    [dtheta1, dtheta2, ddtheta1, ddtheta2]
}

#[inline(always)]
fn axpy<R: Real>(y: [R; 4], h: R, k: [R; 4]) -> [R; 4] {
    [
        y[0] + h * k[0],
        y[1] + h * k[1],
        y[2] + h * k[2],
        y[3] + h * k[3],
    ]
}

/// Wrap into [−π, π] (Gymnasium: `while x > π: x -= 2π; while x < −π: x += 2π`). Two
/// conditional corrections each way cover |x| < 5π, which one 0.2 s step cannot leave; being
/// branch-free, the batched f32 loop vectorises and the shader does the same.
#[inline(always)]
fn wrap<R: Real>(x: R) -> R {
    let pi = R::lit(std::f64::consts::PI);
    let tau = R::lit(2.0 * std::f64::consts::PI);
    let mut x = x;
    x = if x > pi { x - tau } else { x };
    x = if x > pi { x - tau } else { x };
    x = if x < -pi { x + tau } else { x };
    x = if x < -pi { x + tau } else { x };
    x
}

#[inline(always)]
fn clip<R: Real>(x: R, lim: R) -> R {
    if x < -lim {
        -lim
    } else if x > lim {
        lim
    } else {
        x
    }
}

/// §A.4: one env step of the internal state: RK4 over [0, 0.2] with constant torque, then wrap
/// θ1, θ2 and clip θ̇1, θ̇2 (no clipping inside the stages).
#[inline(always)]
pub fn step_state<R: Real>(s: [R; 4], torque: R) -> [R; 4] {
    let h = R::lit(DT);
    let half = R::lit(DT / 2.0);
    let k1 = dsdt(s, torque);
    let k2 = dsdt(axpy(s, half, k1), torque);
    let k3 = dsdt(axpy(s, half, k2), torque);
    let k4 = dsdt(axpy(s, h, k3), torque);
    let sixth = h / R::lit(6.0);
    let two = R::lit(2.0);
    let mut ns = [s[0]; 4];
    for j in 0..4 {
        ns[j] = s[j] + sixth * (k1[j] + two * k2[j] + two * k3[j] + k4[j]);
    }
    [
        wrap(ns[0]),
        wrap(ns[1]),
        clip(ns[2], R::lit(MAX_VEL_1)),
        clip(ns[3], R::lit(MAX_VEL_2)),
    ]
}

/// §A.4 steps 5–6: terminated iff −cos θ1 − cos(θ1 + θ2) > 1.
#[inline(always)]
pub fn height<R: Real>(s: [R; 4]) -> R {
    let (c1, c12) = R::cos_terms(s[0], s[1]);
    -c1 - c12
}

/// Reward of a step that ended in state `s` (`terminated` from [`height`]).
#[inline(always)]
pub fn reward<R: Real>(kind: RewardKind, s: [R; 4], terminated: bool) -> R {
    match kind {
        RewardKind::Gymnasium => {
            if terminated {
                R::lit(0.0)
            } else {
                R::lit(-1.0)
            }
        }
        RewardKind::PaperHeight => {
            let (c1, c12) = R::cos_terms(s[0], s[1]);
            R::lit(-1.0) - c1 - c12
        }
    }
}

/// §A.2 observation [cos θ1, sin θ1, cos θ2, sin θ2, θ̇1, θ̇2], rounded to f32.
#[inline(always)]
pub fn observe<R: Real>(s: [R; 4]) -> [f32; OBS_DIM] {
    let (s1, c1) = s[0].sin_cos();
    let (s2, c2) = s[1].sin_cos();
    [
        c1.to_f32(),
        s1.to_f32(),
        c2.to_f32(),
        s2.to_f32(),
        s[2].to_f32(),
        s[3].to_f32(),
    ]
}

/// §A.3 reset: four uniforms in [−0.1, 0.1), as f32 values. The uniform's top 24 bits `u` give
/// (u − 2^23)·(0.2 / 2^24): one correctly rounded f32 multiply of an exact integer, so WGSL
/// (`acrobot_reset` in `shaders/acrobot.wgsl`) produces the same bits.
#[inline(always)]
pub fn reset_state(rng: &Philox, instance: u32, step: u32) -> [f32; 4] {
    rng.u32x4(instance, step, Purpose::Reset, 0)
        .map(|x| ((x >> 8) as i32 - 8_388_608) as f32 * (0.2f32 / 16_777_216.0))
}

/// State of N Acrobot instances, structure of arrays.
#[derive(Clone, Debug)]
struct Soa<R> {
    th1: Vec<R>,
    th2: Vec<R>,
    dth1: Vec<R>,
    dth2: Vec<R>,
}

impl<R: Real> Soa<R> {
    fn new(n: usize) -> Self {
        Self {
            th1: vec![R::lit(0.0); n],
            th2: vec![R::lit(0.0); n],
            dth1: vec![R::lit(0.0); n],
            dth2: vec![R::lit(0.0); n],
        }
    }
    #[inline(always)]
    fn get(&self, i: usize) -> [R; 4] {
        [self.th1[i], self.th2[i], self.dth1[i], self.dth2[i]]
    }
    #[inline(always)]
    fn set(&mut self, i: usize, s: [R; 4]) {
        self.th1[i] = s[0];
        self.th2[i] = s[1];
        self.dth1[i] = s[2];
        self.dth2[i] = s[3];
    }
}

/// Instances per parallel work item: large enough to amortise the fork, small enough to balance.
const PAR_CHUNK: usize = 4096;

/// The physics pass over one contiguous slice of instances: branch-free per lane, so LLVM
/// vectorises it (every slice is re-cut to the same length to drop bounds checks).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn physics_pass_body<R: Real>(
    kind: RewardKind,
    th1: &mut [R],
    th2: &mut [R],
    dth1: &mut [R],
    dth2: &mut [R],
    actions: &[u32],
    obs: &mut [f32],
    reward_out: &mut [f32],
    term_out: &mut [u32],
) {
    let n = th1.len();
    let (th2, dth1, dth2) = (&mut th2[..n], &mut dth1[..n], &mut dth2[..n]);
    let (actions, reward_out, term_out) = (&actions[..n], &mut reward_out[..n], &mut term_out[..n]);
    let obs = &mut obs[..n * OBS_DIM];
    for i in 0..n {
        let s = [th1[i], th2[i], dth1[i], dth2[i]];
        let torque = R::lit(actions[i] as f64 - 1.0);
        let ns = step_state(s, torque);
        let terminated = height(ns) > R::lit(1.0);
        th1[i] = ns[0];
        th2[i] = ns[1];
        dth1[i] = ns[2];
        dth2[i] = ns[3];
        reward_out[i] = reward(kind, ns, terminated).to_f32();
        term_out[i] = terminated as u32;
        let o = observe(ns);
        for j in 0..OBS_DIM {
            obs[i * OBS_DIM + j] = o[j];
        }
    }
}

/// The same pass compiled for AVX2 + FMA (8 f32 lanes). No `mul_add` is written and Rust never
/// contracts `a * b + c`, so the results are bit-identical to the baseline build.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn physics_pass_avx2<R: Real>(
    kind: RewardKind,
    th1: &mut [R],
    th2: &mut [R],
    dth1: &mut [R],
    dth2: &mut [R],
    actions: &[u32],
    obs: &mut [f32],
    reward_out: &mut [f32],
    term_out: &mut [u32],
) {
    physics_pass_body(
        kind, th1, th2, dth1, dth2, actions, obs, reward_out, term_out,
    )
}

#[allow(clippy::too_many_arguments)]
fn physics_pass<R: Real>(
    kind: RewardKind,
    th1: &mut [R],
    th2: &mut [R],
    dth1: &mut [R],
    dth2: &mut [R],
    actions: &[u32],
    obs: &mut [f32],
    reward_out: &mut [f32],
    term_out: &mut [u32],
) {
    #[cfg(target_arch = "x86_64")]
    if crate::parallel::has_avx2_fma() {
        // SAFETY: the CPU supports AVX2 and FMA (checked at run time just above).
        unsafe {
            return physics_pass_avx2(
                kind, th1, th2, dth1, dth2, actions, obs, reward_out, term_out,
            );
        }
    }
    physics_pass_body(
        kind, th1, th2, dth1, dth2, actions, obs, reward_out, term_out,
    )
}

/// Run `physics_pass` over all instances, split over the available cores.
#[allow(clippy::too_many_arguments)]
fn physics_all<R: Real + Send + Sync>(
    kind: RewardKind,
    soa: &mut Soa<R>,
    actions: &[u32],
    out: &mut StepBatch,
) {
    let n = soa.th1.len();
    let threads = crate::parallel::threads_for(n, PAR_CHUNK);
    let per = n.div_ceil(threads);
    if threads <= 1 {
        physics_pass(
            kind,
            &mut soa.th1,
            &mut soa.th2,
            &mut soa.dth1,
            &mut soa.dth2,
            actions,
            &mut out.final_obs,
            &mut out.reward,
            &mut out.terminated,
        );
        return;
    }
    std::thread::scope(|scope| {
        let parts = soa
            .th1
            .chunks_mut(per)
            .zip(soa.th2.chunks_mut(per))
            .zip(soa.dth1.chunks_mut(per))
            .zip(soa.dth2.chunks_mut(per))
            .zip(actions.chunks(per))
            .zip(out.final_obs.chunks_mut(per * OBS_DIM))
            .zip(out.reward.chunks_mut(per))
            .zip(out.terminated.chunks_mut(per));
        for (((((((a, b), c), d), act), o), r), t) in parts {
            scope.spawn(move || physics_pass(kind, a, b, c, d, act, o, r, t));
        }
    });
}

/// N Acrobot-v1 instances with same-step auto-reset and the 500-step time limit.
pub struct AcrobotVec {
    n: usize,
    rng: Philox,
    kind: RewardKind,
    /// TimeLimit (Gymnasium's `max_episode_steps`; Acrobot-v1 registers 500).
    max_steps: u32,
    /// Same-step auto-reset (the default); off, a finished instance keeps its last state until
    /// `reset()` (`without_auto_reset`).
    auto_reset: bool,
    state: AcrobotState,
    /// Steps taken by each instance since construction: the RNG step counter.
    global_step: Vec<u32>,
    ep_step: Vec<u32>,
    ep_return: Vec<f32>,
    out: StepBatch,
}

enum AcrobotState {
    F64(Soa<f64>),
    F32(Soa<f32>),
}

impl AcrobotVec {
    /// Bytes one instance holds at least: its four state variables (in f32), its step counters
    /// and return, and its observation.
    pub fn instance_bytes() -> usize {
        4 * 4 + 3 * 4 + 6 * 4
    }

    /// The same env with another time limit (`EnvOptions::max_episode_steps`, which
    /// `EnvOptions::validate` keeps ≥ 1).
    /// A finished episode's instance keeps the state it ended in (`obs` is then `final_obs`)
    /// until the caller's `reset()`, which draws what the auto-reset would have drawn: `render`
    /// draws that last state, as Gymnasium's `render()` after the final step shows it.
    pub fn without_auto_reset(mut self) -> Self {
        self.auto_reset = false;
        self
    }

    pub fn with_time_limit(mut self, max_steps: u32) -> Self {
        self.max_steps = max_steps;
        self
    }

    pub fn new(n: usize, seed: u64, precision: Precision, kind: RewardKind) -> Self {
        let state = match precision {
            Precision::F64 => AcrobotState::F64(Soa::new(n)),
            Precision::F32 => AcrobotState::F32(Soa::new(n)),
        };
        let mut env = Self {
            n,
            rng: Philox::new(seed),
            kind,
            max_steps: MAX_EPISODE_STEPS,
            auto_reset: true,
            state,
            global_step: vec![0; n],
            ep_step: vec![0; n],
            ep_return: vec![0.0; n],
            out: StepBatch::new(n, OBS_DIM),
        };
        env.reset();
        env
    }

    /// Overwrite instance `i`'s state (replay of a recorded reset, tests).
    pub fn set_state(&mut self, i: usize, s: [f64; 4]) {
        match &mut self.state {
            AcrobotState::F64(soa) => soa.set(i, s),
            AcrobotState::F32(soa) => soa.set(i, s.map(|x| x as f32)),
        }
        let obs = self.observe_instance(i);
        self.out.obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&obs);
        self.ep_step[i] = 0;
        self.ep_return[i] = 0.0;
    }

    /// Instance `i`'s internal state, widened to f64.
    pub fn state(&self, i: usize) -> [f64; 4] {
        match &self.state {
            AcrobotState::F64(soa) => soa.get(i),
            AcrobotState::F32(soa) => soa.get(i).map(|x| x as f64),
        }
    }

    fn observe_instance(&self, i: usize) -> [f32; OBS_DIM] {
        match &self.state {
            AcrobotState::F64(soa) => observe(soa.get(i)),
            AcrobotState::F32(soa) => observe(soa.get(i)),
        }
    }

    fn reset_instance(&mut self, i: usize) {
        let s = reset_state(&self.rng, i as u32, self.global_step[i]);
        self.set_state(i, s.map(|x| x as f64));
    }
}

impl VecEnv for AcrobotVec {
    fn id(&self) -> EnvId {
        EnvId::Acrobot
    }
    fn num_envs(&self) -> usize {
        self.n
    }
    fn reset(&mut self) -> &[f32] {
        for i in 0..self.n {
            self.reset_instance(i);
        }
        &self.out.obs
    }
    fn obs(&self) -> &[f32] {
        &self.out.obs
    }
    fn save_state(&self, w: &mut Writer) {
        w.section(ENV_NAME);
        match &self.state {
            AcrobotState::F64(soa) => {
                w.put(&64u32);
                for v in [&soa.th1, &soa.th2, &soa.dth1, &soa.dth2] {
                    w.put_slice(v);
                }
            }
            AcrobotState::F32(soa) => {
                w.put(&32u32);
                for v in [&soa.th1, &soa.th2, &soa.dth1, &soa.dth2] {
                    w.put_slice(v);
                }
            }
        }
        w.put(&self.global_step);
        w.put(&self.ep_step);
        w.put(&self.ep_return);
        w.put(&self.out.obs);
    }
    fn load_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        r.section(ENV_NAME)?;
        let bits: u32 = r.get()?;
        match &mut self.state {
            AcrobotState::F64(soa) if bits == 64 => {
                for v in [&mut soa.th1, &mut soa.th2, &mut soa.dth1, &mut soa.dth2] {
                    r.fill(v, "the f64 state")?;
                }
            }
            AcrobotState::F32(soa) if bits == 32 => {
                for v in [&mut soa.th1, &mut soa.th2, &mut soa.dth1, &mut soa.dth2] {
                    r.fill(v, "the f32 state")?;
                }
            }
            _ => {
                return Err(r.invalid(format!(
                    "an f{bits} state for an env of the other precision"
                )))
            }
        }
        r.fill(&mut self.global_step, "the step counters")?;
        r.fill(&mut self.ep_step, "the episode steps")?;
        r.fill(&mut self.ep_return, "the episode returns")?;
        r.fill(&mut self.out.obs, "the observations")
    }
    fn step(&mut self, actions: Actions<'_>) -> Result<&StepBatch, EnvError> {
        let actions = check_discrete(ENV_NAME, actions, self.n, N_ACTIONS)?;
        // Pass 1 (vectorised): physics, reward, termination, the step's own observation.
        match &mut self.state {
            AcrobotState::F64(soa) => physics_all(self.kind, soa, actions, &mut self.out),
            AcrobotState::F32(soa) => physics_all(self.kind, soa, actions, &mut self.out),
        }
        // Pass 2 (cheap, scalar): counters, time limit, same-step auto-reset.
        for i in 0..self.n {
            self.global_step[i] = self.global_step[i].wrapping_add(1);
            self.ep_step[i] += 1;
            self.ep_return[i] += self.out.reward[i];
            let truncated = self.out.terminated[i] == 0 && self.ep_step[i] >= self.max_steps;
            self.out.truncated[i] = truncated as u32;
            let range = i * OBS_DIM..(i + 1) * OBS_DIM;
            let ended = self.out.terminated[i] != 0 || truncated;
            if ended {
                self.out.episode_return[i] = self.ep_return[i];
                self.out.episode_length[i] = self.ep_step[i];
            }
            if ended && self.auto_reset {
                self.reset_instance(i);
            } else {
                let (fin, obs) = (&self.out.final_obs[range.clone()], range);
                let fin: [f32; OBS_DIM] = fin.try_into().expect("OBS_DIM slice");
                self.out.obs[obs].copy_from_slice(&fin);
            }
        }
        Ok(&self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// envs.md §A.5 example: seed 0's f32 reset state, action 0 → the recorded next state.
    #[test]
    #[allow(clippy::excessive_precision)] // the spec's printed f32 values
    fn spec_example_step_f64() {
        let s0 = [0.027392337f32, -0.046042658, -0.091805294, -0.096694469].map(|x| x as f64);
        let s1 = step_state(s0, -1.0f64);
        let want = [
            0.018733548263415892,
            -0.09227109779477985,
            0.005297639786117456,
            -0.3585253877533655,
        ];
        for j in 0..4 {
            assert!(
                (s1[j] - want[j]).abs() < 1e-15,
                "{j}: {} vs {}",
                s1[j],
                want[j]
            );
        }
    }

    #[test]
    fn reset_is_in_range_and_f32() {
        let rng = Philox::new(3);
        for i in 0..1000 {
            for x in reset_state(&rng, i, 0) {
                assert!((-0.1..0.1).contains(&x), "{x}");
            }
        }
    }

    #[test]
    fn truncates_at_500_and_auto_resets() {
        let mut env = AcrobotVec::new(2, 1, Precision::F64, RewardKind::Gymnasium);
        let acts = [1u32, 1u32];
        for t in 1..=500u32 {
            let out = env.step(Actions::Discrete(&acts)).unwrap();
            // Torque 0 from near rest never reaches the goal height.
            assert_eq!(out.terminated, vec![0, 0]);
            assert_eq!(out.truncated[0], (t == 500) as u32, "step {t}");
            if t == 500 {
                assert_eq!(out.episode_length[0], 500);
                assert_eq!(out.episode_return[0], -500.0);
                assert_ne!(out.obs, out.final_obs, "obs is the new episode's");
            }
        }
    }

    /// Without auto-reset a finished instance keeps its last state (obs = final_obs) until
    /// `reset()`, which then draws the episode the auto-reset would have started.
    #[test]
    fn without_auto_reset_holds_the_last_state_until_reset() {
        let mut auto =
            AcrobotVec::new(1, 3, Precision::F64, RewardKind::Gymnasium).with_time_limit(20);
        let mut held = AcrobotVec::new(1, 3, Precision::F64, RewardKind::Gymnasium)
            .with_time_limit(20)
            .without_auto_reset();
        for t in 1..=20u32 {
            let a = auto.step(Actions::Discrete(&[t % 3])).unwrap().clone();
            let h = held.step(Actions::Discrete(&[t % 3])).unwrap().clone();
            assert_eq!(a.final_obs, h.final_obs, "step {t}");
            assert_eq!(
                (a.truncated[0], h.truncated[0]),
                ((t == 20) as u32, (t == 20) as u32)
            );
            if t == 20 {
                assert_eq!(h.episode_length[0], 20);
                assert_eq!(h.obs, h.final_obs, "held: the last state's observation");
                assert_eq!(held.obs(), &h.final_obs[..]);
                assert_eq!(observe(held.state(0))[..], h.final_obs[..]);
                assert_ne!(a.obs, a.final_obs, "auto: the new episode's");
                assert_eq!(
                    held.reset(),
                    &a.obs[..],
                    "reset draws the auto-reset's episode"
                );
            }
        }
    }

    #[test]
    fn bad_actions_are_errors() {
        let mut env = AcrobotVec::new(2, 1, Precision::F32, RewardKind::Gymnasium);
        assert!(matches!(
            env.step(Actions::Discrete(&[0, 3])),
            Err(EnvError::ActionOutOfRange { instance: 1, .. })
        ));
        assert!(matches!(
            env.step(Actions::Discrete(&[0])),
            Err(EnvError::ActionCount { .. })
        ));
    }
}

#[cfg(test)]
mod batch_tests {
    use super::*;

    /// The batched, multiversioned (AVX2) physics pass gives bit-identical results to stepping
    /// each instance with the scalar `step_state`, auto-resets included.
    #[test]
    fn batched_equals_scalar_per_instance() {
        let n = 37; // not a multiple of the SIMD width
        let mut env = AcrobotVec::new(n, 9, Precision::F32, RewardKind::Gymnasium);
        let rng = Philox::new(9);
        let mut scalar: Vec<[f32; 4]> = (0..n).map(|i| reset_state(&rng, i as u32, 0)).collect();
        let mut steps = vec![0u32; n];
        let mut global = vec![0u32; n];
        for t in 0..1200u32 {
            let acts: Vec<u32> = (0..n as u32).map(|i| (i * 7 + t * 3) % 3).collect();
            let out = env.step(Actions::Discrete(&acts)).unwrap().clone();
            for i in 0..n {
                let s = step_state(scalar[i], acts[i] as f32 - 1.0);
                global[i] += 1;
                steps[i] += 1;
                let term = height(s) > 1.0;
                assert_eq!(out.final_obs[i * 6..i * 6 + 6], observe(s), "t {t} i {i}");
                assert_eq!(out.terminated[i], term as u32);
                scalar[i] = s;
                if term || steps[i] == 500 {
                    scalar[i] = reset_state(&rng, i as u32, global[i]);
                    steps[i] = 0;
                }
                assert_eq!(out.obs[i * 6..i * 6 + 6], observe(scalar[i]));
            }
        }
    }
}
