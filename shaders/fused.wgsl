// The fused act-and-step kernel (design.md §Data flow): one invocation per instance runs K steps
// of obs → MLP → strategy → env step → exploration update → rollout row → auto-reset, with the
// instance's state read once and written once. Same sequence as `Shard::chunk_step` in
// src/backend/cpu.rs.

// Pipeline constants (one pipeline per combination): LLVM drops the code of the other modes,
// which a SIMD-per-lane driver such as llvmpipe would otherwise execute under a mask.
// MODE 0 random / 1 MLP; RECORD 1 writes rollout rows; STRATEGY and REWARD_KIND as in `Params`.
override MODE: u32 = 0u;
override RECORD: u32 = 0u;
override STRATEGY: u32 = 0u;
override REWARD_KIND: u32 = 0u;

// Field offsets (in rows) of the structure-of-arrays rollout buffer.
const RO_OBS: u32 = 0u;
const RO_NEXT_OBS: u32 = 6u;
const RO_ACTION: u32 = 12u;
const RO_REWARD: u32 = 13u;
const RO_TERMINATED: u32 = 14u;
const RO_TRUNCATED: u32 = 15u;
const RO_EP_RETURN: u32 = 16u;
const RO_EP_LENGTH: u32 = 17u;
const RO_EPSILON: u32 = 18u;

fn write_obs_row(field: u32, row: u32, s: vec4<f32>) {
    let a = sin_cos_f32(s.x);
    let b = sin_cos_f32(s.y);
    let base = params.rows * field + row * 6u;
    rollout[base] = bitcast<u32>(a.y);
    rollout[base + 1u] = bitcast<u32>(a.x);
    rollout[base + 2u] = bitcast<u32>(b.y);
    rollout[base + 3u] = bitcast<u32>(b.x);
    rollout[base + 4u] = bitcast<u32>(s.z);
    rollout[base + 5u] = bitcast<u32>(s.w);
}

@compute @workgroup_size(64)
fn fused_main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= params.n) {
        return;
    }
    var st = state[i];
    // The unrolled forward's weights, once per dispatch (software adapters: mlp_fixed.rs).
    // @mlp-weights
    if (params.reset_counters == 1u) {
        st.done_count = 0u;
        st.done_len = 0u;
        st.done_ret = 0.0;
    }
    let n_act = params.n_actions;
    let total0 = f32(params.total_hi) * 4294967296.0 + f32(params.total_lo);
    for (var t = 0u; t < params.k; t += 1u) {
        // obs → MLP → strategy (Eq. 1, 2, 8), or a uniform random action.
        var a = 0u;
        var eps_used = 1.0f;
        var q_taken = 0.0f;
        if (MODE == 0u) {
            let x = rng_u32x4(i, st.gstep, PURPOSE_RANDOM_ACTION, 0u).x;
            a = explore_uniform_action(u32_to_unit_f32(x), n_act);
        } else {
            acrobot_observe_into_input(st.s);
            // @mlp-forward
            let xi = u32_to_unit_f32(rng_u32x4(i, st.gstep, PURPOSE_EXPLORE_TEST, 0u).x);
            let u = u32_to_unit_f32(rng_u32x4(i, st.gstep, PURPOSE_EXPLORE_SAMPLE, 0u).x);
            eps_used = st.eps;
            a = explore_select(STRATEGY, st.eps, xi, u, n_act);
            q_taken = q_cur[a];
        }
        // Env step (envs.md §A.4), reward, counters, time limit.
        let ns = acrobot_step_state(st.s, f32(a) - 1.0);
        let terminated = acrobot_height(ns) > 1.0;
        let r = acrobot_reward(REWARD_KIND, ns, terminated);
        st.gstep += 1u;
        st.ep_step += 1u;
        st.ep_ret += r;
        let truncated = !terminated && st.ep_step >= params.max_steps;
        let done = terminated || truncated;
        // Exploration update of this instance's ε (method.md §1).
        if (MODE == 1u) {
            switch STRATEGY {
                case 1u: {
                    if (params.eg_has_decay == 1u) {
                        st.eps = epsilon_schedule(total0 + f32(t + 1u) * f32(params.n));
                    }
                }
                case 3u: {
                    let s3 = rbe_update(vec3<f32>(st.r_mt, st.r_lt, st.eps), r, done, st.ep_ret);
                    st.r_mt = s3.x;
                    st.r_lt = s3.y;
                    st.eps = s3.z;
                }
                case 4u: {
                    // TD error δ = r + γ(1 − term)·max_a Q(s', a) − Q(s, a) from the acting net.
                    acrobot_observe_into_input(ns);
                    // @mlp-forward
                    var mx = q_cur[0];
                    for (var b = 1u; b < n_act; b += 1u) {
                        mx = max(mx, q_cur[b]);
                    }
                    let not_term = select(1.0, 0.0, terminated);
                    st.eps = vdbe_update(st.eps, r + params.gamma * not_term * mx - q_taken);
                }
                default: {}
            }
        }
        if (RECORD == 1u) {
            let row = (params.t_base + t) * params.n + i;
            write_obs_row(RO_OBS, row, st.s);
            write_obs_row(RO_NEXT_OBS, row, ns);
            rollout[params.rows * RO_ACTION + row] = a;
            rollout[params.rows * RO_REWARD + row] = bitcast<u32>(r);
            rollout[params.rows * RO_TERMINATED + row] = select(0u, 1u, terminated);
            rollout[params.rows * RO_TRUNCATED + row] = select(0u, 1u, truncated);
            rollout[params.rows * RO_EP_RETURN + row] = bitcast<u32>(select(0.0, st.ep_ret, done));
            rollout[params.rows * RO_EP_LENGTH + row] = select(0u, st.ep_step, done);
            rollout[params.rows * RO_EPSILON + row] = bitcast<u32>(eps_used);
        }
        // Same-step auto-reset; the finished episode's counters go to the statistics.
        if (done) {
            st.done_count += 1u;
            st.done_len += st.ep_step;
            st.done_ret += st.ep_ret;
            st.s = acrobot_reset_state(i, st.gstep);
            st.ep_step = 0u;
            st.ep_ret = 0.0;
        } else {
            st.s = ns;
        }
    }
    state[i] = st;
}
