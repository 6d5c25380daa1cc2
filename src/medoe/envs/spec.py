"""What every environment module registers with, and the base of their configs: ``EnvConfig`` and
``register``. The bottom of ``envs``: the environment modules import it, and ``registry`` (the top of
``envs``) loads them and fills ``_HOOKS`` (loading the built-in environments, reading a ``module:callable``
id), so that no import goes round a circle."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping

from ..core.config import ConfigError, build_dataclass

#: set by ``registry`` when ``medoe.envs`` is imported (always before a config is read)
_HOOKS: dict[str, Callable] = {}

_PRESETS: dict[str, tuple[type, dict, str]] = {}
_FACTORIES: dict[type, Callable[[Any], Any]] = {}


@dataclasses.dataclass
class EnvConfig:
    """Base of every environment config. ``id`` selects the preset whose fields the section overrides."""

    id: str = "chainball-11"

    @classmethod
    def _config_from_dict(cls, data: Any, path: str):
        _HOOKS["load"]()
        if isinstance(data, str):
            data = {"id": data}
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ConfigError(f"{path}: got {data!r}; expected a mapping with an environment id")
        env_id = data.get("id", cls.id if cls is not EnvConfig else EnvConfig.id)
        if isinstance(env_id, str) and ":" in env_id:          # module:callable (envs/imported.py)
            return _HOOKS["import_path"](dict(data), path)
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
