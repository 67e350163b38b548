//! Paths the integration tests share, relative to the crate so `cargo test` works from any
//! working directory and from a fresh clone.
#![allow(dead_code)]

use std::path::PathBuf;

/// A file of the crate, e.g. `crate_file("configs/default.toml")`: under the crate folder cargo
/// names when it runs the test, else the one the test was built in. A test binary cargo reuses
/// from a target folder shared by two copies of the tree (`.ci/run`'s fresh clones) was built
/// in the other copy, which may be gone.
pub fn crate_file(rel: &str) -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from)
        .join(rel)
}

/// The reference data recorded from Gymnasium by `scripts/record-reference.py`
/// (`tests/data/README.md`), e.g. `reference("traces/acrobot-v1.json")`.
pub fn reference(rel: &str) -> PathBuf {
    crate_file("tests/data").join(rel)
}

/// The crate's config `configs/<name>`.
pub fn config(name: &str) -> PathBuf {
    crate_file("configs").join(name)
}

/// `text` with its first line `key = …` replaced by `key = value`; a key the text does not hold
/// fails the test (an edit that silently did nothing would test the unedited config).
pub fn set_key(text: &str, key: &str, value: &str) -> String {
    let mut done = false;
    let out = text
        .lines()
        .map(|l| {
            if !done && l.trim_start().starts_with(&format!("{key} =")) {
                done = true;
                format!("{key} = {value}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert!(done, "no `{key} =` line to set");
    out
}

/// The crate's config `configs/<name>` with `edits` (`key`, `value`) applied by [`set_key`],
/// written to `<dir>/small.toml`; its path.
pub fn edited_config(name: &str, dir: &std::path::Path, edits: &[(&str, &str)]) -> PathBuf {
    let mut text =
        std::fs::read_to_string(config(name)).unwrap_or_else(|e| panic!("configs/{name}: {e}"));
    for (k, v) in edits {
        text = set_key(&text, k, v);
    }
    let p = dir.join("small.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Train `cfg` (read from `config_path`) quietly into a fresh scratch folder named by `tag`; the
/// run's summary (the folder is removed afterwards).
pub fn train_scratch(
    cfg: &vec_train::config::TrainConfig,
    config_path: &std::path::Path,
    tag: &str,
) -> vec_train::train::Summary {
    let out = std::env::temp_dir().join(format!("vt-{tag}-{}", std::process::id()));
    // As the CLI does: candle's matmuls on the config's learner threads, the other core left to
    // the collection (both cores for the matmuls slow a DDPG run down several times on 2 cores;
    // BENCHMARKS.md, "The DDPG smoke test's budget").
    vec_train::train::set_learner_threads(cfg.learner_threads);
    let s = vec_train::train::train(
        cfg,
        &vec_train::train::RunOptions {
            out: out.clone(),
            name: Some(tag.into()),
            force: true,
            progress: vec_train::train::Progress::Quiet,
            config_path: config_path.display().to_string(),
        },
    )
    .unwrap_or_else(|e| panic!("training {tag}: {e:#}"));
    std::fs::remove_dir_all(&out).ok();
    s
}

/// Gymnasium's random-policy mean return for `env` over the 1000 recorded seeds
/// (`tests/data/gymnasium-stats.json`).
pub fn random_return(env: &str) -> f64 {
    let text = std::fs::read_to_string(reference("gymnasium-stats.json"))
        .expect("tests/data/gymnasium-stats.json");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["results"]
        .as_array()
        .expect("results")
        .iter()
        .find(|r| r["env"] == env && r["policy"] == "random")
        .and_then(|r| r["return_mean"].as_f64())
        .unwrap_or_else(|| panic!("{env} random return_mean"))
}

/// A child `vec-train` exited 0; otherwise fail with its stderr.
pub fn assert_success(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A child `vec-train` refused its input: exit code 2 and one line on stderr that names `what`.
pub fn assert_refused(out: &std::process::Output, what: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "more than one line: {err}"
    );
    assert!(err.contains(what), "no `{what}` in: {err}");
}

/// The `vec-train` binary built for these tests.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_vec-train"))
}

/// An empty scratch folder `<tmp>/<prefix>-<tag>-<pid>` (emptied if it exists).
pub fn tmp_dir(prefix: &str, tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("{prefix}-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A scratch folder removed when dropped.
pub struct TmpDir(pub PathBuf);

impl Drop for TmpDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The wgpu device, or `None` with the reason printed; with VEC_TRAIN_REQUIRE_GPU=1 (CI) a
/// missing adapter fails the test instead.
pub fn gpu() -> Option<vec_train::backend::wgpu::device::GpuContext> {
    match vec_train::backend::wgpu::device::GpuContext::open() {
        Ok(c) => Some(c),
        Err(e) => {
            if std::env::var("VEC_TRAIN_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("VEC_TRAIN_REQUIRE_GPU=1 but no GPU device: {e}");
            }
            eprintln!("skipping: {e}");
            None
        }
    }
}

/// The logical screen size of a GIF file (its header: "GIF89a", then width and height as
/// little-endian u16).
pub fn gif_size(path: &std::path::Path) -> (u16, u16) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&b[..6], b"GIF89a", "{} is not a GIF", path.display());
    (
        u16::from_le_bytes([b[6], b[7]]),
        u16::from_le_bytes([b[8], b[9]]),
    )
}

/// The bit patterns of f32s (so that −0 and 0, or two NaNs, compare as what they are).
pub fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Two rollouts equal field for field, floats bit for bit.
pub fn same_rollout(a: &vec_train::backend::Rollout, b: &vec_train::backend::Rollout, what: &str) {
    assert_eq!(
        (a.k, a.n, a.obs_dim, a.action_dim),
        (b.k, b.n, b.obs_dim, b.action_dim)
    );
    same(&bits(&a.obs), &bits(&b.obs), &format!("{what}: obs"));
    same(
        &bits(&a.next_obs),
        &bits(&b.next_obs),
        &format!("{what}: next_obs"),
    );
    same(&a.actions, &b.actions, &format!("{what}: actions"));
    same(
        &bits(&a.actions_f32),
        &bits(&b.actions_f32),
        &format!("{what}: actions"),
    );
    same(
        &bits(&a.rewards),
        &bits(&b.rewards),
        &format!("{what}: rewards"),
    );
    same(&a.terminated, &b.terminated, &format!("{what}: terminated"));
    same(&a.truncated, &b.truncated, &format!("{what}: truncated"));
    same(
        &bits(&a.episode_return),
        &bits(&b.episode_return),
        &format!("{what}: returns"),
    );
    same(
        &a.episode_length,
        &b.episode_length,
        &format!("{what}: lengths"),
    );
    same(&bits(&a.epsilon), &bits(&b.epsilon), &format!("{what}: ε"));
}

/// Equal slices, or a panic naming the first entry that differs (not the whole vectors).
pub fn same<T: PartialEq + std::fmt::Debug>(a: &[T], b: &[T], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    if let Some(i) = (0..a.len()).find(|&i| a[i] != b[i]) {
        panic!("{what}: entry {i} differs: {:?} vs {:?}", a[i], b[i]);
    }
}
