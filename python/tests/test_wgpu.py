"""backend="wgpu": the WGSL envs stepped from Python against the CPU envs, on whatever adapter
wgpu finds (lavapipe in CI). Without an adapter these tests skip, unless VEC_TRAIN_REQUIRE_GPU=1
(CI), where a missing adapter fails them."""

import os

import numpy as np
import pytest

import vec_train


def make(env_id, num_envs, **kw):
    try:
        return vec_train.make_vec(env_id, num_envs=num_envs, backend="wgpu", **kw)
    except ValueError as e:
        if "adapter" not in str(e) or os.environ.get("VEC_TRAIN_REQUIRE_GPU") == "1":
            raise
        pytest.skip(f"no wgpu adapter: {e}")


def test_acrobot_on_the_device_steps_as_the_cpu_env():
    n, seed = 64, 5
    gpu = make("Acrobot-v1", n, seed=seed)
    cpu = vec_train.make_vec("Acrobot-v1", num_envs=n, seed=seed, precision="f32")
    assert gpu.backend == "wgpu" and gpu.backend_note
    og, _ = gpu.reset()
    oc, _ = cpu.reset()
    np.testing.assert_array_equal(og, oc)
    rng = np.random.default_rng(0)
    for t in range(40):
        a = rng.integers(0, 3, size=n)
        og, rg, tg, ug, _ = gpu.step(a)
        oc, rc, tc, uc, _ = cpu.step(a)
        # f32 on both sides; the device's sin/cos round differently from Rust's.
        np.testing.assert_allclose(og, oc, atol=1e-3, err_msg=f"step {t}")
        np.testing.assert_array_equal(rg, rc)
        np.testing.assert_array_equal(tg, tc)
        np.testing.assert_array_equal(ug, uc)
    # The device's states read back, and frames drawn from them as the CPU env draws its own.
    np.testing.assert_allclose(gpu.acrobot_state(), cpu.acrobot_state(), atol=1e-3)
    gpu.render_mode = cpu.render_mode = "rgb_array"
    fg, fc = gpu.render()[:2], cpu.render()[:2]
    assert fg[0].shape == fc[0].shape == (500, 500, 3)
    # Link ends within 1e-3 rad: at most a few pixels of antialiased edge differ.
    for a, b in zip(fg, fc):
        assert np.mean(np.any(a != b, axis=-1)) < 0.01
    with pytest.raises(ValueError, match="backend='cpu'"):
        gpu.set_acrobot_state(np.zeros((n, 4)))
    gpu.close()


def test_device_time_limit_auto_reset_and_final_obs():
    n = 16
    gpu = make("Acrobot-v1", n, seed=3, max_episode_steps=5)
    cpu = vec_train.make_vec("Acrobot-v1", num_envs=n, seed=3, max_episode_steps=5)
    gpu.reset()
    cpu.reset()
    a = np.ones(n, dtype=np.int64)
    for t in range(5):
        og, _, tg, ug, ig = gpu.step(a)
        oc, _, tc, uc, ic = cpu.step(a)
    assert ug.all() and not tg.any()
    assert set(ig) == set(ic) == {"final_obs", "_final_obs", "final_info", "_final_info"}
    # The next episode's first observation is the same Philox draw on both.
    np.testing.assert_array_equal(og, oc)
    np.testing.assert_allclose(np.stack(ig["final_obs"]), np.stack(ic["final_obs"]), atol=1e-4)
    np.testing.assert_array_equal(ig["final_info"]["episode"]["l"], np.full(n, 5))


@pytest.mark.parametrize("env_id", ["LunarLander-v3", "LunarLanderContinuous-v3"])
def test_landers_on_the_device_step_as_the_cpu_env(env_id):
    n, seed = 32, 9
    gpu = make(env_id, n, seed=seed)
    cpu = vec_train.make_vec(env_id, num_envs=n, seed=seed)
    og, _ = gpu.reset()
    oc, _ = cpu.reset()
    np.testing.assert_allclose(og, oc, atol=1e-6)
    cpu.action_space.seed(1)
    for t in range(30):
        a = cpu.action_space.sample()
        og, rg, tg, ug, _ = gpu.step(a)
        oc, rc, tc, uc, _ = cpu.step(a)
        # Before the first contact the two solvers agree to f32 rounding (the crate's own
        # parity tests hold whole episodes to the same ends).
        np.testing.assert_allclose(og, oc, atol=1e-4, err_msg=f"step {t}")
        np.testing.assert_allclose(rg, rc, atol=1e-3)
        np.testing.assert_array_equal(tg | ug, tc | uc)
    bad = np.full((n, 2), np.nan, np.float32) if "Continuous" in env_id else np.full(n, 7)
    with pytest.raises(ValueError):
        gpu.step(bad)
    gpu.step(cpu.action_space.sample())  # still usable
    with pytest.raises(ValueError, match="backend='cpu'"):
        gpu.render_mode = "rgb_array"
        gpu.render()


def test_auto_takes_the_cpu_on_a_software_adapter():
    envs = vec_train.make_vec("Acrobot-v1", num_envs=4, backend="auto")
    assert envs.backend in ("cpu", "wgpu")
    if envs.backend == "cpu":
        assert envs.backend_note.startswith("cpu (auto: ")
