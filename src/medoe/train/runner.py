"""Train a population of runs together: ``medoe train``.

A population is every (sweep point, seed) pair of one config. Its runs share one compiled program: the
runner maps the algorithm's ``train_step`` over the runs (``map_runs``: on a CPU in blocks of a fixed size
for tables and one run after another for networks, ``vmap``-ped on a GPU; ``batching``), loops over updates
inside ``jit``,
and splits the population across the CPU cores (one XLA host device per core) or runs it on a GPU. Every
run has its own PRNG key derived from its seed alone, so its results do not depend on which other runs
share the population or on how it is split across devices.

Between compiled chunks of updates the host evaluates, logs and checkpoints at the configured periods.
A checkpoint holds the whole population state (parameters, optimiser, environments, PRNG keys) and the
host's running sums, so ``resume`` continues exactly where the checkpoint left off.

Output directory::

    config.yaml          the resolved config       population.json   runs, seeds and hyperparameters
    run-000/metrics.jsonl, ...                     tensorboard/run-000/, ...
    checkpoints/update-000031250.npz               summary.json      final evaluation of every run
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import time
from pathlib import Path
from typing import Any, Literal

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .. import __version__
from ..algos import AlgoConfig, config_class, hyper_paths, make_algo
from .search import Grid, Tie, parse_dimension, points
from ..algos.doe import DEFAULT_HIDDEN
from ..algos.ppo import BOOSTS, PPOConfig
from ..core.config import ConfigError, config_hash, convert, dump_yaml, field_info, from_dict, param, to_dict
from ..envs import EnvConfig, env_config, make_env
from ..core.io import (BackgroundWrites, CheckpointError, JsonlWriter, check_folder_free, flatten_named, folder_lock,
                       load_pytree, read_tree, save_pytree, write_json, write_text)
from ..core.monitor import Progress, TensorBoardWriter
from ..core.runtime import machine_info, setup_jax
from ..core.stats import mean_ci95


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


@dataclasses.dataclass
class LogConfig:
    period: int | None = param(None, ge=1, doc="log training statistics every this many steps (null = eval period)")
    tensorboard: bool = param(True, doc="write TensorBoard event files")
    progress: Literal["auto", "bar", "lines", "off"] = param("auto", doc="auto: a bar on a terminal, else lines")
    max_chunk_updates: int = param(2000, ge=1, doc="at most this many updates per compiled call")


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
    data, later = to_dict(cfg), list(ADDED_FIELDS)[upto or 0:]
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


def build_env(cfg: "TrainConfig"):
    """The config's environment, zero-padded where ``obs_pad_to`` declares it (a host environment -- VMAS
    football, PettingZoo -- pads its own observations)."""
    from ..envs.host import host_task, is_host_env
    if is_host_env(cfg.env):
        return host_task(cfg)
    env = make_env(cfg.env)
    if cfg.obs_pad_to is not None:
        from ..envs.base import PaddedObs
        try:
            env = PaddedObs(env, cfg.obs_pad_to)
        except ValueError as err:
            raise ConfigError(str(err)) from None
    return env


def load_config(path: str | Path | None, overrides=()) -> TrainConfig:
    from ..core.config import apply_overrides, load_yaml
    data = load_yaml(path) if path is not None else {}
    if path is not None and not data:
        raise ConfigError(f"{path}: empty; expected a config with at least env and algo (e.g. "
                          f"configs/chainball/ippo.yaml, or `medoe config show` on one)")
    if path is not None and "name" not in data:
        data["name"] = Path(path).stem
    return from_dict(TrainConfig, apply_overrides(data, overrides))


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


def select_devices(cfg: TrainConfig) -> list:
    if cfg.device == "gpu":
        try:
            devices = jax.devices("gpu")
        except RuntimeError:
            raise ConfigError("device: got 'gpu' but JAX finds no GPU; expected 'cpu' or 'auto' "
                              "(install a CUDA build of jax to use a GPU)") from None
    elif cfg.device == "cpu":
        devices = jax.devices("cpu")
    else:
        devices = jax.devices()
    if devices[0].platform == "cpu" and cfg.cpu_devices is not None:
        devices = devices[:cfg.cpu_devices]
    return devices


def resolve_batching(cfg: TrainConfig, algo, platform: str) -> str:
    """``cfg.batching`` with ``auto`` decided: vmap off the CPU; on a CPU blocks for learners without matrix
    products (tables) and loop for networks (benchmarks/README.md, "Blocks": blocks of 8 keep tables at vmap's
    speed for the paper's populations; looped, MLP populations train 1.2-1.9x faster than vmap-ped)."""
    if cfg.batching != "auto":
        return cfg.batching
    if platform != "cpu":
        return "vmap"
    return "blocks" if algo.matmul_free else "loop"


#: runs per block for ``batching: blocks`` when ``block_size`` is null (benchmarks/README.md, "Blocks")
DEFAULT_BLOCK = 8


def resolve_block(cfg: TrainConfig, batching: str) -> int:
    """Runs computed together in one block: 1 for ``loop``, ``block_size`` (default ``DEFAULT_BLOCK``) for
    ``blocks``; unused (1) for ``vmap``."""
    if batching == "blocks":
        return cfg.block_size or DEFAULT_BLOCK
    return 1


def map_runs(fn, batching: str, mesh: Mesh, in_axes: tuple, initial=None, block: int = 1):
    """``fn`` (one run's arguments -> one run's outputs) over a population sharded along ``mesh``'s "pop"
    axis; arguments with ``in_axes`` 0 carry the run axis, ``None`` ones are shared. Returns ``g(*args,
    n_local)``: ``n_local`` [devices] says how many of each device's runs are real (see ``Trainer``).

    * ``vmap``: one program batched over all of a device's runs (``n_local`` unused).
    * ``loop`` / ``blocks``: on each device, ``fn`` batched over a block of exactly ``block`` runs (``loop``:
      one), one block after another up to the block holding its last real run; each device's share is a
      whole number of blocks. The outputs start as ``initial(*args)`` (default zeros), which blocks of
      padding copies keep. Every run is computed by the same program of the same shape whatever the
      population, so a run's numbers cannot depend on how many runs there are; and the trip count is a
      runtime value, so XLA never inlines a one-block loop into a differently fused program.
    """
    if batching == "vmap":
        batched = jax.vmap(fn, in_axes=in_axes)
        return lambda *args_and_n: batched(*args_and_n[:-1])
    run_axis_args = lambda args: [a for a, ax in zip(args, in_axes) if ax == 0]   # noqa: E731
    one_block = jax.vmap(fn, in_axes=in_axes) if block > 1 else fn

    def local(*args_and_n):
        *args, n_local = args_and_n
        size = jax.tree_util.tree_leaves(run_axis_args(args))[0].shape[0]

        def take(x, i):
            if block == 1:
                return x[i]
            return jax.lax.dynamic_slice_in_dim(x, i * block, block)

        def blockwise(i):
            return one_block(*[jax.tree_util.tree_map(lambda x: take(x, i), a) if ax == 0 else a
                               for a, ax in zip(args, in_axes)])
        if initial is None:
            outs = jax.tree_util.tree_map(
                lambda sd: jnp.zeros((size,) + sd.shape[1 if block > 1 else 0:], sd.dtype),
                jax.eval_shape(blockwise, 0))
        else:
            outs = initial(*args)

        def put(o, r, i):
            if block == 1:
                return o.at[i].set(r)
            return jax.lax.dynamic_update_slice_in_dim(o, r, i * block, 0)

        def body(i, outs):
            return jax.tree_util.tree_map(lambda o, r: put(o, r, i), outs, blockwise(i))
        n_blocks = (n_local[0] + block - 1) // block
        return jax.lax.fori_loop(0, n_blocks, body, outs)

    pop, shared = PartitionSpec("pop"), PartitionSpec()
    return jax.shard_map(local, mesh=mesh, in_specs=tuple(pop if ax == 0 else shared for ax in in_axes) + (pop,),
                         out_specs=pop, check_vma=False)


def _host_copy(tree):
    """``tree`` in host memory, as arrays of its own: ``np.array`` copies once, where ``device_get`` could
    return views (on a CPU) of device buffers that the next chunk, which donates them, overwrites."""
    return jax.tree_util.tree_map(np.array, tree)


def _next_multiple(u: int, period: int) -> int:
    return (u // period + 1) * period


class StopRequest:
    """Ctrl-C (SIGINT) or SIGTERM (what SLURM and Kubernetes send before a kill) during training: the first asks
    the loop to stop at the next consistent point and save a checkpoint there (``requested``); a second stops
    at once. ``on_first`` is called with what arrived ("interrupt" or "SIGTERM"). Installed only in the main
    thread (signal handlers cannot be set elsewhere); restores the previous handlers on exit."""

    def __init__(self, on_first=None):
        self.requested, self._on_first, self._previous = False, on_first, {}

    def _handle(self, signum, frame):
        import signal
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        if self._on_first:
            self._on_first("interrupt" if signum == signal.SIGINT else signal.Signals(signum).name)

    def __enter__(self):
        import signal
        import threading
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc):
        import signal
        for sig, previous in self._previous.items():
            signal.signal(sig, previous if previous is not None else signal.SIG_DFL)
        self._previous = {}
        return False


class PopulationTrainer:
    """The host side of training one population, shared by ``Trainer`` (JAX environments, compiled chunks of
    updates) and ``host_runner.HostTrainer`` (environments stepped from Python): the outputs (``config.yaml``,
    ``population.json``, ``metrics.jsonl``, TensorBoard, checkpoints, snapshots, ``summary.json``), resume,
    the progress display, and the loop that interleaves chunks of updates with evaluation, logging,
    snapshots and checkpoints at the configured periods.

    A subclass's constructor calls ``_setup``; sets ``env`` (``agents``, ``n_agents``, ``return_bounds``),
    ``algo``, ``padded`` (runs including padding copies) and ``devices``; calls ``_schedule`` and
    ``_population_tables``; and builds its programs, setting ``stat_names``, ``_fresh_states`` and
    ``compile_time``. It implements ``_place`` (host arrays to where the population lives), ``_advance``
    (how a chunk of updates runs), ``_evaluate`` (the population's evaluation returns) and ``_describe``,
    and may override ``_restore``, ``_population_info`` and ``_timing``.
    """

    #: extra fields of every checkpoint's metadata
    checkpoint_meta: dict = {}
    #: said after "resuming from update N" (what a resume does not restore)
    resume_note = ""

    # ---- construction --------------------------------------------------------------------------------------
    def _setup(self, cfg: TrainConfig, out: str | Path, resume: bool, progress: str | None,
               runs: list[RunSpec] | None) -> None:
        self.cfg, self.out, self.resume = cfg, Path(out), resume
        check_folder_free(self.out, "run folder")      # refused before compiling; run() takes the lock
        self.progress_mode = progress or cfg.log.progress
        self.runs = runs if runs is not None else population(cfg)
        self.n_runs = len(self.runs)
        self.compile_time = 0.0

    @staticmethod
    def _algo_config(cfg: TrainConfig, keep_experience: bool):
        """``cfg.algo``, without PPO's experience buffer unless it is kept (the curriculum's source runs)."""
        algo_cfg = cfg.algo
        if isinstance(algo_cfg, PPOConfig) and not keep_experience:
            algo_cfg = dataclasses.replace(algo_cfg, experience=dataclasses.replace(algo_cfg.experience, size=0))
        return algo_cfg

    def _check_fine_tuning_pieces(self, prior: bool, doe: str | None) -> None:
        """PPO: MEDoE boosts and the behaviour prior's coefficient need the zoo's pieces."""
        for r in self.runs:
            for b in BOOSTS if doe is None else ():
                value = r.hyper.get(b, self.algo.hyper_default(b))
                if value != 1.0:
                    raise ConfigError(f"algo.medoe.{b}: got {value}; modulation needs DoE classifiers (fine-tune "
                                      f"from the zoo with 'medoe curriculum run'); expected 1 here")
        if not prior and any(r.hyper.get("kl_coef", self.cfg.algo.kl_coef) != 0 for r in self.runs):
            raise ConfigError("algo.kl_coef: a behaviour prior needs source policies (fine-tune from the zoo "
                              "with 'medoe curriculum run'); expected 0 here")

    def _schedule(self) -> None:
        """Updates in all, and the periods (in updates) of evaluation, checkpoints, snapshots and logging."""
        cfg = self.cfg
        spu = self.steps_per_update = self.algo.steps_per_update
        self.total_updates = math.ceil(cfg.total_steps / spu)

        def period(steps):
            return self.total_updates if not steps else max(1, math.ceil(steps / spu))
        self.eval_every = period(cfg.eval.period)
        self.ckpt_every = period(cfg.checkpoint.period)
        self.snapshot_every = (max(1, self.total_updates // cfg.checkpoint.snapshots) if cfg.checkpoint.snapshots
                               else None)
        self.log_every = period(cfg.log.period if cfg.log.period is not None else cfg.eval.period)

    def _population_tables(self, specs: list[RunSpec], start: dict | None) -> None:
        """Per run of ``specs`` (the runs, padding included): hyperparameters, start trees, init and eval keys."""
        algo = self.algo
        self.hyper = algo.Hyper(**{f: np.array([r.hyper.get(f, algo.hyper_default(f)) for r in specs], np.float32)
                                   for f in algo.hyper_paths})
        self._start = None
        if start is not None:
            order = np.array([r.index for r in specs])
            self._start = jax.tree_util.tree_map(lambda x: np.asarray(x)[order], start)
        roots = jax.vmap(jax.random.PRNGKey)(jnp.array([r.seed for r in specs], jnp.uint32))
        self._init_keys = np.asarray(jax.vmap(lambda k: jax.random.fold_in(k, 0))(roots))
        self._eval_roots = np.asarray(jax.vmap(lambda k: jax.random.fold_in(k, 1))(roots))

    # ---- what a subclass provides --------------------------------------------------------------------------
    def _place(self, tree):
        raise NotImplementedError

    def _advance(self, states, hp, update: int, n_updates: int):
        """Run updates ``update`` .. ``update + n_updates``; yields ``(states, updates done, summed statistics
        [padded], episodes)`` per piece, ``episodes`` having the summed returns, lengths and count of the
        episodes the piece finished."""
        raise NotImplementedError

    def _evaluate(self, states, hp, eval_roots, update: int) -> np.ndarray:
        """Returns ``[n_runs, eval.episodes, n_agents]`` of the population's evaluation at ``update``."""
        raise NotImplementedError

    def _describe(self) -> str:
        raise NotImplementedError

    def _restore(self, state):
        """A checkpoint's population state (numpy) placed for training."""
        return self._place(state)

    def _population_info(self) -> dict:
        return {"runs": [dataclasses.asdict(r) for r in self.runs], "padded_to": self.padded,
                "devices": [str(d) for d in self.devices], "steps_per_update": self.steps_per_update,
                "total_updates": self.total_updates}

    def _timing(self, steps_done: int) -> dict:
        """Extra fields of summary.json's timing."""
        return {}

    def _computation(self) -> dict:
        """How the runs were computed (summary.json's ``machine``): batching and block size, where known."""
        device = self.devices[0]
        return {"backend": device.platform, "device_kind": device.device_kind,
                **{k: getattr(self, k) for k in ("batching", "block") if hasattr(self, k)}}

    def eval_temperature(self, h):
        """The sampling temperature of evaluation: ``eval.temperature``, else the algorithm's learned policy's."""
        t = self.cfg.eval.temperature
        return self.algo.policy_temperature(h) if t is None else jnp.float32(t)

    # ---- checkpoints ---------------------------------------------------------------------------------------
    def _zero_acc(self) -> dict:
        n = self.env.n_agents
        return {"updates": np.zeros((), np.int64), "stats": {k: np.zeros(self.padded) for k in self.stat_names},
                "ep_return": np.zeros((self.padded, n)), "ep_length": np.zeros(self.padded),
                "ep_count": np.zeros(self.padded)}

    def _checkpoint_path(self, update: int) -> Path:
        return self.out / "checkpoints" / f"update-{update:09d}.npz"

    @property
    def _writes(self) -> BackgroundWrites:
        if getattr(self, "_background", None) is None:
            self._background = BackgroundWrites()
        return self._background

    def _save_checkpoint(self, update: int, states, acc) -> None:
        """Checkpoint ``update`` (then the oldest beyond ``checkpoint.keep`` pruned), written in the background:
        the state is copied to host memory first (its device buffers are donated to the next chunk)."""
        tree = {"state": _host_copy(states), "acc": copy.deepcopy(acc)}
        meta = {"update": update, "config_hash": config_hash(self.cfg), "version": __version__,
                **self.checkpoint_meta}
        path, folder, keep = self._checkpoint_path(update), self.out / "checkpoints", self.cfg.checkpoint.keep

        def write():
            save_pytree(path, tree, meta)
            for old in sorted(folder.glob("update-*.npz"))[:-keep]:
                old.unlink(missing_ok=True)
        self._writes.submit(write)

    def _save_snapshot(self, update: int, states) -> None:
        """The acting parameters of every run (padded runs included) at ``update``: snapshots/update-N.npz
        (written in the background, as checkpoints)."""
        path = self.out / "snapshots" / f"update-{update:09d}.npz"
        tree = {"actor": _host_copy(states.params["actor"])}
        meta = {"update": update, "step": update * self.steps_per_update, "config_hash": config_hash(self.cfg)}
        self._writes.submit(lambda: save_pytree(path, tree, meta))

    def _load_latest(self):
        template = {"state": jax.device_get(self._fresh_states), "acc": self._zero_acc()}
        self._unreadable: list[str] = []
        for path in sorted((self.out / "checkpoints").glob("update-*.npz"), reverse=True):
            try:
                tree, meta = self._load_repadded(path, template)
                int(meta["update"])
            except (CheckpointError, ValueError, KeyError, TypeError, OSError, EOFError) as err:
                self._unreadable.append(path.name)
                aside = path.with_name(path.name + ".unreadable")     # kept, but out of pruning's way
                self._say(f"skipping unreadable checkpoint {path}: {unreadable_reason(err, path)}; kept as "
                          f"{aside.name}")
                try:
                    path.rename(aside)
                except OSError:
                    pass
                continue
            if meta.get("config_hash") not in run_hashes(self.cfg):
                raise ConfigError(f"{path} was written by a different config; resume with the run's own "
                                  f"config.yaml")
            return int(meta["update"]), tree
        return 0, None

    def _load_repadded(self, path: Path, template):
        """``load_pytree``; a checkpoint whose population was padded to another number of slots (written before
        blocks, or with another ``block_size``) is loaded as it is and re-padded: its real runs come first,
        the padding copies after them, in either layout."""
        try:
            return load_pytree(path, template)
        except CheckpointError as err:
            try:
                with np.load(path, allow_pickle=False) as data:
                    key = next(k for k in flatten_named(template) if k.startswith("state/"))
                    slots = data[key].shape[0] if key in data.files and data[key].ndim else None
            except Exception:                # unreadable: the original error says why
                raise err from None
            if slots is None or slots == self.padded or slots < self.n_runs:
                raise
        with_slots = lambda n: (lambda x: np.zeros((n,) + x.shape[1:], x.dtype) if np.ndim(x) else x)  # noqa: E731
        tree, meta = load_pytree(path, jax.tree_util.tree_map(with_slots(slots), template))
        extra = self.padded - self.n_runs
        tree = jax.tree_util.tree_map(
            lambda x: np.concatenate([x[:self.n_runs]] + [x[self.n_runs - 1:self.n_runs]] * extra) if np.ndim(x) else x,
            tree)
        self._say(f"{path.name}: its population was padded to {slots} slots, now {self.padded} "
                  f"(batching {getattr(self, 'batching', '?')}); re-padded. The runs continue from it exactly, but "
                  f"their later updates are computed by this code's program, so they match an uninterrupted run "
                  f"of the old code only to float rounding")
        return tree, meta

    def _say(self, text: str) -> None:
        if self.progress_mode != "off":
            print(text, flush=True)

    # ---- metrics -------------------------------------------------------------------------------------------
    def _eval_rows(self, returns: np.ndarray) -> list[dict]:
        team = returns.sum(axis=-1)                 # [P, episodes]
        rows = []
        for i in range(self.n_runs):
            row = {"eval/team_return": float(team[i].mean()), "eval/team_return_std": float(team[i].std()),
                   "eval/team_return_min": float(team[i].min()), "eval/team_return_max": float(team[i].max())}
            for a, agent in enumerate(self.env.agents):
                row[f"eval/return/{agent}"] = float(returns[i, :, a].mean())
            if self.bounds is not None:
                lo, hi = self.bounds
                row["eval/normalised_return"] = (row["eval/team_return"] - lo) / (hi - lo)
            rows.append(row)
        return rows

    def _train_rows(self, acc: dict) -> list[dict]:
        rows = []
        n_upd = max(int(acc["updates"]), 1)
        for i in range(self.n_runs):
            row = {f"train/{k}": float(acc["stats"][k][i] / n_upd) for k in self.stat_names}
            count = acc["ep_count"][i]
            row["train/episodes"] = int(count)
            if count > 0:
                row["train/team_return"] = float(acc["ep_return"][i].sum() / count)
                row["train/episode_length"] = float(acc["ep_length"][i] / count)
            rows.append(row)
        return rows

    def _accumulate(self, acc: dict, n_updates: int, sums: dict, episodes) -> None:
        acc["updates"] = acc["updates"] + n_updates
        for k in self.stat_names:
            acc["stats"][k] = acc["stats"][k] + sums[k]
        acc["ep_return"] = acc["ep_return"] + episodes.return_sum
        acc["ep_length"] = acc["ep_length"] + episodes.length_sum
        acc["ep_count"] = acc["ep_count"] + episodes.count

    # ---- the loop ------------------------------------------------------------------------------------------
    def run(self) -> dict:
        """Train (or resume) the population; the run folder is locked meanwhile (``io.folder_lock``: a second
        writer is refused, naming this process's host and pid)."""
        with folder_lock(self.out, "run folder"):
            try:
                return self._run()
            finally:
                self._writes.close()              # every checkpoint and snapshot on disk before the lock goes

    def _run(self) -> dict:
        cfg, out = self.cfg, self.out
        spu = self.steps_per_update
        out.mkdir(parents=True, exist_ok=True)
        start, loaded = (0, None)
        had_run = (out / "config.yaml").exists()
        if self.resume:
            saved = out / "config.yaml"
            if saved.exists() and saved.read_text() != dump_yaml(cfg) and (
                    run_identity(load_config(saved)) != run_identity(cfg)):
                raise ConfigError(f"{saved} differs from the config given; resume without a config or with "
                                  f"the same one")
            start, loaded = self._load_latest()
        write_text(out / "config.yaml", dump_yaml(cfg))
        write_json(out / "population.json", self._population_info())

        if loaded is not None:
            states, acc = self._restore(loaded["state"]), loaded["acc"]
        else:
            states, acc = self._fresh_states, self._zero_acc()
        keep_step = start * spu if loaded is not None else None
        if keep_step is None and self.resume:
            keep_step = -1
        writers = [JsonlWriter(out / r.name / "metrics.jsonl", keep_step) for r in self.runs]
        tboards = ([TensorBoardWriter(out / "tensorboard" / r.name, keep_step + 1 if keep_step is not None else None)
                    for r in self.runs] if cfg.log.tensorboard else [])
        hp, eval_roots = self._place(self.hyper), self._place(self._eval_roots)
        progress = Progress(self.total_updates * spu, self.n_runs, self.progress_mode, start * spu)
        if loaded is not None:
            progress.message(f"resuming from update {start:,} (step {start * spu:,}){self.resume_note}"
                             + ("; already complete" if start == self.total_updates else ""))
        elif self.resume and getattr(self, "_unreadable", None):
            names = self._unreadable
            progress.message(f"resume: none of {out}'s {len(names)} checkpoint(s) is readable "
                             f"({', '.join(names[:3])}{', ...' if len(names) > 3 else ''}); starting from step 0")
        elif self.resume and had_run:
            progress.message(f"resume: {out} has no readable checkpoint (none was written before it stopped); "
                             f"starting from step 0")
        progress.message(f"compiled in {self.compile_time:.1f}s; {self._describe()}")
        t_start = time.perf_counter()

        def emit(update: int, eval_rows, train_rows):
            step = update * spu
            for i, r in enumerate(self.runs):
                row = {"step": step, "update": update}
                if train_rows:
                    row.update(train_rows[i])
                if eval_rows:
                    row.update(eval_rows[i])
                writers[i].write(row)
                if tboards:
                    tboards[i].scalars(step, {k: v for k, v in row.items() if k not in ("step", "update")})
            for tb in tboards:
                tb.flush()

        def evaluate(update: int, states):
            return self._eval_rows(self._evaluate(states, hp, eval_roots, update))

        def summary_text(rows):
            key = "eval/normalised_return" if self.bounds is not None else "eval/team_return"
            label = f"{'normalised' if self.bounds is not None else 'team'} return"
            points = self._per_point([r[key] for r in rows])
            if points:         # a sweep: every point its own mean ± CI (the best first where they are many)
                shown = sorted(points, key=lambda p: -p["mean"])[:3] if len(points) > 3 else points
                more = f" (best 3 of {len(points)} points)" if len(points) > 3 else ""
                return f"{label}{more} " + "; ".join(f"{point_label(p['hyper'])}: {p['mean']:.3f} ± "
                                                     f"{p['ci95']:.3f}" for p in shown)
            m, ci = mean_ci95([r[key] for r in rows])
            return f"{label} {m:.3f} ± {ci:.3f}"

        update = start
        if update == 0 and cfg.eval.at_start and loaded is None:
            rows = evaluate(0, states)
            emit(0, rows, None)
            progress.message(f"[step 0] {summary_text(rows)}")
        if update == 0 and self.snapshot_every:
            self._save_snapshot(0, states)
        progress.restart_clock()
        stop = StopRequest(lambda what: progress.message(f"{what}: stopping at the next chunk boundary to save a "
                                                         f"checkpoint (Ctrl-C or SIGTERM again to stop at once)"))
        with stop:
            update, states, acc, final_eval = self._train_loop(update, states, acc, hp, progress, stop, evaluate,
                                                               emit, summary_text)
        if stop.requested and update < self.total_updates:      # (a stop in the last chunk just finishes)
            self._save_checkpoint(update, states, acc)
            self._writes.wait()
            progress.message(f"interrupted: checkpoint saved at update {update:,} (step {update * spu:,}); "
                             f"resume continues from there")
            progress.close()
            for w in writers:
                w.close()
            for tb in tboards:
                tb.close()
            raise KeyboardInterrupt
        progress.close()
        self.final_states = states
        wall = time.perf_counter() - t_start
        for w in writers:
            w.close()
        for tb in tboards:
            tb.close()
        if not any(final_eval) and loaded is not None:      # resumed an already finished run
            final_eval = evaluate(update, states)
        self._writes.wait()                      # the last checkpoint on disk before the summary says done
        return self._write_summary(final_eval, wall, (update - start) * spu)

    def _train_loop(self, update, states, acc, hp, progress, stop, evaluate, emit, summary_text):
        """Chunks of updates with evaluation, logging, snapshots and checkpoints at their periods, until the
        budget is spent or a stop is requested (then at a consistent point: the last finished sub-chunk).
        Returns (the update reached, states, acc, the last evaluation's rows)."""
        cfg, spu = self.cfg, self.steps_per_update
        final_eval: list[dict] = [{} for _ in self.runs]
        pieces = self.loop_timing = {"chunks": 0, "chunks_s": 0.0, "evaluations": 0, "evaluation_s": 0.0,
                                     "checkpoints": 0, "checkpoint_s": 0.0, "snapshots": 0, "snapshot_s": 0.0,
                                     "host_s": 0.0}
        clock = time.perf_counter
        t_loop = clock()
        while update < self.total_updates:
            target = min(self.total_updates, update + cfg.log.max_chunk_updates,
                         _next_multiple(update, self.eval_every), _next_multiple(update, self.ckpt_every),
                         _next_multiple(update, self.snapshot_every or self.total_updates),
                         _next_multiple(update, self.log_every))
            t = clock()
            for states, n_done, sums, episodes in self._advance(states, hp, update, target - update):
                pieces["chunks_s"] += clock() - t              # the device's work, to its results on the host
                pieces["chunks"] += 1
                self._accumulate(acc, n_done, sums, episodes)
                update += n_done
                if update < target and progress.mode == "bar":
                    progress.update(update * spu)
                if stop.requested:
                    break
                t = clock()
            if stop.requested and update < target:
                break
            done = update == self.total_updates
            train_rows = eval_rows = None
            if update % self.log_every == 0 or done:
                train_rows, acc = self._train_rows(acc), self._zero_acc()
            if update % self.eval_every == 0 or done:
                t = clock()
                eval_rows = evaluate(update, states)
                pieces["evaluation_s"] += clock() - t
                pieces["evaluations"] += 1
            if train_rows or eval_rows:
                emit(update, eval_rows, train_rows)
            if self.snapshot_every and (update % self.snapshot_every == 0 or done):
                t = clock()
                self._save_snapshot(update, states)
                pieces["snapshot_s"] += clock() - t
                pieces["snapshots"] += 1
            if update % self.ckpt_every == 0 or done:
                t = clock()
                self._save_checkpoint(update, states, acc)
                pieces["checkpoint_s"] += clock() - t
                pieces["checkpoints"] += 1
            progress.update(update * spu, summary_text(eval_rows) if eval_rows else "")
            if eval_rows:
                final_eval = eval_rows
            if stop.requested and not done:
                break
        pieces["host_s"] = max(0.0, clock() - t_loop - pieces["chunks_s"] - pieces["evaluation_s"]
                               - pieces["checkpoint_s"] - pieces["snapshot_s"])
        return update, states, acc, final_eval

    def _write_summary(self, final_eval: list[dict], wall: float, steps_done: int) -> dict:
        key = "eval/normalised_return" if self.bounds is not None else "eval/team_return"
        values = [r.get(key, float("nan")) for r in final_eval]
        m, ci = mean_ci95(values)
        summary = {
            "name": self.cfg.name, "env": self.cfg.env.id, "algo": self.cfg.algo.name,
            "steps_per_run": self.total_updates * self.steps_per_update, "runs": self.n_runs,
            "return_bounds": ({"worst": float(self.bounds[0]), "best": float(self.bounds[1])}
                              if self.bounds is not None else None),
            "final": {"metric": key, "mean": float(m), "ci95": float(ci)},
            "timing": {"compile_s": self.compile_time, "train_s": wall,
                       "env_steps_per_s": steps_done * self.n_runs / wall if wall > 0 else None,
                       "loop": getattr(self, "loop_timing", None), **self._timing(steps_done)},
            "per_run": [{"name": r.name, "seed": r.seed, "hyper": r.hyper, **r.labels, **e}
                        for r, e in zip(self.runs, final_eval)],
            "machine": {**machine_info(), **self._computation()},
        }
        points = self._per_point(values)
        if points:                       # a sweep: "final" pools its points; each point's own row
            summary["per_point"] = points
        write_json(self.out / "summary.json", summary)
        return summary

    def _per_point(self, values: list[float]) -> list[dict]:
        """``per_point`` of this population; [] for a fine-tuning population (its runs carry labels: arms and
        teams, which the curriculum reports)."""
        if any(r.labels for r in self.runs):
            return []
        return per_point([{"name": r.name, "seed": r.seed, "hyper": r.hyper} for r in self.runs], values)


class Trainer(PopulationTrainer):
    """One population of one config on a JAX environment, writing to ``out``.

    By default the population is ``population(cfg)``, every run starting from fresh networks. Fine-tuning
    passes its own ``runs`` and ``start``: per run, the initial ``params`` and the ``frozen`` pieces
    (behaviour prior, DoE classifiers), as numpy trees with a leading run axis; ``doe`` names the
    classifiers' form ("table" or "mlp").
    """

    def __init__(self, cfg: TrainConfig, out: str | Path, resume: bool = False, progress: str | None = None,
                 runs: list[RunSpec] | None = None, start: dict | None = None, doe: str | None = None,
                 keep_experience: bool = False, doe_hidden: tuple[int, ...] = DEFAULT_HIDDEN):
        setup_jax()
        self._setup(cfg, out, resume, progress, runs)
        self.env = build_env(cfg)
        prior = start is not None and "prior" in start.get("frozen", {})
        self.algo = make_algo(self._algo_config(cfg, keep_experience), self.env, prior=prior, doe=doe,
                              doe_hidden=doe_hidden)
        if isinstance(cfg.algo, PPOConfig):
            self._check_fine_tuning_pieces(prior, doe)
        self.bounds = self.env.return_bounds()
        self._schedule()

        # Split the population over the devices, padding it with copies of its last run to equal shares of
        # whole blocks. A run's numbers must never depend on the population it is part of. In blocks (``loop``
        # is blocks of one) every run is computed by the same program of the same shape whatever the
        # population, so that holds by construction, and blocks of padding copies are skipped. Batched over a
        # whole share (vmap), XLA compiles a batch of one run otherwise than one of several (a degenerate
        # axis is dropped, reductions and products are fused and ordered otherwise): there a device holds at
        # least two runs with networks, and a run's numbers can still move with its population to rounding.
        devices = select_devices(cfg)
        self.batching = resolve_batching(cfg, self.algo, devices[0].platform)
        self.block = resolve_block(cfg, self.batching)
        min_share = 2 if self.batching == "vmap" and not self.algo.matmul_free else self.block
        n_dev = min(len(devices), math.ceil(self.n_runs / min_share))
        share = max(math.ceil(self.n_runs / n_dev), min_share)
        share = math.ceil(share / self.block) * self.block
        self.padded = share * n_dev
        self.mesh = Mesh(np.array(devices[:n_dev]), ("pop",))
        self.devices = list(self.mesh.devices.flat)
        self.sharding = NamedSharding(self.mesh, PartitionSpec("pop"))
        real = [min(share, max(0, self.n_runs - d * share)) for d in range(n_dev)]
        self._n_local = jax.device_put(np.array(real, np.int32), self.sharding)
        self._population_tables(self.runs + [self.runs[-1]] * (self.padded - self.n_runs), start)
        self._build()

    # ---- compiled programs ----------------------------------------------------------------------------------
    def _build(self) -> None:
        algo, cfg = self.algo, self.cfg
        first_start = (None if self._start is None else
                       jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype), self._start))
        stat_shapes = jax.eval_shape(
            lambda s: algo.train_step(algo.init(jax.random.PRNGKey(0), s), algo.default_hyper())[1],
            first_start)
        self.stat_names = sorted(stat_shapes)

        def run_chunk(state, h, n_updates):
            """``n_updates`` updates of one run, with its statistics summed."""
            def body(_, carry):
                s, acc = carry
                s, stats = algo.train_step(s, h)
                return s, {k: acc[k] + stats[k] for k in acc}
            state = state._replace(episodes=state.episodes.cleared())
            return jax.lax.fori_loop(0, n_updates, body, (state, {k: jnp.zeros(()) for k in self.stat_names}))

        def evaluate_run(params, h, root, update):
            return algo.evaluate(params, h, jax.random.fold_in(root, update), cfg.eval.episodes,
                                 cfg.eval.greedy, self.eval_temperature(h))

        def unchanged_with_zero_sums(states, hp, n_updates):
            return states, {k: jnp.zeros(jax.tree_util.tree_leaves(hp)[0].shape) for k in self.stat_names}

        runs = functools.partial(map_runs, batching=self.batching, mesh=self.mesh, block=self.block)
        chunk = runs(run_chunk, in_axes=(0, 0, None), initial=unchanged_with_zero_sums)
        evaluate = runs(evaluate_run, in_axes=(0, 0, 0, None))
        init = runs(algo.init, in_axes=(0, 0 if self._start is not None else None))

        shard, n_local = self._shard, self._n_local
        states = jax.jit(init, out_shardings=self.sharding)(shard(self._init_keys), shard(self._start), n_local)
        hp = shard(self.hyper)
        t0 = time.perf_counter()
        chunk_fn = jax.jit(chunk, donate_argnums=0).lower(states, hp, np.int32(1), n_local).compile()
        eval_fn = jax.jit(evaluate).lower(states.params["actor"], hp, shard(self._eval_roots), np.int32(0),
                                          n_local).compile()
        self._chunk_fn = lambda states, hp, n_updates: chunk_fn(states, hp, n_updates, n_local)
        self._eval_fn = lambda params, hp, roots, update: eval_fn(params, hp, roots, update, n_local)
        self._programs = (chunk_fn, eval_fn)         # the compiled programs themselves (their text: tests)
        self.compile_time = time.perf_counter() - t0
        self._fresh_states = states

    def _shard(self, tree):
        return jax.device_put(tree, self.sharding)

    _place = _shard

    # ---- the PopulationTrainer's pieces --------------------------------------------------------------------
    def _advance(self, states, hp, update: int, n_updates: int):
        states, sums = self._chunk_fn(states, hp, np.int32(n_updates))
        yield states, n_updates, jax.device_get(sums), jax.device_get(states.episodes)

    def _evaluate(self, states, hp, eval_roots, update: int) -> np.ndarray:
        returns = np.asarray(self._eval_fn(states.params["actor"], hp, eval_roots, np.int32(update)))
        return returns[: self.n_runs]

    def _describe(self) -> str:
        return f"{self.n_runs} runs on {self.mesh.devices.size} {self.mesh.devices.flat[0].platform} device(s)"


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


def point_label(hyper: dict) -> str:
    """A sweep point's hyperparameters in a line: ``lr_actor=0.01 ent_coef=0.001``."""
    return " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in hyper.items()) or "(defaults)"


def unreadable_reason(err: BaseException, path: Path | None = None, limit: int = 160) -> str:
    """Why a file could not be read, in one short line: the underlying exception's type and the start of its
    message (a damaged npz can make numpy quote kilobytes of the file's raw bytes), the path not repeated."""
    cause = err.__context__ if isinstance(err, CheckpointError) and err.__context__ is not None else err
    text = str(err) if cause is err else str(cause)
    if path is not None:
        text = text.replace(f"{path}: ", "", 1).replace(str(path), path.name)
    text = " ".join("".join(c if c.isprintable() else " " for c in text).split())
    if len(text) > limit:
        text = text[:limit - 3].rstrip() + "..."
    return f"{type(cause).__name__}: {text}" if text else type(cause).__name__


def load_checkpoint(run_dir: str | Path, update: int | None = None) -> tuple[int, dict]:
    """(update, state) of a run directory's latest (or given) checkpoint, as numpy arrays with a leading run
    axis (padded runs included; population.json says which are real)."""
    folder = Path(run_dir) / "checkpoints"
    paths = sorted(folder.glob("update-*.npz"))
    if update is not None:
        paths = [p for p in paths if p.name == f"update-{update:09d}.npz"]
    if not paths:
        raise CheckpointError(f"{folder}: no checkpoint{'' if update is None else f' at update {update}'}")
    return int(paths[-1].stem.split("-")[1]), read_tree(paths[-1])[0]


def default_out_dir(cfg: TrainConfig) -> Path:
    return Path(cfg.out_dir) / cfg.name / time.strftime("%Y%m%d-%H%M%S")


__all__ = ["TrainConfig", "EvalConfig", "CheckpointConfig", "LogConfig", "PopulationTrainer", "Trainer", "load_config",
           "population", "to_dict"]
