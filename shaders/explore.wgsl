// Exploration strategies per instance, the twin of src/explore (method.md §1): the ε test, Softmax
// sampling (Eq. 2), argmax, and the per-instance RBE (Eqs. 3–7) and VDBE updates.
// Q-values are read from q_cur[0..n].

// argmax with numpy's tie rule: the first maximal index.
fn explore_argmax(n: u32) -> u32 {
    var best = 0u;
    var best_q = q_cur[0];
    for (var a = 1u; a < n; a += 1u) {
        if (q_cur[a] > best_q) {
            best = a;
            best_q = q_cur[a];
        }
    }
    return best;
}

// A uniform action from u ∈ [0, 1): ⌊u·n⌋, clamped against rounding to n.
fn explore_uniform_action(u: f32, n: u32) -> u32 {
    return min(u32(u * f32(n)), n - 1u);
}

// Eq. 2 by inverse CDF, the max subtracted first so no exponent is positive.
fn explore_softmax_sample(n: u32, inv_tau: f32, u: f32) -> u32 {
    var m = q_cur[0];
    for (var a = 1u; a < n; a += 1u) {
        m = max(m, q_cur[a]);
    }
    var total = 0.0f;
    for (var a = 0u; a < n; a += 1u) {
        total += exp((q_cur[a] - m) * inv_tau);
    }
    let target_mass = u * total;
    var cum = 0.0f;
    for (var a = 0u; a < n; a += 1u) {
        cum += exp((q_cur[a] - m) * inv_tau);
        if (target_mass < cum) {
            return a;
        }
    }
    // u·total rounded up to total: the last action.
    return n - 1u;
}

// Eq. 1, Eq. 2 and Eq. 8: the action of one instance with ε `eps`, uniforms ξ (test) and u
// (`strategy` as `params.strategy`).
fn explore_select(strategy: u32, eps: f32, xi: f32, u: f32, n: u32) -> u32 {
    switch strategy {
        case STRATEGY_GREEDY: {
            return explore_argmax(n);
        }
        case STRATEGY_EPSILON_GREEDY: {
            if (xi < eps) {
                return explore_uniform_action(u, n);
            }
            return explore_argmax(n);
        }
        case STRATEGY_SOFTMAX: {
            return explore_softmax_sample(n, params.inv_tau, u);
        }
        default: {
            if (xi < eps) {
                return explore_softmax_sample(n, params.inv_tau, u);
            }
            return explore_argmax(n);
        }
    }
}

// One RBE update of (r_MT, r_LT, ε) from the signal r: Eqs. 3, 4, 6 (as |tanh|), 7.
fn rbe_step(st: vec3<f32>, r: f32) -> vec3<f32> {
    let r_mt = st.x * params.inv_tau_mt + r;
    let r_lt = st.y * params.inv_tau_lt + r_mt;
    let k = abs(tanh((r_mt - r_lt) * params.half_inv_tau_k));
    let eps = params.theta * k + params.one_minus_theta * st.z;
    return vec3<f32>(r_mt, r_lt, eps);
}

// RBE after an env step, honouring granularity and reset_on_episode_end.
fn rbe_update(st: vec3<f32>, reward: f32, done: bool, episode_return: f32) -> vec3<f32> {
    var s = st;
    if (params.granularity == 0u) {
        s = rbe_step(s, reward);
    } else if (done) {
        s = rbe_step(s, episode_return);
    }
    if (done && params.reset_on_end == 1u) {
        s = vec3<f32>(0.0, 0.0, params.eps_init);
    }
    return s;
}

// VDBE: f = tanh(|α·δ|/(2σ)), ε ← ξ_v·f + (1 − ξ_v)·ε with ξ_v = 1/|A|.
fn vdbe_update(eps: f32, td_error: f32) -> f32 {
    let x = abs(params.vdbe_alpha * td_error) / params.vdbe_sigma;
    let f = tanh(0.5 * x);
    return params.xi_v * f + (1.0 - params.xi_v) * eps;
}

// The linear ε-greedy schedule at `total` env steps (all instances).
fn epsilon_schedule(total: f32) -> f32 {
    let frac = min(total / params.eg_decay, 1.0);
    return params.eg_start + (params.eg_end - params.eg_start) * frac;
}
