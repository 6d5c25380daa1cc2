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

#: algo.name -> (module, config class, algorithm class). Each config class declares what its algorithm needs
#: (``replay``, ``fine_tunes``, ``centralised_critic``, ``exploration_anneal_steps``): callers ask it, not the name
_NAMES = {"ippo": ("ppo", "PPOConfig", "PPO"), "mappo": ("ppo", "PPOConfig", "PPO"),
          "qmix": ("qmix", "QMIXConfig", "QMIX")}


def config_class(name: str) -> type:
    import importlib
    module, cls, _ = _NAMES[name]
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


def make_algo(cfg, env, start=None, total_steps: int | None = None):
    """The algorithm object for config ``cfg`` (a PPOConfig or QMIXConfig) on ``env``; ``start``
    (``medoe.FineTuneStart``, PPO only) says which fine-tuning pieces its runs carry; ``total_steps`` (the
    run's env steps) is what PPO's ``anneal_lr`` anneals over."""
    import importlib
    module, _, cls = _NAMES[cfg.name]
    algo = getattr(importlib.import_module(f"{__name__}.{module}"), cls)
    if not cfg.fine_tunes:
        if start is not None:
            raise ConfigError(f"algo.name: got {cfg.name!r} for fine-tuning; {cls} is a from-scratch baseline "
                              f"(fine-tuning from the zoo uses 'ippo')")
        return algo(cfg, env)
    return algo(cfg, env, total_steps=total_steps, **({} if start is None else start.algo_options()))


def eval_temperature(algo, temperature: float | None, hp):
    """The sampling temperature of evaluation: the config's ``eval.temperature`` when given, else the learned
    policy's (``algo.policy_temperature``: T_base for MEDoE's runs)."""
    import jax.numpy as jnp
    return algo.policy_temperature(hp) if temperature is None else jnp.float32(temperature)


def run_eval_temperatures(algo, temperature: float | None, hypers: list[dict]):
    """``eval_temperature`` of each run of a population from its per-run hyperparameters (``hypers``: the
    ``hyper`` of each run in ``population.json``), as float32 numbers: what the trainer evaluated it at."""
    import numpy as np
    return np.array([np.float32(eval_temperature(algo, temperature, algo.Hyper.from_config(algo.cfg, **h)))
                     for h in hypers], np.float32)

