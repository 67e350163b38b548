//! The `vec-train` binary: bad input exits 2 with one line and writes nothing; a short run
//! writes every output; `eval` scores its checkpoint; a non-finite loss exits 1 and keeps
//! the metrics.

mod common;

use std::path::{Path, PathBuf};

use common::bin;

fn tmp(tag: &str) -> PathBuf {
    common::tmp_dir("vt-cli", tag)
}

/// A small, fast config derived from the default: few instances, small network.
fn small_config(dir: &Path, edits: &[(&str, &str)]) -> PathBuf {
    let base: &[(&str, &str)] = &[
        ("num_envs", "64"),
        ("total_steps", "12800"),
        ("eval_episodes", "4"),
        ("eval_every_steps", "6400"),
        ("eval_every_episodes", "0"),
        ("hidden", "[16]"),
        ("batch_size", "32"),
        ("buffer_size", "10_000"),
        ("learning_starts", "640"),
        ("rollout_steps", "10"),
        ("updates_per_collect", "2"),
    ];
    let all: Vec<(&str, &str)> = base.iter().chain(edits).copied().collect();
    common::edited_config("default.toml", dir, &all)
}

/// With `learning_starts = 0` the first updates come after a collect that put no rows into the
/// buffer (its n-step queues hold the steps until n have passed): they wait for a row instead of
/// sampling an empty buffer.
#[test]
fn updates_wait_for_a_first_row_of_n_step_returns() {
    let d = tmp("nstep0");
    let cfg = small_config(&d, &[("learning_starts", "0"), ("total_steps", "3200")]);
    let text = std::fs::read_to_string(&cfg).unwrap();
    assert!(text.contains("\n[dqn]\n"));
    std::fs::write(&cfg, text.replace("\n[dqn]\n", "\n[dqn]\nn_step = 12\n")).unwrap();
    let out = bin()
        .args(["--config", cfg.to_str().unwrap(), "--out"])
        .arg(d.join("runs"))
        .output()
        .unwrap();
    common::assert_success(&out);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_values_exit_2_with_one_line_and_write_nothing() {
    let d = tmp("bad");
    for (k, v, want) in [
        ("gamma", "2.0", "dqn.gamma = 2 is outside [0, 1]"),
        ("theta", "1.0", "theta = 1 is outside [0, 1)"),
        ("tau", "0.0", "tau = 0 must be > 0"),
        (
            "eval_episodes",
            "2000000",
            "eval_episodes = 2000000 is outside 1..=1048576",
        ),
        (
            "buffer_size",
            "8",
            "buffer_size = 8 is smaller than dqn.batch_size",
        ),
        (
            "learning_starts",
            "10_001",
            "dqn.learning_starts = 10001 is more than dqn.buffer_size = 10000",
        ),
        // More memory than any machine here has, for a budget that would fill it: refused
        // before the allocation could abort the process.
        (
            "buffer_size",
            "400_000_000_000",
            "the largest part is the replay buffer of 400000000000 transitions (dqn.buffer_size)",
        ),
        (
            "hidden",
            "[1_000_000, 1_000_000]",
            "the largest part is networks of 1000011000003 parameters (dqn hidden sizes)",
        ),
        (
            "num_envs",
            "4_000_000_000",
            "the largest part is 4000000000 instances and their rollouts of 10 steps (num_envs",
        ),
    ] {
        let cfg = small_config(&d, &[(k, v), ("total_steps", "800_000_000_000")]);
        let out = bin()
            .args(["--config", cfg.to_str().unwrap(), "--out"])
            .arg(d.join("runs"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{k}: {err}");
        assert!(err.contains(want), "{k}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
        assert!(!d.join("runs").exists(), "{k}: nothing may be written");
    }
    let cfg = small_config(&d, &[]);
    let out = bin()
        .args(["--config", cfg.to_str().unwrap(), "--envs", "0", "--out"])
        .arg(d.join("runs"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("num_envs = 0 must be ≥ 1"));
    let out = bin()
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--strategy",
            "greedy-ish",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown strategy `greedy-ish`"));
    // A run name is one folder inside --out, never a path out of it.
    for name in ["../escaped", "a/b", "", "..", "two\nlines"] {
        let out = bin()
            .args(["--config", cfg.to_str().unwrap(), "--name", name, "--out"])
            .arg(d.join("runs"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains("is not a folder name"), "{name}: {err}");
        assert!(!d.join("runs").exists() && !d.join("escaped").exists());
    }
    let out = bin()
        .args(["--config", "/nonexistent/x.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read config"));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_short_run_writes_its_outputs_and_eval_scores_the_checkpoint() {
    let d = tmp("run");
    let cfg = small_config(&d, &[]);
    let runs = d.join("runs");
    let args = |name: &str| {
        let mut c = bin();
        c.args([
            "--config",
            cfg.to_str().unwrap(),
            "--backend",
            "cpu",
            "--seed",
            "3",
        ])
        .args(["--name", name, "--out"])
        .arg(&runs);
        c
    };
    let out = args("r1").output().unwrap();
    common::assert_success(&out);
    let dir = runs.join("r1");
    for f in [
        "config.toml",
        "metrics.csv",
        "eval.csv",
        "checkpoint.safetensors",
        "summary.json",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for k in [
        "env_steps",
        "gradient_updates",
        "wall_seconds",
        "final_eval_mean",
        "final_eval_std",
        "best_eval_mean",
        "first_solved_env_steps",
        "first_solved_wall_seconds",
        "backend",
        "adapter",
    ] {
        assert!(s.get(k).is_some(), "summary.json lacks {k}: {s}");
    }
    assert_eq!(s["env_steps"], 12800);
    assert_eq!(s["backend"], "cpu");
    assert!(s["gradient_updates"].as_u64().unwrap() > 0);
    // The resolved config is a valid config that reproduces the run's settings.
    let resolved = vec_train::config::TrainConfig::load(&dir.join("config.toml")).unwrap();
    assert_eq!(resolved.seed, 3);
    assert_eq!(resolved.num_envs, 64);
    let evals = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    assert_eq!(
        evals.lines().count(),
        3,
        "header + evals at 6400 and 12800 steps: {evals}"
    );
    // A budget off the evaluation cadence ends with a final evaluation, after the last metrics
    // row of the same step: that row carries it, as eval.csv's last row and summary.json do.
    let out = args("r2").args(["--total-steps", "9600"]).output().unwrap();
    common::assert_success(&out);
    let cell = |file: &str, column: &str| {
        let text = std::fs::read_to_string(runs.join("r2").join(file)).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let i = header.iter().position(|h| *h == column).unwrap();
        let last: Vec<String> = text
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(String::from)
            .collect();
        (last[0].clone(), last[i].parse::<f64>().unwrap())
    };
    let (m_steps, m_eval) = cell("metrics.csv", "eval_return");
    let (e_index, e_mean) = cell("eval.csv", "mean");
    assert_eq!((m_steps.as_str(), e_index.as_str()), ("9600", "1"));
    assert!((m_eval - e_mean).abs() < 1e-3, "{m_eval} vs {e_mean}");

    // Never overwrite without --force.
    let out = args("r1").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("already exists"));
    let out = args("r1").arg("--force").output().unwrap();
    assert!(out.status.success());

    // eval: JSON with the mean over the asked-for episodes.
    let ck = dir.join("checkpoint.safetensors");
    let out = bin()
        .args([
            "eval",
            "--checkpoint",
            ck.to_str().unwrap(),
            "--episodes",
            "6",
            "--json",
        ])
        .output()
        .unwrap();
    common::assert_success(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["episodes"], 6);
    assert_eq!(v["returns"].as_array().unwrap().len(), 6);
    let mean = v["mean"].as_f64().unwrap();
    assert!((-500.0..=0.0).contains(&mean));
    // The run folder names the same checkpoint: the same episodes, the same returns.
    let out = bin()
        .args(["eval", "--checkpoint", dir.to_str().unwrap()])
        .args(["--episodes", "6", "--json"])
        .output()
        .unwrap();
    common::assert_success(&out);
    let by_dir: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(by_dir["returns"], v["returns"]);
    // A folder without a checkpoint says so, rather than that it does not exist.
    let out = bin()
        .args(["eval", "--checkpoint", d.to_str().unwrap()])
        .output()
        .unwrap();
    common::assert_refused(&out, "is a folder with no checkpoint.safetensors in it");
    // More episodes than one evaluation plays at once: refused, not an allocation abort.
    let out = bin()
        .args(["eval", "--checkpoint", ck.to_str().unwrap()])
        .args(["--episodes", "1000000000"])
        .output()
        .unwrap();
    common::assert_refused(&out, "--episodes 1000000000 is outside 1..=1048576");

    // A config whose network differs from the checkpoint's: a clear error, exit 2.
    let other = small_config(&d, &[("hidden", "[32, 32]")]);
    let out = bin()
        .args(["eval", "--checkpoint", ck.to_str().unwrap(), "--config"])
        .arg(&other)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("does not match the network [6, 32, 32, 3]"),
        "{err}"
    );

    // render: the checkpoint's greedy policy as a GIF of its env; asking for another env is a
    // clear error that writes nothing.
    let gif = d.join("greedy.gif");
    let out = bin()
        .args([
            "render",
            "--checkpoint",
            ck.to_str().unwrap(),
            "--max-steps",
            "12",
        ])
        .args(["--every", "3", "--out"])
        .arg(&gif)
        .output()
        .unwrap();
    common::assert_success(&out);
    // Steps 0, 3, 6, 9 and the state after step 12, where --max-steps cut the episode.
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains("(5 frames)"), "{said}");
    assert_eq!(common::gif_size(&gif), (500, 500));
    let other_gif = d.join("other.gif");
    let out = bin()
        .args([
            "render",
            "--checkpoint",
            ck.to_str().unwrap(),
            "--env",
            "LunarLander-v3",
        ])
        .arg("--out")
        .arg(&other_gif)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("holds a policy for Acrobot-v1; it cannot render LunarLander-v3"),
        "{err}"
    );
    assert!(!other_gif.exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_non_finite_loss_exits_1_naming_the_update_and_keeps_the_metrics() {
    let d = tmp("nan");
    // Adam moves every weight by ≈ lr per step: lr = 1e30 overflows f32 in the next forward.
    let cfg = small_config(&d, &[("learning_rate", "1e30"), ("max_grad_norm", "0.0")]);
    let runs = d.join("runs");
    let out = bin()
        .args([
            "--config",
            cfg.to_str().unwrap(),
            "--backend",
            "cpu",
            "--name",
            "nan",
            "--out",
        ])
        .arg(&runs)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("at gradient update"), "{err}");
    let dir = runs.join("nan");
    assert!(dir.join("metrics.csv").is_file());
    // The message says a checkpoint is kept exactly when there is one.
    assert_eq!(
        err.contains("the last good checkpoint are kept"),
        dir.join("checkpoint.safetensors").is_file(),
        "{err}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(s["status"].as_str().unwrap().starts_with("failed"), "{s}");
    // The loss is NaN before the first evaluation, so there is no checkpoint, and eval says the
    // run failed before one, not only that there is none.
    assert!(!dir.join("checkpoint.safetensors").is_file(), "{err}");
    let out = bin()
        .args(["eval", "--checkpoint"])
        .arg(&dir)
        .output()
        .unwrap();
    common::assert_refused(
        &out,
        "the run stopped before its first one (summary.json: failed",
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// A `--resume` of a folder another process holds is refused as in use even before that run's
/// first evaluation wrote its resume state (it said the state was missing); once the folder is
/// free, the missing state is the reason. The lock is this test's own, held as a run holds it.
#[test]
fn a_resume_of_a_folder_in_use_says_so_before_its_first_state() {
    let d = tmp("in-use-early");
    let dir = d.join("early");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(small_config(&d, &[]), dir.join("config.toml")).unwrap();
    let lock = std::fs::File::create(dir.join(".vec-train.lock")).unwrap();
    lock.try_lock().unwrap();
    let resume = || {
        bin()
            .args(["--resume", dir.to_str().unwrap()])
            .output()
            .unwrap()
    };
    common::assert_refused(&resume(), "is in use by another vec-train process");
    drop(lock);
    common::assert_refused(&resume(), "it has no resume.bin");
    std::fs::remove_dir_all(&d).unwrap();
}

/// A run folder in use by one process is refused to a second one (`--force` over it, or a
/// `--resume` of it), which would remove or rewrite the first one's files; the first runs on,
/// and once it has gone (killed, so no clean exit released anything) the folder is free again.
#[test]
fn a_run_folder_in_use_is_refused_to_a_second_process() {
    let d = tmp("in-use");
    let cfg = small_config(&d, &[("total_steps", "2_000_000_000")]);
    let run = |extra: &[&str]| {
        let mut c = bin();
        c.args([
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            d.to_str().unwrap(),
        ])
        .args(["--name", "busy", "--backend", "cpu"])
        .args(extra);
        c
    };
    let mut first = run(&[])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let dir = d.join("busy");
    let t0 = std::time::Instant::now();
    // Its first evaluation writes the resume state a `--resume` reads.
    while !dir.join("resume.bin").is_file() {
        assert!(
            t0.elapsed().as_secs() < 120,
            "the first run never evaluated"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let second = run(&["--force"]).output().unwrap();
    common::assert_refused(&second, "is in use by another vec-train process");
    let resumed = bin()
        .args(["--resume", dir.to_str().unwrap()])
        .output()
        .unwrap();
    common::assert_refused(&resumed, "is in use by another vec-train process");
    assert!(first.try_wait().unwrap().is_none(), "the first run stopped");
    assert!(
        dir.join("config.toml").is_file(),
        "the first run's files were removed"
    );
    first.kill().unwrap();
    first.wait().unwrap();
    let third = run(&["--force", "--total-steps", "1280"]).output().unwrap();
    common::assert_success(&third);
    std::fs::remove_dir_all(&d).unwrap();
}
