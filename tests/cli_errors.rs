//! Bad input gets one clear line on stderr naming the problem and exit code 2, never a panic
//! (issue 2 §Bad input). Good input of the same commands exits 0.

mod common;

use std::path::PathBuf;
use std::process::{Command, Output};

fn vec_train(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vec-train"))
        .args(args)
        .env("VEC_TRAIN_THREADS", "1")
        .output()
        .expect("run vec-train")
}

fn temp_file(name: &str, contents: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("vec-train-test-{}-{name}", std::process::id()));
    std::fs::write(&p, contents).unwrap();
    p
}

/// Exit code 2 and exactly one stderr line containing every needle; no panic message.
fn assert_bad_input(out: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "`{n}` not in: {stderr}");
    }
}

#[test]
fn replay_missing_file() {
    let out = vec_train(&["replay", "/nonexistent/trace.json"]);
    assert_bad_input(&out, &["cannot read trace", "/nonexistent/trace.json"]);
}

#[test]
fn replay_not_json() {
    let p = temp_file("notjson.json", "this is { not json");
    let out = vec_train(&["replay", p.to_str().unwrap()]);
    assert_bad_input(&out, &["is not JSON"]);
}

#[test]
fn replay_json_of_another_format() {
    let p = temp_file(
        "other.json",
        r#"{"format": "gym-monitor/2", "episodes": []}"#,
    );
    let out = vec_train(&["replay", p.to_str().unwrap()]);
    assert_bad_input(&out, &["not a vec-train-trace/1 file", "gym-monitor/2"]);
    let p = temp_file("noformat.json", r#"[1, 2, 3]"#);
    assert_bad_input(
        &vec_train(&["replay", p.to_str().unwrap()]),
        &["no \"format\""],
    );
}

#[test]
fn replay_unknown_env_lists_known_ids() {
    let p = temp_file(
        "cartpole.json",
        r#"{"format": "vec-train-trace/1", "env": "CartPole-v1", "episodes": [{}]}"#,
    );
    let out = vec_train(&["replay", p.to_str().unwrap()]);
    assert_bad_input(
        &out,
        &[
            "CartPole-v1",
            "Acrobot-v1",
            "LunarLander-v3",
            "LunarLanderContinuous-v3",
        ],
    );
}

#[test]
fn replay_malformed_episode_names_it() {
    let p = temp_file(
        "badep.json",
        r#"{"format": "vec-train-trace/1", "env": "Acrobot-v1",
            "episodes": [{"reset": {"state": [0, 0, 0]}, "steps": {}}]}"#,
    );
    let out = vec_train(&["replay", p.to_str().unwrap()]);
    assert_bad_input(&out, &["episode 0", "reset.state"]);
}

/// An episode whose `length` or `return` disagrees with its step columns, or that has no steps, is refused
/// (it replayed as a shorter episode, and passed), in the Acrobot and the lander parser alike.
#[test]
fn replay_refuses_an_episode_cut_short_or_empty() {
    for name in ["acrobot-v1", "lunar-lander-v3"] {
        let path = common::reference(&format!("traces/{name}.json"));
        let text = std::fs::read_to_string(&path).unwrap();
        let trace: serde_json::Value = serde_json::from_str(&text).unwrap();
        let mut cut = trace.clone();
        let steps = cut["episodes"][1]["steps"].as_object_mut().unwrap();
        for column in steps.values_mut() {
            column.as_array_mut().unwrap().truncate(3);
        }
        let p = temp_file(&format!("{name}-cut.json"), &cut.to_string());
        let out = vec_train(&["replay", p.to_str().unwrap()]);
        assert_bad_input(&out, &["episode 1", "\"length\" is", "has 3 rows"]);
        let mut empty = trace;
        let ep = &mut empty["episodes"][0];
        for column in ep["steps"].as_object_mut().unwrap().values_mut() {
            column.as_array_mut().unwrap().clear();
        }
        ep["length"] = 0.into();
        let p = temp_file(&format!("{name}-empty.json"), &empty.to_string());
        let out = vec_train(&["replay", p.to_str().unwrap()]);
        assert_bad_input(&out, &["episode 0", "no steps"]);
        let mut edited: serde_json::Value = serde_json::from_str(&text).unwrap();
        edited["episodes"][2]["return"] = (-5.0).into();
        let p = temp_file(&format!("{name}-return.json"), &edited.to_string());
        let out = vec_train(&["replay", p.to_str().unwrap()]);
        assert_bad_input(&out, &["episode 2", "\"return\" is -5 but"]);
    }
}

#[test]
fn bench_zero_envs() {
    assert_bad_input(
        &vec_train(&["bench", "--envs", "0"]),
        &["--envs must be at least 1"],
    );
}

#[test]
fn bench_zero_runs() {
    assert_bad_input(
        &vec_train(&["bench", "--runs", "0"]),
        &["--runs must be at least 1"],
    );
}

#[test]
fn bench_hidden_needs_widths_and_the_mlp_policy() {
    for (args, says) in [
        (
            &["--policy", "mlp", "--hidden", "64,0"][..],
            "--hidden [64, 0]",
        ),
        (&["--hidden", "64,64"][..], "--policy random has none"),
        (
            &["--policy", "mlp", "--hidden", "100000000,100000000"][..],
            "needs at least",
        ),
    ] {
        let mut all = vec!["bench", "--envs", "4"];
        all.extend_from_slice(args);
        assert_bad_input(&vec_train(&all), &[says]);
    }
}

/// Options that do not apply are refused, not ignored: f64 for a lander, and solver iterations
/// no step would finish.
#[test]
fn bench_and_heuristic_refuse_options_that_would_be_ignored_or_hang() {
    let out = vec_train(&["bench", "--env", "LunarLander-v3", "--precision", "f64"]);
    assert_bad_input(&out, &["--precision f64", "f32 only"]);
    let out = vec_train(&[
        "heuristic",
        "--env",
        "LunarLander-v3",
        "--episodes",
        "1",
        "--velocity-iterations",
        "100000000",
    ]);
    assert_bad_input(&out, &["velocity_iterations = 100000000", "outside 1..="]);
    for flag in ["--velocity-iterations", "--position-iterations"] {
        let out = vec_train(&["bench", "--env", "Acrobot-v1", flag, "10"]);
        assert_bad_input(&out, &[flag, "Acrobot-v1 has none"]);
    }
    let out = vec_train(&["bench", "--envs", "4", "--steps-per-dispatch", "5"]);
    assert_bad_input(
        &out,
        &["--steps-per-dispatch sets K", "steps one step at a time"],
    );
}

#[test]
fn bench_unknown_env_lists_known_ids() {
    let out = vec_train(&["bench", "--env", "Pendulum-v1", "--envs", "4"]);
    assert_bad_input(
        &out,
        &["Pendulum-v1", "Acrobot-v1", "LunarLanderContinuous-v3"],
    );
}

#[test]
fn replay_reference_trace_json_passes() {
    let acrobot_trace = common::reference("traces/acrobot-v1.json");
    let out = vec_train(&[
        "replay",
        acrobot_trace.to_str().unwrap(),
        "--precision",
        "f64",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["pass"], true);
    let eps = v["episodes"].as_array().unwrap();
    let recorded = vec_train::trace::Trace::load(&acrobot_trace).unwrap();
    assert_eq!(eps.len(), recorded.episodes.len());
    for e in eps {
        assert!(e["max_obs_error"].as_f64().unwrap() <= 1e-9);
        assert!(e["max_reward_error"].as_f64().unwrap() <= 1e-9);
        assert_eq!(e["flag_mismatches"], 0);
    }
}

#[test]
fn replay_out_of_tolerance_exits_1() {
    // f32 arithmetic cannot meet the f64 tolerance: a failing comparison, not bad input.
    let acrobot_trace = common::reference("traces/acrobot-v1.json");
    let out = vec_train(&[
        "replay",
        acrobot_trace.to_str().unwrap(),
        "--precision",
        "f32",
        "--tolerance",
        "1e-9",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["pass"], false);
}

#[test]
fn bench_json_has_the_named_fields() {
    let out = vec_train(&[
        "bench",
        "--env",
        "Acrobot-v1",
        "--backend",
        "cpu",
        "--envs",
        "64",
        "--steps",
        "20",
        "--repeats",
        "2",
        "--json",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["env"], "Acrobot-v1");
    assert_eq!(v["backend"], "cpu");
    assert_eq!(v["envs"], 64);
    assert!(v["steps_per_sec"].as_f64().unwrap() > 0.0);
}

#[test]
fn envs_lists_ids_spaces_and_backends() {
    let out = vec_train(&["envs"]);
    assert_eq!(out.status.code(), Some(0));
    let s = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "Acrobot-v1",
        "Discrete(3)",
        "LunarLander-v3",
        "Discrete(4)",
        "cpu",
    ] {
        assert!(s.contains(needle), "{needle} missing in {s}");
    }
}

#[test]
fn every_subcommand_has_help() {
    for sub in ["train", "eval", "replay", "bench", "envs", "heuristic"] {
        let out = vec_train(&[sub, "--help"]);
        assert_eq!(out.status.code(), Some(0), "{sub} --help");
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage"));
    }
}

#[test]
fn replay_lunar_lander_traces_pass() {
    for f in ["lunar-lander-v3", "lunar-lander-continuous-v3"] {
        let path = common::reference(&format!("traces/{f}.json"));
        let out = vec_train(&["replay", path.to_str().unwrap(), "--json"]);
        assert_eq!(out.status.code(), Some(0), "{f}");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["pass"], true);
        // The lander's arithmetic is f32 and the report says so.
        assert_eq!(v["precision"], "f32", "{f}");
        for e in v["episodes"].as_array().unwrap() {
            assert!(e["max_obs_error"].as_f64().unwrap() <= 1e-3, "{f}: {e}");
        }
        // Asking for f64 there is refused, not ignored.
        let out = vec_train(&["replay", path.to_str().unwrap(), "--precision", "f64"]);
        assert_bad_input(&out, &["--precision f64", "lander", "f32 only"]);
    }
}

#[test]
fn replay_lunar_lander_malformed_terrain_is_exit_2() {
    let text = std::fs::read_to_string(common::reference("traces/lunar-lander-v3.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["episodes"][2]["reset"]["terrain_heights"] = serde_json::json!(vec![1.0; 11]);
    let p = temp_file("badterrain.json", &v.to_string());
    let out = vec_train(&["replay", p.to_str().unwrap()]);
    assert_bad_input(&out, &["episode 2", "terrain_heights"]);
    v["episodes"][2]["reset"]["terrain_heights"] =
        serde_json::json!([1.0, 2.0, -5.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
    let p = temp_file("badterrain2.json", &v.to_string());
    let out = vec_train(&["replay", p.to_str().unwrap()]);
    assert_bad_input(&out, &["episode 2", "terrain"]);
}

/// Each cause is named once: the io error's text is not repeated after the message that quotes it.
#[test]
fn a_missing_file_names_its_cause_once() {
    for args in [
        vec!["replay", "/nonexistent/trace.json"],
        vec!["--config", "/nonexistent/config.toml"],
    ] {
        let out = vec_train(&args);
        assert_bad_input(&out, &["/nonexistent/", "os error 2"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.matches("os error 2").count(), 1, "{stderr}");
    }
}

/// A TOML syntax error is one line with the file, line and column.
#[test]
fn toml_syntax_error_is_one_line_with_line_and_column() {
    let p = temp_file("syntax.toml", "env = \"Acrobot-v1\"\nnum_envs = [\n");
    // toml 1 points at the unclosed array, just after its `[`.
    let out = vec_train(&["--config", p.to_str().unwrap()]);
    assert_bad_input(
        &out,
        &[p.to_str().unwrap(), "line 2, column 13", "unclosed array"],
    );
    // `env` is the one key without a default.
    let p = temp_file("missing.toml", "seed = 1\nnum_envs = 8\n");
    let out = vec_train(&["--config", p.to_str().unwrap()]);
    assert_bad_input(&out, &["line 1, column 1", "missing field `env`"]);
}

/// A reader that has gone (`vec-train envs | head -1`) ends the printing, not the process: no
/// panic, exit 0. The pipe's read end is closed before the child starts, so its first write fails.
#[test]
fn a_closed_stdout_pipe_is_not_a_panic() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_vec-train"))
        .args(["envs", "--json"])
        .env("VEC_TRAIN_THREADS", "1")
        .env("RUST_BACKTRACE", "1")
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .expect("run vec-train");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "stderr: {stderr}");
    assert!(stderr.trim().is_empty(), "{stderr}");
}

/// Output that cannot be written for another reason (a full disk behind `> F`) is said once and
/// the command exits 1: its result may be that output.
#[test]
fn an_unwritable_stdout_exits_1_in_one_line() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        println!("skipped: no /dev/full here");
        return;
    };
    let out = Command::new(env!("CARGO_BIN_EXE_vec-train"))
        .args(["envs"])
        .env("VEC_TRAIN_THREADS", "1")
        .stdout(full)
        .stderr(std::process::Stdio::piped())
        .output()
        .expect("run vec-train");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains("stdout"), "{stderr}");
}
