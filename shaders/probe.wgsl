// Entry points that expose single pieces of the shaders to the parity tests
// (src/backend/wgpu/probe.rs). Inputs come in `aux`, outputs go to `rollout`; all words u32.

// Philox: aux[6j..6j+6] = counter (4 words), key (2 words) → rollout[4j..4j+4].
@compute @workgroup_size(64)
fn probe_rng(@builtin(global_invocation_id) gid: vec3<u32>) {
    rng_key_from_params();
    let j = gid.x;
    if (j >= params.n) {
        return;
    }
    let c = vec4<u32>(aux[6u * j], aux[6u * j + 1u], aux[6u * j + 2u], aux[6u * j + 3u]);
    let key = vec2<u32>(aux[6u * j + 4u], aux[6u * j + 5u]);
    let x = philox4x32_10(c, key);
    rollout[4u * j] = x.x;
    rollout[4u * j + 1u] = x.y;
    rollout[4u * j + 2u] = x.z;
    rollout[4u * j + 3u] = x.w;
}

// Acrobot reset: aux[2j], aux[2j+1] = (instance, step) → rollout[4j..4j+4] the f32 state.
@compute @workgroup_size(64)
fn probe_reset(@builtin(global_invocation_id) gid: vec3<u32>) {
    rng_key_from_params();
    let j = gid.x;
    if (j >= params.n) {
        return;
    }
    let s = acrobot_reset_state(aux[2u * j], aux[2u * j + 1u]);
    for (var c = 0u; c < 4u; c += 1u) {
        rollout[4u * j + c] = bitcast<u32>(s[c]);
    }
}

// Acrobot open loop, no auto-reset: n instances from the states aux[4i..4i+4] (f32), actions
// aux[4n + t·n + i] for t < k. Per row t·n + i: state [4] at 4·row, obs [6] at 4·rows + 6·row,
// reward at 10·rows + row, terminated at 11·rows + row.
@compute @workgroup_size(64)
fn probe_acrobot(@builtin(global_invocation_id) gid: vec3<u32>) {
    rng_key_from_params();
    let i = gid.x;
    let n = params.n;
    if (i >= n) {
        return;
    }
    var s = vec4<f32>(bitcast<f32>(aux[4u * i]), bitcast<f32>(aux[4u * i + 1u]),
                      bitcast<f32>(aux[4u * i + 2u]), bitcast<f32>(aux[4u * i + 3u]));
    let rows = params.rows;
    // The trig of `s`, carried from step to step as the fused kernel does.
    var trig = acrobot_trig(s);
    for (var t = 0u; t < params.k; t += 1u) {
        let a = aux[4u * n + t * n + i];
        let e = acrobot_transition(params.reward_kind, s, trig, f32(a) - 1.0);
        s = e.ns;
        trig = e.trig_ns;
        let terminated = e.terminated;
        let row = t * n + i;
        for (var c = 0u; c < 4u; c += 1u) {
            rollout[4u * row + c] = bitcast<u32>(s[c]);
        }
        acrobot_observe_into_input(s, trig);
        for (var c = 0u; c < 6u; c += 1u) {
            rollout[4u * rows + 6u * row + c] = bitcast<u32>(act_a[c >> 2u][c & 3u]);
        }
        rollout[10u * rows + row] = bitcast<u32>(e.r);
        rollout[11u * rows + row] = select(0u, 1u, terminated);
    }
}

// MLP forward: n rows of input aux[in·j ..] (f32) → rollout[out·j ..], through the forward the
// fused kernel uses: the looped forward, or the unrolled one of mlp_fixed.rs when the program was
// built for a fixed shape (the markers below), on the weights of run 0.
@compute @workgroup_size(64)
fn probe_mlp(@builtin(global_invocation_id) gid: vec3<u32>) {
    rng_key_from_params();
    let j = gid.x;
    if (j >= params.n) {
        return;
    }
    let w_base4 = 0u;
    // @mlp-weights
    let inp = mlp_size(0u);
    let out = mlp_size(params.num_layers);
    for (var c = 0u; c < inp; c += 1u) {
        act_a[c >> 2u][c & 3u] = bitcast<f32>(aux[inp * j + c]);
    }
    // @mlp-forward
    for (var c = 0u; c < out; c += 1u) {
        rollout[out * j + c] = bitcast<u32>(q_cur[c]);
    }
}

// Exploration over k steps of n instances from given Q-values and uniforms. Inputs per row
// t·n + i (R = rows): q at aux[na·row ..], then at na·R: ξ, u, reward, done, episode return, TD
// error (one word each per row, f32 except done). Outputs: action at row, ε after the update at
// R + row, r_MT at 2R + row, r_LT at 3R + row. State starts at (0, 0, ε_0).
@compute @workgroup_size(64)
fn probe_explore(@builtin(global_invocation_id) gid: vec3<u32>) {
    rng_key_from_params();
    let i = gid.x;
    let n = params.n;
    if (i >= n) {
        return;
    }
    let na = params.n_actions;
    let rows = params.rows;
    let base = na * rows;
    var st = vec3<f32>(0.0, 0.0, params.eps_init);
    for (var t = 0u; t < params.k; t += 1u) {
        let row = t * n + i;
        for (var a = 0u; a < na; a += 1u) {
            q_cur[a] = bitcast<f32>(aux[na * row + a]);
        }
        let xi = bitcast<f32>(aux[base + row]);
        let u = bitcast<f32>(aux[base + rows + row]);
        let r = bitcast<f32>(aux[base + 2u * rows + row]);
        let done = aux[base + 3u * rows + row] != 0u;
        let ep_ret = bitcast<f32>(aux[base + 4u * rows + row]);
        let td = bitcast<f32>(aux[base + 5u * rows + row]);
        rollout[row] = explore_select(params.strategy, st.z, xi, u, na);
        if (params.strategy == STRATEGY_RBE_SOFTMAX) {
            st = rbe_update(st, r, done, ep_ret);
        } else if (params.strategy == STRATEGY_VDBE_SOFTMAX) {
            st.z = vdbe_update(st.z, td);
        }
        rollout[rows + row] = bitcast<u32>(st.z);
        rollout[2u * rows + row] = bitcast<u32>(st.x);
        rollout[3u * rows + row] = bitcast<u32>(st.y);
    }
}
