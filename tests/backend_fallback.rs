//! `--backend auto|wgpu` when no Vulkan driver can be found (design.md §Backends and fallback):
//! the driver is hidden from a child `vec-train` with VK_ICD_FILENAMES=/nonexistent. `auto` must
//! fall back to the CPU with one line saying why; `wgpu` must fail (exit ≠ 0) naming the cause.
//! Neither may panic.

use std::process::Command;

/// A tiny `vec-train bench` on `backend` (64 instances, 4 steps, K = 2, one repetition).
fn bench(backend: &str) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_vec-train"));
    cmd.args([
        "bench",
        "--backend",
        backend,
        "--envs",
        "64",
        "--steps",
        "4",
    ])
    .args(["--steps-per-dispatch", "2", "--repeats", "1"]);
    cmd
}

fn vec_train_without_vulkan(backend: &str) -> std::process::Output {
    bench(backend)
        .env("VK_ICD_FILENAMES", "/nonexistent")
        .env("VK_DRIVER_FILES", "/nonexistent")
        .env_remove("VK_ADD_DRIVER_FILES")
        .output()
        .expect("run vec-train")
}

#[test]
fn auto_falls_back_to_cpu_with_one_line_saying_why() {
    let out = vec_train_without_vulkan("auto");
    let err = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "exit {:?}\n{err}", out.status.code());
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("backend:")).collect();
    assert_eq!(lines.len(), 1, "one start-up line, got {lines:?}");
    assert!(lines[0].contains("falls back to cpu"), "{}", lines[0]);
    assert!(lines[0].contains("no GPU adapter found"), "{}", lines[0]);
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        stdout.contains("on cpu"),
        "the bench ran on the CPU: {stdout}"
    );
}

#[test]
fn explicit_wgpu_without_adapter_is_an_error_naming_the_cause() {
    let out = vec_train_without_vulkan("wgpu");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "must fail: {err}");
    assert_eq!(out.status.code(), Some(2), "bad input exits 2: {err}");
    assert!(
        err.contains("--backend wgpu: no GPU adapter found"),
        "{err}"
    );
    assert!(
        err.contains("VK_ICD_FILENAMES=/nonexistent"),
        "names the driver path: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn explicit_wgpu_names_the_adapter_when_there_is_one() {
    // The random-action kernel: the start-up line is the same for every policy, and on
    // llvmpipe the unrolled Q-network's pipeline alone takes minutes to compile on a cold cache
    // (wgpu_backend.rs builds that one).
    let out = bench("wgpu")
        .args(["--policy", "random"])
        .output()
        .expect("run vec-train");
    let err = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() && err.contains("no GPU adapter found") {
        if std::env::var("VEC_TRAIN_REQUIRE_GPU").as_deref() == Ok("1") {
            panic!("VEC_TRAIN_REQUIRE_GPU=1 but no adapter: {err}");
        }
        eprintln!("skipping: {err}");
        return;
    }
    assert!(out.status.success(), "{err}");
    let line = err.lines().find(|l| l.contains("backend:")).unwrap_or("");
    assert!(line.starts_with("backend: wgpu, adapter "), "{err}");
    assert!(
        line.contains("Vulkan") || line.contains("Metal") || line.contains("Dx12"),
        "{line}"
    );
}

/// With only a software adapter (lavapipe, as in CI), `auto` runs on the CPU backend and says why
/// in its one start-up line; a hardware GPU would be taken instead.
#[test]
fn auto_prefers_the_cpu_backend_over_a_software_adapter() {
    let ctx = match vec_train::backend::wgpu::device::GpuContext::open() {
        Ok(ctx) => ctx,
        Err(e) => {
            if std::env::var("VEC_TRAIN_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("VEC_TRAIN_REQUIRE_GPU=1 but no adapter: {e}");
            }
            eprintln!("skipping: {e}");
            return;
        }
    };
    let software = ctx.info.device_type == wgpu::DeviceType::Cpu;
    drop(ctx);
    let out = bench("auto")
        .args(["--policy", "mlp"])
        .output()
        .expect("run vec-train");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("backend:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    if software {
        assert!(lines[0].contains("falls back to cpu"), "{}", lines[0]);
        assert!(lines[0].contains("software rasterizer"), "{}", lines[0]);
    } else {
        assert!(
            lines[0].starts_with("backend: wgpu (auto), adapter "),
            "{}",
            lines[0]
        );
    }
}
