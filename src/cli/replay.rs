//! `vec-train replay TRACE.json`: replay a recorded Gymnasium trace open loop and report per
//! episode the max |error| of obs, state and reward and any flag mismatch.
//! Exit 0 when the trace passes (Acrobot: every episode within tolerance; LunarLander: no more
//! missed episodes than `replay::lunar_misses_allowed`), 1 when it does not, 2 on bad input.

use crate::envs::Precision;
use crate::replay::{self, ReplayReport, Tolerance};
use crate::trace::Trace;
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
pub struct ReplayArgs {
    /// A `vec-train-trace/1` JSON file (e.g. tests/data/traces/acrobot-v1.json).
    pub trace: PathBuf,
    /// Arithmetic of Acrobot-v1 on the CPU: f64 (the default) reproduces Gymnasium, f32 is the
    /// shader's. The landers and the wgpu backend are f32 only.
    #[arg(long)]
    pub precision: Option<Precision>,
    /// Where to run: cpu, or wgpu (the WGSL kernels; always f32).
    #[arg(long, default_value = "cpu")]
    pub backend: String,
    /// Override the max |error| tolerance (default: Acrobot 1e-9 in f64, 1e-4 in f32;
    /// LunarLander 1e-3 until the first contact).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Override how many steps of each episode are compared (default: Acrobot f64 all, f32 100).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: ReplayArgs) -> anyhow::Result<i32> {
    let trace = Trace::load(&args.trace)?;
    // One arithmetic per case, and a request for another one refused rather than ignored.
    let f32_only = if args.backend == "wgpu" {
        Some("the wgpu backend (WGSL has no f64)")
    } else if trace.env != crate::envs::EnvId::Acrobot {
        Some("the lander (Box2D's own arithmetic)")
    } else {
        None
    };
    let precision = match (args.precision, f32_only) {
        (Some(Precision::F64), Some(what)) => {
            anyhow::bail!("--precision f64: {} replays in f32 only", what)
        }
        (Some(p), _) => p,
        (None, Some(_)) => Precision::F32,
        (None, None) => Precision::F64,
    };
    let mut tol = Tolerance::default_for(trace.env, precision);
    if let Some(t) = args.tolerance {
        anyhow::ensure!(
            t.is_finite() && t >= 0.0,
            "--tolerance must be a finite number ≥ 0 (got {t})"
        );
        tol.max_error = t;
    }
    if let Some(s) = args.steps {
        anyhow::ensure!(s > 0, "--steps must be at least 1");
        tol.steps = Some(s);
    }
    let report = match args.backend.as_str() {
        "cpu" => replay::replay_cpu(&trace, precision, tol)?,
        "wgpu" => replay::replay_wgpu(&trace, tol)?,
        other => anyhow::bail!("unknown backend `{other}` for replay (expected cpu or wgpu)"),
    };
    if args.json {
        crate::say!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(&report);
    }
    Ok(if report.pass { 0 } else { 1 })
}

fn print_table(r: &ReplayReport) {
    let window = match r.tolerance.steps {
        Some(s) => format!("first {s} steps"),
        None if r.env.starts_with("LunarLander") => {
            "obs until the first contact event; then the trace's own ending, within ±3 steps \
             (heuristic episodes: with return within ±15)"
                .into()
        }
        None => "whole episodes".into(),
    };
    crate::say!(
        "{} replay, {} on {}, tolerance {:e} over {}",
        r.env,
        r.precision,
        r.backend,
        r.tolerance.max_error,
        window
    );
    crate::say!(
        "{:>3} {:>5} {:>10} {:>6} {:>8} {:>12} {:>12} {:>12} {:>6}  result",
        "ep",
        "seed",
        "policy",
        "length",
        "compared",
        "max|obs|",
        "max|state|",
        "max|reward|",
        "flags"
    );
    for e in &r.episodes {
        crate::say!(
            "{:>3} {:>5} {:>10} {:>6} {:>8} {:>12.3e} {:>12} {:>12.3e} {:>6}  {}{}",
            e.index,
            e.seed,
            e.policy,
            e.length,
            e.steps_compared,
            e.max_obs_error,
            e.max_state_error
                .map_or("not read".to_string(), |x| format!("{x:.3e}")),
            e.max_reward_error,
            e.flag_mismatches,
            if e.pass { "ok" } else { "FAIL" },
            e.note
                .as_ref()
                .map(|n| format!("  ({n})"))
                .unwrap_or_default()
        );
    }
    let n = r.episodes.len();
    let failed = r.episodes.iter().filter(|e| !e.pass).count();
    let allowance = if r.env.starts_with("LunarLander") {
        format!(
            " (a LunarLander trace may miss up to {} of {n}: after the first contact the landers \
             agree statistically, docs/envs.md §D)",
            replay::lunar_misses_allowed(n)
        )
    } else {
        String::new()
    };
    crate::say!(
        "{}: {} of {n} episodes within tolerance{allowance}",
        if r.pass { "PASS" } else { "FAIL" },
        n - failed,
    );
}
