//! Property-based fuzzing of every reader of user-supplied input (proptest): configs, traces,
//! checkpoints, resume state and the command line. Thousands of generated and mutated inputs
//! each; none may panic, and every rejection is one line. The process-level cases check exit 2.

mod common;

use proptest::prelude::*;
use serde_json::Value;
use vec_train::backend::{cpu::CpuBackend, Backend, BackendConfig, Policy};
use vec_train::config::TrainConfig;
use vec_train::envs::{EnvId, EnvOptions, Precision};
use vec_train::snapshot::{Reader, Writer};

const CASES: u32 = 10_000;

fn one_line(e: &dyn std::fmt::Display) -> bool {
    let s = format!("{e:#}");
    !s.is_empty() && !s.contains('\n')
}

/// A small deterministic generator driven by a proptest-chosen seed (splitmix64).
struct Gen(u64);

impl Gen {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

/// Values a user might type (or a corrupted file might hold) in place of a config value.
const TOML_VALUES: &[&str] = &[
    "0",
    "-1",
    "1",
    "2",
    "64",
    "1e309",
    "-1e309",
    "nan",
    "inf",
    "-inf",
    "1.5",
    "0.0",
    "-0.0",
    "18446744073709551616",
    "9223372036854775807",
    "4294967296",
    "65536",
    "1_000_000_000_000",
    "\"\"",
    "\"cpu\"",
    "\"wgpu\"",
    "\"ddpg\"",
    "\"dqn\"",
    "\"softmax\"",
    "\"rbe-softmax\"",
    "\"Acrobot-v1\"",
    "\"LunarLander-v3\"",
    "\"LunarLanderContinuous-v3\"",
    "\"Pendulum-v1\"",
    "\"f64\"",
    "\"paper-height\"",
    "true",
    "false",
    "[]",
    "[0]",
    "[64, 64]",
    "[1e9]",
    "[-3]",
    "{}",
    "{ a = 1 }",
    "1979-05-27",
    "'x'",
    "\"\\u0000\"",
];

fn shipped_configs() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(common::crate_file("configs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    v.sort();
    v
}

fn mutate_toml(base: &str, g: &mut Gen) -> String {
    let mut lines: Vec<String> = base.lines().map(str::to_string).collect();
    for _ in 0..1 + g.below(4) {
        let i = g.below(lines.len());
        match g.below(7) {
            // A key's value replaced by another type, range or size.
            0..=2 => {
                if let Some((k, _)) = lines[i].split_once('=') {
                    lines[i] = format!("{k}= {}", g.pick(TOML_VALUES));
                }
            }
            3 => {
                lines.remove(i);
                if lines.is_empty() {
                    lines.push(String::new());
                }
            }
            4 => {
                let dup = lines[i].clone();
                lines.insert(g.below(lines.len()), dup);
            }
            5 => {
                // Raw bytes cut or spliced anywhere in the line.
                let l = &lines[i];
                let cut = g.below(l.len() + 1);
                let cut = (0..=cut)
                    .rev()
                    .find(|&c| l.is_char_boundary(c))
                    .unwrap_or(0);
                lines[i] = format!(
                    "{}{}",
                    &l[..cut],
                    g.pick(&["=", "[", "]", "\"", "#", "\\", "é", ""])
                );
            }
            _ => lines.insert(
                g.below(lines.len()),
                format!(
                    "{} = {}",
                    g.pick(&[
                        "seed",
                        "env",
                        "strategy",
                        "tau",
                        "hidden",
                        "bogus",
                        "[ddpg]",
                        "[dqn]",
                        "[strategy]"
                    ]),
                    g.pick(TOML_VALUES)
                ),
            ),
        }
    }
    lines.join("\n")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn configs_parse_or_fail_in_one_line(seed in any::<u64>(), which in any::<usize>()) {
        thread_local!(static BASES: Vec<String> = shipped_configs());
        let text = BASES.with(|b| {
            let mut g = Gen(seed);
            mutate_toml(&b[which % b.len()], &mut g)
        });
        match TrainConfig::parse("fuzz.toml", &text) {
            Err(e) => prop_assert!(one_line(&e), "{e:#}"),
            Ok(cfg) => match cfg.validate("fuzz.toml") {
                Err(e) => prop_assert!(one_line(&e), "{e:#}"),
                Ok(()) => {
                    // A valid config survives its own round trip.
                    let again = TrainConfig::parse("again.toml", &cfg.to_toml().unwrap()).unwrap();
                    prop_assert_eq!(again.to_toml().unwrap(), cfg.to_toml().unwrap());
                    let _ = vec_train::train::policy_of(&cfg).map_err(|e| assert!(one_line(&e)));
                }
            },
        }
    }

    #[test]
    fn arbitrary_text_is_never_a_panic(text in ".{0,200}") {
        if let Err(e) = TrainConfig::parse("fuzz.toml", &text) {
            prop_assert!(one_line(&e), "{e:#}");
        }
        if let Err(e) = vec_train::trace::Trace::parse("fuzz.json", &text) {
            prop_assert!(one_line(&e), "{e:#}");
        }
    }
}

/// A short real episode of each env's trace (the first `steps` steps kept), as a whole trace.
fn short_traces() -> Vec<Value> {
    [
        "acrobot-v1.json",
        "lunar-lander-v3.json",
        "lunar-lander-continuous-v3.json",
    ]
    .iter()
    .map(|f| {
        let text = std::fs::read_to_string(common::reference(&format!("traces/{f}"))).unwrap();
        let mut v: Value = serde_json::from_str(&text).unwrap();
        let eps = v["episodes"].as_array_mut().unwrap();
        // The shortest episode keeps a case cheap.
        eps.sort_by_key(|e| e["length"].as_u64().unwrap_or(u64::MAX));
        eps.truncate(1);
        v
    })
    .collect()
}

fn json_leaf(g: &mut Gen) -> Value {
    match g.below(12) {
        0 => Value::Null,
        1 => Value::Bool(g.below(2) == 0),
        2 => serde_json::json!(-1),
        3 => serde_json::json!(1e300),
        4 => serde_json::json!(u64::MAX),
        5 => serde_json::json!(i64::MIN),
        6 => serde_json::json!("x"),
        7 => serde_json::json!([]),
        8 => serde_json::json!({}),
        9 => serde_json::json!(0.5),
        10 => serde_json::json!(3),
        _ => serde_json::json!([1, 2, 3]),
    }
}

/// Change one node somewhere in the tree: replace it, delete it, shorten or lengthen an array.
fn mutate_json(v: &mut Value, g: &mut Gen, depth: usize) {
    let descend = depth < 6 && g.below(4) != 0;
    match v {
        Value::Object(m) if !m.is_empty() => {
            let keys: Vec<String> = m.keys().cloned().collect();
            let k = g.pick(&keys).clone();
            if descend {
                mutate_json(m.get_mut(&k).unwrap(), g, depth + 1);
            } else if g.below(2) == 0 {
                m.remove(&k);
            } else {
                m.insert(k, json_leaf(g));
            }
        }
        Value::Array(a) if !a.is_empty() => {
            let i = g.below(a.len());
            if descend {
                mutate_json(&mut a[i], g, depth + 1);
            } else {
                match g.below(3) {
                    0 => a.truncate(i),
                    1 => {
                        let x = a[i].clone();
                        a.push(x);
                    }
                    _ => a[i] = json_leaf(g),
                }
            }
        }
        _ => *v = json_leaf(g),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn traces_replay_or_fail_in_one_line(seed in any::<u64>(), which in 0usize..3) {
        thread_local!(static BASES: Vec<Value> = short_traces());
        let mut g = Gen(seed);
        let mut v = BASES.with(|b| b[which].clone());
        for _ in 0..1 + g.below(3) {
            mutate_json(&mut v, &mut g, 0);
        }
        let text = if g.below(8) == 0 {
            // Sometimes the bytes themselves are cut.
            let t = v.to_string();
            t[..t.len() * g.below(100) / 100].to_string()
        } else {
            v.to_string()
        };
        match vec_train::trace::Trace::parse("fuzz.json", &text) {
            Err(e) => prop_assert!(one_line(&e), "{e:#}"),
            Ok(trace) => {
                let tol = vec_train::replay::Tolerance::default_for(trace.env, Precision::F32);
                if let Err(e) = vec_train::replay::replay_cpu(&trace, Precision::F32, tol) {
                    prop_assert!(one_line(&e), "{e:#}");
                }
            }
        }
    }
}

fn mutate_bytes(base: &[u8], g: &mut Gen) -> Vec<u8> {
    let mut b = base.to_vec();
    for _ in 0..1 + g.below(4) {
        let i = g.below(b.len() + 1);
        match g.below(5) {
            0 => b.truncate(i),
            1 if i < b.len() => b[i] ^= 1 << g.below(8),
            2 if i < b.len() => b[i] = g.next() as u8,
            3 => b.insert(i, g.next() as u8),
            _ if i + 8 <= b.len() => b[i..i + 8].copy_from_slice(&g.next().to_le_bytes()),
            _ => {}
        }
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn checkpoints_load_or_fail_in_one_line(seed in any::<u64>()) {
        // The folder goes with the test thread (`TmpDir`'s drop), not left in /tmp.
        thread_local!(static CASE: (common::TmpDir, Vec<u8>) = {
            let d = common::TmpDir(common::tmp_dir("vt-fuzz", "ckpt"));
            let shape = vec_train::backend::MlpShape::new(vec![6, 8, 3]);
            let w: Vec<f32> = (0..shape.num_params()).map(|i| i as f32 * 0.01).collect();
            let p = d.0.join("base.safetensors");
            vec_train::eval::save_checkpoint(&p, &[("q", &shape, &w), ("target", &shape, &w)]).unwrap();
            let bytes = std::fs::read(&p).unwrap();
            (d, bytes)
        });
        let mut g = Gen(seed);
        let (path, bytes) = CASE.with(|(d, b)| (d.0.join("case.safetensors"), mutate_bytes(b, &mut g)));
        std::fs::write(&path, &bytes).unwrap();
        let shape = vec_train::backend::MlpShape::new(vec![6, 8, 3]);
        for prefix in ["q", "target"] {
            if let Err(e) = vec_train::eval::load_checkpoint(&path, &shape, prefix) {
                prop_assert!(one_line(&e), "{e:#}");
            }
        }
    }

    #[test]
    fn resume_state_loads_or_fails_in_one_line(seed in any::<u64>(), lander in any::<bool>()) {
        thread_local!(static STATES: Vec<(BackendConfig, Vec<u8>)> = [false, true].iter().map(|&lander| {
            let cfg = backend_config(lander);
            let mut b = CpuBackend::new(&cfg).unwrap();
            b.collect(7).unwrap();
            let mut w = Writer::default();
            b.save_state(&mut w).unwrap();
            (cfg, w.buf)
        }).collect());
        let mut g = Gen(seed);
        let (cfg, bytes) = STATES.with(|s| {
            let (c, b) = &s[lander as usize];
            (c.clone(), mutate_bytes(b, &mut g))
        });
        let mut b = CpuBackend::new(&cfg).unwrap();
        let mut r = Reader::new(&bytes);
        match b.load_state(&mut r).and_then(|_| Ok(r.finish()?)) {
            Err(e) => prop_assert!(one_line(&e), "{e:#}"),
            // A mutation that left a loadable state (a changed float) must still step.
            Ok(()) => { b.collect(2).unwrap(); }
        }
    }
}

fn backend_config(lander: bool) -> BackendConfig {
    BackendConfig {
        env: if lander {
            EnvId::LunarLander
        } else {
            EnvId::Acrobot
        },
        env_options: EnvOptions::default(),
        num_envs: 3,
        seed: 9,
        policy: Policy::Random,
        gamma: 0.99,
    }
}

/// Flags and values of the command line, valid and not.
const ARGS: &[&str] = &[
    "train",
    "eval",
    "replay",
    "bench",
    "envs",
    "heuristic",
    "report",
    "sweep",
    "--config",
    "--envs",
    "--seed",
    "--total-steps",
    "--strategy",
    "--backend",
    "--out",
    "--name",
    "--force",
    "--log",
    "--quiet",
    "--resume",
    "--checkpoint",
    "--episodes",
    "--json",
    "--env",
    "--policy",
    "--precision",
    "--configs",
    "--seeds",
    "--strategies",
    "--steps-per-dispatch",
    "0",
    "-1",
    "1",
    "4096",
    "1e9",
    "nan",
    "18446744073709551616",
    "cpu",
    "wgpu",
    "auto",
    "softmax",
    "bogus",
    "Acrobot-v1",
    "LunarLander-v3",
    "",
    "--",
    "-",
    "configs/default.toml",
    "/nonexistent",
    "é",
    "--envs=0",
    "--seed=x",
    "-h",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: CASES, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn command_lines_parse_or_fail_without_a_panic(seed in any::<u64>()) {
        use clap::Parser;
        let mut g = Gen(seed);
        let n = g.below(7);
        let args: Vec<String> = std::iter::once("vec-train".to_string())
            .chain((0..n).map(|_| g.pick(ARGS).to_string()))
            .collect();
        match vec_train::cli::Cli::try_parse_from(&args) {
            Err(_) => {} // clap's own usage message (exit 2, tested below on real processes)
            Ok(cli) => {
                // Resolving a train command reads and checks its config without training.
                if cli.command.is_none() && cli.train.resume.is_none() {
                    if let Err(e) = vec_train::cli::train::resolve(&cli.train) {
                        prop_assert!(one_line(&e), "{e:#}");
                    }
                }
            }
        }
    }
}

#[test]
fn bad_command_lines_exit_2_with_one_line() {
    // Real processes, each with one bad value among otherwise valid flags.
    let bad: &[&[&str]] = &[
        &["--envs", "0"],
        &["--envs", "-3"],
        &["--envs", "x"],
        &["--seed", "18446744073709551616"],
        &["--total-steps", "0"],
        &["--strategy", "bogus"],
        &["--backend", "tpu"],
        &["--config", "/nonexistent/x.toml"],
        &["--resume", "/nonexistent/run"],
        &["--bogus-flag"],
        &["eval", "--checkpoint", "/nonexistent.safetensors"],
        &["eval", "--episodes", "0", "--checkpoint", "x"],
        &["eval", "--episodes", "1000000000", "--checkpoint", "x"],
        &["--name", "../escaped", "--total-steps", "1000"],
        &["replay", "/nonexistent.json"],
        &["bench", "--env", "Pendulum-v1"],
        &["bench", "--envs", "0"],
        &["bench", "--envs", "4000000000", "--runs", "1000"],
        &[
            "heuristic",
            "--env",
            "LunarLander-v3",
            "--episodes",
            "4000000000",
        ],
        &["heuristic", "--env", "Acrobot-v1"],
        &["report", "/nonexistent"],
        &["sweep", "--seeds", "0"],
    ];
    for args in bad {
        let out = common::bin().args(*args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        // clap adds a usage hint under its one-line message; ours are exactly one line.
        assert!(
            lines.first().is_some_and(|l| l.starts_with("error:")),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
