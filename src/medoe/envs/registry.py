"""Environment ids, their preset configs, and ``make_env``.

An environment section in a config names a preset ``id`` and overrides any of its fields::

    env: {id: chainball-11-att, spawn: 8}
    env: {id: "mypkg.tasks:make_target", n_agents: 4}     # any importable callable (envs/imported.py)

Each environment module registers its presets with ``register`` (``envs.spec``); ``EnvConfig`` is the base
class of every environment's config dataclass and resolves the section to the right one.
"""

from __future__ import annotations

from typing import Mapping, NamedTuple

from ..core.config import ConfigError
from . import chainball, football, imported, matrix, overcooked  # noqa: F401  (each registers its presets)
from .spec import _FACTORIES, _PRESETS, EnvConfig, register  # noqa: F401  (register: the modules' way in)


def env_ids() -> dict[str, str]:
    """id -> one-line description."""
    return {k: v[2] for k, v in sorted(_PRESETS.items())}


def env_config(env_id: str, overrides: Mapping | None = None, path: str = "env"):
    """The validated config of preset ``env_id`` with ``overrides`` applied."""
    return EnvConfig._config_from_dict({**(overrides or {}), "id": env_id}, path)


def make_env(cfg: EnvConfig, obs_pad_to: int | None = None):
    """The environment of ``cfg``, its observations zero-padded to ``obs_pad_to`` features where given: a JAX
    environment (``envs.base.PaddedObs`` around it), or for a host-stepped one (VMAS football's vmas backend, a
    PettingZoo ``ParallelEnv``; ``envs.host.is_host_env``, the one place that asks) its task
    (``envs.host.task_of``, which pads its own observations)."""
    from .host import is_host_env, task_of
    if is_host_env(cfg):
        return task_of(cfg, obs_pad_to)
    try:
        factory = _FACTORIES[type(cfg)]
    except KeyError:
        raise ConfigError(f"no environment is registered for config type {type(cfg).__name__}") from None
    env = factory(cfg)
    if obs_pad_to is not None:
        from .base import PaddedObs
        try:
            env = PaddedObs(env, obs_pad_to)
        except ValueError as err:
            raise ConfigError(str(err)) from None
    return env


class DeclaredSpaces(NamedTuple):
    """What an environment's config alone says of its spaces, before it is built (``declared_spaces``): what an
    algorithm config's ``check_env`` reads."""
    name: str
    one_hot_obs: bool
    one_hot_state: bool


def declared_spaces(cfg: EnvConfig) -> DeclaredSpaces | None:
    """The spaces of ``cfg``'s environment where its config alone says them: a preset whose factory is the
    environment's class (Chainball, Overcooked, the matrix game) declares whether its observation and global
    state are one-hot (``obs_pad_to`` keeps one-hot observations one-hot); None where only the built environment
    tells (football, whose factory picks a backend; an import path)."""
    factory = _FACTORIES.get(type(cfg))
    if not isinstance(factory, type) or not hasattr(factory, "one_hot_obs"):
        return None
    return DeclaredSpaces(cfg.id, bool(factory.one_hot_obs), bool(factory.one_hot_state))


def describe(env, env_id: str) -> list[str]:
    """``medoe env describe``'s lines for ``env``: agents, spaces, episode length and ``env.describe()``."""
    lines = [env_id, f"  agents:        {', '.join(env.agents)}",
             f"  observation:   Box({env.obs_low}, {env.obs_high}, ({env.obs_dim},), float32) per agent"
             f"{' (one-hot)' if env.one_hot_obs else ''}",
             f"  global state:  ({env.state_dim},)", f"  actions:       Discrete({env.n_actions}) per agent",
             f"  episode limit: {env.max_steps} steps"]
    for key, value in env.describe().items():
        if isinstance(value, list) and value and isinstance(value[0], str):
            lines += [f"  {key}:"] + [f"    {line}" for line in value]
        else:
            lines.append(f"  {key}: {value}")
    return lines


def export_table(env, env_id: str, path) -> str:
    """Write ``env``'s forward-probability table to ``path`` (``.npy``, atomically); the line that says so."""
    import io
    import numpy as np
    from ..core.io import atomic_write
    table = getattr(env, "table", None)
    if table is None:
        raise ConfigError(f"--export-table: {env_id} has no transition table")
    buf = io.BytesIO()
    np.save(buf, np.asarray(table, np.float64))
    atomic_write(path, buf.getvalue())
    return (f"wrote the forward-probability table, shape {tuple(table.shape)} indexed "
            f"[location 0..{table.shape[0] - 1}, a_1, ..., a_{table.ndim - 1}], to {path}")

