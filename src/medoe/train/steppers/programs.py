"""A population's compiled programs, reused within one process.

Building a population traces, lowers and compiles its programs (the chunk of updates, the evaluation, the
initial state; a host stepper's acting and update functions): seconds on a CPU, most of a short run. A second
trainer of the same population in the same process -- a resume after a stop, a study's rerun, the same run
again from Python -- takes the first one's programs instead. XLA's persistent cache (``core.runtime``) already
skips the compile across processes; this skips the tracing and the lowering too.

What a program is built from, and so the key: the stepper's kind; the environment's class (and those of what it
holds) and the config less the fields that never reach a program (``OUTSIDE``: where results go, when they are
written, the seed, the run's length); the algorithm's config and the run length its programs are built for
(``schedule_updates``); the fine-tuning start's options (``FineTuneStart.algo_options``); the shapes and dtypes
of every table the programs take (hyperparameters, start trees, keys); the number of runs, their slots, the
batching, the block and the devices; JAX's x64 and matmul-precision settings.

Every array a population starts from is an argument of its programs, never a constant in them: the start
trees, the init keys, the evaluation roots and the hyperparameters are passed at each call, so two populations
of one key with other seeds, other sweep values or other zoo teams compute their own numbers
(tests/test_runner.py checks it against a build from nothing). An environment whose behaviour is not a function
of its class and its config (one that reads a file, say) can turn the reuse off: ``MEDOE_PROGRAM_CACHE=off``.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections import OrderedDict
from typing import Any, Callable

import jax

from ...core.config import to_dict

#: config fields no compiled program reads: the name and folders, logging and trackers, checkpoints, when
#: evaluations happen, the seed (it reaches the programs only through the init keys, an argument), the run's
#: length (what of it a program reads is the algorithm's ``schedule_updates``, in the key), the guard
OUTSIDE = ("name", "out_dir", "seed", "total_steps", "log", "checkpoint", "memory_guard", "eval.period",
           "eval.at_start")

SIZE = 8                       # populations kept (least recently used dropped first)

_kept: OrderedDict[tuple, Any] = OrderedDict()
_fresh = 0                     # inside ``compiling()``: build afresh


def enabled() -> bool:
    return os.environ.get("MEDOE_PROGRAM_CACHE", "").lower() not in ("off", "0", "false", "none")


@contextlib.contextmanager
def compiling():
    """Builds inside compile their programs afresh (and keep them): what a measurement of the compile needs
    (``studies.estimate.calibrate``, the benchmarks' ``compile_s``)."""
    global _fresh
    _fresh += 1
    try:
        yield
    finally:
        _fresh -= 1


def _program_config(cfg) -> dict:
    tree = to_dict(cfg)
    for path in OUTSIDE:
        *parents, leaf = path.split(".")
        node = tree
        for p in parents:
            node = node.get(p, {})
        node.pop(leaf, None)
    return tree


def _shapes(tree) -> str:
    leaves, structure = jax.tree_util.tree_flatten(tree)
    return f"{structure}|{[(tuple(x.shape), str(x.dtype)) for x in leaves]}"


def program_key(stepper, tables, layout: tuple) -> tuple:
    """The key of ``stepper``'s programs for ``tables`` (``build.PopulationTables``); ``layout``: how the stepper
    lays the runs out (batching, block, ...)."""
    text = json.dumps({
        "config": _program_config(stepper.cfg), "algo": to_dict(stepper.algo.cfg),
        "start": stepper.start_options,
        "tables": [_shapes(t) for t in tables],
        "schedule": stepper.algo.schedule_updates, "runs": stepper.n_runs, "slots": stepper.padded,
        "layout": list(layout),
        "devices": [str(d) for d in stepper.devices],
        "jax": [bool(jax.config.jax_enable_x64), str(jax.config.jax_default_matmul_precision)],
    }, sort_keys=True, default=str)
    return type(stepper), _classes(stepper.env), text


def _classes(env) -> tuple:
    """The environment's class and the classes of what it holds (a wrapper's ``inner``: a user's env class,
    reloaded in a notebook, is a new class, so a new key)."""
    held = vars(env).values() if hasattr(env, "__dict__") else ()
    return (type(env), *(type(v) for v in held if type(v).__module__ != "builtins"))


def reuse(key: tuple, make: Callable[[], Any]) -> Any:
    """The programs kept under ``key``, else ``make()``'s, kept."""
    if not enabled():
        return make()
    if key in _kept and not _fresh:
        _kept.move_to_end(key)
        return _kept[key]
    programs = make()
    _kept[key] = programs
    while len(_kept) > SIZE:
        _kept.popitem(last=False)
    return programs


def clear() -> None:
    """Forget every kept program (the next build of each population compiles it again)."""
    _kept.clear()


__all__ = ["OUTSIDE", "SIZE", "clear", "compiling", "enabled", "program_key", "reuse"]
