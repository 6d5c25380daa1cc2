"""Environment ids, their preset configs, and ``make_env``.

An environment section in a config names a preset ``id`` and overrides any of its fields::

    env: {id: chainball-11-att, spawn: 8}
    env: {id: "mypkg.tasks:make_target", n_agents: 4}     # any importable callable (envs/imported.py)

Each environment module registers its presets with ``register``; ``EnvConfig`` is the base class of every
environment's config dataclass and resolves the section to the right one.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping

from ..config import ConfigError, build_dataclass

_PRESETS: dict[str, tuple[type, dict, str]] = {}
_FACTORIES: dict[type, Callable[[Any], Any]] = {}


@dataclasses.dataclass
class EnvConfig:
    """Base of every environment config. ``id`` selects the preset whose fields the section overrides."""

    id: str = "chainball-11"

    @classmethod
    def _config_from_dict(cls, data: Any, path: str):
        _load_builtin()
        if isinstance(data, str):
            data = {"id": data}
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ConfigError(f"{path}: got {data!r}; expected a mapping with an environment id")
        env_id = data.get("id", cls.id if cls is not EnvConfig else EnvConfig.id)
        if isinstance(env_id, str) and ":" in env_id:          # module:callable (envs/imported.py)
            from .imported import config_from
            return config_from(dict(data), path)
        if env_id not in _PRESETS:
            raise ConfigError(f"{path}.id: got {env_id!r}; expected one of "
                              f"{', '.join(sorted(k for k in _PRESETS if ':' not in k))}, or an import path "
                              f"'module:callable'")
        preset_cls, preset, _ = _PRESETS[env_id]
        merged = {**preset, **dict(data), "id": env_id}
        return build_dataclass(preset_cls, merged, path)


def register(env_id: str, config_cls: type, factory: Callable[[Any], Any], preset: dict, doc: str) -> None:
    _PRESETS[env_id] = (config_cls, dict(preset), doc)
    _FACTORIES[config_cls] = factory


def env_ids() -> dict[str, str]:
    """id -> one-line description."""
    _load_builtin()
    return {k: v[2] for k, v in sorted(_PRESETS.items())}


def env_config(env_id: str, overrides: Mapping | None = None, path: str = "env"):
    """The validated config of preset ``env_id`` with ``overrides`` applied."""
    _load_builtin()
    return EnvConfig._config_from_dict({**(overrides or {}), "id": env_id}, path)


def make_env(cfg: EnvConfig):
    _load_builtin()
    try:
        factory = _FACTORIES[type(cfg)]
    except KeyError:
        raise ConfigError(f"no environment is registered for config type {type(cfg).__name__}") from None
    return factory(cfg)


def _load_builtin() -> None:
    from . import chainball  # noqa: F401  (registers its presets)
    from . import overcooked  # noqa: F401
    from . import matrix  # noqa: F401
    from . import football  # noqa: F401  (config only; torch and vmas load when an env is made)
    from . import imported  # noqa: F401  (module:callable ids)
