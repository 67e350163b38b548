"""vec-train's batched environments as a Gymnasium ``VectorEnv``.

One Rust batch (``_vec_train.RawVecEnv``) steps every instance at once, with Gymnasium's
same-step auto-reset: where an episode ends, ``obs`` is already the first observation of the next
one and ``infos["final_obs"]`` holds the last observation of the one that ended, exactly as
``gymnasium.vector.SyncVectorEnv(..., autoreset_mode=AutoresetMode.SAME_STEP)`` reports it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import gymnasium
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _vec_train

# Observation bounds as Gymnasium declares them (acrobot.py, lunar_lander.py).
_ACROBOT_HIGH = np.array([1.0, 1.0, 1.0, 1.0, 4 * np.pi, 9 * np.pi], dtype=np.float32)
_LUNAR_LOW = np.array([-2.5, -2.5, -10.0, -10.0, -2 * np.pi, -10.0, -0.0, -0.0], dtype=np.float32)
_LUNAR_HIGH = np.array([2.5, 2.5, 10.0, 10.0, 2 * np.pi, 10.0, 1.0, 1.0], dtype=np.float32)

BACKENDS = ("cpu", "wgpu", "auto")


def _check_seed(seed: Any) -> int:
    """One int seed for the whole batch, 0 ≤ seed < 2**64 (the constructor's and reset's)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be one int for the whole batch, got {type(seed).__name__}")
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed must be in 0..2**64, got {seed}")
    return int(seed)


# Options that are whole numbers (with their least value), checked here so a wrong one is named
# (the extension's unsigned conversion says only "out of range"); 0 position iterations is
# Box2D's uncorrected solver.
_COUNT_OPTIONS = {"max_episode_steps": 1, "velocity_iterations": 1, "position_iterations": 0}


def _observation_space(env_id: str) -> spaces.Box:
    if env_id == "Acrobot-v1":
        return spaces.Box(low=-_ACROBOT_HIGH, high=_ACROBOT_HIGH, dtype=np.float32)
    return spaces.Box(low=_LUNAR_LOW, high=_LUNAR_HIGH, dtype=np.float32)


class VecTrainEnv(VectorEnv):
    """``num_envs`` instances of ``env_id`` stepped together by vec-train.

    ``backend="cpu"`` (the default) steps them in Rust on the CPU's cores; ``"wgpu"`` in WGSL
    compute shaders on the best adapter wgpu finds (f32; the instances stay on the device and a
    step moves only the actions and the results); ``"auto"`` takes wgpu on a hardware GPU only
    and the CPU otherwise (``backend_note`` says why). With ``"wgpu"`` Acrobot runs in f32 only
    (its ``render()`` and ``acrobot_state()`` read the states back from the device), and a
    lander's ``render()`` and ``set_acrobot_state()`` need the CPU backend.

    Options (keyword arguments): ``max_episode_steps`` (TimeLimit; default the env's own),
    Acrobot ``precision`` (``"f64"``: Gymnasium's arithmetic exactly; ``"f32"``: faster, the
    default) and ``reward`` (``"gymnasium"`` or ``"paper-height"``); LunarLander
    ``enable_wind``, ``wind_power``, ``turbulence_power``, ``velocity_iterations``,
    ``position_iterations``. ``render_mode="rgb_array"`` makes ``render()`` return frames
    (``render_envs=K``: of the first K envs only).
    """

    metadata = {
        "autoreset_mode": AutoresetMode.SAME_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": None,
    }

    def __init__(
        self,
        env_id: str,
        num_envs: int,
        seed: int | None = None,
        backend: str = "cpu",
        render_mode: str | None = None,
        render_envs: int | None = None,
        **options: Any,
    ):
        if not isinstance(env_id, str):
            raise TypeError(f"env_id must be a str, got {type(env_id).__name__}")
        if env_id.startswith("vec_train/"):
            env_id = env_id[len("vec_train/"):]
        if env_id not in _vec_train.KNOWN_ENVS:
            raise ValueError(
                f"unknown env id {env_id!r}; known: {', '.join(_vec_train.KNOWN_ENVS)}"
            )
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs must be an int, got {type(num_envs).__name__}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1 (got {num_envs})")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(
                f"render_mode must be None or 'rgb_array', got {render_mode!r}"
            )
        if render_envs is not None and (
            isinstance(render_envs, bool)
            or not isinstance(render_envs, (int, np.integer))
            or not 1 <= render_envs <= num_envs
        ):
            raise ValueError(f"render_envs must be an int in 1..{num_envs}, got {render_envs!r}")
        if seed is None:
            seed = int(np.random.SeedSequence().entropy % (2**63))
        seed = _check_seed(seed)
        known = {
            "max_episode_steps", "precision", "reward", "enable_wind", "wind_power",
            "turbulence_power", "velocity_iterations", "position_iterations",
        }
        unknown = sorted(set(options) - known)
        if unknown:
            raise TypeError(
                f"unknown option(s) {', '.join(unknown)} for {env_id}; known: {', '.join(sorted(known))}"
            )
        for name, least in _COUNT_OPTIONS.items():
            v = options.get(name)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise TypeError(f"{name} must be an int, got {type(v).__name__}")
            if not least <= v < 2**32:
                raise ValueError(f"{name} must be at least {least} (and below 2**32), got {v}")
        self._seed = seed
        self._raw = _vec_train.RawVecEnv(env_id, int(num_envs), self._seed, backend, **options)
        self.env_id = env_id
        # "cpu" or "wgpu" (what "auto" chose), and the adapter or why auto took the CPU.
        self.backend = self._raw.backend
        self.backend_note = self._raw.backend_note
        self.num_envs = int(num_envs)
        self.single_observation_space = _observation_space(env_id)
        kind, n, low, high = self._raw.action_space
        self._discrete = kind == "discrete"
        if self._discrete:
            self.single_action_space = spaces.Discrete(n)
        else:
            self.single_action_space = spaces.Box(low=low, high=high, shape=(n,), dtype=np.float32)
        self._action_dtype = np.dtype(np.int64 if self._discrete else np.float32)
        self._action_shape = (
            (self.num_envs,) if self._discrete else (self.num_envs, self.single_action_space.shape[0])
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.options = self._raw.options()
        self.render_mode = render_mode
        self._render_envs = self.num_envs if render_envs is None else int(render_envs)
        self.metadata = dict(self.metadata, render_fps=15 if env_id == "Acrobot-v1" else 50)
        self.spec = None
        # The extension's step for this action space once reset (None before the first reset
        # and after close): bound once, so a step costs one attribute lookup for it.
        self._step_raw = None

    # -- Gymnasium API -------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every instance. ``seed`` (an int) rebuilds the batch keyed by it, so the same
        seed gives the same initial observations; a list of per-env seeds is not supported."""
        if self._raw is None:
            raise RuntimeError("the env is closed")
        if options:
            raise ValueError(f"reset options are not supported (got {sorted(options)})")
        if seed is not None:
            self._seed = _check_seed(seed)
            obs = self._raw.reset(self._seed)
        elif self._step_raw is None:  # the first reset
            obs = self._raw.reset(self._seed)
        else:
            obs = self._raw.reset(None)
        self._step_raw = self._raw.step_discrete if self._discrete else self._raw.step_continuous
        return obs, {}

    def step(self, actions):
        """Step every instance once; returns ``(obs, rewards, terminations, truncations, infos)``."""
        step_raw = self._step_raw
        if step_raw is None:
            raise RuntimeError("the env is closed" if self._raw is None else "call reset() before step()")
        # The common case in one test (already the array the Rust side reads), else converted
        # or refused with the expected shape and dtype.
        if not (
            type(actions) is np.ndarray
            and actions.dtype is self._action_dtype
            and actions.shape == self._action_shape
            and actions.flags.c_contiguous
        ):
            actions = self._check_actions(actions)
        obs, rewards, terminated, truncated, ended = step_raw(actions)
        if ended is None:
            return obs, rewards, terminated, truncated, {}
        return obs, rewards, terminated, truncated, self._final_infos(terminated, truncated, ended)

    def _final_infos(self, terminated, truncated, ended) -> dict[str, Any]:
        """``infos`` of a step where the episodes of ``ended`` = (indices, last observations,
        returns, lengths) ended, as SyncVectorEnv's same-step auto-reset reports them
        (Gymnasium's ``_add_info``)."""
        idx, final_obs, ep_return, ep_length = ended
        infos: dict[str, Any] = {}
        done = terminated | truncated
        fo = np.empty(self.num_envs, dtype=object)  # every entry None
        # One row view per ended env, placed by one fancy assignment: the trailing None
        # makes numpy build a 1-D object array of the views instead of a 2-D float one.
        rows = list(final_obs)
        rows.append(None)
        fo[idx] = np.array(rows, dtype=object)[:-1]
        infos["final_obs"] = fo
        r = np.zeros(self.num_envs, dtype=np.float64)
        l = np.zeros(self.num_envs, dtype=np.int64)
        r[idx] = ep_return
        l[idx] = ep_length
        # One mask array behind every `_key` (each is the same set of envs).
        done.flags.writeable = False
        infos["_final_obs"] = done
        infos["final_info"] = {"episode": {"r": r, "l": l, "_r": done, "_l": done}, "_episode": done}
        infos["_final_info"] = done
        return infos

    def close_extras(self, **kwargs: Any) -> None:
        self._raw = None
        self._step_raw = None

    def render(self) -> tuple[np.ndarray, ...] | None:
        """With ``render_mode="rgb_array"``: one frame per env (the first ``render_envs`` of them
        if that option was given), each ``(height, width, 3)`` uint8, drawn as ``vec-train
        render`` draws the env (Acrobot 500 × 500, the landers 600 × 400; a few ms each, so
        drawing thousands of envs takes seconds). Without a render mode: None, as Gymnasium."""
        if self._raw is None:
            raise RuntimeError("the env is closed")
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; make the env with render_mode='rgb_array'"
            )
            return None
        if self._step_raw is None:
            raise RuntimeError("call reset() before render()")
        return tuple(self._raw.render(list(range(self._render_envs))))

    # -- vec-train specifics -------------------------------------------------------------------

    def acrobot_state(self) -> np.ndarray:
        """Acrobot only: the internal state (θ1, θ2, dθ1, dθ2) of every instance, (N, 4) f64."""
        if self._raw is None:
            raise RuntimeError("the env is closed")
        return self._raw.acrobot_state()

    def set_acrobot_state(self, states) -> None:
        """Acrobot only: start every instance's episode from ``states`` (N, 4), finite."""
        if self._raw is None:
            raise RuntimeError("the env is closed")
        s = np.ascontiguousarray(states, dtype=np.float64)
        self._raw.set_acrobot_state(s)

    def _check_actions(self, actions) -> np.ndarray:
        """``actions`` as the array the Rust side reads (`step` has checked the common case
        already), or a TypeError / ValueError naming the expected shape and dtype."""
        if not isinstance(actions, np.ndarray):
            # A list or tuple of actions, as Gymnasium's SyncVectorEnv takes (it iterates them).
            try:
                converted = np.asarray(actions)
            except (TypeError, ValueError):  # ragged or unconvertible
                converted = None
            if converted is None or converted.dtype.kind not in "iuf" or converted.ndim == 0:
                raise TypeError(
                    "actions must be a numpy array or a sequence of numbers, "
                    f"got {type(actions).__name__}"
                )
            actions = converted
        n = self.num_envs
        if self._discrete:
            if actions.shape != (n,):
                raise ValueError(
                    f"actions must have shape ({n},) for {n} envs of {self.env_id}, got {actions.shape}"
                )
            if actions.dtype.kind not in "iu":
                raise TypeError(
                    f"discrete actions must have an integer dtype, got {actions.dtype}"
                )
            # The range is checked on the Rust side (ValueError naming the env).
            if actions.dtype == np.uint64:
                actions = np.minimum(actions, np.iinfo(np.int64).max)
            return np.ascontiguousarray(actions, dtype=np.int64)
        dim = self.single_action_space.shape[0]
        if actions.shape != (n, dim):
            raise ValueError(
                f"actions must have shape ({n}, {dim}) for {n} envs of {self.env_id}, got {actions.shape}"
            )
        if actions.dtype.kind != "f":
            raise TypeError(
                f"continuous actions must have a float dtype, got {actions.dtype}"
            )
        # NaN is refused on the Rust side (ValueError naming the env); the box clips the rest.
        return np.ascontiguousarray(actions, dtype=np.float32)
