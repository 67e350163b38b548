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
/// Least seconds between two resume states written at evaluations (a signal always writes one):
/// a lander run's state holds its whole replay buffer (≈ 80 MB), too much to write at every
/// evaluation. A run killed without a signal resumes from the last one written.
pub const STATE_EVERY_S: f64 = 60.0;
/// And at least this many times the seconds the next state is expected to take to write, so
/// that writing states costs at most about 1/50 of a run's time: the states of a batch's runs
/// hold all their replay buffers, which once a minute took a large share of a short batch
/// (BENCHMARKS.md, "Many seeds in one process").
pub const STATE_COST_FACTOR: f64 = 50.0;
/// The write speed assumed until a state of at least [`MEASURED_STATE_BYTES`] has been timed.
pub const DEFAULT_STATE_BYTES_PER_S: f64 = 200e6;
/// The smallest state whose write time says something about the disk (a smaller one is mostly
/// latency).
pub const MEASURED_STATE_BYTES: u64 = 64 << 20;

/// When the next resume state at an evaluation is due: [`STATE_EVERY_S`] after the last one,
/// or later where writing it would take more than 1/[`STATE_COST_FACTOR`] of that time.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StateCadence {
    /// Bytes per second of the last timed write, or the default.
    bytes_per_s: f64,
}

impl Default for StateCadence {
    fn default() -> Self {
        Self {
            bytes_per_s: DEFAULT_STATE_BYTES_PER_S,
        }
    }
}

impl StateCadence {
    /// Seconds from the last state to the next, for a state of about `bytes`.
    pub fn interval(&self, bytes: u64) -> f64 {
        STATE_EVERY_S.max(STATE_COST_FACTOR * bytes as f64 / self.bytes_per_s)
    }

    /// A state of `bytes` took `seconds` to write.
    pub fn measured(&mut self, bytes: u64, seconds: f64) {
        if bytes >= MEASURED_STATE_BYTES && seconds > 0.0 {
            self.bytes_per_s = bytes as f64 / seconds;
        }
    }
}
/// First section of the file: names the format and its version. Version 2 ends with the CRC-32
/// of every byte before it (little-endian); version 1, which has none, still loads.
const MAGIC: &str = "vec-train-resume/2";
const MAGIC_V1: &str = "vec-train-resume/1";

/// The sections of a state file, its version's CRC-32 checked: a bit flipped on the disk or a
/// cut-short copy would otherwise resume into another run than the one that stopped.
fn checked_body(bytes: &[u8]) -> Result<&[u8], String> {
    match read_magic(&mut Reader::new(bytes)) {
        None => Err(not_a_state_file()),
        Some(2) => {
            let Some(split) = bytes.len().checked_sub(4) else {
                return Err("it ends early (cut short)".into());
            };
            let (body, tail) = bytes.split_at(split);
            let stored = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
            if crc32fast::hash(body) != stored {
                return Err(
                    "the state file is damaged: its CRC-32 does not match its contents (cut \
                     short or altered after it was written)"
                        .into(),
                );
            }
            Ok(body)
        }
        Some(_) => Ok(bytes),
    }
}

/// Either version's first section read: its version (1 or 2), or None for another file.
fn read_magic(r: &mut Reader<'_>) -> Option<u8> {
    match r.any_section().ok().as_deref() {
        Some(MAGIC) => Some(2),
        Some(MAGIC_V1) => Some(1),
        _ => None,
    }
}

fn not_a_state_file() -> String {
    format!("not a {MAGIC} file (written by another version of vec-train?)")
}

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

/// Write `dir/resume.bin` (atomically); the bytes written.
pub(crate) fn save(dir: &Path, p: Parts<'_>) -> anyhow::Result<u64> {
    let mut w = Writer::default();
    w.section(MAGIC);
    w.put(&p.config.to_string());
    w.section("loop");
    w.put(p.state);
    p.record.save_state(&mut w);
    p.learner.save_state(p.slot, &mut w)?;
    p.replay.save_state(&mut w);
    p.backend.save_run_state(p.run, &mut w)?;
    let crc = crc32fast::hash(&w.buf);
    w.buf.extend_from_slice(&crc.to_le_bytes());
    let path = dir.join(STATE_FILE);
    write_atomic(&path, &w.buf).with_context(|| format!("writing {}", path.display()))?;
    Ok(w.buf.len() as u64)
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
        read_magic(&mut r)
            .ok_or_else(|| crate::snapshot::SnapshotError::Invalid(not_a_state_file()))?;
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
    let body = checked_body(&bytes).map_err(|e| fail(&e))?;
    let mut r = Reader::new(body);
    read_magic(&mut r).ok_or_else(|| fail(&not_a_state_file()))?;
    let saved: String = r.get().map_err(|e| fail(&e))?;
    if saved != p.config {
        let first = crate::config::first_difference(p.config, &saved)
            .map(|(x, y)| format!(" (`{x}` there, `{y}` when it was saved)"))
            .unwrap_or_default();
        return Err(fail(&format!(
            "the run folder's config.toml differs from the config this state was saved \
             with{first}; put the saved value back to continue the run"
        )));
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A small state is written once a minute; a large one as rarely as keeps its writing at
    /// 1/50 of the run, at the speed the last large write was timed at.
    #[test]
    fn the_state_cadence_bounds_the_time_spent_writing() {
        let mut c = StateCadence::default();
        assert_eq!(c.interval(80 << 20), STATE_EVERY_S);
        // 7.2 GB at the assumed 200 MB/s: 36 s to write, so 1800 s apart.
        assert!((c.interval(7_200_000_000) - 1800.0).abs() < 1e-6);
        // A small write says nothing about the disk; a large one sets the speed.
        c.measured(1 << 20, 10.0);
        assert!((c.interval(7_200_000_000) - 1800.0).abs() < 1e-6);
        c.measured(800_000_000, 2.0);
        assert!((c.interval(7_200_000_000) - 900.0).abs() < 1e-6);
    }
}
