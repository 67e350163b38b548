//! Collect finished runs (`runs/<name>/summary.json`) and build the paper's tables from them:
//! per variant the mean and std over runs of the converged score, and RBE-Softmax against each
//! baseline (% improvement, % std reduction, one-sided Welch and Mann–Whitney).
//!
//! A *variant* is a run's resolved `config.toml` without its seed: runs pool only when every
//! other key agrees, so two configs with the same strategy but another env, reward or learner
//! setting stay apart, and the table names the keys in which they differ. RBE-Softmax is
//! compared with the variants that differ from it in the `[strategy]` table alone.

use super::stats::{self, OneSided};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The strategy a report compares against the others when `--ours` is not given.
pub const DEFAULT_OURS: &str = "rbe-softmax";

/// The strategy compared against every other one: `ours` (`--ours`), which must be the strategy
/// of one of the report's runs (`strategies`), or without it RBE-Softmax, whose absence leaves
/// the comparisons out (a report of baselines alone is still a report).
pub fn resolve_ours<'a>(ours: Option<&'a str>, strategies: &[&str]) -> anyhow::Result<&'a str> {
    let Some(o) = ours else {
        return Ok(DEFAULT_OURS);
    };
    if strategies.contains(&o) {
        return Ok(o);
    }
    let mut have = strategies.to_vec();
    have.sort_unstable();
    have.dedup();
    anyhow::bail!(
        "--ours {o}: no run of the report has that strategy (its runs': {})",
        have.join(", ")
    )
}

/// What a report needs from one run's `summary.json` and `config.toml`.
#[derive(Clone, Debug, Serialize)]
pub struct RunRecord {
    pub dir: String,
    pub env: String,
    pub strategy: String,
    /// The run's config as flattened `key = value` pairs, without `seed` (empty for a run
    /// without `config.toml`: then env and strategy alone identify it).
    #[serde(skip)]
    pub config: BTreeMap<String, String>,
    pub seed: u64,
    /// The converged score (mean of the last evaluations; method.md §4).
    pub score: f64,
    pub final_eval_mean: Option<f64>,
    pub first_solved_wall_seconds: Option<f64>,
    pub first_solved_env_steps: Option<f64>,
    /// Evaluations the run made (fewer than `converged_evals`: the score is the mean of all).
    pub evaluations: Option<u64>,
    /// Whether the run stays learned ([`stays_learned`]); None without its `eval.csv`.
    pub stays_learned: Option<bool>,
}

/// A run "stays learned" when it solved and, after its first solve, no greedy evaluation in the
/// last half of the run (by env steps) scores below the threshold by more than the threshold's
/// magnitude: below −200 on Acrobot-v1 (issue 13's criterion), below 0 on the landers.
pub fn stays_learned(
    evals: &[(f64, f64)],
    first_solved_steps: Option<f64>,
    total_steps: f64,
    threshold: f64,
) -> bool {
    let Some(solved_at) = first_solved_steps else {
        return false;
    };
    let floor = threshold - threshold.abs();
    evals
        .iter()
        .filter(|(steps, _)| *steps > solved_at && *steps >= total_steps / 2.0)
        .all(|(_, mean)| *mean >= floor)
}

/// [`stays_learned`] from a run folder's `eval.csv` (None where it has none).
fn read_stays_learned(
    dir: &Path,
    env: &str,
    first_solved_steps: Option<f64>,
    total_steps: Option<f64>,
) -> anyhow::Result<Option<bool>> {
    let path = dir.join("eval.csv");
    let (Ok(id), Some(total), true) = (crate::envs::EnvId::parse(env), total_steps, path.is_file())
    else {
        return Ok(None);
    };
    let cols = super::figures::read_columns(&path, &["env_steps", "mean"])?;
    let evals: Vec<(f64, f64)> = cols[0]
        .iter()
        .copied()
        .zip(cols[1].iter().copied())
        .collect();
    Ok(Some(stays_learned(
        &evals,
        first_solved_steps,
        total,
        id.reward_threshold(),
    )))
}

/// Read `summary.json` from each given folder, or from each run folder inside a folder that has
/// none. A run folder without its summary (still training, or killed) and runs of more than one
/// env are refused: a report compares the finished variants of one env.
pub fn collect(paths: &[PathBuf]) -> anyhow::Result<Vec<RunRecord>> {
    let mut runs = Vec::new();
    // Each run once: the same folder given twice (or inside a folder also given) would count
    // twice in every mean and test.
    let mut seen: BTreeMap<PathBuf, PathBuf> = BTreeMap::new();
    let mut add = |dir: &Path, runs: &mut Vec<RunRecord>| -> anyhow::Result<()> {
        let key = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
        if let Some(first) = seen.insert(key, dir.to_path_buf()) {
            anyhow::bail!(
                "run `{}` is given twice (also as `{}`); a report counts each run once, so \
                 name it once",
                dir.display(),
                first.display()
            );
        }
        runs.push(read_run(dir)?);
        Ok(())
    };
    for p in paths {
        if is_run_folder(p)? {
            add(p, &mut runs)?;
        } else if p.is_dir() {
            let subs = run_folders(p)?;
            anyhow::ensure!(
                !subs.is_empty(),
                "`{}` holds no run (no summary.json in it or its sub-folders)",
                p.display()
            );
            for s in subs {
                add(&s, &mut runs)?;
            }
        } else if p.exists() {
            anyhow::bail!("`{}` is not a run folder", p.display());
        } else {
            anyhow::bail!("`{}` does not exist", p.display());
        }
    }
    one_env(&runs)?;
    Ok(runs)
}

/// A run's folder: it has a `summary.json`, or a `config.toml` (a run that has not written its
/// summary yet). A folder that cannot be looked into is an error, not "no run": a report that
/// left it out would quietly count fewer runs.
fn is_run_folder(d: &Path) -> anyhow::Result<bool> {
    for f in ["summary.json", "config.toml"] {
        match std::fs::metadata(d.join(f)) {
            Ok(m) if m.is_file() => return Ok(true),
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
                ) => {}
            Err(e) => anyhow::bail!("cannot look into `{}`: {e}", d.display()),
        }
    }
    Ok(false)
}

/// The run folders directly inside `dir` (`is_run_folder`), sorted.
pub fn run_folders(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut subs = Vec::new();
    for entry in std::fs::read_dir(dir)
        .map_err(|e| anyhow::anyhow!("cannot list `{}`: {e}", dir.display()))?
    {
        let d = entry
            .map_err(|e| anyhow::anyhow!("cannot list `{}`: {e}", dir.display()))?
            .path();
        if is_run_folder(&d)? {
            subs.push(d);
        }
    }
    subs.sort();
    Ok(subs)
}

/// Refuse runs of more than one env, naming each env with its run count and first folder.
fn one_env(runs: &[RunRecord]) -> anyhow::Result<()> {
    let mut envs: BTreeMap<&str, (usize, &str)> = BTreeMap::new();
    for r in runs {
        envs.entry(r.env.as_str()).or_insert((0, r.dir.as_str())).0 += 1;
    }
    if envs.len() > 1 {
        let list: Vec<String> = envs
            .iter()
            .map(|(env, (n, first))| format!("{env}: {n} run(s), e.g. `{first}`"))
            .collect();
        anyhow::bail!(
            "the runs are of more than one env ({}); a report compares the variants of one env, \
             so report each env's run folders on their own",
            list.join("; ")
        );
    }
    Ok(())
}

/// One run's record from its `summary.json` and `config.toml`: a completed run, or an error
/// naming the folder.
pub fn read_run(dir: &Path) -> anyhow::Result<RunRecord> {
    let path = dir.join("summary.json");
    if !path.is_file() {
        // `--resume` needs the resume state; a run stopped before its first one (a second
        // Ctrl-C during its first evaluation) can only be trained again.
        let finish = if dir.join(crate::train::resume::STATE_FILE).is_file() {
            format!("rerun the sweep, or `vec-train --resume {}`", dir.display())
        } else {
            "rerun the sweep, or train it again with --force; it has no resume state".to_string()
        };
        anyhow::bail!(
            "`{}` is a run without a summary.json (still training, or stopped before it wrote \
             one); finish it ({finish}) or leave it out",
            dir.display()
        );
    }
    let text = std::fs::read_to_string(&path)
        .map_err(|e| anyhow::anyhow!("cannot read `{}`: {e}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| anyhow::anyhow!("`{}` is not JSON: {e}", path.display()))?;
    let s = |k: &str| -> anyhow::Result<String> {
        v.get(k)
            .and_then(|x| x.as_str())
            .map(str::to_string)
            .ok_or_else(|| anyhow::anyhow!("`{}` has no string field \"{k}\"", path.display()))
    };
    let f = |k: &str| v.get(k).and_then(|x| x.as_f64());
    // The status first: a run that failed or stopped says so, rather than "no score".
    let status = s("status")?;
    anyhow::ensure!(
        status == "completed",
        "`{}` is not a completed run (status: {status}); finish it (rerun the sweep) or leave it out",
        path.display()
    );
    let score = f("converged_eval_mean")
        .or_else(|| f("final_eval_mean"))
        .ok_or_else(|| {
            anyhow::anyhow!(
                "`{}` has no evaluation score (its budget ended before the first evaluation); \
                 leave it out",
                path.display()
            )
        })?;
    let env = s("env")?;
    let stays = read_stays_learned(dir, &env, f("first_solved_env_steps"), f("env_steps"))?;
    Ok(RunRecord {
        dir: dir.display().to_string(),
        env,
        strategy: s("strategy")?,
        config: read_config(dir)?,
        seed: v.get("seed").and_then(|x| x.as_u64()).unwrap_or(0),
        score,
        final_eval_mean: f("final_eval_mean"),
        first_solved_wall_seconds: f("first_solved_wall_seconds"),
        first_solved_env_steps: f("first_solved_env_steps"),
        evaluations: v.get("evaluations").and_then(|x| x.as_u64()),
        stays_learned: stays,
    })
}

/// `config.toml` of a run folder flattened to `table.key = value`, without the seed.
fn read_config(dir: &Path) -> anyhow::Result<BTreeMap<String, String>> {
    let path = dir.join("config.toml");
    let mut out = BTreeMap::new();
    // Runs pool by their configs: one without would be a variant of its own.
    anyhow::ensure!(
        path.is_file(),
        "`{}` has a summary.json but no config.toml, which the report groups runs by; put it \
         back or leave the run out",
        dir.display()
    );
    let text = std::fs::read_to_string(&path)
        .map_err(|e| anyhow::anyhow!("cannot read `{}`: {e}", path.display()))?;
    let v: toml::Table = text.parse().map_err(|e| {
        anyhow::anyhow!(
            "`{}` is not TOML: {}",
            path.display(),
            crate::config::toml_error_line(&text, &e)
        )
    })?;
    fn walk(prefix: &str, t: &toml::Table, out: &mut BTreeMap<String, String>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(sub) => walk(&key, sub, out),
                other => {
                    out.insert(key, other.to_string());
                }
            }
        }
    }
    walk("", &v, &mut out);
    out.remove("seed");
    Ok(out)
}

/// The identity of a run's variant: its config (or env and strategy without one).
fn identity(r: &RunRecord) -> Vec<(String, String)> {
    if r.config.is_empty() {
        vec![
            ("env".into(), format!("\"{}\"", r.env)),
            ("strategy.strategy".into(), format!("\"{}\"", r.strategy)),
        ]
    } else {
        r.config.clone().into_iter().collect()
    }
}

/// The non-strategy part of an identity: variants with the same one are compared.
fn setting(id: &[(String, String)]) -> Vec<(String, String)> {
    id.iter()
        .filter(|(k, _)| !k.starts_with("strategy."))
        .cloned()
        .collect()
}

/// One variant's row of the table.
#[derive(Clone, Debug, Serialize)]
pub struct StrategyRow {
    pub env: String,
    pub strategy: String,
    /// The strategy, and where another variant of the report differs in more than the
    /// strategy, the keys that set this one apart (e.g. `rbe-softmax [reward = "paper-height"]`).
    pub variant: String,
    pub runs: usize,
    pub score_mean: f64,
    pub score_std: f64,
    pub score_median: f64,
    pub score_min: f64,
    pub score_max: f64,
    pub solved_runs: usize,
    /// Runs that stay learned ([`stays_learned`]); None where a run has no `eval.csv`.
    pub stays_learned_runs: Option<usize>,
    pub median_seconds_to_solve: Option<f64>,
    pub median_steps_to_solve: Option<f64>,
}

/// RBE-Softmax against one baseline.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    pub env: String,
    pub ours: String,
    pub baseline: String,
    pub percent_improvement: f64,
    pub percent_std_reduction: f64,
    pub welch: Option<OneSided>,
    pub mann_whitney: Option<OneSided>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub alpha: f64,
    /// Config keys (outside `[strategy]`) whose values differ between the report's variants.
    pub differing: Vec<String>,
    pub rows: Vec<StrategyRow>,
    pub comparisons: Vec<Comparison>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    })
}

/// The runs of one variant (one config identity), as the tables and figures show it.
#[derive(Clone, Debug)]
pub struct Variant<'a> {
    pub env: String,
    pub strategy: String,
    /// The strategy, and the keys that set this variant apart (`StrategyRow::variant`).
    pub label: String,
    id: Vec<(String, String)>,
    pub runs: Vec<&'a RunRecord>,
}

/// Group `runs` by config identity: the config keys outside `[strategy]` whose values differ
/// between the groups, and the groups in a fixed order (by identity).
pub fn variants(runs: &[RunRecord]) -> (Vec<String>, Vec<Variant<'_>>) {
    let mut groups: BTreeMap<Vec<(String, String)>, Vec<&RunRecord>> = BTreeMap::new();
    for r in runs {
        groups.entry(identity(r)).or_default().push(r);
    }
    // Keys outside [strategy] whose values are not the same in every variant: they name a row.
    let ids: Vec<&Vec<(String, String)>> = groups.keys().collect();
    let mut differing: Vec<String> = Vec::new();
    let all_keys: std::collections::BTreeSet<&String> = ids
        .iter()
        .flat_map(|id| id.iter().map(|(k, _)| k))
        .collect();
    for k in all_keys {
        if k.starts_with("strategy.") {
            continue;
        }
        let vals: std::collections::BTreeSet<Option<&String>> = ids
            .iter()
            .map(|id| id.iter().find(|(kk, _)| kk == k).map(|(_, v)| v))
            .collect();
        if vals.len() > 1 {
            differing.push(k.clone());
        }
    }
    let label = |id: &[(String, String)], strategy: &str| {
        let parts: Vec<String> = differing
            .iter()
            .filter(|k| k.as_str() != "env")
            .map(|k| {
                let v = id
                    .iter()
                    .find(|(kk, _)| kk == k)
                    .map_or("(absent)".to_string(), |(_, v)| v.clone());
                format!("{k} = {v}")
            })
            .collect();
        if parts.is_empty() {
            strategy.to_string()
        } else {
            format!("{strategy} [{}]", parts.join(", "))
        }
    };
    let variants = groups
        .into_iter()
        .map(|(id, g)| Variant {
            env: g[0].env.clone(),
            strategy: g[0].strategy.clone(),
            label: label(&id, &g[0].strategy),
            id,
            runs: g,
        })
        .collect();
    (differing, variants)
}

/// Build the tables from the runs grouped by [`variants`] (`differing` and `variants` as it
/// returns them); `ours` is the strategy compared against every variant whose config differs
/// from one of its variants in the `[strategy]` table alone.
pub fn build(differing: Vec<String>, variants: &[Variant<'_>], ours: &str, alpha: f64) -> Report {
    let scores = |g: &[&RunRecord]| g.iter().map(|r| r.score).collect::<Vec<_>>();
    let rows: Vec<StrategyRow> = variants
        .iter()
        .map(|v| {
            let g = &v.runs;
            let all = scores(g);
            let (m, s) = stats::mean_std(&all);
            StrategyRow {
                env: v.env.clone(),
                strategy: v.strategy.clone(),
                variant: v.label.clone(),
                runs: g.len(),
                score_mean: m,
                score_std: s,
                score_median: median(all.clone()).unwrap_or(f64::NAN),
                score_min: all.iter().copied().fold(f64::INFINITY, f64::min),
                score_max: all.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                stays_learned_runs: g
                    .iter()
                    .map(|r| r.stays_learned.map(usize::from))
                    .sum::<Option<usize>>(),
                solved_runs: g
                    .iter()
                    .filter(|r| r.first_solved_wall_seconds.is_some())
                    .count(),
                median_seconds_to_solve: median(
                    g.iter()
                        .filter_map(|r| r.first_solved_wall_seconds)
                        .collect(),
                ),
                median_steps_to_solve: median(
                    g.iter().filter_map(|r| r.first_solved_env_steps).collect(),
                ),
            }
        })
        .collect();
    let mut comparisons = Vec::new();
    for ov in variants {
        if ov.strategy != ours {
            continue;
        }
        let a = scores(&ov.runs);
        let (ma, sa) = stats::mean_std(&a);
        for bv in variants {
            if bv.strategy == ours || bv.env != ov.env || setting(&bv.id) != setting(&ov.id) {
                continue;
            }
            let b = scores(&bv.runs);
            let (mb, sb) = stats::mean_std(&b);
            comparisons.push(Comparison {
                env: ov.env.clone(),
                ours: ov.label.clone(),
                baseline: bv.label.clone(),
                percent_improvement: stats::percent_improvement(ma, mb),
                percent_std_reduction: stats::percent_std_reduction(sa, sb),
                welch: stats::welch_t_test_greater(&a, &b, alpha),
                mann_whitney: stats::mann_whitney_greater(&a, &b, alpha),
            });
        }
    }
    Report {
        alpha,
        differing,
        rows,
        comparisons,
    }
}

/// The report as Markdown tables.
pub fn to_markdown(r: &Report) -> String {
    let opt = |x: Option<f64>, p: usize| x.map(|v| format!("{v:.p$}")).unwrap_or("–".into());
    let mut s = String::new();
    s.push_str("| env | variant | runs | converged score (mean, std) | median [min, max] | solved runs | stays learned | median s to solve | median steps to solve |\n|---|---|---|---|---|---|---|---|---|\n");
    for row in &r.rows {
        s.push_str(&format!(
            "| {} | {} | {} | ({:.1}, {:.1}) | {:.2} [{:.1}, {:.1}] | {}/{} | {} | {} | {} |\n",
            row.env,
            row.variant,
            row.runs,
            row.score_mean,
            row.score_std,
            row.score_median,
            row.score_min,
            row.score_max,
            row.solved_runs,
            row.runs,
            row.stays_learned_runs
                .map_or("–".into(), |n| format!("{n}/{}", row.runs)),
            opt(row.median_seconds_to_solve, 1),
            opt(row.median_steps_to_solve, 0)
        ));
    }
    s.push_str(
        "\nA run stays learned when it solved and, after its first solve, no greedy evaluation \
         in the last half of the run scores below the solve threshold by more than the \
         threshold's magnitude (Acrobot-v1: below −200; the landers: below 0).\n",
    );
    let named: Vec<&String> = r.differing.iter().filter(|k| k.as_str() != "env").collect();
    if !named.is_empty() {
        s.push_str(&format!(
            "\nThe variants' configs differ in more than the strategy: {}. Only variants that \
             differ in the [strategy] table alone are compared below.\n",
            named
                .iter()
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    if let Some(first) = r.comparisons.first() {
        // One variant of ours heads the table; variants of several settings (each compared with
        // the baselines of its own setting) get a column of their own.
        let one = r.comparisons.iter().all(|c| c.ours == first.ours);
        let (head, rule) = if one {
            (format!("{} vs", first.ours), "")
        } else {
            ("variant | vs".to_string(), "---|")
        };
        s.push_str(&format!(
            "\n| env | {head} | % improvement | % std reduction | Welch t (H, p) | Mann–Whitney U (H, p) |\n|---|{rule}---|---|---|---|---|\n"
        ));
        let test = |t: &Option<OneSided>| {
            t.map(|t| format!("({}, {:.3e})", u8::from(t.reject), t.p_value))
                .unwrap_or("–".into())
        };
        for c in &r.comparisons {
            let ours = if one {
                String::new()
            } else {
                format!("{} | ", c.ours)
            };
            s.push_str(&format!(
                "| {} | {ours}{} | {} | {} | {} | {} |\n",
                c.env,
                c.baseline,
                stats::fmt_percent(c.percent_improvement),
                stats::fmt_percent(c.percent_std_reduction),
                test(&c.welch),
                test(&c.mann_whitney)
            ));
        }
        let h1 = if one {
            format!("{} scores higher", first.ours)
        } else {
            "each row's variant scores higher than the baseline beside it".to_string()
        };
        s.push_str(&format!(
            "\nOne-sided tests of H1: {h1}, α = {}.\n",
            r.alpha
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(strategy: &str, seed: u64, score: f64) -> RunRecord {
        RunRecord {
            dir: format!("runs/{strategy}-{seed}"),
            env: "Acrobot-v1".into(),
            strategy: strategy.into(),
            config: BTreeMap::new(),
            seed,
            score,
            final_eval_mean: Some(score),
            first_solved_wall_seconds: (score >= -100.0).then_some(10.0 + seed as f64),
            first_solved_env_steps: None,
            evaluations: Some(46),
            stays_learned: None,
        }
    }

    /// Issue 13's rule on Acrobot-v1: after the first solve, nothing below −200 in the last
    /// half; a dip before the half or before the solve does not count, and a run that never
    /// solves does not stay learned.
    #[test]
    fn stays_learned_is_judged_after_the_first_solve_in_the_last_half() {
        let evals = [
            (1e6, -500.0),
            (2e6, -90.0),
            (4e6, -300.0),
            (7e6, -150.0),
            (10e6, -80.0),
        ];
        assert!(stays_learned(&evals, Some(2e6), 12e6, -100.0));
        let mut dip = evals.to_vec();
        dip.push((11e6, -500.0));
        assert!(!stays_learned(&dip, Some(2e6), 12e6, -100.0));
        assert!(!stays_learned(&evals, None, 12e6, -100.0));
        // The landers: 200 to solve, a fall below 0 counts.
        assert!(stays_learned(&[(8e6, 10.0)], Some(1e6), 10e6, 200.0));
        assert!(!stays_learned(&[(8e6, -10.0)], Some(1e6), 10e6, 200.0));
    }

    fn with_config(strategy: &str, seed: u64, score: f64, reward: &str) -> RunRecord {
        let mut r = rec(strategy, seed, score);
        r.config = [
            ("env", "\"Acrobot-v1\""),
            ("reward", reward),
            ("num_envs", "4096"),
            ("strategy.strategy", &format!("\"{strategy}\"")),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        r
    }

    /// Runs with the same strategy but another reward are separate variants, named by the key
    /// that differs, and RBE-Softmax is compared only with the baseline of its own setting.
    #[test]
    fn variants_are_config_identities_and_comparisons_stay_within_a_setting() {
        // Four seeds of `strategy` scoring `base`, `base` − 1, … on `reward`.
        let push = |runs: &mut Vec<RunRecord>, strategy: &str, base: f64, reward: &str| {
            runs.extend((0..4).map(|s| with_config(strategy, s, base - s as f64, reward)));
        };
        let mut runs = Vec::new();
        push(&mut runs, "rbe-softmax", -80.0, "\"gymnasium\"");
        push(&mut runs, "softmax", -90.0, "\"gymnasium\"");
        push(&mut runs, "rbe-softmax", -170.0, "\"paper-height\"");
        let (differing, vs) = variants(&runs);
        let r = build(differing, &vs, "rbe-softmax", 0.05);
        assert_eq!(r.rows.len(), 3, "{:#?}", r.rows);
        assert_eq!(r.differing, vec!["reward".to_string()]);
        let labels: Vec<&str> = r.rows.iter().map(|x| x.variant.as_str()).collect();
        assert!(
            labels.contains(&"rbe-softmax [reward = \"paper-height\"]"),
            "{labels:?}"
        );
        assert!(
            labels.contains(&"rbe-softmax [reward = \"gymnasium\"]"),
            "{labels:?}"
        );
        assert!(r.rows.iter().all(|x| x.runs == 4));
        // The paper-height RBE runs have no softmax baseline of their own setting.
        assert_eq!(r.comparisons.len(), 1);
        assert_eq!(
            r.comparisons[0].ours,
            "rbe-softmax [reward = \"gymnasium\"]"
        );
        assert_eq!(
            r.comparisons[0].baseline,
            "softmax [reward = \"gymnasium\"]"
        );
        let md = to_markdown(&r);
        assert!(
            md.contains("differ in more than the strategy: `reward`"),
            "{md}"
        );
        assert!(
            md.contains("| rbe-softmax [reward = \"gymnasium\"] vs |"),
            "{md}"
        );

        // With a paper-height baseline as well, each setting's RBE-Softmax has its comparison,
        // and the table names which of ours each row is (one header cannot).
        push(&mut runs, "softmax", -180.0, "\"paper-height\"");
        let (differing, vs) = variants(&runs);
        let r = build(differing, &vs, "rbe-softmax", 0.05);
        let pairs: Vec<(&str, &str)> = r
            .comparisons
            .iter()
            .map(|c| (c.ours.as_str(), c.baseline.as_str()))
            .collect();
        assert_eq!(pairs.len(), 2, "{pairs:?}");
        let md = to_markdown(&r);
        for (ours, baseline) in pairs {
            assert_eq!(ours.split(' ').nth(1), baseline.split(' ').nth(1));
            assert!(
                md.contains(&format!("| Acrobot-v1 | {ours} | {baseline} |")),
                "{md}"
            );
        }
        assert!(md.contains("| env | variant | vs |"), "{md}");
        assert!(
            md.contains("each row's variant scores higher than the baseline beside it"),
            "{md}"
        );
    }

    #[test]
    fn groups_and_compares() {
        let mut runs = Vec::new();
        for s in 0..5 {
            runs.push(rec("rbe-softmax", s, -80.0 - s as f64));
            runs.push(rec("epsilon-greedy", s, -120.0 - 3.0 * s as f64));
        }
        let (differing, vs) = variants(&runs);
        let r = build(differing, &vs, "rbe-softmax", 0.05);
        assert_eq!(r.rows.len(), 2);
        let rb = r.rows.iter().find(|x| x.strategy == "rbe-softmax").unwrap();
        assert_eq!((rb.runs, rb.solved_runs), (5, 5));
        assert!((rb.score_mean + 82.0).abs() < 1e-12);
        assert_eq!(rb.median_seconds_to_solve, Some(12.0));
        assert_eq!(r.comparisons.len(), 1);
        let c = &r.comparisons[0];
        assert_eq!(c.baseline, "epsilon-greedy");
        // (−82 − (−126)) / 126 = 34.9 %; std 1.58 vs 4.74 → 66.7 % reduction.
        assert!((c.percent_improvement - 34.92).abs() < 0.01);
        assert!((c.percent_std_reduction - 66.67).abs() < 0.01);
        assert!(c.welch.unwrap().reject && c.mann_whitney.unwrap().reject);
        let md = to_markdown(&r);
        assert!(
            md.contains("| Acrobot-v1 | epsilon-greedy | 34.9 % |"),
            "{md}"
        );
        // Scores −80, −81, …, −84: median −82, range [−84, −80]; no eval.csv, no stays-learned.
        assert!(
            md.contains(
                "| Acrobot-v1 | rbe-softmax | 5 | (-82.0, 1.6) | -82.00 [-84.0, -80.0] | 5/5 | – |"
            ),
            "{md}"
        );
        // A baseline whose scores are all the same has std 0: its std reduction is undefined,
        // "–" in the table as `null` in report.json, not "-inf %".
        let flat: Vec<RunRecord> = (0..5)
            .map(|s| rec("rbe-softmax", s, -80.0 - s as f64))
            .chain((0..5).map(|s| rec("epsilon-greedy", s, -120.0)))
            .collect();
        let (differing, vs) = variants(&flat);
        let md = to_markdown(&build(differing, &vs, "rbe-softmax", 0.05));
        assert!(
            md.contains("| Acrobot-v1 | epsilon-greedy | 31.7 % | – |"),
            "{md}"
        );
        assert!(!md.contains("inf") && !md.contains("NaN"), "{md}");
    }
}
