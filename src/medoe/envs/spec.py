"""What every environment module registers with, and the base of their configs: ``EnvConfig``, ``register``
(a preset id: its config class, factory, fields and description) and ``register_ids`` (a family of ids read by
a function of the module that registers it: ``module:callable``, ``envs/imported.py``). The bottom of
``envs``: the environment modules import it and register themselves when imported; ``registry`` (the top of
``envs``, imported with ``medoe.envs``) imports every built-in one, so a config is only ever read after they
have registered, and nothing here calls up."""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping

from ..core.config import ConfigError, build_dataclass

_PRESETS: dict[str, tuple[type, dict, str]] = {}
_FACTORIES: dict[type, Callable[[Any], Any]] = {}
#: (does this id belong to the family, its config from the section): ``register_ids``
_FAMILIES: list[tuple[Callable[[str], bool], Callable[[dict, str], Any]]] = []


@dataclasses.dataclass
class EnvConfig:
    """Base of every environment config. ``id`` selects the preset whose fields the section overrides."""

    id: str = "chainball-11"

    @classmethod
    def _config_from_dict(cls, data: Any, path: str):
        if isinstance(data, str):
            data = {"id": data}
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ConfigError(f"{path}: got {data!r}; expected a mapping with an environment id")
        env_id = data.get("id", cls.id if cls is not EnvConfig else EnvConfig.id)
        for belongs, config_from in _FAMILIES:                  # e.g. module:callable (envs/imported.py)
            if isinstance(env_id, str) and belongs(env_id):
                return config_from(dict(data), path)
        if env_id not in _PRESETS:
            raise ConfigError(f"{path}.id: got {env_id!r}; expected one of "
                              f"{', '.join(sorted(k for k in _PRESETS if ':' not in k))}, or an import path "
                              f"'module:callable'")
        preset_cls, preset, _ = _PRESETS[env_id]
        merged = {**preset, **dict(data), "id": env_id}
        return build_dataclass(preset_cls, merged, path)


def register(env_id: str, config_cls: type, factory: Callable[[Any], Any], preset: dict, doc: str) -> None:
    """A preset ``env_id``: the config class its section builds (``preset`` its fields' values), the factory
    that makes the environment of such a config, and a line of description."""
    _PRESETS[env_id] = (config_cls, dict(preset), doc)
    _FACTORIES[config_cls] = factory


def register_ids(belongs: Callable[[str], bool], config_from: Callable[[dict, str], Any]) -> None:
    """A family of ids that are not presets: ``belongs(id)`` says whether an id is one of them, and
    ``config_from(section, path)`` reads such a section into its config."""
    _FAMILIES.append((belongs, config_from))
