//! Counter-based random numbers: Philox4x32-10 (Salmon et al., "Parallel random numbers: as easy
//! as 1, 2, 3", SC'11; the generator of cuRAND, JAX and PyTorch).
//!
//! design.md §Randomness: key = run seed, counter = (instance, step, purpose, block). A draw
//! therefore depends only on *what* it is for, never on the backend, the thread count or the
//! order of work, and `shaders/rng.wgsl` computes the same bits with u32 arithmetic only.

/// Philox4x32 round multipliers and Weyl key increments (Random123 `philox.h`).
const PHILOX_M0: u32 = 0xD251_1F53;
const PHILOX_M1: u32 = 0xCD9E_8D57;
const PHILOX_W0: u32 = 0x9E37_79B9;
const PHILOX_W1: u32 = 0xBB67_AE85;

/// What a draw is for: the third counter word. Distinct purposes give independent streams.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// Environment reset state (Acrobot's 4 uniforms, LunarLander's terrain and force).
    Reset = 1,
    /// Random actions of the benchmark / random policy. Discrete actions share one call per
    /// eight steps ([`Philox::random_discrete_action`]); continuous ones use (instance, step).
    RandomAction = 2,
    /// The exploration draws of one step ([`Philox::explore_uniforms`]): word 0 is ξ of the
    /// test ξ < ε (Eq. 1, Eq. 8), word 1 the u of the categorical draw of Softmax sampling
    /// (Eq. 2) or of a uniform random action.
    ExploreTest = 3,
    /// Gaussian action noise of DDPG's optional `action_noise` (docs/method.md §2):
    /// normal j of (instance, step, ActionNoise) for action dimension j ([`Philox::normals4`]).
    ActionNoise = 4,
    /// LunarLander engine dispersion (envs.md §B.5 step 4).
    Dispersion = 5,
    /// The Gaussian perturbations n_k of DDPG's Softmax candidates (docs/method.md §2):
    /// [`Philox::candidate_normal`].
    CandidateNoise = 6,
    /// Replay-buffer sampling on the host.
    Replay = 7,
    /// Network initialisation.
    Init = 8,
    /// The target policy smoothing noise of DDPG's critic target (`target_noise`,
    /// docs/method.md §3): normal j of (batch row, update, TargetNoise) for action dimension j.
    TargetNoise = 9,
}

impl Purpose {
    /// Every purpose, for the constants the shaders are given (`backend::wgpu::layout`).
    pub const ALL: [Purpose; 9] = [
        Purpose::Reset,
        Purpose::RandomAction,
        Purpose::ExploreTest,
        Purpose::ActionNoise,
        Purpose::Dispersion,
        Purpose::CandidateNoise,
        Purpose::Replay,
        Purpose::Init,
        Purpose::TargetNoise,
    ];
}

/// One Philox4x32 round: two 32×32→64 multiplies, then the word permutation of Random123.
#[inline(always)]
fn philox_round(c: [u32; 4], k: [u32; 2]) -> [u32; 4] {
    let p0 = (PHILOX_M0 as u64) * (c[0] as u64);
    let p1 = (PHILOX_M1 as u64) * (c[2] as u64);
    let (hi0, lo0) = ((p0 >> 32) as u32, p0 as u32);
    let (hi1, lo1) = ((p1 >> 32) as u32, p1 as u32);
    [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0]
}

/// Random123's `kat_vectors`, the three philox4x32 10 lines (counter, key → output): the
/// known answers both twins are tested against (this module's tests and the WGSL Philox's in
/// `tests/wgpu_parity.rs`).
#[doc(hidden)]
pub const KNOWN_ANSWERS: [([u32; 4], [u32; 2], [u32; 4]); 3] = [
    (
        [0; 4],
        [0; 2],
        [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8],
    ),
    (
        [u32::MAX; 4],
        [u32::MAX; 2],
        [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd],
    ),
    (
        [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
        [0xa4093822, 0x299f31d0],
        [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1],
    ),
];

/// Philox4x32-10: ten rounds, the key bumped by the Weyl constants before rounds 2..10.
#[inline(always)]
pub fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = counter;
    let mut k = key;
    c = philox_round(c, k);
    for _ in 1..10 {
        k[0] = k[0].wrapping_add(PHILOX_W0);
        k[1] = k[1].wrapping_add(PHILOX_W1);
        c = philox_round(c, k);
    }
    c
}

/// u32 → uniform f32 in [0, 1): the top 24 bits, exactly representable, never 1.0.
#[inline(always)]
pub fn u32_to_unit_f32(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Two u32 → uniform f64 in [0, 1) with 53 bits (used only where f64 is wanted on the host).
#[inline(always)]
pub fn u32x2_to_unit_f64(hi: u32, lo: u32) -> f64 {
    let bits = ((hi as u64) << 21) ^ ((lo as u64) >> 11);
    (bits & ((1u64 << 53) - 1)) as f64 * (1.0 / 9_007_199_254_740_992.0)
}

/// The run's generator: just the key. Every draw names its counter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Philox {
    pub key: [u32; 2],
}

impl Philox {
    /// Key from a 64-bit seed (low word first).
    pub fn new(seed: u64) -> Self {
        Self {
            key: [seed as u32, (seed >> 32) as u32],
        }
    }

    /// Four u32 for (instance, step, purpose, block).
    #[inline(always)]
    pub fn u32x4(&self, instance: u32, step: u32, purpose: Purpose, block: u32) -> [u32; 4] {
        philox4x32_10([instance, step, purpose as u32, block], self.key)
    }

    /// Four uniforms in [0, 1) for (instance, step, purpose, block).
    #[inline(always)]
    pub fn uniform4(&self, instance: u32, step: u32, purpose: Purpose, block: u32) -> [f32; 4] {
        self.u32x4(instance, step, purpose, block)
            .map(u32_to_unit_f32)
    }

    /// A uniformly random *discrete* action in 0..n of `instance` at `step`: the 16-bit half
    /// `step & 1` of word `(step >> 1) & 3` of the call (instance, step >> 3, RandomAction, 0),
    /// mapped as ⌊h·n / 2^16⌋ (n ≤ 2^16; each action's probability is within 2^-16 of 1/n).
    /// One call serves eight consecutive steps, so the fused WGSL kernel draws once per 8-step
    /// block (`shaders/fused.wgsl`, `fused_random`) instead of paying ten Philox rounds per step;
    /// every backend uses this mapping, so random actions stay identical across backends.
    #[inline(always)]
    pub fn random_discrete_action(&self, instance: u32, step: u32, n: u32) -> u32 {
        let x = self.u32x4(instance, step >> 3, Purpose::RandomAction, 0);
        let h = (x[((step >> 1) & 3) as usize] >> (16 * (step & 1))) & 0xFFFF;
        (h * n) >> 16
    }

    /// (ξ, u) of an exploring action of `instance` at `step`: words 0 and 1 of one call
    /// (instance, step, ExploreTest, 0), so a step costs one Philox call (every backend, WGSL too).
    #[inline(always)]
    pub fn explore_uniforms(&self, instance: u32, step: u32) -> (f32, f32) {
        let x = self.u32x4(instance, step, Purpose::ExploreTest, 0);
        (u32_to_unit_f32(x[0]), u32_to_unit_f32(x[1]))
    }

    /// Four standard normals for (instance, step, purpose, block): the call's four uniforms as
    /// two Box–Muller pairs (words 0, 1 → normals 0, 1; words 2, 3 → normals 2, 3). Normal j of a
    /// stream is `normals4(.., j / 4)[j % 4]`; candidate k = 1..K−1 of a d-dimensional action
    /// takes j = (k − 1)·d + dim (`explore::continuous`).
    #[inline]
    pub fn normals4(&self, instance: u32, step: u32, purpose: Purpose, block: u32) -> [f32; 4] {
        let u = self.uniform4(instance, step, purpose, block);
        let (a, b) = box_muller(u[0], u[1]);
        let (c, d) = box_muller(u[2], u[3]);
        [a, b, c, d]
    }

    /// A derived generator for a sub-stream (evaluation instances, replay sampling, …), so that
    /// those draws never collide with the training instances' counters.
    pub fn derive(&self, tag: u32) -> Self {
        let out = philox4x32_10([tag, 0x5EED_0000, 0, 0], self.key);
        Self {
            key: [out[0], out[1]],
        }
    }
}

/// Standard normal from two uniforms (Box–Muller); `u1` ∈ [0, 1) is mapped to (0, 1].
#[inline(always)]
pub fn box_muller(u1: f32, u2: f32) -> (f32, f32) {
    let r = (-2.0 * (1.0 - u1).ln()).sqrt();
    let a = std::f32::consts::TAU * u2;
    (r * a.cos(), r * a.sin())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_discrete_actions_tile_one_call_per_eight_steps() {
        let g = Philox::new(77);
        for step in [0u32, 1, 2, 3, 4, 7, 8, 401, 4095, u32::MAX] {
            let block = g.u32x4(9, step / 8, Purpose::RandomAction, 0);
            let half = (block[((step % 8) / 2) as usize] >> (16 * (step % 2))) & 0xFFFF;
            assert_eq!(g.random_discrete_action(9, step, 3), half * 3 / 65536);
        }
        // All actions occur, with frequencies near 1/n (20 000 draws, 4 actions: ±3 %).
        let mut count = [0u32; 4];
        for step in 0..20_000 {
            let a = g.random_discrete_action(5, step, 4);
            count[a as usize] += 1;
        }
        for c in count {
            assert!((4850..=5150).contains(&c), "{count:?}");
        }
    }

    #[test]
    fn known_answer_vectors() {
        for (ctr, key, want) in KNOWN_ANSWERS {
            assert_eq!(philox4x32_10(ctr, key), want);
        }
    }

    #[test]
    fn unit_f32_range() {
        assert_eq!(u32_to_unit_f32(0), 0.0);
        assert!(u32_to_unit_f32(u32::MAX) < 1.0);
    }

    #[test]
    fn purposes_give_different_streams() {
        let g = Philox::new(7);
        assert_ne!(
            g.u32x4(0, 0, Purpose::Reset, 0),
            g.u32x4(0, 0, Purpose::ExploreTest, 0)
        );
        assert_ne!(g.derive(1).key, g.derive(2).key);
    }
}
