"""Learning algorithms: PPO (IPPO / MAPPO, with the optional MEDoE modulation) and QMIX.

Each implements the ``protocol.Algorithm`` protocol, and its config class the ``protocol.AlgorithmConfig``
one: every caller (the trainer and its steppers, the API, the analyses) builds an algorithm with ``make_algo``
and asks it (or its config) what it needs, never its class or its name. An ``algo:`` config section is
resolved by its ``name`` to the config class that lists it in ``names``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from ..core.config import ConfigError, build_dataclass
from .medoe import FineTunePieces
from .ppo import PPOConfig
from .protocol import Algorithm, AlgorithmConfig
from .qmix import QMIXConfig

#: the algorithms' config classes; each lists the ``algo.name`` values it configures (``names``)
CONFIGS: tuple[type, ...] = (PPOConfig, QMIXConfig)
_BY_NAME = {name: cls for cls in CONFIGS for name in cls.names}


def config_class(name: str) -> type:
    """The config class of ``algo.name`` ``name``."""
    return _BY_NAME[name]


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
        if name not in _BY_NAME:
            raise ConfigError(f"{path}.name: got {name!r}; expected one of {', '.join(_BY_NAME)}")
        return build_dataclass(config_class(name), data, path)


def hyper_paths(name: str) -> Mapping[str, str]:
    """The per-run hyperparameters of algorithm ``name``: name -> dotted path inside its config."""
    return config_class(name).hyper_paths


def make_algo(cfg: AlgorithmConfig, env, start=None, total_steps: int | None = None,
              pieces: FineTunePieces | None = None) -> Algorithm:
    """The algorithm ``cfg`` configures (``cfg.algorithm``) on ``env`` (refused, in one line, where it cannot learn
    on it: ``cfg.check_env``); ``start`` (the population's ``medoe.FineTuneStart``, for an algorithm that
    ``fine_tunes``) says which fine-tuning pieces its runs carry, or ``pieces`` says it without their arrays
    (an analysis of a fine-tuned run); ``total_steps`` (the run's env steps) is what PPO's ``anneal_lr`` anneals
    over."""
    cfg.check_env(env)
    if pieces is None and start is not None:
        pieces = start.pieces()
    if not cfg.fine_tunes:
        if pieces is not None:
            raise ConfigError(f"algo.name: got {cfg.name!r} for fine-tuning; {cfg.algorithm.__name__} is a "
                              f"from-scratch baseline (fine-tuning from the zoo uses 'ippo')")
        return cfg.algorithm(cfg, env)
    return cfg.algorithm(cfg, env, total_steps=total_steps, **({} if pieces is None else pieces._asdict()))


def eval_temperature(algo: Algorithm, temperature: float | None, hp):
    """The sampling temperature of evaluation: the config's ``eval.temperature`` when given, else the learned
    policy's (``algo.policy_temperature``: T_base for MEDoE's runs)."""
    import jax.numpy as jnp
    return algo.policy_temperature(hp) if temperature is None else jnp.float32(temperature)


def run_eval_temperatures(algo: Algorithm, temperature: float | None, hypers: list[dict]):
    """``eval_temperature`` of each run of a population from its per-run hyperparameters (``hypers``: the
    ``hyper`` of each run in ``population.json``), as float32 numbers: what the trainer evaluated it at."""
    import numpy as np
    return np.array([np.float32(eval_temperature(algo, temperature, algo.Hyper.from_config(algo.cfg, **h)))
                     for h in hypers], np.float32)



__all__ = ["Algorithm", "AlgorithmConfig", "AlgoConfig", "CONFIGS", "FineTunePieces", "config_class", "hyper_paths",
           "make_algo", "eval_temperature", "run_eval_temperatures"]
