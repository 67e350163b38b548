//! Learners and what they need: the flat-parameter networks (`nets`), the host replay buffer
//! (`replay_buffer`; trace replay is `crate::replay`), the DQN learner (`dqn`, discrete actions),
//! the DDPG learner (`ddpg`, continuous actions), and what both share when they stack many runs'
//! networks (`slots`).

pub mod adam;
pub mod ddpg;
pub mod dqn;
pub mod n_step;
pub mod nets;
pub mod replay_buffer;
pub mod slots;
mod stacked_mlp;

/// Which learner trains the run (`algorithm = "dqn" | "ddpg"` in a config).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// DQN: a Q-network over a discrete action space.
    Dqn,
    /// DDPG: an actor and a critic over a continuous action box.
    Ddpg,
}

impl Algorithm {
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Dqn => "dqn",
            Algorithm::Ddpg => "ddpg",
        }
    }
}

impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
