//! The `vec-train` binary with DDPG on LunarLanderContinuous-v3: a short run writes every output
//! and names its algorithm, `eval` scores its checkpoint, a checkpoint whose networks do not match
//! the config is one line and exit 2, and the algorithm/env mismatches are bad input that writes
//! nothing.

mod common;

use std::path::{Path, PathBuf};

use common::bin;

fn tmp(tag: &str) -> PathBuf {
    common::tmp_dir("vt-ddpg", tag)
}

/// configs/lunar-rb-ddpg.toml with small sizes and `edits` applied (`key = value` lines).
fn small_config(dir: &Path, edits: &[(&str, &str)]) -> PathBuf {
    let base: &[(&str, &str)] = &[
        ("num_envs", "16"),
        ("total_steps", "1600"),
        ("eval_episodes", "2"),
        ("eval_every_steps", "800"),
        ("actor_hidden", "[16]"),
        ("critic_hidden", "[16]"),
        ("batch_size", "32"),
        ("buffer_size", "10_000"),
        ("learning_starts", "320"),
        ("rollout_steps", "10"),
    ];
    let all: Vec<(&str, &str)> = base.iter().chain(edits).copied().collect();
    common::edited_config("lunar-rb-ddpg.toml", dir, &all)
}

/// Add `line` to `cfg`'s `[ddpg]` table, the file's last.
fn append_to_ddpg(cfg: &Path, line: &str) {
    let mut text = std::fs::read_to_string(cfg).unwrap();
    text.push_str(&format!("\n{line}\n"));
    std::fs::write(cfg, text).unwrap();
}

/// Drop the shipped `eval_polyak_tau` line from `cfg`: its evaluations score the online actor.
fn score_online(cfg: &Path) -> &Path {
    let text = std::fs::read_to_string(cfg).unwrap();
    let kept: Vec<&str> = text
        .lines()
        .filter(|l| !l.starts_with("eval_polyak_tau ="))
        .collect();
    assert!(kept.len() < text.lines().count(), "no eval_polyak_tau line");
    std::fs::write(cfg, kept.join("\n")).unwrap();
    cfg
}

/// Train `cfg` on the CPU as run `r` under `runs`, which must succeed; the run's folder.
fn train(cfg: &Path, runs: &Path) -> PathBuf {
    let out = bin()
        .args(["--config", cfg.to_str().unwrap(), "--backend", "cpu"])
        .args(["--name", "r", "--out"])
        .arg(runs)
        .output()
        .unwrap();
    common::assert_success(&out);
    runs.join("r")
}

#[test]
fn a_short_ddpg_run_writes_its_outputs_and_eval_scores_the_checkpoint() {
    let d = tmp("run");
    let cfg = small_config(&d, &[]);
    let dir = train(&cfg, &d.join("runs"));
    for f in vec_train::train::run_dir::RUN_FILES {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["algorithm"], "ddpg");
    assert_eq!(s["env"], "LunarLanderContinuous-v3");
    assert_eq!(s["solved_threshold"], 200.0);
    assert_eq!(s["env_steps"], 1600);
    assert!(s["gradient_updates"].as_u64().unwrap() > 0);
    let resolved = vec_train::config::TrainConfig::load(&dir.join("config.toml")).unwrap();
    assert_eq!(resolved.algorithm(), vec_train::agents::Algorithm::Ddpg);
    assert_eq!(resolved.ddpg().actor_hidden, vec![16]);

    // The shipped config sets eval_polyak_tau: the checkpoint keeps the evaluated average
    // beside the online and target networks.
    let ck = dir.join("checkpoint.safetensors");
    let tensors = candle_core::safetensors::load(&ck, &candle_core::Device::Cpu).unwrap();
    for name in [
        "actor.0.weight",
        "actor_target.0.weight",
        "actor_average.0.weight",
    ] {
        assert!(tensors.contains_key(name), "{name} missing");
    }
    let v = eval_scores(&ck, 3);
    assert_eq!(v["algorithm"], "ddpg");
    assert_eq!(v["returns"].as_array().unwrap().len(), 3);

    // Networks of another shape than the checkpoint's: one line naming the tensor, exit 2. The
    // shipped config sets eval_polyak_tau, so the actor that eval scores is the evaluated average.
    for (k, v, want) in [
        ("actor_hidden", "[32]", "actor_average.0.weight"),
        ("critic_hidden", "[8, 8]", "critic.0.weight"),
    ] {
        let err = eval_refused(&ck, &small_config(&d, &[(k, v)]));
        assert!(err.contains(want), "{k}: {err}");
    }
    // Without it eval scores the online actor, `actor`; with acting_network = "target" as well
    // the Polyak averages, `actor_target` and `critic_target` ([ddpg] is the config's last table).
    let other = small_config(&d, &[("actor_hidden", "[32]")]);
    let err = eval_refused(&ck, score_online(&other));
    assert!(err.contains(": `actor.0.weight`"), "{err}");
    append_to_ddpg(&other, "acting_network = \"target\"");
    let err = eval_refused(&ck, &other);
    assert!(err.contains("actor_target.0.weight"), "{err}");
    // A DQN checkpoint is not a DDPG one.
    let dqn = std::fs::read_to_string(common::config("default.toml")).unwrap();
    let p = d.join("dqn.toml");
    std::fs::write(&p, dqn).unwrap();
    let out = bin()
        .args(["eval", "--checkpoint", ck.to_str().unwrap(), "--config"])
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    // default.toml acts with the target network: the entry it reads is `target`.
    assert!(String::from_utf8_lossy(&out.stderr).contains("target.0.weight"));
    std::fs::remove_dir_all(&d).unwrap();
}

/// A run that scores the online actor (no `eval_polyak_tau`) keeps no average in its checkpoint,
/// and `vec-train eval` scores the online actor from there.
#[test]
fn a_run_scoring_the_online_actor_keeps_no_average_and_eval_scores_it() {
    let d = tmp("online");
    let cfg = small_config(&d, &[]);
    let ck = train(score_online(&cfg), &d.join("runs")).join("checkpoint.safetensors");
    let tensors = candle_core::safetensors::load(&ck, &candle_core::Device::Cpu).unwrap();
    assert!(tensors.contains_key("actor.0.weight"));
    assert!(!tensors.keys().any(|k| k.starts_with("actor_average")));
    assert_eq!(eval_scores(&ck, 2)["returns"].as_array().unwrap().len(), 2);
    std::fs::remove_dir_all(&d).unwrap();
}

/// `vec-train eval --json` of checkpoint `ck` over `episodes` episodes, which must succeed.
fn eval_scores(ck: &Path, episodes: u32) -> serde_json::Value {
    let out = bin()
        .args(["eval", "--checkpoint", ck.to_str().unwrap()])
        .args(["--episodes", &episodes.to_string(), "--json"])
        .output()
        .unwrap();
    common::assert_success(&out);
    serde_json::from_slice(&out.stdout).unwrap()
}

/// `vec-train eval` of checkpoint `ck` with `config`, which must refuse it: one line, exit 2.
fn eval_refused(ck: &Path, config: &Path) -> String {
    let out = bin()
        .args(["eval", "--checkpoint", ck.to_str().unwrap(), "--config"])
        .arg(config)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    err
}

#[test]
fn mismatched_algorithm_env_or_strategy_exits_2_and_writes_nothing() {
    let d = tmp("bad");
    let runs = d.join("runs");
    for (edits, want) in [
        (
            vec![("env", "\"LunarLander-v3\"")],
            "algorithm = \"ddpg\" needs a continuous env",
        ),
        (
            vec![("algorithm", "\"dqn\"")],
            "algorithm = \"dqn\" needs a discrete env",
        ),
        (
            vec![("algorithm", "\"dqn\""), ("env", "\"LunarLander-v3\"")],
            "a [ddpg] table is given but algorithm = \"dqn\"",
        ),
        (
            vec![("polyak_tau", "2.0")],
            "ddpg.polyak_tau = 2 is outside (0, 1]",
        ),
    ] {
        let cfg = small_config(&d, &edits);
        let out = bin()
            .args(["--config", cfg.to_str().unwrap(), "--out"])
            .arg(&runs)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(want), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!runs.exists(), "nothing may be written");
    }
    let cfg = small_config(&d, &[]);
    let out = bin()
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--strategy",
            "vdbe-softmax",
        ])
        .args(["--out"])
        .arg(&runs)
        .output()
        .unwrap();
    common::assert_refused(&out, "not defined for DDPG");
    // DQN on the continuous lander.
    let dqn = std::fs::read_to_string(common::config("default.toml"))
        .unwrap()
        .replace("env = \"Acrobot-v1\"", "env = \"LunarLanderContinuous-v3\"");
    let p = d.join("dqn-cont.toml");
    std::fs::write(&p, dqn).unwrap();
    let out = bin()
        .args(["--config", p.to_str().unwrap(), "--out"])
        .arg(&runs)
        .output()
        .unwrap();
    common::assert_refused(&out, "algorithm = \"dqn\" needs a discrete env");
    assert!(!runs.exists());
    std::fs::remove_dir_all(&d).unwrap();
}

/// Table 2 in one command: a sweep over the three shipped DDPG configs (tiny budget) writes one
/// folder per config and seed, and the report compares RB-DDPG with both baselines.
#[test]
fn table_2_sweep_over_the_three_ddpg_configs_reports_the_comparisons() {
    let d = tmp("sweep");
    let configs = [
        "lunar-ddpg-epsilon-greedy",
        "lunar-ddpg-softmax",
        "lunar-rb-ddpg",
    ]
    .map(|c| common::config(&format!("{c}.toml")).display().to_string())
    .join(",");
    let out = bin()
        .args([
            "sweep",
            "--configs",
            &configs,
            "--seeds",
            "1",
            "--envs",
            "16",
        ])
        .args(["--total-steps", "30000", "--backend", "cpu", "--out"])
        .arg(&d)
        .output()
        .unwrap();
    common::assert_success(&out);
    for run in [
        "lunar-ddpg-epsilon-greedy-s0",
        "lunar-ddpg-softmax-s0",
        "lunar-rb-ddpg-s0",
    ] {
        assert!(d.join(run).join("summary.json").is_file(), "{run}");
    }
    let report = std::fs::read_to_string(d.join("report.md")).unwrap();
    for row in [
        "| LunarLanderContinuous-v3 | rbe-softmax | 1 |",
        "| LunarLanderContinuous-v3 | epsilon-greedy | 1 |",
        "| LunarLanderContinuous-v3 | softmax | 1 |",
        "% improvement",
    ] {
        assert!(report.contains(row), "{row} not in {report}");
    }
    // Each baseline twice: its row of scores and its row of the comparison table.
    for baseline in ["epsilon-greedy", "softmax"] {
        let row = format!("| LunarLanderContinuous-v3 | {baseline} | ");
        assert_eq!(report.matches(&row).count(), 2, "{row} in {report}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("report.json")).unwrap()).unwrap();
    assert_eq!(v["report"]["comparisons"].as_array().unwrap().len(), 2);
    std::fs::remove_dir_all(&d).unwrap();
}
