//! The `vec-train` command line (clap). Each subcommand lives in its own module; `run` returns
//! the process exit code. Errors print one line and exit 2 (bad input) or 1 (a run that failed).

pub mod bench;
pub mod envs;
pub mod eval;
pub mod heuristic;
pub mod render;
pub mod replay;
pub mod report;
pub mod slurm;
pub mod sweep;
pub mod train;

use clap::{Parser, Subcommand};

use crate::train::interrupt::Abandoned;
use crate::train::{Interrupted, RunFailure};

#[derive(Parser, Debug)]
#[command(
    name = "vec-train",
    version,
    about = "Train DQN/DDPG agents on thousands of Acrobot-v1 / LunarLander instances at once, \
             with RBE-Softmax exploration and its baselines.",
    long_about = "Train DQN/DDPG agents on thousands of Acrobot-v1 / LunarLander instances at once, \
                  with RBE-Softmax exploration and its baselines.\n\nWithout a subcommand, \
                  `vec-train [FLAGS]` runs `train` with configs/default.toml (RB-DQN on \
                  Acrobot-v1); e.g. `vec-train --envs 4096`.",
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub train: train::TrainArgs,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Train an agent (the default when no subcommand is given).
    Train(train::TrainArgs),
    /// Score a saved policy greedily on fresh instances.
    Eval(eval::EvalArgs),
    /// Replay a vec-train-trace/1 file through the project's environment and report the errors.
    Replay(replay::ReplayArgs),
    /// Measure environment (and fused act-and-step) throughput.
    Bench(bench::BenchArgs),
    /// List environment ids, their spaces, and the backends available here.
    Envs(envs::EnvsArgs),
    /// Run Gymnasium's LunarLander heuristic controller and print return statistics.
    Heuristic(heuristic::HeuristicArgs),
    /// Draw a few episodes of a checkpoint's policy (or random / heuristic) as a GIF.
    Render(render::RenderArgs),
    /// Build the paper's tables (mean, std, % improvement, Welch / Mann–Whitney) from runs.
    Report(report::ReportArgs),
    /// Train every (strategy, seed) of an experiment, then report (the paper's tables).
    Sweep(sweep::SweepArgs),
}

/// Parse the command line, run, and return the exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if !e.use_stderr() => {
            // --help, --version: clap's own text on stdout.
            let _ = e.print();
            return 0;
        }
        Err(e) => {
            eprintln!("{}", one_line(&e.render().to_string()));
            return 2;
        }
    };
    let result = match cli.command {
        None => train::run(cli.train),
        Some(Command::Train(a)) => train::run(a),
        Some(Command::Eval(a)) => eval::run(a),
        Some(Command::Replay(a)) => replay::run(a),
        Some(Command::Bench(a)) => bench::run(a),
        Some(Command::Envs(a)) => envs::run(a),
        Some(Command::Heuristic(a)) => heuristic::run(a),
        Some(Command::Render(a)) => render::run(a),
        Some(Command::Report(a)) => report::run(a),
        Some(Command::Sweep(a)) => sweep::run(a),
    };
    match result {
        // Printed output that could not be written (other than to a reader that left) is a
        // failure of a command whose result may be that output (`report --json > F`).
        Ok(0) if crate::stdout::write_failed() => 1,
        Ok(code) => code,
        Err(e) if stopped_by(&e).is_some() => {
            // Not an error: the command stopped where asked and says what it left.
            eprintln!("vec-train: {e}");
            stopped_by(&e).map_or(1, |signal| 128 + signal)
        }
        Err(e) => {
            // `{:#}` appends each source; the crate's errors quote their cause in their own message
            // and keep it out of `source()` (a field named `cause`), so it is named once.
            eprintln!("error: {e:#}");
            if e.downcast_ref::<RunFailure>().is_some() {
                1
            } else {
                2
            }
        }
    }
}

/// The signal that stopped a command: a run that saved its state (`Interrupted`), or a command
/// that removed the output it had begun (`Abandoned`).
fn stopped_by(e: &anyhow::Error) -> Option<i32> {
    e.downcast_ref::<Interrupted>()
        .map(|i| i.signal)
        .or_else(|| e.downcast_ref::<Abandoned>().map(|a| a.signal))
}

/// clap's error text as the one line every other error is: its paragraphs (the error, the
/// arguments it lists, a tip) joined, without the usage block that `--help` gives in full.
fn one_line(text: &str) -> String {
    let parts: Vec<String> = text
        .split("\n\n")
        .map(str::trim)
        .filter(|p| {
            !p.is_empty() && !p.starts_with("Usage:") && !p.starts_with("For more information")
        })
        .map(|p| p.split_whitespace().collect::<Vec<_>>().join(" "))
        .collect();
    format!("{} (`--help` lists the options)", parts.join("; "))
}
