"""A population built for training (``build_population``): the environment and the algorithm, each built once
(for a memory-guarded stepper here, before the memory guard's call; for another by its stepper), the runs,
the stepper that lays them out on the devices, the run slots (the runs, then padding copies of the last one),
what each slot starts from (``PopulationTables``) and the stepper's compiled programs and fresh state."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..algos import make_algo
from ..algos.medoe import FineTuneStart
from ..envs.build import build_env
from .config import RunSpec, TrainConfig, population
from .memory_guard import guard_memory, population_size


def algo_config(cfg: TrainConfig, keep_experience: bool):
    """The algorithm config a population trains: ``cfg.algo.for_population`` (PPO drops its experience buffer
    unless it is kept: the curriculum's source runs)."""
    return cfg.algo.for_population(keep_experience)


class PopulationTables(NamedTuple):
    """Per run slot (padding included), what the stepper starts from: the hyperparameters (``algo.Hyper`` of
    arrays [slots]), the start trees (fine-tuning: ``FineTuneStart.state_tree`` in slot order; else None), the
    init keys and the evaluation key roots."""
    hyper: Any
    start: Any
    init_keys: np.ndarray
    eval_roots: np.ndarray


def population_tables(algo, specs: list[RunSpec], start: FineTuneStart | None) -> PopulationTables:
    hyper = algo.Hyper(**{f: np.array([r.hyper.get(f, algo.hyper_default(f)) for r in specs], np.float32)
                          for f in algo.hyper_paths})
    trees = None
    if start is not None:
        order = np.array([r.index for r in specs])
        trees = jax.tree_util.tree_map(lambda x: np.asarray(x)[order], start.state_tree())
    roots = jax.vmap(jax.random.PRNGKey)(jnp.array([r.seed for r in specs], jnp.uint32))
    init_keys = np.asarray(jax.vmap(lambda k: jax.random.fold_in(k, 0))(roots))
    eval_roots = np.asarray(jax.vmap(lambda k: jax.random.fold_in(k, 1))(roots))
    return PopulationTables(hyper, trees, init_keys, eval_roots)


def slot_specs(runs: list[RunSpec], slots: int) -> list[RunSpec]:
    """The run of each of ``slots`` run slots: the runs, then copies of the last one (the padding)."""
    return runs + [runs[-1]] * (slots - len(runs))


class BuiltPopulation(NamedTuple):
    """A population ready to train: its runs, its stepper (``stepper.env``, ``stepper.algo``: the environment
    and the algorithm), the env's return bounds (None: returns are not normalised), the slots' tables, the
    compiled programs' fresh state, the names of an update's statistics, and the memory guard's estimate (None:
    the stepper is not memory-guarded)."""
    runs: list[RunSpec]
    stepper: Any
    bounds: Any
    tables: PopulationTables
    fresh_states: Any
    stat_names: list[str]
    memory_estimate: Any


def build_population(cfg: TrainConfig, stepper_class: type, runs: list[RunSpec] | None, start: FineTuneStart | None,
                     keep_experience: bool, env=None) -> BuiltPopulation:
    """The population of ``runs`` (None: ``population(cfg)``) built with ``stepper_class`` (compiled);
    ``start``: the fine-tuning start, or None; ``env``: the environment, when the caller has built it already.
    A memory-guarded population is refused before anything is built for its runs (their specs included)."""
    algo_cfg = algo_config(cfg, keep_experience)
    algo = estimate = None
    if stepper_class.memory_guarded:     # the env and algorithm the estimate measures are those that train
        n_runs = population_size(cfg, runs)
        env = env if env is not None else build_env(cfg)
        algo = make_algo(algo_cfg, env, start, cfg.total_steps)
        estimate = guard_memory(cfg, n_runs, runs is None, start, algo, env)
    runs = runs if runs is not None else population(cfg)
    # (a stepper that is not memory-guarded, host-stepped on a host task, builds both itself: algo None)
    stepper = stepper_class(cfg, runs, start, algo_cfg, env, algo=algo)
    stepper.algo.check_runs([r.hyper for r in runs], start)
    bounds = stepper.env.return_bounds()
    tables = population_tables(stepper.algo, slot_specs(runs, stepper.padded), start)
    fresh_states, stat_names = stepper.build(tables)
    return BuiltPopulation(runs, stepper, bounds, tables, fresh_states, stat_names, estimate)


__all__ = ["BuiltPopulation", "PopulationTables", "algo_config", "build_population", "population_tables",
           "slot_specs"]
