"""A numpy linear Q-learner improves on Acrobot-v1 through the Python API alone (no torch)."""

import numpy as np

import vec_train


def features(obs):
    return np.concatenate([obs, np.ones((obs.shape[0], 1), np.float32)], axis=1)


def greedy_return(w, seed, n=64):
    """Mean return of the first episode of n instances under the greedy policy."""
    envs = vec_train.make_vec("Acrobot-v1", num_envs=n, seed=seed)
    obs, _ = envs.reset()
    ret, alive = np.zeros(n), np.ones(n, bool)
    for _ in range(envs.options["max_episode_steps"]):
        obs, r, term, trunc, _ = envs.step((features(obs) @ w.T).argmax(1))
        ret += r * alive
        alive &= ~(term | trunc)
    return ret.mean()


def test_linear_q_learning_improves_on_acrobot():
    n, gamma, alpha, eps = 256, 0.99, 0.05, 0.1
    rng = np.random.default_rng(0)
    envs = vec_train.make_vec("Acrobot-v1", num_envs=n, seed=1)
    w = np.zeros((3, 7))
    before = greedy_return(w, seed=99)
    obs, _ = envs.reset()
    for _ in range(3000):
        x = features(obs)
        q = x @ w.T
        a = np.where(rng.random(n) < eps, rng.integers(0, 3, n), q.argmax(1))
        nxt, r, term, trunc, infos = envs.step(a)
        # Truncation bootstraps from the episode's last observation; termination does not.
        boot = nxt.copy()
        if "final_obs" in infos:
            m = infos["_final_obs"]
            boot[m] = np.stack(infos["final_obs"][m])
        y = r + gamma * (1 - term) * (features(boot) @ w.T).max(1)
        delta = y - q[np.arange(n), a]
        for k in range(3):
            m = a == k
            if m.any():
                w[k] += alpha * (delta[m, None] * x[m]).mean(0)
        obs = nxt
    after = greedy_return(w, seed=99)
    assert before == -500.0, before
    assert after > -300.0, f"greedy return after training {after} (before {before})"
