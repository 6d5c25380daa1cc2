"""How long a population will take on this machine, from a short calibration.

``calibrate(cfg, runs)`` builds the population's trainer (``runs`` runs of ``cfg`` from fresh networks),
times two updates and one evaluation with at most 8 episodes, and keeps the compile time. ``estimate(cfg,
runs)`` turns that into seconds for the whole budget::

    compile + updates x (seconds per update) + evaluations x (seconds per evaluation)

Calibrations are kept in ``~/.cache/medoe/calibration.json`` (beside the compilation cache; with
``MEDOE_CACHE_DIR`` set, in that folder), keyed by the machine (host name, CPU count, JAX backend) and by everything of
the config that decides the speed (environment, algorithm, population size), not by the budget: a rerun, or a
second curriculum with the same stages at another budget, costs nothing to estimate.

Fine-tuning populations are calibrated as the same population from scratch: the behaviour prior and the DoE
classifiers are left out (they add one forward pass of a frozen actor and of a classifier per sample), so
MEDoE and STC + BP stages are underestimated by that much.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import tempfile
import time
from pathlib import Path

from .config import config_hash, to_dict
from .io import write_json
from .runner import TrainConfig

EVAL_EPISODES = 8          # episodes of the calibration's evaluation (scaled to the config's)


def _cache_file() -> Path | None:
    choice = os.environ.get("MEDOE_CACHE_DIR", "")
    if choice.lower() in ("off", "0", "none", "false"):
        return None
    return (Path(choice) if choice else Path.home() / ".cache" / "medoe") / "calibration.json"


def _machine() -> str:
    import jax
    return f"{platform.node()}/{os.cpu_count()}cpu/{jax.default_backend()}"


def speed_key(cfg: TrainConfig, runs: int) -> str:
    """What decides a population's speed: its environment, algorithm, evaluation protocol, device, size."""
    parts = {"env": to_dict(cfg.env), "algo": to_dict(cfg.algo), "device": cfg.device, "runs": runs,
             "greedy": cfg.eval.greedy, "obs_pad_to": cfg.obs_pad_to, "batching": cfg.batching,
             "machine": _machine()}
    return config_hash(parts)[:16]


def calibrate(cfg: TrainConfig, runs: int) -> dict:
    """Seconds: ``compile`` (the trainer's build plus the first update's extra), ``update`` (one update of the
    whole population), ``eval`` (one evaluation of ``cfg.eval.episodes`` episodes); ``steps_per_update``."""
    import jax

    from .trainers import make_trainer
    episodes = min(cfg.eval.episodes, EVAL_EPISODES)
    cal = dataclasses.replace(cfg, seeds=runs, sweep={}, eval=dataclasses.replace(cfg.eval, episodes=episodes))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        trainer = make_trainer(cal, Path(tmp) / "calibration", progress="off")
        build = time.perf_counter() - t0
        states, hp = trainer._fresh_states, trainer._place(trainer.hyper)

        def one_update(states):
            t = time.perf_counter()
            for states, *_ in trainer._advance(states, hp, 0, 1):
                pass
            jax.block_until_ready(states)
            return states, time.perf_counter() - t
        states, first = one_update(states)
        states, second = one_update(states)
        roots = trainer._place(trainer._eval_roots)
        t = time.perf_counter()
        trainer._evaluate(states, hp, roots, 0)
        evaluation = (time.perf_counter() - t) * cfg.eval.episodes / episodes
        spu = trainer.steps_per_update
    return {"compile": build + max(first - second, 0.0), "update": second, "eval": evaluation,
            "steps_per_update": spu}


def calibration(cfg: TrainConfig, runs: int) -> dict:
    """``calibrate``'s result for this machine, from the cache when there."""
    path, key = _cache_file(), speed_key(cfg, runs)
    cache = {}
    if path is not None and path.exists():
        try:
            cache = json.loads(path.read_text())
        except (OSError, ValueError):
            cache = {}
    if key not in cache:
        cache[key] = {**calibrate(cfg, runs), "measured": time.strftime("%Y-%m-%d %H:%M")}
        if path is not None:
            try:
                write_json(path, cache)
            except OSError:
                pass
    return cache[key]


def estimate(cfg: TrainConfig, runs: int) -> float:
    """Estimated seconds for ``runs`` runs of ``cfg``'s whole budget on this machine."""
    c = calibration(cfg, runs)
    updates = math.ceil(cfg.total_steps / c["steps_per_update"])
    every = updates if not cfg.eval.period else max(1, math.ceil(cfg.eval.period / c["steps_per_update"]))
    evaluations = math.ceil(updates / every) + int(cfg.eval.at_start)
    return c["compile"] + updates * c["update"] + evaluations * c["eval"]


def fmt_duration(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600} h {s // 60 % 60:02d} min" if s >= 3600 else f"{s // 60} min {s % 60:02d} s"
