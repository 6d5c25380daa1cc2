"""Which loop trains a config: ``make_trainer``.

A JAX environment (Chainball, Overcooked, the matrix game) trains with ``runner.Trainer``: the rollout compiled
into the update. A host environment (VMAS football) trains with ``host_runner.HostTrainer`` (PPO) or
``host_runner.HostQMIXTrainer`` (QMIX): the environments stepped from Python, the algorithm's acting,
evaluation and update functions compiled. Both loops call the same functions of the algorithm.
"""

from __future__ import annotations

from .runner import TrainConfig


def is_host_config(cfg: TrainConfig) -> bool:
    from ..envs.host import is_host_env
    return is_host_env(cfg.env)


def make_trainer(cfg: TrainConfig, out, **kwargs):
    """The trainer for ``cfg``; keyword arguments are the Trainer's (``resume``, ``progress``, ``runs``,
    ``start``, ...)."""
    if is_host_config(cfg):
        from .host_runner import HostQMIXTrainer, HostTrainer
        cls = HostQMIXTrainer if cfg.algo.name == "qmix" else HostTrainer
        return cls(cfg, out, **kwargs)
    from .runner import Trainer
    return Trainer(cfg, out, **kwargs)


__all__ = ["make_trainer", "is_host_config"]
