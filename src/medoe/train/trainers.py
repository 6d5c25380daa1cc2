"""Which stepper trains a config: ``make_trainer``, and the trainers by name.

A JAX environment (Chainball, Overcooked, VMAS football, the matrix game) trains with ``steppers.compiled``: the
rollout compiled into the update. A host environment (VMAS football's vmas backend, PettingZoo; ``envs.host``)
trains with ``steppers.host.HostStepper``, whatever the algorithm: the environments stepped from Python, the
algorithm's acting, collecting, evaluation and update functions compiled (its ``HostCollector``). Both are driven
by the one ``loop.PopulationTrainer``, and call the same functions of the algorithm. The choice is the
environment's alone: no algorithm is named here.
"""

from __future__ import annotations

from pathlib import Path

from ..envs.host import is_host_env
from .config import TrainConfig
from .loop import PopulationTrainer
from .steppers.compiled import CompiledStepper


def is_host_config(cfg: TrainConfig) -> bool:
    """Whether ``cfg``'s environment is stepped from Python (``envs.host.is_host_env`` of ``cfg.env``)."""
    return is_host_env(cfg.env)


def stepper_for(cfg: TrainConfig) -> type:
    """The stepper class of ``cfg``: compiled for JAX environments, host-stepped otherwise."""
    if is_host_env(cfg.env):
        from .steppers.host import HostStepper
        return HostStepper
    return CompiledStepper


def make_trainer(cfg: TrainConfig, out, **kwargs) -> PopulationTrainer:
    """The trainer of ``cfg`` writing to ``out``; keyword arguments are ``PopulationTrainer``'s (``resume``,
    ``progress``, ``runs``, ``start``, ``keep_experience``, ``artefacts``, and ``env``: the environment, when the
    caller has built it already)."""
    return PopulationTrainer(cfg, out, stepper_for(cfg), **kwargs)


class Trainer(PopulationTrainer):
    """A population on a JAX environment (``steppers.compiled``)."""

    def __init__(self, cfg: TrainConfig, out: str | Path, **kwargs):
        super().__init__(cfg, out, CompiledStepper, **kwargs)


class HostTrainer(PopulationTrainer):
    """A population of any algorithm on a host environment (``steppers.host.HostStepper``)."""

    def __init__(self, cfg: TrainConfig, out: str | Path, **kwargs):
        from .steppers.host import HostStepper
        super().__init__(cfg, out, HostStepper, **kwargs)


__all__ = ["make_trainer", "stepper_for", "is_host_config", "Trainer", "HostTrainer"]
