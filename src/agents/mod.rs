//! Learners and what they need: the Q-network (`nets`), the host replay buffer (`replay`), the
//! DQN learner (`dqn`) and a host-side actor over the CPU environments (`actor`).

pub mod actor;
pub mod dqn;
pub mod nets;
pub mod replay;
