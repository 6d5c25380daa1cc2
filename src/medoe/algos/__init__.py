"""Learning algorithms: PPO (IPPO / MAPPO, with the optional MEDoE modulation) and QMIX.

An ``algo:`` config section is resolved by its ``name`` to the algorithm's config dataclass. Every algorithm
object offers the runner the same interface: ``init(key, start)``, ``train_step(state, hp)``,
``evaluate(actor_params, hp, key, episodes, greedy, temperature)``, ``steps_per_update``, ``Hyper`` (the
per-run hyperparameters) with ``hyper_paths``, ``hyper_default(name)`` and ``default_hyper()``,
``policy_temperature(hp)`` and ``matmul_free``; its state has ``params["actor"]`` (what acts) and ``episodes``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from ..core.config import ConfigError, build_dataclass

#: algo.name -> (module, config class)
_NAMES = {"ippo": ("ppo", "PPOConfig"), "mappo": ("ppo", "PPOConfig"), "qmix": ("qmix", "QMIXConfig")}


def config_class(name: str) -> type:
    import importlib
    module, cls = _NAMES[name]
    return getattr(importlib.import_module(f"{__name__}.{module}"), cls)


@dataclasses.dataclass
class AlgoConfig:
    """An ``algo:`` section; its ``name`` picks the algorithm and so the dataclass the section builds."""

    name: str = "ippo"

    @classmethod
    def _config_from_dict(cls, data: Any, path: str):
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise ConfigError(f"{path}: got {data!r}; expected a mapping with an algorithm name")
        name = data.get("name", "ippo")
        if name not in _NAMES:
            raise ConfigError(f"{path}.name: got {name!r}; expected one of {', '.join(_NAMES)}")
        return build_dataclass(config_class(name), data, path)


def hyper_paths(name: str) -> dict[str, str]:
    """The per-run hyperparameters of algorithm ``name``: name -> dotted path inside its config."""
    import importlib
    return importlib.import_module(f"{__name__}.{_NAMES[name][0]}").HYPER_PATHS


def make_algo(cfg, env, **kwargs):
    """The algorithm object for config ``cfg`` (a PPOConfig or QMIXConfig) on ``env``. Keyword arguments
    (fine-tuning pieces: ``prior``, ``doe``, ``doe_hidden``) are PPO's only."""
    if cfg.name == "qmix":
        from .qmix import QMIX
        used = [k for k in ("prior", "doe") if kwargs.get(k)]
        if used:
            raise ConfigError(f"algo.name: got 'qmix' with {', '.join(used)}; fine-tuning from the zoo uses 'ippo'")
        return QMIX(cfg, env)
    from .ppo import PPO
    return PPO(cfg, env, **kwargs)
