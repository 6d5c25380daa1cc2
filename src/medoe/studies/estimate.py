"""How long a population will take on this machine, from a short calibration.

``calibrate(cfg, runs)`` builds the population's trainer (``runs`` runs of ``cfg`` from fresh networks),
times two updates and an evaluation with at most 32 episodes (scaled to the config's; a second one when the
first took 0.5 to 5 s, so that its compile counts once), and keeps the compile time. ``estimate(cfg, runs)`` turns that into seconds for the whole budget::

    compile + updates x (seconds per update) + evaluations x (seconds per evaluation)

Calibrations are kept in ``~/.cache/medoe/calibration.json`` (beside the compilation cache; with
``MEDOE_CACHE_DIR`` set, in that folder), keyed by the machine (host name, CPU count, JAX backend) and by everything of
the config that decides the speed (environment, algorithm, population size), not by the budget: a rerun, or a
second curriculum with the same stages at another budget, costs nothing to estimate.

A plan of many populations is estimated by ``Estimator`` under one calibration budget (``MEDOE_CALIBRATION_S``,
default 30 s; each calibration is mostly the trainer's compile, tens of seconds on a 2-core CPU): one population
per (environment, algorithm) first, the heaviest first, then the rest while time is left; a population left
uncalibrated is extrapolated only from a calibrated one that differs from it in the population size alone (the
same environment, learner and network shapes: ``_kin``; times per update and per evaluation scaled to the runs,
``scales``), or left unestimated, and the plan says which and how many env steps that leaves out.
Host-stepped populations (VMAS football's vmas backend), whose updates cost seconds per run, are timed at one run
per CPU and scaled by ``HOST_EXPONENTS`` (measured: one simulator batch costs less per environment the larger it
is).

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

from ..core.config import config_hash, to_dict
from ..core.io import write_json
from ..train.config import TrainConfig
from ..train.steppers import programs

EVAL_EPISODES = 32         # at most this many episodes in the calibration's evaluation (scaled to the
                           # config's): evaluation episodes run side by side, so fewer would mostly
                           # time the per-step overhead and, scaled, overstate the evaluation
CALIBRATION_S = 30.0       # a plan's calibration budget (MEDOE_CALIBRATION_S)
CALIBRATION_VERSION = 4    # in the cache key: entries measured another way are not reused


def _cache_file() -> Path | None:
    choice = os.environ.get("MEDOE_CACHE_DIR", "")
    if choice.lower() in ("off", "0", "none", "false"):
        return None
    return (Path(choice) if choice else Path.home() / ".cache" / "medoe") / "calibration.json"


def _machine() -> str:
    import jax
    return f"{platform.node()}/{os.cpu_count()}cpu/{jax.default_backend()}"


def _speed_parts(cfg: TrainConfig) -> dict:
    """Everything of ``cfg`` that decides its speed but the population's size."""
    return {"env": to_dict(cfg.env), "algo": to_dict(cfg.algo), "device": cfg.device, "greedy": cfg.eval.greedy,
            "obs_pad_to": cfg.obs_pad_to, "batching": cfg.batching, "block_size": cfg.block_size,
            "machine": _machine(), "calibration": CALIBRATION_VERSION}


def speed_key(cfg: TrainConfig, runs: int) -> str:
    """What decides a population's speed: its environment, algorithm, evaluation protocol, device, size."""
    return config_hash({**_speed_parts(cfg), "runs": runs})[:16]


def _kind(cfg: TrainConfig) -> str:
    """Everything of ``speed_key`` but the runs, as a hash."""
    return config_hash(_speed_parts(cfg))[:16]


def _kin(cfg: TrainConfig) -> dict:
    """What an extrapolation may borrow from: a timing of the same machine, environment, learner and network
    shapes (``kind``: everything of ``speed_key`` but the runs), so that only the population size differs and
    ``scales`` applies; the names beside it are for the plan's lines."""
    return {"machine": _machine(), "algo": cfg.algo.name, "device": cfg.device, "env": cfg.env.id,
            "kind": _kind(cfg)}


def calibration_budget() -> float:
    """Seconds a plan may spend calibrating: ``MEDOE_CALIBRATION_S`` (default 30; 0: only cached timings)."""
    from ..core.config import ConfigError
    raw = os.environ.get("MEDOE_CALIBRATION_S", "")
    if not raw:
        return CALIBRATION_S
    try:
        value = float(raw)
    except ValueError:
        value = -1.0
    if not value >= 0:
        raise ConfigError(f"MEDOE_CALIBRATION_S: got {raw!r}; expected seconds, a number >= 0 (default "
                          f"{CALIBRATION_S:g})")
    return value


@dataclasses.dataclass
class Timing:
    """What ``calibrate`` measures, in seconds: ``compile`` (the trainer's build plus the first update's and
    evaluation's extra), ``update`` (one update of the whole population), ``eval`` (one evaluation of
    ``cfg.eval.episodes`` episodes); and the env steps of one update."""
    compile: float
    update: float
    eval: float
    steps_per_update: int


@dataclasses.dataclass
class Calibration(Timing):
    """A ``Timing`` as the cache keeps it: when, how long it took, the load and CPUs it ran under, the runs
    timed, and ``_kin`` (what an extrapolation may borrow it for)."""
    measured: str = ""
    wall: float = 0.0
    load: float | None = None
    cpus: int | None = None
    runs: int = 1
    kin: dict = dataclasses.field(default_factory=dict)

    @classmethod
    def from_json(cls, data) -> "Calibration | None":
        """A cache entry; None for one this version cannot read (written by another, or damaged)."""
        names = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(data, dict) or not names <= set(data) or not isinstance(data.get("kin"), dict):
            return None
        return cls(**{k: data[k] for k in names})


def calibrate(cfg: TrainConfig, runs: int) -> Timing:
    """The population's ``Timing`` on this machine."""
    import jax

    from ..train.trainers import make_trainer
    episodes = min(cfg.eval.episodes, EVAL_EPISODES)
    cal = dataclasses.replace(cfg, seeds=runs, sweep={}, eval=dataclasses.replace(cfg.eval, episodes=episodes))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with programs.compiling():       # the compile a fresh process pays, not a kept program's reuse
            trainer = make_trainer(cal, Path(tmp) / "calibration", progress="off")
        build = time.perf_counter() - t0
        stepper = trainer.stepper
        states, hp = trainer.fresh_states, stepper.place(trainer.tables.hyper)

        def one_update(states):
            t = time.perf_counter()
            for states, *_ in stepper.advance(states, hp, 0, 1):
                pass
            jax.block_until_ready(states)
            return states, time.perf_counter() - t
        states, first = one_update(states)
        states, second = one_update(states)
        roots = stepper.place(trainer.tables.eval_roots)

        def one_evaluation():
            t = time.perf_counter()
            stepper.evaluate(states, hp, roots, 0)
            return time.perf_counter() - t
        first_eval = second_eval = one_evaluation()
        if 0.5 < first_eval < 5.0:   # its compile counted once; a long one (a host loop's 1,024 steps) is mostly
            second_eval = min(one_evaluation(), first_eval)         # stepping, and a second would double it
        evaluation = second_eval * cfg.eval.episodes / episodes
        spu = trainer.steps_per_update
    return Timing(compile=build + max(first - second, 0.0) + first_eval - second_eval, update=second,
                  eval=evaluation, steps_per_update=spu)


def _read_cache() -> dict:
    path = _cache_file()
    if path is not None and path.exists():
        try:
            cache = json.loads(path.read_text())
            return cache if isinstance(cache, dict) else {}
        except (OSError, ValueError):
            return {}
    return {}


def _write_cache(cache: dict) -> None:
    path = _cache_file()
    if path is not None:
        try:
            write_json(path, cache)
        except OSError:
            pass


def calibrate_within(cfg: TrainConfig, runs: int, limit_s: float | None) -> Timing | None:
    """``calibrate``, given at most ``limit_s`` seconds: in a process of its own (``python -m
    medoe.studies.estimate``), ended when the time is up (None: not timed). A compile cannot be stopped
    part-way inside a process, and most of a calibration is the compile. ``limit_s`` None: in this process,
    with no limit."""
    if limit_s is None:
        return calibrate(cfg, runs)
    import subprocess
    import sys

    from ..core.config import dump_yaml
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / "config.yaml"
        config.write_text(dump_yaml(cfg))
        try:
            done = subprocess.run([sys.executable, "-m", "medoe.studies.estimate", str(config), str(runs)],
                                  capture_output=True, text=True, timeout=max(limit_s, 0.0))
        except subprocess.TimeoutExpired:
            return None
    if done.returncode != 0:
        raise RuntimeError(f"calibrating {cfg.name} ({runs} runs) failed:\n{done.stderr[-3000:]}")
    return Timing(**json.loads(done.stdout.strip().splitlines()[-1]))


def _measure(cfg: TrainConfig, runs: int, limit_s: float | None = None) -> Calibration | None:
    """``calibrate_within`` with what the cache keeps beside it (when, the load, what it can stand in for);
    None when it did not finish within ``limit_s``."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    t = time.perf_counter()
    timing = calibrate_within(cfg, runs, limit_s)
    if timing is None:
        return None
    return Calibration(**dataclasses.asdict(timing), measured=time.strftime("%Y-%m-%d %H:%M"),
                       wall=time.perf_counter() - t, load=load, cpus=os.cpu_count(), runs=runs, kin=_kin(cfg))


def calibration(cfg: TrainConfig, runs: int) -> Calibration:
    """``calibrate``'s result for this machine, from the cache when there."""
    cache, key = _read_cache(), speed_key(cfg, runs)
    found = Calibration.from_json(cache.get(key))
    if found is None:
        found = _measure(cfg, runs)
        cache[key] = dataclasses.asdict(found)
        _write_cache(cache)
    return found


#: Host-stepped populations (VMAS football's vmas backend): how update and evaluation times grow with the runs, as
#: (runs / timed runs) ** exponent. One simulator steps every run's environments in one batch, which costs less
#: per environment the more there are: on the idle 2-core machine 12 target runs trained at 17.0k env-steps/s
#: with 36 s per evaluation, 2 runs at 10.0k with 24 s (benchmarks/README.md, football quick): 0.7 and 0.25.
HOST_EXPONENTS = (0.7, 0.25)


def on_accelerator(cfg: TrainConfig) -> bool:
    """Whether ``cfg`` trains on a GPU (or another accelerator): ``device: gpu``, or ``auto`` where JAX's
    default backend is not the CPU."""
    if cfg.device == "cpu":
        return False
    import jax
    return cfg.device == "gpu" or jax.default_backend() != "cpu"


def scales(cfg: TrainConfig, runs: int, timed: int, cpus: int, exponent: float | None = None) -> tuple[float, float]:
    """Factors on a calibration of ``timed`` runs' update and evaluation times for ``runs`` runs of ``cfg``:
    host-stepped loops by ``HOST_EXPONENTS``; JAX-native ones on a CPU in proportion to the runs beyond one per
    CPU (each core trains its share of the runs one after another); on an accelerator, where the runs are
    ``vmap``-ped side by side, by ``(runs / timed) ** exponent``, the exponent fitted from two calibrations of
    the same kind (``Estimator._extrapolate``), else 1 (in proportion: an upper bound)."""
    from ..train.trainers import is_host_config
    if is_host_config(cfg):
        return tuple((runs / timed) ** e for e in HOST_EXPONENTS)
    if on_accelerator(cfg):
        s = (runs / timed) ** (1.0 if exponent is None else exponent)
        return s, s
    s = _blocks_per_core(cfg, runs, cpus) / _blocks_per_core(cfg, timed, cpus)
    return s, s


def _blocks_per_core(cfg: TrainConfig, runs: int, cpus: int) -> int:
    """Blocks (``train.devices.resolve_block``'s size; one run for networks) the busiest core computes: its cost
    (runs in one block cost about as much as one)."""
    from types import SimpleNamespace

    from ..train.devices import resolve_batching, resolve_block
    tabular = all(getattr(getattr(cfg.algo, part, None), "kind", None) == "tabular" for part in ("actor", "critic"))
    block = resolve_block(cfg, resolve_batching(cfg, SimpleNamespace(matmul_free=tabular), "cpu"))
    n_dev = max(1, min(cpus, math.ceil(runs / block)))
    return max(1, math.ceil(math.ceil(runs / n_dev) / block))


def seconds(c: Timing, cfg: TrainConfig, scale: tuple[float, float] = (1.0, 1.0)) -> float:
    """Seconds of ``cfg``'s whole budget from calibration ``c``; ``scale``: the update and evaluation times'
    factors (an extrapolation to another population size, ``scales``)."""
    updates = math.ceil(cfg.total_steps / c.steps_per_update)
    every = updates if not cfg.eval.period else max(1, math.ceil(cfg.eval.period / c.steps_per_update))
    evaluations = math.ceil(updates / every) + int(cfg.eval.at_start)
    return c.compile + scale[0] * updates * c.update + scale[1] * evaluations * c.eval


def estimate(cfg: TrainConfig, runs: int) -> float:
    """Estimated seconds for ``runs`` runs of ``cfg``'s whole budget on this machine."""
    return seconds(calibration(cfg, runs), cfg)


@dataclasses.dataclass
class Estimate:
    seconds: float | None            # None: not estimated
    how: str                         # cached | measured | extrapolated | none
    note: str = ""                   # what an extrapolation borrowed from, or why there is none


class Estimator:
    """Estimates of many populations under one calibration budget of ``budget_s`` seconds (default
    ``calibration_budget()``): cached timings are free; then one population per kind (environment, learner, network shapes), the
    heaviest (runs x steps) first, then the others, each calibrated while the budget lasts (one is started when
    the longest so far would still fit; the first always is, unless the budget is 0); the rest are extrapolated
    or left unestimated. ``spent``: seconds calibrating; ``loads``: the load averages (and CPU count) the
    calibrations ran under; ``measured``, ``cached``: how many populations."""

    def __init__(self, budget_s: float | None = None, log=None):
        self.budget = calibration_budget() if budget_s is None else budget_s
        self.log = log
        self.spent = 0.0
        self.measured = self.cached = 0
        self.longest = 0.0               # the longest calibration so far: the next is started if one more fits
        self.loads: list[tuple[float, int]] = []

    def estimate_all(self, pops: list[tuple[TrainConfig, int]]) -> list[Estimate]:
        from ..train.trainers import is_host_config
        cache = _read_cache()
        known = {k: c for k, c in ((k, Calibration.from_json(v)) for k, v in cache.items()) if c is not None}
        cpus = os.cpu_count() or 1
        # host-stepped populations (VMAS football's vmas backend) are timed at one run per CPU and scaled: their
        # updates cost seconds per run, so a whole population's two updates would take minutes
        timed = [runs if speed_key(cfg, runs) in known or not is_host_config(cfg) else min(runs, cpus)
                 for cfg, runs in pops]
        keys = [speed_key(cfg, r) for (cfg, _), r in zip(pops, timed)]
        weight = [runs * cfg.total_steps for cfg, runs in pops]
        by_kin: dict[tuple, list[int]] = {}
        for i, (cfg, _) in enumerate(pops):
            by_kin.setdefault(_kind(cfg), []).append(i)
        heads = sorted((max(g, key=lambda i: weight[i]) for g in by_kin.values()), key=lambda i: -weight[i])
        order = heads + sorted((i for i in range(len(pops)) if i not in heads), key=lambda i: -weight[i])
        out: list[Estimate | None] = [None] * len(pops)
        for i in order:
            cfg, runs = pops[i]
            scale = scales(cfg, runs, timed[i], cpus)
            note = f"timed at {timed[i]} of the {runs} runs, scaled" if timed[i] < runs else ""
            if keys[i] in known:
                out[i] = Estimate(seconds(known[keys[i]], cfg, scale), "cached", note)
                self.cached += 1
            elif self.spent < self.budget and self.spent + self.longest <= self.budget:   # the next one fits
                if self.log:
                    if not self.measured:
                        self.log(f"calibrating, at most about {self.budget:g} s (MEDOE_CALIBRATION_S); the timings "
                                 f"are kept for reruns:")
                    self.log(f"  {cfg.name}: {timed[i]} runs of {cfg.env.id}, {cfg.algo.name}")
                t = time.perf_counter()
                c = _measure(cfg, timed[i], self.budget - self.spent)
                if c is None:                      # the budget ran out during it: nothing more is timed
                    self.spent = self.budget
                    if self.log:
                        self.log(f"  {cfg.name}: not timed within the budget (stopped after "
                                 f"{time.perf_counter() - t:.0f} s); MEDOE_CALIBRATION_S=120, say, times it")
                    continue
                known[keys[i]] = c
                cache[keys[i]] = dataclasses.asdict(c)
                self.spent += c.wall
                self.longest = max(self.longest, c.wall)
                self.measured += 1
                if c.load is not None:
                    self.loads.append((c.load, c.cpus))
                _write_cache(cache)
                out[i] = Estimate(seconds(c, cfg, scale), "measured", note)
        for i in range(len(pops)):
            if out[i] is None:
                out[i] = self._extrapolate(pops[i][0], pops[i][1], list(known.values()))
        return out

    def _extrapolate(self, cfg: TrainConfig, runs: int, timings: list[Calibration]) -> Estimate:
        """From a calibration of this machine and algorithm (this environment's, when there is one), with
        update and evaluation times scaled to the runs (``scales``); the nearest population size wins."""
        kind = _kind(cfg)
        peers = [c for c in timings if c.kin.get("kind") == kind]
        if not peers:
            return Estimate(None, "none", f"not calibrated (calibration budget of {self.budget:g} s spent; "
                                          f"MEDOE_CALIBRATION_S) and no timing of {cfg.env.id} with this "
                                          f"{cfg.algo.name} learner and networks to extrapolate from")
        best = min(peers, key=lambda c: abs(math.log(c.runs / runs)))
        exponent, how = None, ""
        if on_accelerator(cfg):       # how this device's update time grows with the runs, from two sizes
            sizes = {c.runs: c for c in peers}
            others = [c for r, c in sizes.items() if r != best.runs and c.update > 0]
            if others and best.update > 0:
                other = min(others, key=lambda c: abs(math.log(c.runs / runs)))
                exponent = min(1.0, max(0.0, math.log(best.update / other.update) / math.log(best.runs / other.runs)))
                how = f", update time ~ runs^{exponent:.2f} (fitted to {other.runs} and {best.runs} runs)"
            else:
                how = ", in proportion to the runs (an upper bound: one size timed)"
        scale = scales(cfg, runs, best.runs, best.cpus or os.cpu_count() or 1, exponent)
        return Estimate(seconds(best, cfg, scale), "extrapolated", f"extrapolated from {best.runs} runs{how}")


def fmt_duration(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600} h {s // 60 % 60:02d} min" if s >= 3600 else f"{s // 60} min {s % 60:02d} s"


def _calibrate_main(argv: list[str]) -> int:
    """``python -m medoe.studies.estimate CONFIG RUNS``: ``calibrate`` in this process, its ``Timing`` as one
    JSON line on stdout (``calibrate_within``'s child)."""
    from ..core.runtime import setup_jax
    from ..train.config import load_config
    setup_jax()
    config, runs = argv
    timing = calibrate(load_config(config), int(runs))
    print(json.dumps(dataclasses.asdict(timing)), flush=True)
    return 0


if __name__ == "__main__":
    import sys
    sys.exit(_calibrate_main(sys.argv[1:]))
