//! The paper beside us: its Table 1 (Acrobot-v1, DQN) and Table 2 (LunarLanderContinuous-v2,
//! DDPG) next to the report's rows, a random-policy baseline measured as the paper's "Random"
//! column (the mean return of 50 episodes of uniform random actions) on each env and reward the
//! report's runs used, and the reward, evaluation cadence and budget of those runs, since the
//! paper's scale depends on all three (docs/method.md §4).

use super::runs::{Report, RunRecord, Variant};
use super::stats;
use crate::config::TrainConfig;
use crate::envs::acrobot::RewardKind;
use crate::envs::EnvId;
use crate::eval::Evaluator;
use std::path::Path;

/// Episodes of the random baseline (the paper's "Random": 50 test episodes).
pub const RANDOM_EPISODES: usize = 50;

/// One cell of the paper's tables: (mean, std) of the converged score.
#[derive(Clone, Copy, Debug)]
pub struct PaperScore {
    pub mean: f64,
    pub std: f64,
}

/// The paper's numbers for one env.
pub struct PaperTable {
    pub table: &'static str,
    /// The env the paper ran (it used LunarLanderContinuous-v2; the project runs v3).
    pub paper_env: &'static str,
    pub random: f64,
    /// Per strategy name as the configs spell it.
    pub scores: [(&'static str, PaperScore); 3],
    /// RBE-Softmax against (ε-greedy, Softmax): % improvement and % std reduction (§3.2).
    pub improvement: [(&'static str, f64, f64); 2],
}

/// Tables 1 and 2 of the paper, as printed.
pub fn paper_table(env: EnvId) -> Option<PaperTable> {
    let s = |mean, std| PaperScore { mean, std };
    match env {
        EnvId::Acrobot => Some(PaperTable {
            table: "Table 1",
            paper_env: "Acrobot-v1",
            random: -855.2,
            scores: [
                ("epsilon-greedy", s(-195.2, 18.2)),
                ("softmax", s(-199.8, 26.4)),
                ("rbe-softmax", s(-171.8, 13.9)),
            ],
            improvement: [("epsilon-greedy", 13.6, 27.5), ("softmax", 15.9, 47.3)],
        }),
        EnvId::LunarLanderContinuous => Some(PaperTable {
            table: "Table 2",
            paper_env: "LunarLanderContinuous-v2",
            random: -304.9,
            scores: [
                ("epsilon-greedy", s(210.8, 28.6)),
                ("softmax", s(188.9, 39.3)),
                ("rbe-softmax", s(241.2, 19.3)),
            ],
            improvement: [("epsilon-greedy", 14.7, 32.5), ("softmax", 27.7, 50.8)],
        }),
        EnvId::LunarLander => None,
    }
}

/// What the runs of one env and reward were measured with: the first run's config (its
/// variants differ in their strategy; where they differ in more, the tables say so).
fn config_of(run: &RunRecord) -> anyhow::Result<Option<TrainConfig>> {
    let path = Path::new(&run.dir).join("config.toml");
    if !path.is_file() {
        return Ok(None);
    }
    Ok(Some(
        TrainConfig::load(&path).map_err(|e| anyhow::anyhow!("{e}"))?,
    ))
}

/// The random baseline on `config`'s env and reward: mean and std of the returns of
/// [`RANDOM_EPISODES`] episodes of uniform random actions (fresh instances, a fixed seed).
pub fn random_baseline(config: &TrainConfig) -> anyhow::Result<(f64, f64)> {
    let ev = Evaluator::new(
        config.env_id(),
        config.env_options(),
        RANDOM_EPISODES,
        0x5241_4E44,
    );
    let r = ev.evaluate(&crate::backend::Policy::Random, &[], 0)?;
    Ok((r.mean, r.std))
}

fn reward_name(c: &TrainConfig) -> String {
    match c.env_id() {
        EnvId::Acrobot => match c.reward {
            RewardKind::Gymnasium => "Gymnasium's (−1 per step, 0 at the goal)".into(),
            RewardKind::PaperHeight => {
                "the paper's height reward (−1 − cos θ1 − cos(θ1 + θ2) per step)".into()
            }
        },
        _ => "Gymnasium's (shaping + engine cost, ±100 at the end)".into(),
    }
}

/// The section comparing the report with the paper: one part per env and reward (a report may
/// hold Table 1 on Gymnasium's reward and on the paper's side by side).
pub fn to_markdown(report: &Report, variants: &[Variant<'_>]) -> anyhow::Result<String> {
    // (env, reward) → its variants, in report order.
    let mut parts: Vec<((&str, String), Vec<&Variant<'_>>)> = Vec::new();
    for v in variants {
        let reward = v.runs[0].config.get("reward").cloned().unwrap_or_default();
        let key = (v.env.as_str(), reward);
        match parts.iter_mut().find(|(k, _)| *k == key) {
            Some((_, vs)) => vs.push(v),
            None => parts.push((key, vec![v])),
        }
    }
    parts.sort_by(|a, b| a.0.cmp(&b.0));
    let mut s = String::from("\n## Beside the paper\n");
    for ((env_name, _), vs) in &parts {
        let env_name = *env_name;
        let labels: Vec<&String> = vs.iter().map(|v| &v.label).collect();
        let first = vs[0].runs[0];
        let Some(c) = config_of(first)? else {
            s.push_str(&format!(
                "\n{env_name}: the runs have no config.toml, so the reward and budget they used \
                 are unknown; no comparison.\n"
            ));
            continue;
        };
        let c = &c;
        let (rand_mean, rand_std) = random_baseline(c)?;
        let cadence = if c.eval_every_steps > 0 {
            format!("every {} env steps", c.eval_every_steps)
        } else {
            format!("every {} training episodes", c.eval_every_episodes)
        };
        // A run with fewer evaluations than `converged_evals` scores the mean of all it made.
        let fewest = vs
            .iter()
            .flat_map(|v| v.runs.iter())
            .filter_map(|r| r.evaluations)
            .min()
            .filter(|&n| n < c.converged_evals as u64)
            .map_or(String::new(), |n| {
                format!(", or of all of a run's evaluations where it made fewer (the fewest: {n})")
            });
        s.push_str(&format!(
            "\n### {env_name}, {} reward\n\nReward: {}. Budget: {} env steps over {} instances; greedy \
             evaluation of {} episodes {cadence}; converged score = mean of the last {} \
             evaluations{fewest}. Random policy here: {rand_mean:.1} ± {rand_std:.1} ({RANDOM_EPISODES} \
             episodes of uniform random actions).\n",
            match c.reward {
                RewardKind::Gymnasium => "Gymnasium's",
                RewardKind::PaperHeight => "the paper's",
            },
            reward_name(c),
            c.total_steps,
            c.num_envs,
            c.eval_episodes,
            c.converged_evals,
        ));
        let Some(paper) = paper_table(c.env_id()) else {
            s.push_str("\nThe paper has no experiment on this env.\n");
            continue;
        };
        s.push_str(&format!(
            "\n| variant | ours (mean, std) | paper, {} on {} (mean, std) |\n|---|---|---|\n| random policy | ({rand_mean:.1}, {rand_std:.1}) | ({:.1}, –) |\n",
            paper.table, paper.paper_env, paper.random
        ));
        for row in report
            .rows
            .iter()
            .filter(|r| r.env == env_name && labels.contains(&&r.variant))
        {
            let theirs = paper
                .scores
                .iter()
                .find(|(k, _)| *k == row.strategy)
                .map_or("–".to_string(), |(_, p)| {
                    format!("({:.1}, {:.1})", p.mean, p.std)
                });
            s.push_str(&format!(
                "| {} | ({:.1}, {:.1}) | {theirs} |\n",
                row.variant, row.score_mean, row.score_std
            ));
        }
        let ours: Vec<_> = report
            .comparisons
            .iter()
            .filter(|c| c.env == env_name && labels.contains(&&c.ours))
            .collect();
        if !ours.is_empty() {
            s.push_str(
                "\n| RBE-Softmax vs | ours: % improvement, % std reduction | paper |\n|---|---|---|\n",
            );
            for cmp in ours {
                let strategy = cmp.baseline.split(' ').next().unwrap_or("");
                let theirs = paper
                    .improvement
                    .iter()
                    .find(|(k, _, _)| *k == strategy)
                    .map_or("–".to_string(), |(_, i, r)| format!("{i:.1} %, {r:.1} %"));
                s.push_str(&format!(
                    "| {} | {}, {} | {theirs} |\n",
                    cmp.baseline,
                    stats::fmt_percent(cmp.percent_improvement),
                    stats::fmt_percent(cmp.percent_std_reduction)
                ));
            }
        }
        s.push_str(&caveat(c, paper.random, rand_mean));
    }
    Ok(s)
}

/// Why the two columns of an env are or are not on one scale.
fn caveat(c: &TrainConfig, paper_random: f64, our_random: f64) -> String {
    let limit = c.env_options().time_limit(c.env_id());
    match (c.env_id(), c.reward) {
        (EnvId::Acrobot, RewardKind::Gymnasium) => format!(
            "\nOn Gymnasium's reward an episode scores at least −{limit} (the time limit), so the \
             paper's random baseline {paper_random:.1} cannot be reached on this scale (ours: \
             {our_random:.1}); compare the differences between variants, or run the \
             `configs/acrobot-*-paper-height.toml` variants for the paper's reward.\n"
        ),
        (EnvId::Acrobot, RewardKind::PaperHeight) => format!(
            "\nThe paper's height reward as it writes it, r = −1 − cos θ1 − cos(θ1 + θ2), over \
             a {limit}-step limit: its random policy scores {our_random:.1} here against \
             the paper's {paper_random:.1}, so the paper's episodes or reward were not quite \
             these (docs/method.md §4); the variants' order is what carries over.\n"
        ),
        _ => format!(
            "\nThe paper ran LunarLanderContinuous-v2 (Box2D); these runs use v3 (the project's \
             Box2D-free solver, Gymnasium-faithful, docs/envs.md). Its random baseline \
             {paper_random:.1} against ours {our_random:.1}.\n"
        ),
    }
}
