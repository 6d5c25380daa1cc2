"""A training run's config and the population it stands for: ``TrainConfig`` (with its evaluation, checkpoint
and log sections), the sweep parsed into runs (``population``: one ``RunSpec`` per sweep point and seed), and
the per-point view of a sweep's results (``per_point``). Nothing here runs anything."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any, Literal

from ..algos import AlgoConfig, config_class, hyper_paths
from ..algos.ppo import PPOConfig
from ..core.config import ConfigError, config_hash, convert, field_info, from_dict, hash_form, param
from ..core.records import point_label
from ..core.stats import mean_ci95
from ..envs import EnvConfig, env_config
from ..envs.registry import declared_spaces
from .search import Grid, Tie, parse_dimension, points


@dataclasses.dataclass
class EvalConfig:
    period: int = param(20_000, ge=0, doc="evaluate every this many env steps per run (0 = at the end only)")
    episodes: int = param(100, ge=1, doc="episodes per evaluation, run side by side")
    greedy: bool = param(False, doc="act greedily instead of sampling")
    temperature: float | None = param(None, gt=0, doc="sampling temperature (null = algo.temperature)")
    at_start: bool = param(True, doc="also evaluate before training")


@dataclasses.dataclass
class CheckpointConfig:
    period: int = param(100_000, ge=0, doc="checkpoint every this many env steps per run (0 = at the end only)")
    keep: int = param(2, ge=1, doc="checkpoints kept (the newest)")
    snapshots: int = param(0, ge=0, doc="also save the acting parameters this many times, evenly spaced over "
                                        "training, and at the start (100 = every 1%; for the forgetting study); "
                                        "never pruned")


TRACKERS = ("tensorboard", "wandb", "mlflow")


@dataclasses.dataclass
class WandbConfig:
    project: str | None = param(None, doc="W&B project (null: the population's name)")
    entity: str | None = param(None, doc="W&B entity (team or user; null: the API key's default)")
    group: str | None = param(None, doc="W&B group of the population's runs (null: the population: NAME/FOLDER)")
    tags: list[str] = param([], doc="W&B tags of every run (the arm, team and sweep point are added)")
    mode: Literal["online", "offline", "disabled"] | None = param(
        None, doc="null: online with an API key (WANDB_API_KEY or wandb login), else offline (said at the start)")


@dataclasses.dataclass
class MlflowConfig:
    tracking_uri: str | None = param(None, doc="null: MLFLOW_TRACKING_URI if set, else a local store beside the run "
                                               "folder (mlruns/mlflow.db, artefacts in mlruns/)")
    experiment: str | None = param(None, doc="MLflow experiment (null: the config's name)")


@dataclasses.dataclass
class LogConfig:
    period: int | None = param(None, ge=1, doc="log training statistics every this many steps (null = eval period)")
    tensorboard: bool = param(True, doc="write TensorBoard event files")
    progress: Literal["auto", "bar", "lines", "off"] = param("auto", doc="auto: a bar on a terminal, else lines")
    max_chunk_updates: int = param(2000, ge=1, doc="at most this many updates per compiled call")
    stop_grace: float = param(20.0, gt=0, identity=False,
                              doc="seconds a run may take to checkpoint and exit after SIGTERM / Ctrl-C: compiled "
                                  "work comes in pieces of at most half of it (--stop-grace); changes no number")
    trackers: list[Literal["tensorboard", "wandb", "mlflow"]] = param(
        ["tensorboard"], identity=False, doc="where metrics go besides metrics.jsonl: tensorboard (with "
                                             "log.tensorboard), wandb, mlflow (pip install 'medoe[wandb]' / "
                                             "'medoe[mlflow]'); never part of a run's identity")
    wandb: WandbConfig = param(default_factory=WandbConfig, identity=False)
    mlflow: MlflowConfig = param(default_factory=MlflowConfig, identity=False)


@dataclasses.dataclass
class TrainConfig:
    name: str = param("train", doc="experiment name: results go to out_dir/name/<date-time>")
    env: EnvConfig = param(default_factory=lambda: env_config("chainball-11"))
    algo: AlgoConfig = param(default_factory=PPOConfig, doc="the algorithm: its name (ippo, mappo, qmix) picks its "
                                                            "fields")
    seed: int = param(0, ge=0, doc="seed of the first run; run k of each sweep point has seed + k")
    seeds: int = param(1, ge=1, doc="runs per sweep point")
    sweep: dict[str, Any] = param({}, doc="algo.<field> -> a list of values (grid), loguniform(lo, hi), "
                                          "uniform(lo, hi), choice([...]) or a tie ('2 * algo.lr_actor'); each "
                                          "point is crossed with the seeds (medoe.train.search)")
    samples: int | None = param(None, ge=1, doc="points drawn from a sweep with sampled dimensions")
    sample_seed: int = param(0, ge=0, doc="seed of the sampled sweep's points (independent of the runs' seeds)")
    sweep_points: list[dict[str, Any]] = param([], doc="explicit points (algo.<hyperparameter> -> value), each "
                                                       "crossed with the seeds; written by medoe tune; replaces "
                                                       "sweep")
    total_steps: int = param(1_000_000, ge=1, doc="env steps per run")
    eval: EvalConfig = param(default_factory=EvalConfig)
    checkpoint: CheckpointConfig = param(default_factory=CheckpointConfig)
    log: LogConfig = param(default_factory=LogConfig)
    out_dir: str = param("runs", doc="root folder of results")
    device: Literal["cpu", "gpu", "auto"] = param("cpu", doc="where to run; auto = JAX's default backend")
    cpu_devices: int | None = param(None, ge=1, doc="CPU cores to split the population over (null = all)")
    batching: Literal["auto", "vmap", "loop", "blocks"] = param(
        "auto", doc="how a device computes its runs: vmap (one program batched over all of them: GPUs), loop "
                    "(one run after another), blocks (block_size runs batched together, one block after "
                    "another); loop and blocks compute every run by the same program whatever the population; "
                    "auto = vmap on a GPU, else blocks for tabular learners and loop for networks")
    block_size: int | None = param(None, ge=1, doc="runs per block with batching: blocks (null = the "
                                                   "learner's measured default: 8 for tables)")
    obs_pad_to: int | None = param(None, ge=1, doc="zero-pad observations to this size (a sub-task whose agents "
                                                   "fill roles of a target with larger observations)")
    memory_guard: bool = param(True, identity=False, doc="before compiling, refuse a population whose estimated "
                               "peak memory exceeds what is available (train.memory); false (--force): run anyway")

    def validate(self, path: str) -> None:
        dims = sweep_dimensions(self)
        for key, dim in dims.items():
            if isinstance(dim, Grid):
                self.sweep[key] = list(dim.values)
        if self.sweep_points and self.sweep:
            raise ConfigError("sweep_points: given together with sweep; expected one of them")
        per_run = per_run_keys(self.algo.name)
        for i, point in enumerate(self.sweep_points):
            for key, value in point.items():
                if key not in per_run:
                    raise ConfigError(f"sweep_points[{i}].{key}: not a per-run hyperparameter; allowed: "
                                      f"{', '.join(per_run)}")
                tp, meta = field_info(config_class(self.algo.name), key.split(".", 1)[1])
                point[key] = convert(tp, value, f"sweep_points[{i}].{key}", meta)
        if not dims and self.samples is not None:
            raise ConfigError(f"samples: got {self.samples} without a sweep; expected sampled sweep dimensions")
        spaces = declared_spaces(self.env)
        if spaces is not None:          # an algorithm that cannot learn on the env, refused now where the env's
            self.algo.check_env(spaces, "algo")      # config says it (else when the algorithm is built)


def per_run_keys(algo_name: str) -> list[str]:
    """The sweep keys one population varies run by run (the rest change the compiled program)."""
    return [f"algo.{p}" for p in hyper_paths(algo_name).values()]


def sweep_dimensions(cfg: "TrainConfig") -> dict:
    """``cfg.sweep`` parsed (``medoe.train.search``), every key checked to be an ``algo.<field>`` and every value
    against the field's type and range."""
    dims = {}
    cls = config_class(cfg.algo.name)
    for key, spec in cfg.sweep.items():
        try:
            if not key.startswith("algo."):
                raise KeyError(key)
            tp, meta = field_info(cls, key.split(".", 1)[1])
        except KeyError:
            raise ConfigError(f"sweep.{key}: unknown field; allowed: the per-run hyperparameters "
                              f"{', '.join(per_run_keys(cfg.algo.name))}, or (medoe tune only) any other "
                              f"algo.<field>") from None
        dims[key] = parse_dimension(key, spec, lambda v, where, tp=tp, meta=meta: convert(tp, v, where, meta))
    for key, dim in dims.items():
        if isinstance(dim, Tie):
            for ref in dim.refs:
                try:
                    if not ref.startswith("algo."):
                        raise KeyError(ref)
                    field_info(cls, ref.split(".", 1)[1])
                except KeyError:
                    raise ConfigError(f"sweep.{key}: the tie {dim.expr!r} reads {ref}, not an algo.<field>") from None
    return dims


def static_keys(cfg: "TrainConfig") -> list[str]:
    """The sweep's keys that change the compiled program (one population per value: ``medoe tune``)."""
    per_run = per_run_keys(cfg.algo.name)
    return [k for k in cfg.sweep if k not in per_run]


def config_value(cfg: "TrainConfig", key: str):
    value = cfg
    for part in key.split("."):
        value = getattr(value, part)
    return value


#: TrainConfig fields added after runs were written, oldest first, with their defaults: at its default such a
#: field does not count in the resume check, so a run folder written before it existed still resumes
ADDED_FIELDS = {"batching": "auto", "block_size": None}


def run_identity(cfg: "TrainConfig", upto: int | None = None) -> dict:
    """The config's plain-data form, less the ``ADDED_FIELDS`` (from the ``upto``-th on; all by default) that
    are at their defaults."""
    data, later = hash_form(cfg), list(ADDED_FIELDS)[upto or 0:]
    return {k: v for k, v in data.items() if not (k in later and v == ADDED_FIELDS[k])}


def run_hashes(cfg: "TrainConfig") -> set[str]:
    """The config hashes a checkpoint of this config may carry: the current one (``config_hash``), and those
    written by code from before each of ``ADDED_FIELDS`` existed (the later fields at their defaults)."""
    return {config_hash(run_identity(cfg, k)) for k in range(len(ADDED_FIELDS) + 1)}


def sweep_points(cfg: "TrainConfig") -> list[dict]:
    """The config's sweep points: ``sweep_points`` as given, else the grid or the ``samples`` drawn points."""
    if cfg.sweep_points:
        return [dict(p) for p in cfg.sweep_points]
    cls = config_class(cfg.algo.name)

    def check(key, value):
        tp, meta = field_info(cls, key.split(".", 1)[1])
        if tp is int and isinstance(value, float):
            value = round(value)
        return convert(tp, value, f"sweep.{key} (a drawn or tied value)", meta)
    return points(sweep_dimensions(cfg), cfg.samples, cfg.sample_seed, lambda k: config_value(cfg, k), check)


def read_config(path: str | Path | None) -> dict:
    """A config file's contents as data (its ``name`` the file's stem when it sets none); {} for no file."""
    from ..core.config import load_yaml
    data = load_yaml(path) if path is not None else {}
    if path is not None and not data:
        raise ConfigError(f"{path}: empty; expected a config with at least env and algo (e.g. "
                          f"configs/chainball/ippo.yaml, or `medoe config show` on one)")
    if path is not None and isinstance(data, dict) and {"sources", "finetune"} & set(data) and "algo" not in data:
        raise ConfigError(f"{path}: this is a curriculum (it has {', '.join(sorted({'sources', 'finetune'} & set(data)))}"
                          f"; a training config has env and algo): run it with medoe curriculum run {path}")
    if path is not None and "name" not in data:
        data["name"] = Path(path).stem
    return data


def config_of(data: dict, overrides=()) -> TrainConfig:
    """The typed, validated config of ``read_config``'s data with ``overrides`` applied (``data`` unchanged)."""
    from ..core.config import apply_overrides
    return from_dict(TrainConfig, apply_overrides(data, overrides))


def load_config(path: str | Path | None, overrides=()) -> TrainConfig:
    return config_of(read_config(path), overrides)


@dataclasses.dataclass
class RunSpec:
    index: int
    name: str
    seed: int
    hyper: dict
    labels: dict = dataclasses.field(default_factory=dict)   # e.g. the arm and team of a fine-tuning run


def population(cfg: TrainConfig) -> list[RunSpec]:
    static = static_keys(cfg)
    if static:
        raise ConfigError(f"sweep.{static[0]}: changes the compiled program, so one population cannot vary it; "
                          f"`medoe tune` runs one population per value; a population sweeps: "
                          f"{', '.join(per_run_keys(cfg.algo.name))}")
    runs = []
    for point in sweep_points(cfg):
        hyper = {k.rsplit(".", 1)[1]: float(v) for k, v in point.items()}
        for s in range(cfg.seeds):
            i = len(runs)
            runs.append(RunSpec(i, f"run-{i:03d}", cfg.seed + s, hyper))
    return runs


def per_point(runs: list[dict], values: list[float]) -> list[dict]:
    """A sweep's rows, one per point in sweep order: its hyperparameters, runs (count, names, seeds) and the
    mean and 95% CI of ``values`` (one per run) over its runs; [] when every run has the same hyperparameters.
    ``runs``: summary.json's ``per_run`` rows (name, seed, hyper)."""
    groups: dict[tuple, list[int]] = {}
    for i, r in enumerate(runs):
        groups.setdefault(tuple(sorted(r["hyper"].items())), []).append(i)
    if len(groups) < 2:
        return []
    rows = []
    for members in groups.values():
        m, ci = mean_ci95([values[i] for i in members])
        rows.append({"hyper": dict(runs[members[0]]["hyper"]), "runs": len(members),
                     "names": [runs[i]["name"] for i in members], "seeds": [runs[i]["seed"] for i in members],
                     "mean": float(m), "ci95": float(ci)})
    return rows


def default_out_dir(cfg: TrainConfig) -> Path:
    return Path(cfg.out_dir) / cfg.name / time.strftime("%Y%m%d-%H%M%S")



__all__ = ["TrainConfig", "EvalConfig", "CheckpointConfig", "LogConfig", "RunSpec", "config_of", "load_config",
           "population", "read_config",
           "sweep_points", "sweep_dimensions", "static_keys", "per_run_keys", "run_identity", "run_hashes",
           "per_point", "point_label", "default_out_dir"]
