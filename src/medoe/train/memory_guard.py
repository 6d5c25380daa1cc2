"""The memory guard's call for a population, before anything is built for its runs (their specs included): its
size (``population_size``), and its estimated peak memory checked against what is available (``guard_memory``;
the estimate and the refusal are ``train.memory``'s)."""

from __future__ import annotations

import jax
import numpy as np

from . import memory
from .config import RunSpec, TrainConfig, sweep_points
from .devices import resolve_batching, resolve_block, select_devices


def population_size(cfg: TrainConfig, runs: list[RunSpec] | None) -> int:
    """The runs of a population: those given (fine-tuning), else every sweep point's ``seeds``."""
    return len(runs) if runs is not None else len(sweep_points(cfg)) * cfg.seeds


def concurrent_runs(cfg: TrainConfig, algo, n_runs: int) -> tuple[str, int]:
    """(The platform the population trains on, how many of its ``n_runs`` runs compute an update at once: all of
    them under ``vmap``, a block under ``blocks``, one under ``loop``)."""
    platform = select_devices(cfg)[0].platform
    batching = resolve_batching(cfg, algo, platform)
    return platform, {"vmap": n_runs, "blocks": min(n_runs, resolve_block(cfg, batching) or 1)}.get(batching, 1)


def guard_memory(cfg: TrainConfig, n_runs: int, of_config: bool, start, algo, env) -> memory.Estimate:
    """Refuse a population of ``n_runs`` runs of ``algo`` on ``env`` (``start``: its fine-tuning start, or None)
    whose estimated peak memory exceeds what is available (``memory_guard: false``: only one above the
    machine's whole memory); ``of_config``: its runs are the config's (the refusal names its ``seeds``), not
    given. Returns the estimate."""
    platform, concurrent = concurrent_runs(cfg, algo, n_runs)
    first = None if start is None else jax.tree_util.tree_map(
        lambda x: jax.ShapeDtypeStruct(np.shape(x)[1:], np.asarray(x).dtype), start.state_tree())
    est = memory.estimate(algo, env, first, n_runs, concurrent)
    memory.check(est, memory.available_bytes(platform), cfg.seeds, max(1, n_runs // cfg.seeds),
                 f"seeds={cfg.seeds}" if of_config else f"{n_runs:,} runs", force=not cfg.memory_guard)
    return est


__all__ = ["concurrent_runs", "guard_memory", "population_size"]
