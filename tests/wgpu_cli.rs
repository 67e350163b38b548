//! `vec-train replay --backend wgpu`: the reference Acrobot trace through the WGSL kernels.
//! Without an adapter the test prints why and returns, unless VEC_TRAIN_REQUIRE_GPU=1 (CI).

mod common;

use std::process::Command;

fn have_adapter() -> bool {
    match vec_train::backend::wgpu::device::GpuContext::open() {
        Ok(_) => true,
        Err(e) => {
            if std::env::var("VEC_TRAIN_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("VEC_TRAIN_REQUIRE_GPU=1 but no GPU device: {e}");
            }
            eprintln!("skipping: {e}");
            false
        }
    }
}

fn replay(extra: &[&str]) -> (Option<i32>, serde_json::Value) {
    let out = Command::new(env!("CARGO_BIN_EXE_vec-train"))
        .args([
            "replay",
            common::reference("traces/acrobot-v1.json")
                .to_str()
                .unwrap(),
            "--backend",
            "wgpu",
            "--json",
        ])
        .args(extra)
        .output()
        .unwrap();
    let v = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
    (out.status.code(), v)
}

#[test]
fn wgpu_replay_within_f32_tolerance() {
    if !have_adapter() {
        return;
    }
    // Default window (100 steps, 1e-4): fixed and random episodes pass; see README "Known limits"
    // for the chaotic swing-up episodes, which pass over their first 50 steps.
    let (code, v) = replay(&[]);
    assert_eq!(v["backend"], "wgpu");
    for e in v["episodes"].as_array().unwrap() {
        if e["policy"] != "swingup" {
            assert_eq!(e["pass"], true, "{e}");
            assert_eq!(e["steps_compared"], 100);
        }
    }
    assert!(matches!(code, Some(0) | Some(1)));
    let (code, v) = replay(&["--steps", "50"]);
    assert_eq!(code, Some(0), "{v}");
    assert_eq!(v["pass"], true);
}
