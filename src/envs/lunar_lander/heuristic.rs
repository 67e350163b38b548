//! Gymnasium's heuristic LunarLander controller (`heuristic(env, s)`, envs.md §B.12).
//!
//! Gymnasium evaluates it on the float32 observation with NumPy 2 scalar promotion, so every
//! intermediate is float32; the same here.

/// The heuristic's discrete action for observation `s`.
pub fn discrete(s: &[f32]) -> u32 {
    let (angle_todo, hover_todo) = todo(s);
    if hover_todo > angle_todo.abs() && hover_todo > 0.05 {
        2
    } else if angle_todo < -0.05 {
        3
    } else if angle_todo > 0.05 {
        1
    } else {
        0
    }
}

/// The heuristic's continuous action [main, lateral] for observation `s`.
pub fn continuous(s: &[f32]) -> [f32; 2] {
    let (angle_todo, hover_todo) = todo(s);
    [
        (hover_todo * 20.0 - 1.0).clamp(-1.0, 1.0),
        (-angle_todo * 20.0).clamp(-1.0, 1.0),
    ]
}

fn todo(s: &[f32]) -> (f32, f32) {
    let angle_targ = (s[0] * 0.5 + s[2] * 1.0).clamp(-0.4, 0.4);
    let hover_targ = 0.55 * s[0].abs();
    let mut angle_todo = (angle_targ - s[4]) * 0.5 - s[5] * 1.0;
    let mut hover_todo = (hover_targ - s[1]) * 0.5 - s[3] * 0.5;
    if s[6] != 0.0 || s[7] != 0.0 {
        // Legs have contact: only damp the fall.
        angle_todo = 0.0;
        hover_todo = -s[3] * 0.5;
    }
    (angle_todo, hover_todo)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fires_main_engine_when_falling_and_damps_after_contact() {
        // Falling fast at the centre: main engine.
        let s = [0.0, 0.1, 0.0, -0.5, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(discrete(&s), 2);
        assert!(continuous(&s)[0] > 0.0);
        // Tilted left (positive angle) at rest: fire the right engine (action 3) to turn back.
        let s = [0.0, 1.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0];
        assert_eq!(discrete(&s), 3);
        // With a leg down, the angle is ignored.
        let s = [0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0];
        assert_eq!(discrete(&s), 0);
    }
}
