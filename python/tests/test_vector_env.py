"""vec_train.make_vec against Gymnasium's own envs and conventions (gymnasium 1.x)."""

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.envs.classic_control.acrobot import AcrobotEnv

import vec_train

ENVS = ["Acrobot-v1", "LunarLander-v3", "LunarLanderContinuous-v3"]


@pytest.mark.parametrize("env_id", ENVS)
def test_spaces_and_dtypes_match_gymnasium(env_id):
    envs = vec_train.make_vec(env_id, num_envs=8, seed=1)
    ref = gymnasium.make(env_id) if env_id == "Acrobot-v1" else None
    assert envs.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    if ref is not None:
        assert envs.single_observation_space == ref.observation_space
        assert envs.single_action_space == ref.action_space
    assert envs.observation_space.shape == (8, envs.single_observation_space.shape[0])
    obs, info = envs.reset()
    assert info == {}
    assert obs.dtype == np.float32 and obs.shape == envs.observation_space.shape
    obs, rew, term, trunc, infos = envs.step(envs.action_space.sample())
    assert obs.dtype == np.float32
    assert rew.dtype == np.float64 and rew.shape == (8,)
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_
    if env_id == "LunarLanderContinuous-v3":
        assert envs.single_action_space == spaces.Box(-1.0, 1.0, (2,), np.float32)
    elif env_id == "LunarLander-v3":
        assert envs.single_action_space == spaces.Discrete(4)
    envs.close()


def test_acrobot_f64_steps_as_gymnasium_acrobot_from_the_same_state():
    """Same state and action → the same next state as Gymnasium's AcrobotEnv: to 1e-12 per step
    (the order of floating-point operations differs in the last bit now and then; the crate's own
    trace replay holds f64 to 1e-9 over whole episodes)."""
    n = 256
    rng = np.random.default_rng(7)
    envs = vec_train.make_vec("Acrobot-v1", num_envs=n, seed=0, precision="f64")
    envs.reset()
    ref = AcrobotEnv()
    ref.reset(seed=0)
    compared, worst = 0, 0.0
    for _ in range(20):
        states = np.column_stack([
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-4 * np.pi, 4 * np.pi, n),
            rng.uniform(-9 * np.pi, 9 * np.pi, n),
        ])
        actions = rng.integers(0, 3, n)
        envs.set_acrobot_state(states)
        obs, rew, term, trunc, infos = envs.step(actions)
        after = envs.acrobot_state()
        for i in range(n):
            ref.state = states[i].copy()
            r_obs, r_rew, r_term, _, _ = ref.step(int(actions[i]))
            mine = infos["final_obs"][i] if term[i] else obs[i]
            np.testing.assert_allclose(mine, r_obs.astype(np.float32), rtol=0, atol=1e-6)
            assert rew[i] == r_rew and bool(term[i]) == r_term
            if not term[i]:
                d = after[i] - ref.state
                # Angles compare on the circle: a last-bit difference at ±π wraps to the other side.
                d[:2] = (d[:2] + np.pi) % (2 * np.pi) - np.pi
                worst = max(worst, float(np.abs(d).max()))
                compared += 1
    assert compared > 4000
    assert worst <= 1e-12, worst


@pytest.mark.parametrize("env_id", ["LunarLander-v3", "LunarLanderContinuous-v3"])
def test_lunar_observations_stay_in_bounds_and_episodes_end_as_gymnasium_ends_them(env_id):
    n, limit = 64, 200
    envs = vec_train.make_vec(env_id, num_envs=n, seed=3, max_episode_steps=limit)
    envs.action_space.seed(3)
    obs, _ = envs.reset()
    space = envs.single_observation_space
    lengths, ends = [], 0
    steps = np.zeros(n, dtype=np.int64)
    for _ in range(3 * limit):
        obs, rew, term, trunc, infos = envs.step(envs.action_space.sample())
        steps += 1
        assert np.isfinite(obs).all() and np.isfinite(rew).all()
        assert not (term & trunc).any(), "an episode ends either way, not both"
        # Legs: contact flags are 0 or 1.
        assert np.isin(obs[:, 6:], (0.0, 1.0)).all()
        assert (np.abs(obs[:, :6]) <= space.high[:6] + 1e-6).all()
        done = term | trunc
        if done.any():
            idx = np.flatnonzero(done)
            assert infos["_final_obs"].tolist() == done.tolist()
            for i in idx:
                assert infos["final_obs"][i].shape == (8,)
                # The time limit truncates exactly at `limit`; an earlier end terminates.
                assert trunc[i] == (steps[i] == limit)
                assert infos["final_info"]["episode"]["l"][i] == steps[i]
            lengths.extend(steps[idx].tolist())
            ends += len(idx)
            steps[idx] = 0
    assert ends > n, "random landers crash or time out within the steps"
    assert max(lengths) <= limit


def test_seeding_is_deterministic_and_reset_seed_restarts():
    def roll(seed):
        e = vec_train.make_vec("LunarLander-v3", num_envs=16, seed=seed)
        o, _ = e.reset()
        out = [o]
        a = np.arange(16) % 4
        for _ in range(30):
            out.append(e.step(a)[0])
        return np.stack(out), e

    a, e = roll(11)
    b, _ = roll(11)
    c, _ = roll(12)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], c[0])
    o, _ = e.reset(seed=11)
    np.testing.assert_array_equal(o, a[0])


def test_same_step_autoreset_reports_final_obs_like_sync_vector_env():
    envs = vec_train.make_vec("Acrobot-v1", num_envs=4, seed=5, max_episode_steps=3)
    envs.reset()
    a = np.zeros(4, dtype=np.int64)
    for t in range(3):
        obs, rew, term, trunc, infos = envs.step(a)
    assert trunc.all() and not term.any()
    assert infos["_final_obs"].all()
    for i in range(4):
        assert not np.array_equal(infos["final_obs"][i], obs[i]), "obs is the next episode's"
    assert infos["final_info"]["episode"]["l"].tolist() == [3, 3, 3, 3]
    np.testing.assert_array_equal(infos["final_info"]["episode"]["r"], [-3.0] * 4)
    obs, rew, term, trunc, infos = envs.step(a)
    assert not trunc.any() and "final_obs" not in infos


def test_a_list_of_actions_steps_as_the_same_array_does():
    # Gymnasium's SyncVectorEnv iterates whatever sequence it is given; so do we.
    for env_id, acts in [
        ("Acrobot-v1", [[0, 1, 2, 1], (2, 2, 0, 1)]),
        ("LunarLanderContinuous-v3", [[[0.5, -0.2], [1.0, 0.7], [0.0, 0.0], [-1.0, 0.3]]]),
    ]:
        by_list = vec_train.make_vec(env_id, num_envs=4, seed=3)
        by_array = vec_train.make_vec(env_id, num_envs=4, seed=3)
        by_list.reset()
        by_array.reset()
        for a in acts:
            got = by_list.step(a)
            want = by_array.step(np.asarray(a, dtype=by_array.action_space.dtype))
            for g, w in zip(got[:4], want[:4]):
                np.testing.assert_array_equal(g, w)


def test_bad_input_raises_one_clear_exception_and_the_env_stays_usable():
    envs = vec_train.make_vec("Acrobot-v1", num_envs=4, seed=0)
    envs.reset()
    with pytest.raises(ValueError, match=r"shape \(4,\)"):
        envs.step(np.zeros(3, dtype=np.int64))
    with pytest.raises(TypeError, match="integer dtype"):
        envs.step(np.zeros(4, dtype=np.float32))
    with pytest.raises(TypeError, match="numpy array or a sequence of numbers"):
        envs.step("0120")
    with pytest.raises(TypeError, match="numpy array or a sequence of numbers"):
        envs.step(None)
    with pytest.raises(TypeError, match="integer dtype"):
        envs.step([0.0, 1.0, 2.0, 0.0])
    with pytest.raises(ValueError, match="outside 0..2"):
        envs.step(np.array([0, 1, 3, 0]))
    with pytest.raises(ValueError, match="outside 0..2"):
        envs.step(np.array([0, -1, 0, 0]))
    envs.step(np.zeros(4, dtype=np.int64))  # still usable

    cont = vec_train.make_vec("LunarLanderContinuous-v3", num_envs=2, seed=0)
    cont.reset()
    with pytest.raises(ValueError, match="NaN"):
        cont.step(np.array([[0.0, np.nan], [0.0, 0.0]]))
    with pytest.raises(ValueError, match=r"shape \(2, 2\)"):
        cont.step(np.zeros((2,)))
    cont.step(np.zeros((2, 2), dtype=np.float32))

    with pytest.raises(ValueError, match="unknown env id 'CartPole-v1'"):
        vec_train.make_vec("CartPole-v1", num_envs=2)
    for bad in (None, b"Acrobot-v1"):
        with pytest.raises(TypeError, match="env_id must be a str"):
            vec_train.make_vec(bad, num_envs=2)
    with pytest.raises(ValueError, match="at least 1"):
        vec_train.make_vec("Acrobot-v1", num_envs=0)
    with pytest.raises(MemoryError, match="num_envs=4000000000 .*lower num_envs"):
        vec_train.make_vec("LunarLander-v3", num_envs=4_000_000_000)
    with pytest.raises(TypeError, match="unknown option"):
        vec_train.make_vec("Acrobot-v1", num_envs=2, gravity=3)
    with pytest.raises(ValueError, match="does not apply to Acrobot-v1"):
        vec_train.make_vec("Acrobot-v1", num_envs=2, enable_wind=True)
    with pytest.raises(ValueError, match="precision"):
        vec_train.make_vec("Acrobot-v1", num_envs=2, precision="f16")
    with pytest.raises(ValueError, match="backend='wgpu'.*f32"):
        vec_train.make_vec("Acrobot-v1", num_envs=2, backend="wgpu", precision="f64")
    with pytest.raises(ValueError, match="backend must be one of"):
        vec_train.make_vec("Acrobot-v1", num_envs=2, backend="cuda")
    with pytest.raises(RuntimeError, match="reset"):
        vec_train.make_vec("Acrobot-v1", num_envs=2).step(np.zeros(2, dtype=np.int64))
    # The constructor's seed is checked as reset's is (1.9, "1" and True became seed 1).
    for bad in (1.9, "1", True):
        with pytest.raises(TypeError, match="seed must be one int"):
            vec_train.make_vec("Acrobot-v1", num_envs=2, seed=bad)
    with pytest.raises(ValueError, match="seed must be in 0..2"):
        vec_train.make_vec("Acrobot-v1", num_envs=2, seed=-1)
    with pytest.raises(ValueError, match="max_episode_steps must be at least 1"):
        vec_train.make_vec("Acrobot-v1", num_envs=2, max_episode_steps=-1)
    with pytest.raises(TypeError, match="velocity_iterations must be an int"):
        vec_train.make_vec("LunarLander-v3", num_envs=2, velocity_iterations=1.5)
    # A non-finite state is refused; a closed env says so for the state calls too.
    with pytest.raises(ValueError, match="must be finite"):
        envs.set_acrobot_state(np.full((4, 4), np.nan))
    envs.close()
    with pytest.raises(RuntimeError, match="closed"):
        envs.acrobot_state()
    with pytest.raises(RuntimeError, match="closed"):
        envs.set_acrobot_state(np.zeros((4, 4)))


def test_gymnasium_make_vec_finds_the_registered_envs():
    envs = gymnasium.make_vec("vec_train/Acrobot-v1", num_envs=16, precision="f64")
    assert isinstance(envs, vec_train.VecTrainEnv) and envs.num_envs == 16
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (16, 6)
    envs = gymnasium.make_vec("vec_train/LunarLanderContinuous-v3", num_envs=4, enable_wind=True)
    assert envs.options["enable_wind"] is True


def test_wind_and_iteration_options_reach_the_solver():
    calm = vec_train.make_vec("LunarLander-v3", num_envs=8, seed=2)
    windy = vec_train.make_vec("LunarLander-v3", num_envs=8, seed=2, enable_wind=True)
    a = np.zeros(8, dtype=np.int64)
    o1, _ = calm.reset()
    o2, _ = windy.reset()
    for _ in range(20):
        o1 = calm.step(a)[0]
        o2 = windy.step(a)[0]
    assert not np.allclose(o1, o2)


def _pixels(frame, rgb):
    """Row and column indices of the pixels of exactly colour ``rgb``."""
    return np.nonzero(np.all(frame == np.array(rgb, dtype=np.uint8), axis=-1))


def test_render_draws_each_env_from_its_own_state_as_rgb_array():
    envs = vec_train.make_vec("Acrobot-v1", num_envs=3, seed=0, precision="f64",
                              render_mode="rgb_array")
    envs.reset()
    # Env 0 hangs straight down, env 1 stands straight up (Gymnasium's link colour, 0 204 204).
    states = np.zeros((3, 4))
    states[1, 0] = np.pi
    envs.set_acrobot_state(states)
    frames = envs.render()
    assert len(frames) == 3
    for f in frames:
        assert f.shape == (500, 500, 3) and f.dtype == np.uint8
    down, _ = _pixels(frames[0], (0, 204, 204))
    up, _ = _pixels(frames[1], (0, 204, 204))
    assert len(down) > 500 and len(up) > 500
    assert down.mean() > 300 and up.mean() < 200, (down.mean(), up.mean())  # rows grow downwards
    # The lander: black sky, white moon, the hull in Gymnasium's purple; the main engine's flame
    # appears once it fires.
    envs = vec_train.make_vec("LunarLander-v3", num_envs=2, seed=0, render_mode="rgb_array",
                              render_envs=1)
    envs.reset()
    (frame,) = envs.render()
    assert frame.shape == (400, 600, 3)
    assert len(_pixels(frame, (128, 102, 230))[0]) > 100
    assert len(_pixels(frame, (255, 140, 20))[0]) == 0
    envs.step(np.array([2, 2]))
    (fired,) = envs.render()
    assert len(_pixels(fired, (255, 140, 20))[0]) > 0
    # Without a render mode: None, as Gymnasium; a mode it cannot draw is refused.
    plain = vec_train.make_vec("Acrobot-v1", num_envs=2, seed=0)
    plain.reset()
    with pytest.warns(UserWarning, match="render_mode"):
        assert plain.render() is None
    with pytest.raises(ValueError, match="render_mode"):
        vec_train.make_vec("Acrobot-v1", num_envs=2, render_mode="human")
    with pytest.raises(ValueError, match="render_envs"):
        vec_train.make_vec("Acrobot-v1", num_envs=2, render_mode="rgb_array", render_envs=3)
