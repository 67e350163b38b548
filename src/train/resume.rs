//! The resume state of a run (docs/design.md §S): `resume.bin` in the run folder, written with
//! the checkpoint at an evaluation at most every [`STATE_EVERY_S`] seconds and whenever a signal
//! stops the run, removed when it completes.
//! It holds everything the loop needs to continue as if it had never stopped: the loop's
//! counters, the CSV text so far, the learner (networks, targets, Adam moments), the replay
//! buffer and its sampling counter, and every instance's env and exploration state.

use super::learner::Learner;
use super::progress::RecentReturns;
use super::run_dir::{write_atomic, Record};
use crate::agents::replay_buffer::ReplayBuffer;
use crate::backend::Backend;
use crate::snapshot::{Reader, Writer};
use anyhow::Context;
use std::path::Path;

/// The state file's name in the run folder.
pub const STATE_FILE: &str = "resume.bin";
/// Seconds between two resume states written at evaluations (a signal always writes one): a
/// lander run's state holds its whole replay buffer (≈ 80 MB), too much to write at every
/// evaluation. A run killed without a signal resumes from the last one written.
pub const STATE_EVERY_S: f64 = 60.0;
/// First section of the file: names the format and its version.
const MAGIC: &str = "vec-train-resume/1";

/// The loop's own counters between two iterations.
#[derive(Default)]
pub(crate) struct LoopState {
    /// Env steps of all instances together (K·N per iteration).
    pub env_steps: u64,
    pub episodes: u64,
    pub eps_since_eval: u64,
    pub steps_since_eval: u64,
    pub recent: RecentReturns,
    pub first_solved: Option<(u64, f64)>,
    pub best: Option<f64>,
    pub last_eval: f64,
    pub last_loss: f64,
    /// Updates decided by the last iteration, run beside the next collect.
    pub pending_updates: usize,
    /// Wall seconds of the run before this process (a resumed run's clock continues).
    pub wall: f64,
}

crate::snapshot_struct!(LoopState {
    env_steps,
    episodes,
    eps_since_eval,
    steps_since_eval,
    recent,
    first_solved,
    best,
    last_eval,
    last_loss,
    pending_updates,
    wall
});

/// The parts of a run the state file holds.
pub(crate) struct Parts<'a> {
    pub config: &'a str,
    pub state: &'a mut LoopState,
    pub record: &'a mut Record,
    pub learner: &'a mut dyn Learner,
    /// The learner's slot this run is (0 unless `--batch-seeds`).
    pub slot: usize,
    pub replay: &'a mut ReplayBuffer,
    pub backend: &'a mut dyn Backend,
    /// This run's index among the backend's runs (0 unless it holds several, docs/design.md §M).
    pub run: usize,
}

/// Write `dir/resume.bin` (atomically).
pub(crate) fn save(dir: &Path, p: Parts<'_>) -> anyhow::Result<()> {
    let mut w = Writer::default();
    w.section(MAGIC);
    w.put(&p.config.to_string());
    w.section("loop");
    w.put(p.state);
    p.record.save_state(&mut w);
    p.learner.save_state(p.slot, &mut w)?;
    p.replay.save_state(&mut w);
    p.backend.save_run_state(p.run, &mut w)?;
    let path = dir.join(STATE_FILE);
    write_atomic(&path, &w.buf).with_context(|| format!("writing {}", path.display()))
}

/// The env step at which `dir/resume.bin` was written, read from the head of the file (the
/// loop's counters come before the large parts): `sweep --batch-seeds` resumes together the
/// runs whose states are of one iteration.
pub fn saved_env_steps(dir: &Path) -> anyhow::Result<u64> {
    use std::io::Read;
    let path = dir.join(STATE_FILE);
    let fail =
        |e: &dyn std::fmt::Display| anyhow::anyhow!("cannot resume from {}: {e}", path.display());
    let mut head = Vec::new();
    std::fs::File::open(&path)
        .and_then(|f| f.take(1 << 20).read_to_end(&mut head))
        .map_err(|e| fail(&e))?;
    let mut r = Reader::new(&head);
    (|| -> Result<u64, crate::snapshot::SnapshotError> {
        r.section(MAGIC)?;
        let _config: String = r.get()?;
        r.section("loop")?;
        let st: LoopState = r.get()?;
        Ok(st.env_steps)
    })()
    .map_err(|e| fail(&e))
}

/// Restore every part from `dir/resume.bin`; `p.config` must be the config text it was saved
/// with.
pub(crate) fn load(dir: &Path, p: Parts<'_>) -> anyhow::Result<()> {
    let path = dir.join(STATE_FILE);
    let bytes = std::fs::read(&path).map_err(|cause| {
        anyhow::anyhow!(
            "cannot resume {}: cannot read {}: {cause}",
            dir.display(),
            path.display()
        )
    })?;
    let name = path.display().to_string();
    let fail = |e: &dyn std::fmt::Display| anyhow::anyhow!("cannot resume from {name}: {e}");
    let mut r = Reader::new(&bytes);
    r.section(MAGIC).map_err(|_| {
        fail(&format!(
            "not a {MAGIC} file (written by another version of vec-train?)"
        ))
    })?;
    let saved: String = r.get().map_err(|e| fail(&e))?;
    if saved != p.config {
        return Err(fail(
            &"the run folder's config.toml differs from the config this state was saved with",
        ));
    }
    (|| -> anyhow::Result<()> {
        r.section("loop")?;
        *p.state = r.get()?;
        p.record.load_state(&mut r)?;
        p.learner.load_state(p.slot, &mut r)?;
        p.replay.load_state(&mut r)?;
        p.backend.load_run_state(p.run, &mut r)?;
        r.finish()?;
        Ok(())
    })()
    .map_err(|e| fail(&e))
}
