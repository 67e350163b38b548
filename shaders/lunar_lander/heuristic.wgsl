// Twin of src/envs/lunar_lander/heuristic.rs: Gymnasium's heuristic LunarLander controller
// (`heuristic(env, s)`, envs.md §B.12), every intermediate in f32 as NumPy 2 computes it.

struct Todo {
    angle_todo: f32,
    hover_todo: f32,
}

// The heuristic's discrete action for observation `s`.
fn heuristic_discrete(s: array<f32, 8>) -> u32 {
    let t = heuristic_todo(s);
    if (t.hover_todo > abs(t.angle_todo) && t.hover_todo > 0.05) {
        return 2u;
    } else if (t.angle_todo < -0.05) {
        return 3u;
    } else if (t.angle_todo > 0.05) {
        return 1u;
    }
    return 0u;
}

// The heuristic's continuous action [main, lateral] for observation `s`.
fn heuristic_continuous(s: array<f32, 8>) -> vec2<f32> {
    let t = heuristic_todo(s);
    return vec2<f32>(b2_clamp(t.hover_todo * 20.0 - 1.0, -1.0, 1.0), b2_clamp(-t.angle_todo * 20.0, -1.0, 1.0));
}

fn heuristic_todo(s: array<f32, 8>) -> Todo {
    let angle_targ = b2_clamp(s[0] * 0.5 + s[2] * 1.0, -0.4, 0.4);
    let hover_targ = 0.55 * abs(s[0]);
    var angle_todo = (angle_targ - s[4]) * 0.5 - s[5] * 1.0;
    var hover_todo = (hover_targ - s[1]) * 0.5 - s[3] * 0.5;
    if (s[6] != 0.0 || s[7] != 0.0) {
        // Legs have contact: only damp the fall.
        angle_todo = 0.0;
        hover_todo = -s[3] * 0.5;
    }
    return Todo(angle_todo, hover_todo);
}
