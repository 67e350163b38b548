//! The backends of a group of runs that differ only in their seeds (`sweep --batch-seeds`,
//! docs/design.md §M), addressed by run. Where a backend can hold several runs' instances side
//! by side (the CPU backend), one holds them all and one collect steps every run; otherwise each
//! run has a backend of its own. Either way run r's transitions are those it would collect alone.

use super::{Backend, Rollout};

pub struct RunGroup {
    parts: Vec<Box<dyn Backend>>,
    /// Per run: (its part, its run within that part).
    of_run: Vec<(usize, usize)>,
}

impl RunGroup {
    /// The group of `parts`' runs, in order.
    pub fn new(parts: Vec<Box<dyn Backend>>) -> Self {
        let of_run = parts
            .iter()
            .enumerate()
            .flat_map(|(p, b)| (0..b.runs()).map(move |r| (p, r)))
            .collect();
        Self { parts, of_run }
    }

    pub fn runs(&self) -> usize {
        self.of_run.len()
    }

    /// The backend of run `run` and the run's index there.
    pub fn of(&mut self, run: usize) -> (&mut dyn Backend, usize) {
        let (p, r) = self.of_run[run];
        (self.parts[p].as_mut(), r)
    }

    /// The first backend (name, adapter, whether it saves state: the same for every part).
    pub fn first(&self) -> &dyn Backend {
        self.parts[0].as_ref()
    }

    pub fn set_weights(&mut self, run: usize, flat: &[f32]) -> anyhow::Result<()> {
        let (b, r) = self.of(run);
        b.set_run_weights(r, flat)
    }

    pub fn exploration_stats(&mut self, run: usize) -> anyhow::Result<(f32, f32)> {
        let (b, r) = self.of(run);
        b.run_exploration_stats(r)
    }

    /// K steps of every run without recording transitions (`Backend::run_steps`, the env-only
    /// benchmark): the counters of all runs together.
    pub fn run_steps(&mut self, k: usize) -> anyhow::Result<super::StepStats> {
        let mut stats = super::StepStats::default();
        for b in &mut self.parts {
            stats = stats.add(&b.run_steps(k)?);
        }
        Ok(stats)
    }

    /// K steps of every backend that holds a live run; per run its rollout, or `None` where the
    /// run is not live. A backend shared with runs that have ended steps those too (their
    /// instances are their own, so the live runs' transitions do not change); their rows are
    /// dropped. A failed collect is every one of its live runs' error.
    pub fn collect(&mut self, k: usize, live: &[bool]) -> Vec<Option<anyhow::Result<&Rollout>>> {
        let mut out: Vec<Option<anyhow::Result<&Rollout>>> =
            (0..self.of_run.len()).map(|_| None).collect();
        for (p, b) in self.parts.iter_mut().enumerate() {
            let runs: Vec<usize> = (0..self.of_run.len())
                .filter(|&i| self.of_run[i].0 == p && live[i])
                .collect();
            if runs.is_empty() {
                continue;
            }
            match b.collect_runs(k) {
                Ok(rollouts) => {
                    for i in runs {
                        out[i] = Some(Ok(&rollouts[self.of_run[i].1]));
                    }
                }
                Err(e) => {
                    for i in runs {
                        out[i] = Some(Err(anyhow::anyhow!("{e:#}")));
                    }
                }
            }
        }
        out
    }
}
