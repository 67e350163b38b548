//! `vec-train sweep`: every (strategy, seed) trained into its own folder, a report over them, and
//! an interrupted sweep resumes without retraining completed runs.

mod common;

use std::process::Command;

fn vec_train(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_vec-train"))
        .args(args)
        .output()
        .expect("run vec-train")
}

/// `vec_train(args)`, which must exit 0 (else the test fails showing its stderr).
fn vec_train_ok(args: &[&str]) -> std::process::Output {
    let r = vec_train(args);
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    r
}

#[test]
fn sweep_trains_reports_and_resumes() {
    let out = std::env::temp_dir().join(format!("vec-train-sweep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = out.to_str().unwrap();
    let args = [
        "sweep",
        "--strategies",
        "rbe-softmax,softmax",
        "--seeds",
        "2",
        "--envs",
        "256",
        "--total-steps",
        "270000",
        "--backend",
        "cpu",
        "--out",
        o,
    ];
    vec_train_ok(&args);
    for run in [
        "rbe-softmax-s0",
        "rbe-softmax-s1",
        "softmax-s0",
        "softmax-s1",
    ] {
        assert!(out.join(run).join("summary.json").is_file(), "{run}");
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("| Acrobot-v1 | rbe-softmax | 2 |"),
        "{report}"
    );
    assert!(report.contains("| Acrobot-v1 | softmax |"), "{report}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["runs"].as_array().unwrap().len(), 4);
    check_figures(&out, &report);
    // `vec-train report --out` draws the same figures beside the file it writes.
    let other = out.join("again");
    let md = other.join("report.md");
    vec_train_ok(&["report", o, "--out", md.to_str().unwrap()]);
    check_figures(&other, &std::fs::read_to_string(&md).unwrap());
    // An existing file is kept unless --force.
    std::fs::write(&md, "notes\n").unwrap();
    refused(
        &["report", o, "--out", md.to_str().unwrap()],
        "exists; pass --force",
    );
    assert_eq!(std::fs::read_to_string(&md).unwrap(), "notes\n");
    vec_train_ok(&["report", o, "--out", md.to_str().unwrap(), "--force"]);
    check_figures(&other, &std::fs::read_to_string(&md).unwrap());
    std::fs::remove_dir_all(&other).unwrap();
    // A folder is not a file to write, --force or not, and nothing is drawn beside it.
    let folder = other.join("od");
    std::fs::create_dir_all(&folder).unwrap();
    refused(
        &["report", o, "--out", folder.to_str().unwrap(), "--force"],
        "is a folder; name the Markdown file to write",
    );
    assert_eq!(std::fs::read_dir(&other).unwrap().count(), 1, "only od/");
    std::fs::remove_dir_all(&other).unwrap();
    // Without figures the file alone makes the folders it goes in, as the figures do.
    let tables = other.join("new").join("report.md");
    vec_train_ok(&[
        "report",
        o,
        "--out",
        tables.to_str().unwrap(),
        "--no-figures",
    ]);
    let written = std::fs::read_to_string(&tables).unwrap();
    assert!(
        written.contains("| Acrobot-v1 | rbe-softmax | 2 |"),
        "{written}"
    );
    assert!(!other.join("new").join("figures").exists());
    std::fs::remove_dir_all(&other).unwrap();
    // Second invocation: nothing is retrained.
    let r = vec_train(&args);
    assert_eq!(r.status.code(), Some(0));
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert_eq!(
        stdout.matches("completed earlier, kept").count(),
        4,
        "{stdout}"
    );
    // Another budget into the same folders: refused before anything is trained, nothing
    // touched (the completed runs would otherwise be pooled into the report as of this config).
    let before = std::fs::read(out.join("softmax-s1").join("summary.json")).unwrap();
    let mut other_budget = args;
    other_budget[8] = "300000";
    let r = vec_train(&other_budget);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("rbe-softmax-s0 holds a run of another config")
            && err.contains("`total_steps = 270000` there, `total_steps = 300000` in the plan")
            && err.contains("--force"),
        "{err}"
    );
    assert!(String::from_utf8_lossy(&r.stdout).is_empty());
    assert_eq!(
        std::fs::read(out.join("softmax-s1").join("summary.json")).unwrap(),
        before
    );
    // So is a Slurm job of that plan: refused when it is written, not by each of its tasks.
    let jobs = out.with_extension("jobs");
    let mut emit: Vec<&str> = other_budget.to_vec();
    emit.extend(["--emit", "slurm", jobs.to_str().unwrap()]);
    refused(&emit, "rbe-softmax-s0 holds a run of another config");
    assert!(!jobs.exists(), "a refused --emit wrote its folder");
    let _ = std::fs::remove_dir_all(&out);
}

/// The report's figures: every PNG and SVG written and linked, the PNGs at their size, the
/// learning curves with one legend entry per variant naming its runs.
fn check_figures(dir: &std::path::Path, report: &str) {
    for fig in [
        "eval-vs-steps",
        "eval-vs-wall",
        "epsilon",
        "delta-r",
        "converged",
    ] {
        for ext in ["png", "svg"] {
            let rel = format!("figures/acrobot-v1-{fig}.{ext}");
            assert!(
                report.contains(&format!("({rel})")),
                "{rel} not linked:\n{report}"
            );
            let bytes = std::fs::read(dir.join(&rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
            if ext == "png" {
                assert_eq!(&bytes[1..4], b"PNG", "{rel}");
                // IHDR: width and height, big-endian, at bytes 16..24.
                let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
                let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
                assert_eq!((w, h), (1000, 620), "{rel}");
                assert!(
                    bytes.len() > 20_000,
                    "{rel}: {} bytes, nearly blank",
                    bytes.len()
                );
            } else {
                let svg = String::from_utf8(bytes).unwrap();
                assert!(svg.starts_with("<svg"), "{rel}");
                if fig != "converged" {
                    for label in ["rbe-softmax (2 runs)", "softmax (2 runs)"] {
                        assert!(svg.contains(label), "{rel} has no legend entry {label}");
                    }
                }
            }
        }
    }
}

#[test]
fn sweep_bad_input_is_exit_2() {
    let r = vec_train(&[
        "sweep",
        "--strategies",
        "rbe-softmax",
        "--seeds",
        "0",
        "--out",
        "/tmp/x",
    ]);
    assert_eq!(r.status.code(), Some(2));
    let r = vec_train(&[
        "sweep",
        "--strategies",
        "no-such-strategy",
        "--seeds",
        "1",
        "--out",
        "/tmp/x",
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("no-such-strategy"));
    let r = vec_train(&["report", "/nonexistent-runs"]);
    assert_eq!(r.status.code(), Some(2));
}

/// A run folder as a finished run leaves it, as far as the report reads one: `summary.json`.
fn fake_run(dir: &std::path::Path, env: &str, strategy: &str, score: f64) {
    std::fs::create_dir_all(dir).unwrap();
    let summary = serde_json::json!({
        "status": "completed",
        "env": env,
        "strategy": strategy,
        "seed": 0,
        "converged_eval_mean": score,
        "final_eval_mean": score,
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    let config = format!("env = \"{env}\"\n[strategy]\nstrategy = \"{strategy}\"\n");
    std::fs::write(dir.join("config.toml"), config).unwrap();
}

/// `vec_train(args)`, which must refuse with one line naming `what`, exit 2.
fn refused(args: &[&str], what: &str) {
    common::assert_refused(&vec_train(args), what);
}

/// A report over runs of two envs, or over a folder holding a run without its summary, is one
/// line and exit 2, and `--out` is not written; a sweep whose report would be refused so is
/// refused before it trains anything.
#[test]
fn report_and_sweep_refuse_mixed_envs_and_unfinished_runs() {
    let root = std::env::temp_dir().join(format!("vec-train-mixed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (acro, lander) = (root.join("acrobot"), root.join("lander"));
    fake_run(&acro.join("a-s0"), "Acrobot-v1", "rbe-softmax", -80.0);
    fake_run(&acro.join("b-s0"), "Acrobot-v1", "softmax", -90.0);
    fake_run(
        &lander.join("c-s0"),
        "LunarLanderContinuous-v3",
        "rbe-softmax",
        250.0,
    );
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let md = root.join("report.md");
    vec_train_ok(&["report", &s(&acro)]);
    refused(
        &["report", &s(&acro), &s(&lander), "--out", &s(&md)],
        "more than one env (Acrobot-v1: 2 run(s)",
    );
    assert!(!md.exists(), "a refused report wrote its --out");
    // The figures read each run's eval.csv, which these runs lack: refused before anything is
    // written, neither the tables nor an empty figures folder.
    refused(&["report", &s(&acro), "--out", &s(&md)], "eval.csv");
    assert!(!md.exists(), "a refused report wrote its --out");
    assert!(
        !root.join("figures").exists(),
        "a refused report left a figures folder"
    );

    // A run that has written its config but not yet its summary (training, or killed).
    let unfinished = acro.join("a-s1");
    std::fs::create_dir_all(&unfinished).unwrap();
    std::fs::write(unfinished.join("config.toml"), "env = \"Acrobot-v1\"\n").unwrap();
    refused(
        &["report", &s(&acro)],
        "a-s1` is a run without a summary.json",
    );
    // With no resume state it cannot be resumed, and the message does not say to.
    refused(
        &["report", &s(&unfinished)],
        "or train it again with --force; it has no resume state",
    );
    std::fs::write(unfinished.join("resume.bin"), "").unwrap();
    refused(
        &["report", &s(&unfinished)],
        &format!("or `vec-train --resume {}`", unfinished.display()),
    );
    std::fs::remove_dir_all(&unfinished).unwrap();
    // --config goes with --strategies, not --configs (it was ignored).
    refused(
        &[
            "sweep",
            "--configs",
            "a.toml",
            "--config",
            "b.toml",
            "--out",
            &s(&root),
        ],
        "--config is the one config --strategies runs",
    );
    // A sweep's --out is a folder.
    let file = root.join("a-file");
    std::fs::write(&file, "").unwrap();
    refused(
        &["sweep", "--strategies", "softmax", "--out", &s(&file)],
        "is a file; the sweep writes its runs and report into a folder",
    );

    // A run named twice, directly or inside a folder also named, would count twice.
    refused(
        &["report", &s(&acro), &s(&acro.join("a-s0"))],
        "a-s0` is given twice",
    );
    refused(
        &["report", &s(&root.join("nowhere"))],
        "nowhere` does not exist",
    );

    let config = |name: &str| common::config(name).display().to_string();
    let fresh = root.join("fresh");
    let two_envs = format!(
        "{},{}",
        config("acrobot-rb-dqn.toml"),
        config("lunar-rb-ddpg.toml")
    );
    refused(
        &[
            "sweep",
            "--configs",
            &two_envs,
            "--seeds",
            "1",
            "--out",
            &s(&fresh),
        ],
        "the sweep's variants are of more than one env",
    );
    assert!(!fresh.exists(), "a refused sweep created its --out");
    // Into a folder that holds another env's run: the sweep's report would mix them.
    let acrobot = config("acrobot-rb-dqn.toml");
    refused(
        &[
            "sweep",
            "--configs",
            &acrobot,
            "--seeds",
            "1",
            "--out",
            &s(&lander),
        ],
        "c-s0` holds a run of LunarLanderContinuous-v3",
    );
    assert_eq!(
        std::fs::read_dir(&lander).unwrap().count(),
        1,
        "the sweep wrote into --out"
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// `--ours` must name the strategy of one of the report's runs (a typo would otherwise leave the
/// comparisons out without a word); left out, a report of baselines alone says why it compares
/// none. A sweep checks the same before it trains, and a seed range past 2^63 − 1 is refused.
#[test]
fn report_and_sweep_refuse_an_ours_of_no_run() {
    let root = std::env::temp_dir().join(format!("vec-train-ours-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let runs = root.join("runs");
    fake_run(&runs.join("a-s0"), "Acrobot-v1", "softmax", -80.0);
    fake_run(&runs.join("b-s0"), "Acrobot-v1", "epsilon-greedy", -90.0);
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    for ours in ["rbe_softmax", "rbe-softmax"] {
        refused(
            &["report", &s(&runs), "--ours", ours],
            &format!("--ours {ours}: no run of the report has that strategy (its runs': epsilon-greedy, softmax)"),
        );
    }
    let r = vec_train_ok(&["report", &s(&runs)]);
    assert!(String::from_utf8_lossy(&r.stdout).contains("No variant is rbe-softmax"));
    let r = vec_train_ok(&["report", &s(&runs), "--ours", "softmax"]);
    assert!(String::from_utf8_lossy(&r.stdout).contains("| softmax vs |"));

    let fresh = root.join("fresh");
    let sweep = |extra: &[&str]| {
        let mut a = vec![
            "sweep",
            "--strategies",
            "softmax",
            "--seeds",
            "2",
            "--out",
            fresh.to_str().unwrap(),
        ];
        a.extend(extra);
        a.iter().map(|x| x.to_string()).collect::<Vec<_>>()
    };
    let args = sweep(&["--ours", "rbe-softmax"]);
    refused(
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        "--ours rbe-softmax: no run of the report has that strategy (its runs': softmax)",
    );
    // Seeds 2^63 − 2 and 2^63 − 1 are the two largest (TOML's integers end there); one more
    // is past them.
    let args = sweep(&["--seed-start", "9223372036854775807"]);
    refused(
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        "runs past the largest seed",
    );
    let jobs = root.join("jobs");
    let args = sweep(&[
        "--seed-start",
        "9223372036854775806",
        "--emit",
        "slurm",
        jobs.to_str().unwrap(),
    ]);
    vec_train_ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let array = std::fs::read_dir(&jobs)
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap_or_default())
        .find(|t| t.contains("#SBATCH --array"))
        .expect("a job-array script");
    assert!(array.contains("#SBATCH --array=0-1"), "{array}");
    assert!(!fresh.exists(), "a refused sweep created its --out");
    let _ = std::fs::remove_dir_all(&root);
}

/// Two configs with the same strategy get folders named after their files, and the report keeps
/// them apart because their configs differ (here in the reward), naming the key.
#[test]
fn sweep_configs_of_one_strategy_do_not_collide_or_pool() {
    let out = std::env::temp_dir().join(format!("vec-train-sweep-cfg-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let base = std::fs::read_to_string(common::config("acrobot-rb-dqn.toml")).unwrap();
    let height = out.join("acrobot-rb-dqn-height.toml");
    std::fs::write(
        &height,
        base.replace("reward = \"gymnasium\"", "reward = \"paper-height\""),
    )
    .unwrap();
    let configs = format!(
        "{},{}",
        common::config("acrobot-rb-dqn.toml").display(),
        height.display()
    );
    let runs = out.join("runs");
    vec_train_ok(&[
        "sweep",
        "--configs",
        &configs,
        "--seeds",
        "1",
        "--envs",
        "128",
        "--total-steps",
        "140000",
        "--backend",
        "cpu",
        "--out",
        runs.to_str().unwrap(),
    ]);
    for run in ["acrobot-rb-dqn-s0", "acrobot-rb-dqn-height-s0"] {
        assert!(runs.join(run).join("summary.json").is_file(), "{run}");
    }
    let report = std::fs::read_to_string(runs.join("report.md")).unwrap();
    assert!(
        report.contains("rbe-softmax [reward = \"paper-height\"] | 1 |"),
        "{report}"
    );
    assert!(
        report.contains("rbe-softmax [reward = \"gymnasium\"] | 1 |"),
        "{report}"
    );
    // Beside the paper: one part per reward, each with its own random baseline and only its own
    // variant's row.
    let gym = report
        .split("### Acrobot-v1, Gymnasium's reward")
        .nth(1)
        .expect("a Gymnasium-reward part");
    let (gym, height) = gym
        .split_once("### Acrobot-v1, the paper's reward")
        .expect("a paper-reward part after it");
    assert!(
        gym.contains("reward = \"gymnasium\"]") && !gym.contains("paper-height\"]"),
        "{gym}"
    );
    assert!(height.contains("reward = \"paper-height\"]"), "{height}");
    assert!(!height.contains("reward = \"gymnasium\"]"), "{height}");
    // The same file twice would share folders: bad input before anything runs.
    let twice = format!(
        "{},{}",
        common::config("acrobot-rb-dqn.toml").display(),
        common::config("acrobot-rb-dqn.toml").display()
    );
    let r = vec_train(&[
        "sweep",
        "--configs",
        &twice,
        "--seeds",
        "1",
        "--out",
        "/tmp/x-none",
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("share the run folders"));
    let _ = std::fs::remove_dir_all(&out);
}

/// `--emit slurm DIR` writes the job array (one task per variant and seed) and trains nothing;
/// each task's `--task I` trains its one run and no report; the folder is never overwritten.
/// (The same files against a running Slurm: scripts/slurm-e2e.sh.)
#[test]
fn sweep_emits_a_slurm_job_array_whose_tasks_train_one_run_each() {
    let root = std::env::temp_dir().join(format!("vec-train-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (out, jobs) = (root.join("out"), root.join("jobs"));
    let (o, j) = (out.to_str().unwrap(), jobs.to_str().unwrap());
    let plan = [
        "sweep",
        "--strategies",
        "rbe-softmax,epsilon-greedy",
        "--seeds",
        "2",
        "--envs",
        "256",
        "--total-steps",
        "40000",
        "--backend",
        "cpu",
        "--out",
        o,
    ];
    let emit: Vec<&str> = plan
        .iter()
        .copied()
        .chain([
            "--emit",
            "slurm",
            j,
            "--slurm-cpus",
            "3",
            "--slurm-mem",
            "2G",
        ])
        .collect();
    vec_train_ok(&emit);
    assert!(!out.exists(), "emitting trains nothing");
    let array = std::fs::read_to_string(jobs.join("sweep.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=0-3",
        "#SBATCH --cpus-per-task=3",
        "#SBATCH --mem=2G",
    ] {
        assert!(array.lines().any(|l| l == line), "{line} not in\n{array}");
    }
    assert!(array.contains(&format!("--out {o} ")), "{array}");
    assert!(array.contains("--task \"$SLURM_ARRAY_TASK_ID\""), "{array}");
    let tsv = std::fs::read_to_string(jobs.join("plan.tsv")).unwrap();
    let task2 = tsv.lines().find(|l| l.starts_with("2\t")).unwrap();
    assert!(task2.ends_with("epsilon-greedy-s0"), "{tsv}");
    assert!(jobs.join("submit.sh").is_file() && jobs.join("report.sbatch").is_file());

    // Again into the same folder: refused, nothing changed.
    let r = vec_train(&emit);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("is not empty"), "{err}");
    assert_eq!(
        std::fs::read_to_string(jobs.join("sweep.sbatch")).unwrap(),
        array
    );

    // Task 2 of the plan, as its array task runs it: one run, no report.
    let task: Vec<&str> = plan.iter().copied().chain(["--task", "2"]).collect();
    vec_train_ok(&task);
    let made: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(made, ["epsilon-greedy-s0"]);
    assert!(out.join("epsilon-greedy-s0/summary.json").is_file());
    let r = vec_train(&task);
    assert!(String::from_utf8_lossy(&r.stdout).contains("completed earlier, kept"));

    for (bad, why) in [
        (
            vec!["--task", "4"],
            "--task 4 is past the plan's last entry 3",
        ),
        (vec!["--slurm-cpus", "2"], "--emit"),
        (
            vec!["--emit", "pbs", "/tmp/x"],
            "the engine must be `slurm`",
        ),
    ] {
        let args: Vec<&str> = plan.iter().copied().chain(bad.iter().copied()).collect();
        let r = vec_train(&args);
        assert_eq!(r.status.code(), Some(2), "{bad:?}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains(why), "{bad:?}: {err}");
    }
    std::fs::remove_dir_all(&root).unwrap();
}

/// `--batch-seeds`: three seeds trained side by side (one stacked learner) write what each run
/// writes alone — the same metrics, evaluations, checkpoint bytes and summary, wall times aside.
#[test]
fn batched_seeds_write_what_each_run_writes_alone() {
    let base = std::env::temp_dir().join(format!("vec-train-batch-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).unwrap();
    // The default config, evaluated every 32768 steps (about ten evaluations a run).
    let config = common::edited_config("default.toml", &base, &[("eval_every_steps", "32768")]);
    batched_equals_alone(&base, &config, "cpu", "256", "330000");
}

/// The same on the WGSL backend (on a hardware adapter one dispatch steps the three runs'
/// instances side by side, on a software one each run has its own backend; docs/design.md §M;
/// tests/wgpu_backend.rs holds the shared backend's runs to theirs alone). A small network, so
/// the unrolled forward compiles quickly on llvmpipe; skips without an adapter unless
/// VEC_TRAIN_REQUIRE_GPU=1.
#[test]
fn batched_wgpu_seeds_write_what_each_run_writes_alone() {
    if common::gpu().is_none() {
        return;
    }
    let base = std::env::temp_dir().join(format!("vec-train-batch-wgpu-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).unwrap();
    let config = common::edited_config(
        "default.toml",
        &base,
        &[("eval_every_steps", "32768"), ("hidden", "[16]")],
    );
    batched_equals_alone(&base, &config, "wgpu", "300", "330000");
}

/// The same for DDPG's stacked actors and critics: RB-DDPG on LunarLanderContinuous-v3, updating
/// from the first collects so that every evaluation follows learning.
#[test]
fn batched_ddpg_seeds_write_what_each_run_writes_alone() {
    let base = std::env::temp_dir().join(format!("vec-train-batch-ddpg-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).unwrap();
    let config = common::edited_config(
        "lunar-rb-ddpg.toml",
        &base,
        &[
            ("eval_every_steps", "16384"),
            ("eval_episodes", "8"),
            ("learning_starts", "2048"),
        ],
    );
    batched_equals_alone(&base, &config, "cpu", "128", "100000");
}

/// Sweep `config` (a `small.toml`) over seeds 0–2 on `backend` with `envs` instances for `total`
/// steps, alone and with `--batch-seeds 3`, in folders under `base` (removed afterwards). Every
/// run's files must be the same both ways, wall times aside.
fn batched_equals_alone(
    base: &std::path::Path,
    config: &std::path::Path,
    backend: &str,
    envs: &str,
    total: &str,
) {
    let sweep = |dir: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "sweep",
            "--configs",
            config.to_str().unwrap(),
            "--seeds",
            "3",
            "--envs",
            envs,
            "--total-steps",
            total,
            "--backend",
            backend,
            "--out",
            dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let r = vec_train_ok(&args);
        String::from_utf8_lossy(&r.stdout).into_owned()
    };
    let (alone, batched) = (base.join("alone"), base.join("batched"));
    sweep(&alone, &[]);
    let out = sweep(&batched, &["--batch-seeds", "3"]);
    assert!(out.contains("3 seeds batched"), "{out}");
    // CSV text without the columns that hold wall-clock readings.
    let csv = |p: std::path::PathBuf| -> Vec<Vec<String>> {
        let text = std::fs::read_to_string(&p).unwrap();
        let mut lines = text.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let keep: Vec<usize> = (0..head.len())
            .filter(|&i| !head[i].contains("wall") && !head[i].contains("per_second"))
            .collect();
        std::iter::once(text.lines().next().unwrap())
            .chain(lines)
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                keep.iter().map(|&i| f[i].to_string()).collect()
            })
            .collect()
    };
    let summary = |p: std::path::PathBuf| -> serde_json::Value {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        for k in ["wall_seconds", "first_solved_wall_seconds", "run_dir"] {
            v.as_object_mut().unwrap().remove(k);
        }
        v
    };
    let runs: Vec<String> = (0..3).map(|s| format!("small-s{s}")).collect();
    for run in &runs {
        let (a, b) = (alone.join(run), batched.join(run));
        for f in ["metrics.csv", "eval.csv"] {
            let (x, y) = (csv(a.join(f)), csv(b.join(f)));
            assert!(x.len() > 5, "{run}/{f} has rows: {x:?}");
            assert_eq!(x, y, "{run}/{f}");
        }
        let sb = summary(b.join("summary.json"));
        assert_eq!(sb["backend"], backend, "{run} ran on the backend asked for");
        assert_eq!(summary(a.join("summary.json")), sb);
        assert_eq!(
            std::fs::read(a.join("checkpoint.safetensors")).unwrap(),
            std::fs::read(b.join("checkpoint.safetensors")).unwrap(),
            "{run} checkpoint"
        );
        assert_eq!(
            std::fs::read(a.join("config.toml")).unwrap(),
            std::fs::read(b.join("config.toml")).unwrap()
        );
    }
    // The seeds differ from one another (the comparison above is not of three copies).
    assert_ne!(
        csv(batched.join(&runs[0]).join("metrics.csv")),
        csv(batched.join(&runs[1]).join("metrics.csv"))
    );
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn batch_seeds_bad_input_is_one_line_and_exit_2() {
    let dir = std::env::temp_dir().join(format!("vec-train-batch-bad-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    for (args, want) in [
        (
            vec!["--strategies", "rbe-softmax", "--batch-seeds", "0"],
            "--batch-seeds must be at least 1",
        ),
        (
            vec![
                "--strategies",
                "rbe-softmax",
                "--batch-seeds",
                "2",
                "--task",
                "0",
            ],
            "cannot be used with",
        ),
    ] {
        let mut a = vec!["sweep", "--seeds", "2", "--out", d];
        a.extend(args);
        let r = vec_train(&a);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{a:?}: {err}");
        assert!(err.contains(want), "{a:?}: {err}");
    }
    assert!(!dir.exists(), "nothing trained, no folder made");
    // Replay buffers that cannot all fit in memory: refused before anything is written.
    std::fs::create_dir_all(&dir).unwrap();
    // (A budget that fills them: a buffer larger than a run collects holds only what it does.)
    let config = common::edited_config(
        "default.toml",
        &dir,
        &[
            ("buffer_size", "400_000_000_000"),
            ("total_steps", "800_000_000_000"),
        ],
    );
    let out = dir.join("out");
    let r = vec_train(&[
        "sweep",
        "--configs",
        config.to_str().unwrap(),
        "--seeds",
        "2",
        "--batch-seeds",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--batch-seeds 2 needs at least")
            && err.contains("the largest part is the replay buffer of 400000000000 transitions"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run with fewer evaluations than `converged_evals` scores the mean of all it made, and the
/// report says so rather than "the mean of the last 5".
#[test]
fn report_says_when_a_run_had_fewer_evaluations_than_it_averages() {
    let root = std::env::temp_dir().join(format!("vec-train-fewer-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    for (name, strategy, evaluations) in [("a-s0", "rbe-softmax", 3), ("b-s0", "softmax", 7)] {
        let dir = root.join(name);
        fake_run(&dir, "Acrobot-v1", strategy, -90.0);
        let p = dir.join("summary.json");
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        v["evaluations"] = evaluations.into();
        std::fs::write(&p, v.to_string()).unwrap();
    }
    let r = vec_train_ok(&["report", root.to_str().unwrap()]);
    let md = String::from_utf8_lossy(&r.stdout);
    assert!(
        md.contains(
            "mean of the last 5 evaluations, or of all of a run's evaluations where it made \
             fewer (the fewest: 3)"
        ),
        "{md}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}
