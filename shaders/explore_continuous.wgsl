// Exploration over the lander's continuous action box [−1, 1]² for DDPG, the twin of
// src/explore/continuous.rs (method.md §2): the branch an instance takes (ε-greedy, Softmax over
// candidates, RB-DDPG), the uniform action, the candidates C(s) = {μ(s)} ∪ {clip(μ(s) + σ_c·n_k)}
// and the optional Gaussian action noise, each from the same Philox counters as the CPU.

const CHOICE_GREEDY: u32 = 0u;
const CHOICE_UNIFORM: u32 = 1u;
const CHOICE_CANDIDATES: u32 = 2u;
// The action box's bounds BOX_LOW, BOX_HIGH are generated from the env's `ActionSpace`
// (src/backend/wgpu/lunar_layout.rs).

// `Explorer::continuous_choice`: the branch of an instance with ε `eps` and test uniform ξ.
fn continuous_choice(strategy: u32, eps: f32, xi: f32) -> u32 {
    switch strategy {
        case STRATEGY_EPSILON_GREEDY: {
            return select(CHOICE_GREEDY, CHOICE_UNIFORM, xi < eps);
        }
        case STRATEGY_SOFTMAX: {
            return CHOICE_CANDIDATES;
        }
        case STRATEGY_RBE_SOFTMAX: {
            return select(CHOICE_GREEDY, CHOICE_CANDIDATES, xi < eps);
        }
        default: {
            return CHOICE_GREEDY;
        }
    }
}

// `uniform_box_action`: low + (high − low)·u, word d of (instance, step, RandomAction, 0) for
// dimension d.
fn uniform_box_action(instance: u32, step: u32) -> vec2<f32> {
    let x = rng_u32x4(instance, step, PURPOSE_RANDOM_ACTION, 0u);
    return vec2<f32>(
        BOX_LOW + (BOX_HIGH - BOX_LOW) * u32_to_unit_f32(x.x),
        BOX_LOW + (BOX_HIGH - BOX_LOW) * u32_to_unit_f32(x.y),
    );
}

// Candidate `c` of `candidate_set` (c = 0 is μ(s)): dimension d of candidate c ≥ 1 takes normal
// j = (c − 1)·2 + d of the (instance, step, CandidateNoise) stream, which for two dimensions is one
// Box–Muller pair: words 0, 1 of call (c − 1) / 2 for odd c, words 2, 3 for even c. The CPU builds
// the whole set at once; here each candidate is built when the critic scores it.
fn candidate(instance: u32, step: u32, mu: vec2<f32>, sigma: f32, c: u32) -> vec2<f32> {
    if (c == 0u) {
        return mu;
    }
    let j = (c - 1u) * 2u;
    let x = rng_u32x4(instance, step, PURPOSE_CANDIDATE_NOISE, j / 4u);
    var z: vec2<f32>;
    if ((j & 3u) == 0u) {
        z = box_muller(u32_to_unit_f32(x.x), u32_to_unit_f32(x.y));
    } else {
        z = box_muller(u32_to_unit_f32(x.z), u32_to_unit_f32(x.w));
    }
    return clamp(mu + sigma * z, vec2<f32>(BOX_LOW), vec2<f32>(BOX_HIGH));
}

// `add_action_noise`: σ·N(0, 1) added to each dimension, clipped to the box.
fn add_action_noise(instance: u32, step: u32, sigma: f32, a: vec2<f32>) -> vec2<f32> {
    let z = normals4(instance, step, PURPOSE_ACTION_NOISE, 0u);
    return clamp(a + sigma * z.xy, vec2<f32>(BOX_LOW), vec2<f32>(BOX_HIGH));
}
