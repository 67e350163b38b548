//! Runs that survive (docs/design.md §S): the same config and seed give the same CSVs; SIGINT /
//! SIGTERM sent to a real child stop it with every output written and exit 130 / 143; a run
//! resumed after a signal, or after SIGKILL from its last checkpoint, writes `metrics.csv` and
//! `eval.csv` identical to an uninterrupted run (wall-clock columns aside), for DQN and DDPG;
//! a diverging run keeps its last good checkpoint; resume refuses what it cannot continue.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::bin;

fn tmp(tag: &str) -> PathBuf {
    common::tmp_dir("vt-resume", tag)
}

/// RB-DQN on Acrobot-v1, the fused CPU engine: long enough (≈ 2 s) for a signal to land.
const ACROBOT: &str = r#"
env = "Acrobot-v1"
num_envs = 256
seed = 3
total_steps = 786_432
backend = "cpu"
pipeline = true
eval_episodes = 5
eval_every_steps = 16_384
[dqn]
hidden = [32, 32]
buffer_size = 50_000
learning_starts = 4096
rollout_steps = 8
updates_per_collect = 16
batch_size = 64
"#;

/// RB-DDPG on LunarLanderContinuous-v3 (the generic CPU engine, the lander's solver state).
const LANDER: &str = r#"
algorithm = "ddpg"
env = "LunarLanderContinuous-v3"
num_envs = 64
seed = 2
total_steps = 98_304
backend = "cpu"
pipeline = true
eval_episodes = 2
eval_every_steps = 4096
[strategy]
strategy = "rbe-softmax"
[ddpg]
actor_hidden = [32, 32]
critic_hidden = [32, 32]
buffer_size = 20_000
learning_starts = 1024
rollout_steps = 4
replay_ratio = 0.5
batch_size = 64
actor_learning_rate_end = 1e-5
critic_learning_rate_end = 1e-5
"#;

fn write_config(d: &Path, text: &str) -> PathBuf {
    let p = d.join("run.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn train(cfg: &Path, out: &Path, name: &str) -> Command {
    let mut c = bin();
    c.arg("--config")
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .args(["--name", name, "--quiet"]);
    c
}

/// The CSV's rows with the wall-clock columns removed.
fn rows(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !matches!(header[i], "wall_seconds" | "steps_per_second"))
        .collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| f[i].to_string()).collect()
        })
        .collect()
}

fn assert_same_csvs(a: &Path, b: &Path) {
    for f in ["metrics.csv", "eval.csv"] {
        let (ra, rb) = (rows(&a.join(f)), rows(&b.join(f)));
        assert!(ra.len() > 3, "{f}: only {} rows", ra.len());
        if let Some(i) = (0..ra.len().min(rb.len())).find(|&i| ra[i] != rb[i]) {
            panic!("{f} row {i} differs:\n{:?}\n{:?}", ra[i], rb[i]);
        }
        assert_eq!(ra.len(), rb.len(), "{f}: row counts differ");
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Start a run and wait until it has written its first resume state.
fn start_until_first_checkpoint(cfg: &Path, out: &Path, name: &str) -> Child {
    let mut child = train(cfg, out, name)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let state = out.join(name).join("resume.bin");
    let t0 = Instant::now();
    while !state.is_file() {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the run ended ({st}) before its first checkpoint");
        }
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint");
        std::thread::sleep(Duration::from_millis(5));
    }
    child
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig} failed");
}

fn resume(dir: &Path) -> std::process::Output {
    bin()
        .arg("--resume")
        .arg(dir)
        .arg("--quiet")
        .output()
        .unwrap()
}

/// Interrupt a run with `sig` (expecting `code`), resume it, compare with an uninterrupted run.
fn interrupt_and_resume(tag: &str, config: &str, sig: &str, code: i32) {
    interrupt_edit_and_resume(tag, config, sig, code, |_| {});
}

/// [`interrupt_and_resume`], with `edit` applied to the interrupted run's folder before it is
/// resumed.
fn interrupt_edit_and_resume(tag: &str, config: &str, sig: &str, code: i32, edit: fn(&Path)) {
    let d = tmp(tag);
    let cfg = write_config(&d, config);
    let whole = train(&cfg, &d, "whole").output().unwrap();
    common::assert_success(&whole);

    let child = start_until_first_checkpoint(&cfg, &d, "cut");
    signal(&child, sig);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{err}");
    let dir = d.join("cut");
    assert!(err.contains("--resume"), "{err}");
    // One line (a software adapter's compile notice, `wgpu: …`, aside).
    let lines = err.trim().lines().filter(|l| !l.starts_with("wgpu: "));
    assert_eq!(lines.count(), 1, "one line: {err}");
    assert_eq!(summary(&dir)["status"], "interrupted");
    for f in [
        "checkpoint.safetensors",
        "metrics.csv",
        "eval.csv",
        "resume.bin",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing after the signal");
    }
    let cut_at = summary(&dir)["env_steps"].as_u64().unwrap();
    assert!(cut_at < summary(&d.join("whole"))["env_steps"].as_u64().unwrap());

    edit(&dir);
    let out = resume(&dir);
    common::assert_success(&out);
    assert_same_csvs(&d.join("whole"), &dir);
    let (a, b) = (summary(&d.join("whole")), summary(&dir));
    assert_eq!(b["status"], "completed");
    for k in [
        "env_steps",
        "gradient_updates",
        "episodes",
        "final_eval_mean",
        "converged_eval_mean",
    ] {
        assert_eq!(a[k], b[k], "{k}");
    }
    assert!(
        !dir.join("resume.bin").exists(),
        "a completed run keeps no state"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// The WGSL backends save their instances' device state too: a run interrupted on `wgpu`
/// resumes there exactly. Small networks, so the unrolled forward compiles quickly on llvmpipe;
/// skips without an adapter unless VEC_TRAIN_REQUIRE_GPU=1.
#[test]
fn a_wgpu_dqn_run_resumes_exactly() {
    if common::gpu().is_none() {
        return;
    }
    let cfg = on_wgpu(ACROBOT).replace("hidden = [32, 32]", "hidden = [16]");
    interrupt_and_resume("wgpu-dqn", &cfg, "-INT", 130);
}

#[test]
fn a_wgpu_ddpg_lander_run_resumes_exactly() {
    if common::gpu().is_none() {
        return;
    }
    // Half the steps: each lander step is several dispatches on llvmpipe.
    let cfg = on_wgpu(LANDER).replace("total_steps = 98_304", "total_steps = 49_152");
    interrupt_and_resume("wgpu-ddpg", &cfg, "-TERM", 143);
}

/// A run started with `backend = "auto"` on a machine where auto took the GPU resumes on the
/// backend its summary names, since its state holds that backend's instances. Auto never takes
/// a software adapter, so the run here starts on `wgpu` and its saved config (in `config.toml`
/// and in the state, which must agree) is then made `auto`: the two names have the same length.
#[test]
fn an_auto_run_that_ran_on_wgpu_resumes_on_wgpu() {
    if common::gpu().is_none() {
        return;
    }
    let cfg = on_wgpu(ACROBOT).replace("hidden = [32, 32]", "hidden = [16]");
    interrupt_edit_and_resume("wgpu-auto", &cfg, "-INT", 130, |dir| {
        let (from, to) = (b"backend = \"wgpu\"", b"backend = \"auto\"");
        for f in ["config.toml", "resume.bin"] {
            let path = dir.join(f);
            let mut bytes = std::fs::read(&path).unwrap();
            let at = bytes
                .windows(from.len())
                .position(|w| w == from)
                .unwrap_or_else(|| panic!("{f} names no wgpu backend"));
            bytes[at..at + to.len()].copy_from_slice(to);
            if f == "resume.bin" {
                // The state ends with the CRC-32 of the bytes before it: written anew, as
                // vec-train would have written this state.
                let body = bytes.len() - 4;
                let crc = crc32fast::hash(&bytes[..body]);
                bytes[body..].copy_from_slice(&crc.to_le_bytes());
            }
            std::fs::write(&path, bytes).unwrap();
        }
    });
}

fn on_wgpu(config: &str) -> String {
    let c = config.replace("backend = \"cpu\"", "backend = \"wgpu\"");
    assert_ne!(c, config);
    c
}

#[test]
fn dqn_interrupted_by_sigint_exits_130_and_resumes_exactly() {
    interrupt_and_resume("dqn-int", ACROBOT, "-INT", 130);
}

#[test]
fn an_n_step_dqn_run_resumes_exactly_with_its_queued_steps() {
    // The steps waiting in the n-step queues at the signal are part of the state: a resume
    // that lost them would store other transitions and diverge.
    interrupt_and_resume("dqn-n-step", &format!("{ACROBOT}n_step = 3\n"), "-INT", 130);
}

#[test]
fn ddpg_interrupted_by_sigterm_exits_143_and_resumes_exactly() {
    interrupt_and_resume("ddpg-term", LANDER, "-TERM", 143);
}

#[test]
fn a_td3_ddpg_run_resumes_exactly_with_its_second_critic_and_its_update_schedule() {
    // The second critic and its target are learner state outside the checkpoint: a resume that
    // re-initialised them would bootstrap from other values and diverge. The smoothing noise and
    // the delayed actor steps follow the update count, which the state must carry too.
    interrupt_and_resume(
        "ddpg-td3",
        &format!("{LANDER}twin_critics = true\ntarget_noise = 0.2\npolicy_delay = 2\n"),
        "-TERM",
        143,
    );
}

#[test]
fn a_killed_run_resumes_from_its_last_checkpoint_exactly() {
    // SIGKILL leaves no chance to write: the state of the last evaluation is what remains.
    let d = tmp("kill");
    let cfg = write_config(&d, LANDER);
    common::assert_success(&train(&cfg, &d, "whole").output().unwrap());
    let mut child = start_until_first_checkpoint(&cfg, &d, "killed");
    child.kill().unwrap();
    child.wait().unwrap();
    let dir = d.join("killed");
    common::assert_success(&resume(&dir));
    assert_same_csvs(&d.join("whole"), &dir);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn the_same_config_and_seed_give_the_same_csvs() {
    let d = tmp("det");
    for (tag, config) in [("dqn", ACROBOT), ("ddpg", LANDER)] {
        let cfg = write_config(&d, config);
        for name in ["one", "two"] {
            common::assert_success(&train(&cfg, &d, &format!("{tag}-{name}")).output().unwrap());
        }
        assert_same_csvs(&d.join(format!("{tag}-one")), &d.join(format!("{tag}-two")));
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_diverging_run_keeps_its_last_good_checkpoint_and_exits_1() {
    // Decoupled weight decay with lr·λ = 3 multiplies the critic's weights by −2 every update:
    // finite for a few evaluations, then an overflow.
    let d = tmp("diverge");
    let text = LANDER
        .replace("eval_every_steps = 4096", "eval_every_steps = 1024")
        .replace(
            "critic_learning_rate_end = 1e-5",
            "critic_weight_decay = 1e4",
        );
    let cfg = write_config(&d, &text);
    let out = train(&cfg, &d, "bad").output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("gradient update"), "{err}");
    let dir = d.join("bad");
    assert!(summary(&dir)["status"]
        .as_str()
        .unwrap()
        .starts_with("failed"));
    assert!(
        rows(&dir.join("eval.csv")).len() >= 2,
        "evaluations before the failure"
    );
    // The checkpoint is that of the last evaluation: finite, and it scores.
    let ck = candle_core::safetensors::load(
        dir.join("checkpoint.safetensors"),
        &candle_core::Device::Cpu,
    )
    .unwrap();
    for (name, t) in &ck {
        let v = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert!(v.iter().all(|x| x.is_finite()), "{name} is not finite");
    }
    let ev = bin()
        .args(["eval", "--episodes", "2", "--checkpoint"])
        .arg(dir.join("checkpoint.safetensors"))
        .arg("--config")
        .arg(&cfg)
        .output()
        .unwrap();
    common::assert_success(&ev);
    // Its resume state is that evaluation's too: resuming fails again, at the same update.
    let again = resume(&dir);
    assert_eq!(again.status.code(), Some(1));
    let first_line = |s: &str| s.split(" (run folder").next().unwrap_or("").to_string();
    assert_eq!(
        first_line(&String::from_utf8_lossy(&again.stderr)),
        first_line(&err)
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn resume_refuses_what_it_cannot_continue_with_one_line_and_exit_2() {
    let d = tmp("refuse");
    let cfg = write_config(&d, LANDER);
    let check = |dir: &Path, want: &str| {
        let out = resume(dir);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(want), "want `{want}`: {err}");
    };
    check(&d.join("nope"), "no such run folder");
    common::assert_success(&train(&cfg, &d, "done").output().unwrap());
    check(&d.join("done"), "the run completed");

    let child = start_until_first_checkpoint(&cfg, &d, "cut");
    signal(&child, "-INT");
    child.wait_with_output().unwrap();
    let dir = d.join("cut");
    let state = std::fs::read(dir.join("resume.bin")).unwrap();
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    std::fs::write(dir.join("resume.bin"), &state[..state.len() / 2]).unwrap();
    check(&dir, "cut short or altered");
    // One bit flipped inside: every length and section still reads, the CRC does not.
    let mut flipped = state.clone();
    flipped[state.len() * 6 / 10] ^= 0x40;
    std::fs::write(dir.join("resume.bin"), &flipped).unwrap();
    check(&dir, "its CRC-32 does not match its contents");
    std::fs::write(dir.join("resume.bin"), b"something else entirely").unwrap();
    check(&dir, "resume.bin");
    std::fs::write(dir.join("resume.bin"), &state).unwrap();
    std::fs::write(
        dir.join("config.toml"),
        config.replace("seed = 2", "seed = 5"),
    )
    .unwrap();
    check(&dir, "config.toml differs");
    std::fs::write(dir.join("config.toml"), &config).unwrap();
    std::fs::remove_file(dir.join("resume.bin")).unwrap();
    check(&dir, "has no resume.bin");
    // Resume flags do not mix with a new config.
    let out = bin()
        .arg("--resume")
        .arg(&dir)
        .args(["--seed", "4"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&d).unwrap();
}

/// `vec-train sweep` of `cfg` over seeds 0 and 1 into `out`, with `extra` flags.
fn sweep(cfg: &Path, out: &Path, extra: &[&str]) -> Command {
    sweep_seeds(cfg, out, 2, extra)
}

fn sweep_seeds(cfg: &Path, out: &Path, seeds: u32, extra: &[&str]) -> Command {
    let mut c = bin();
    c.arg("sweep")
        .arg("--configs")
        .arg(cfg)
        .args(["--seeds", &seeds.to_string(), "--out"])
        .arg(out)
        .args(extra);
    c
}

/// Start `cmd` (a sweep), wait until every file of `states` exists, and SIGINT it: it must exit
/// 130, naming the command that continues it.
fn interrupt_once_saved(mut cmd: Command, states: &[PathBuf]) {
    let mut child = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !states.iter().all(|s| s.is_file()) {
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended first");
        assert!(t0.elapsed() < Duration::from_secs(120));
        std::thread::sleep(Duration::from_millis(5));
    }
    signal(&child, "-INT");
    let got = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&got.stderr);
    assert_eq!(got.status.code(), Some(130), "{err}");
    assert!(err.contains("the same `vec-train sweep` command"), "{err}");
}

/// Train `cfg` alone into `d/name` with `seed`.
fn train_alone(cfg: &Path, d: &Path, name: &str, seed: u64) {
    common::assert_success(
        &train(cfg, d, name)
            .arg("--seed")
            .arg(seed.to_string())
            .output()
            .unwrap(),
    );
}

#[test]
fn an_interrupted_sweep_continues_when_rerun() {
    let d = tmp("sweep");
    let cfg = write_config(&d, ACROBOT);
    let out = d.join("sweep");
    interrupt_once_saved(
        sweep(&cfg, &out, &[]),
        &[out.join("run-s0").join("resume.bin")],
    );
    let again = sweep(&cfg, &out, &[]).output().unwrap();
    common::assert_success(&again);
    let text = String::from_utf8_lossy(&again.stdout);
    assert!(text.contains("run-s0: resuming"), "{text}");
    for s in ["run-s0", "run-s1"] {
        assert_eq!(summary(&out.join(s))["status"], "completed");
    }
    // The resumed run is the run it would have been.
    train_alone(&cfg, &d, "alone", 0);
    assert_same_csvs(&d.join("alone"), &out.join("run-s0"));
    std::fs::remove_dir_all(&d).unwrap();
}

/// `--batch-seeds`: an interrupted batch of DQN runs continues as one batch when the sweep is
/// rerun, and each of its runs is the run it would have been alone.
#[test]
fn an_interrupted_batched_sweep_continues_as_a_batch() {
    interrupted_batch_continues("sweep-batch", ACROBOT);
}

/// The same for a batch of DDPG runs: the stacked actor, critic, their targets and both Adams
/// are saved per run and stacked again on resume.
#[test]
fn an_interrupted_batched_ddpg_sweep_continues_as_a_batch() {
    interrupted_batch_continues("sweep-batch-ddpg", LANDER);
}

/// Interrupt a 3-seed sweep of `config` batched by 2 once the first batch's runs have saved,
/// rerun it, and compare each run of that batch with the same seed trained alone: CSVs and
/// checkpoint. The signal ends the sweep with its batch: the third seed's batch does not start.
fn interrupted_batch_continues(tag: &str, config: &str) {
    let d = tmp(tag);
    let cfg = write_config(&d, config);
    let out = d.join("sweep");
    let batched = ["--batch-seeds", "2"];
    let runs = ["run-s0", "run-s1"];
    interrupt_once_saved(
        sweep_seeds(&cfg, &out, 3, &batched),
        &runs.map(|r| out.join(r).join("resume.bin")),
    );
    assert!(
        !out.join("run-s2").exists(),
        "a batch started after the signal"
    );
    let cut = runs.map(|r| summary(&out.join(r))["env_steps"].as_u64());
    assert_eq!(cut[0], cut[1], "the runs of a batch stop at one iteration");
    let again = sweep_seeds(&cfg, &out, 3, &batched).output().unwrap();
    common::assert_success(&again);
    let text = String::from_utf8_lossy(&again.stdout);
    assert!(
        text.contains(&format!(
            "run-s0, run-s1: 2 seeds resumed batched at env step {}",
            cut[0].unwrap()
        )),
        "{text}"
    );
    for (s, run) in runs.iter().enumerate() {
        let name = format!("alone-s{s}");
        train_alone(&cfg, &d, &name, s as u64);
        let run = out.join(run);
        assert_eq!(summary(&run)["status"], "completed");
        assert_same_csvs(&d.join(&name), &run);
        assert_eq!(
            std::fs::read(d.join(&name).join("checkpoint.safetensors")).unwrap(),
            std::fs::read(run.join("checkpoint.safetensors")).unwrap(),
            "{} checkpoint",
            run.display()
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}
