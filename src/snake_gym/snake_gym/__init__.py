"""Learning on the wheeled snake (no ROS): the Gymnasium environment and its layouts.

Importing the package registers the environment's id :data:`ENV_ID`
(``snake_suite/WheeledSnake-v0``) with Gymnasium, so that::

    import gymnasium
    import snake_gym  # noqa: F401  (registers the id)
    env = gymnasium.make("snake_suite/WheeledSnake-v0", n_links=10,
                         contact_models=("exact", "coulomb"), mu_range=(0.3, 2.0))

or, without the import, ``gymnasium.make("snake_gym:snake_suite/WheeledSnake-v0", ...)``
(Gymnasium imports the module before the ``:``; Gymnasium 1.x no longer loads plugin
packages from entry points). The registered step limit is that of the default config
(``EnvConfig().max_episode_steps``, 10 s); :func:`make` passes the limit of the config given.
Layouts: :mod:`snake_gym.layout`; the env: :mod:`snake_gym.env`.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from .layout import EnvConfig

__all__ = ["ENV_ID", "make"]

#: The id of :class:`snake_gym.env.WheeledSnakeEnv` in Gymnasium's registry.
ENV_ID = "snake_suite/WheeledSnake-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="snake_gym.env:WheeledSnakeEnv",
                       vector_entry_point="snake_gym.batched:WheeledSnakeVectorEnv",
                       max_episode_steps=EnvConfig().max_episode_steps)


def make(config: EnvConfig | None = None, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make(ENV_ID, ...)`` with the step limit of the config: ``config`` and the
    EnvConfig fields among ``kwargs`` give the env's settings (:func:`snake_gym.env.env_config`),
    the other ``kwargs`` go to ``gymnasium.make`` (``disable_env_checker=True``, ...)."""
    from .env import env_config

    fields = {k: kwargs.pop(k) for k in list(kwargs) if k in EnvConfig.__dataclass_fields__}
    cfg = env_config(config, **fields)
    kwargs.setdefault("max_episode_steps", cfg.max_episode_steps)
    return gymnasium.make(ENV_ID, config=cfg, **kwargs)
