"""vec-train's batched Acrobot-v1 and LunarLander-v3 environments from Python.

    import vec_train
    envs = vec_train.make_vec("Acrobot-v1", num_envs=4096, seed=0)
    obs, info = envs.reset()
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())

Importing the package also registers ``vec_train/<env id>`` with Gymnasium, so
``gymnasium.make_vec("vec_train/Acrobot-v1", num_envs=4096)`` gives the same env (or, without
importing first, ``gymnasium.make_vec("vec_train:vec_train/Acrobot-v1", num_envs=4096)``).
"""

from __future__ import annotations

from typing import Any

from . import _vec_train
from .vector import VecTrainEnv

__all__ = ["VecTrainEnv", "make_vec", "KNOWN_ENVS"]

KNOWN_ENVS = tuple(_vec_train.KNOWN_ENVS)


def make_vec(
    env_id: str,
    num_envs: int,
    seed: int | None = None,
    backend: str = "cpu",
    **options: Any,
) -> VecTrainEnv:
    """A ``gymnasium.vector.VectorEnv`` of ``num_envs`` instances of ``env_id`` (see
    :class:`VecTrainEnv` for the options)."""
    return VecTrainEnv(env_id, num_envs, seed=seed, backend=backend, **options)


def _gymnasium_vector_entry_point(env_id: str):
    def create(num_envs: int = 1, **kwargs: Any) -> VecTrainEnv:
        return VecTrainEnv(env_id, num_envs, **kwargs)

    return create


def _register() -> None:
    import gymnasium

    for env_id in KNOWN_ENVS:
        name = f"vec_train/{env_id}"
        if name not in gymnasium.registry:
            gymnasium.register(
                id=name,
                entry_point=None,
                vector_entry_point=_gymnasium_vector_entry_point(env_id),
            )


_register()
