// Twin of src/envs/lunar_lander/env.rs: the batched LunarLander's random draws from Philox
// counters (design.md §R) and the in-place reset:
// - reset: PURPOSE_RESET (instance, global step, blocks 0..4): 12 terrain heights uniform(0, H/2),
//   2 initial-force draws uniform(−1000, 1000), 2 wind offsets;
// - every step's two dispersion uniforms(−1, 1): PURPOSE_DISPERSION (instance, global step,
//   block 0); the hidden reset step uses block 1 of the reset's counter.

// Everything a reset draws (§B.4).
struct ResetDraws {
    heights: array<f64, 12>,
    force: vec2<f64>,
    wind_idx: i32,
    torque_idx: i32,
    dispersion: vec2<f64>,
}

fn unit_f64(x: u32) -> f64 {
    return f64(u32_to_unit_f32(x));
}

// The reset draws of `instance` at RNG step `step`.
fn reset_draws(instance: u32, step: u32) -> ResetDraws {
    var u: array<u32, 16>;
    for (var block = 0u; block < 4u; block += 1u) {
        let x = rng_u32x4(instance, step, PURPOSE_RESET, block);
        u[block * 4u] = x.x;
        u[block * 4u + 1u] = x.y;
        u[block * 4u + 2u] = x.z;
        u[block * 4u + 3u] = x.w;
    }
    var d: ResetDraws;
    for (var i = 0u; i < 12u; i += 1u) {
        d.heights[i] = unit_f64(u[i]) * (LUNAR_H / 2.0lf);
    }
    d.force = vec2<f64>(
        -INITIAL_RANDOM + 2.0lf * INITIAL_RANDOM * unit_f64(u[12]),
        -INITIAL_RANDOM + 2.0lf * INITIAL_RANDOM * unit_f64(u[13]),
    );
    // integers(−9999, 9999): the upper bound is exclusive.
    d.wind_idx = i32(u[14] % 19998u) - 9999;
    d.torque_idx = i32(u[15] % 19998u) - 9999;
    let x = rng_u32x4(instance, step, PURPOSE_DISPERSION, 1u);
    d.dispersion = vec2<f64>(-1.0lf + 2.0lf * unit_f64(x.x), -1.0lf + 2.0lf * unit_f64(x.y));
    return d;
}

// The two dispersion uniforms(−1, 1) of an agent step.
fn step_dispersion(instance: u32, step: u32) -> vec2<f64> {
    let x = rng_u32x4(instance, step, PURPOSE_DISPERSION, 0u);
    return vec2<f64>(-1.0lf + 2.0lf * unit_f64(x.x), -1.0lf + 2.0lf * unit_f64(x.y));
}

// LUNAR_ACTIONS_REPLAY (`vec-train replay --backend wgpu`, src/replay/lunar.rs): the host gives
// what Gymnasium drew for a recorded episode instead of Philox's draws, as the CPU replay hands
// them to `Lander::new` and `Lander::step`. `aux` holds, per local instance, REPLAY_RESET_WORDS
// words of reset draws (12 terrain heights, the initial force, the hidden step's dispersion),
// then per (step of this readback, local instance) REPLAY_STEP_WORDS words: the action (a
// discrete one in the first word, or two f32) and the step's dispersion. An f64 travels as two
// f32 words, hi + lo (the host's split; 48 bits of the value, far below the replay's tolerance).
fn replay_f64(j: u32) -> f64 {
    return f64(bitcast<f32>(aux[j])) + f64(bitcast<f32>(aux[j + 1u]));
}

// The first word of local instance `li`'s row of the agent step `params.t_base`.
fn replay_step_word(li: u32) -> u32 {
    return REPLAY_RESET_WORDS * params.n + (params.t_base * params.n + li) * REPLAY_STEP_WORDS;
}

// The dispersion of an agent step: Philox's, or the host's in a replay.
fn lunar_dispersion(instance: u32, li: u32, step: u32) -> vec2<f64> {
    if (params.mode == LUNAR_ACTIONS_REPLAY) {
        let j = replay_step_word(li) + 2u;
        return vec2<f64>(replay_f64(j), replay_f64(j + 2u));
    }
    return step_dispersion(instance, step);
}

// A reset's draws: Philox's, or in a replay the host's heights, force and dispersion (the wind
// indices stay Philox's; a replay runs without wind).
fn lunar_reset_draws(instance: u32, step: u32) -> ResetDraws {
    var d = reset_draws(instance, step);
    if (params.mode == LUNAR_ACTIONS_REPLAY) {
        // The host's order (`WgpuLunar::replay`): the CHUNKS + 1 heights, the force, the
        // dispersion, two words each.
        let j = (instance - params.first) * REPLAY_RESET_WORDS;
        for (var k = 0u; k < CHUNKS + 1u; k += 1u) {
            d.heights[k] = replay_f64(j + 2u * k);
        }
        let f = j + 2u * (CHUNKS + 1u);
        d.force = vec2<f64>(replay_f64(f), replay_f64(f + 2u));
        d.dispersion = vec2<f64>(replay_f64(f + 4u), replay_f64(f + 6u));
    }
    return d;
}

// `reset_one` of env.rs, over the kernel's passes: here the draws, the new world and the hidden
// no-op step's engines (§B.4 steps 1–8); the instance enters PHASE_RESET, the passes then step its
// world once, and `end_reset` takes the first observation. The RNG step counter is the
// instance's current `gstep`.
fn begin_reset(instance: u32, m: ptr<function, LunarMeta>) {
    let d = lunar_reset_draws(instance, (*m).gstep);
    world_new(terrain_from_heights(d.heights), vec2<f32>(f32(d.force.x), f32(d.force.y)));
    (*m).has_prev = 0u;
    (*m).wind_idx = d.wind_idx;
    (*m).torque_idx = d.torque_idx;
    let powers = pre_step(m, params.continuous == 1u, Action(0u, vec2<f32>(0.0, 0.0)), d.dispersion);
    (*m).powers_main = powers.main;
    (*m).powers_side = powers.side;
    (*m).phase = PHASE_RESET;
}

// After the hidden step: the first observation, fresh episode counters.
fn end_reset(m: ptr<function, LunarMeta>, r: StepResult) {
    (*m).obs = r.obs;
    (*m).ep_step = 0u;
    (*m).ep_return = 0.0lf;
    (*m).phase = PHASE_AGENT;
}
