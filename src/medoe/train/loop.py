"""One training loop for every population: ``PopulationTrainer``.

A population is every (sweep point, seed) pair of one config (``config.population``), or a fine-tuning
stage's runs. Every run has its own PRNG key derived from its seed alone, so its results do not depend on
which other runs share the population or on how it is split across devices. A ``stepper``
(``steppers.Stepper``) computes the updates and evaluations; this loop does everything else.

Between chunks of updates the loop evaluates, logs and checkpoints at the configured periods. A checkpoint
holds the whole population state (parameters, optimiser, JAX environments, PRNG keys) and the loop's running
sums, so ``resume`` continues exactly where the checkpoint left off (a host-stepped simulator excepted:
``steppers.host``).

Output directory::

    config.yaml          the resolved config       population.json   runs, seeds and hyperparameters
    run-000/metrics.jsonl, ...                     tensorboard/run-000/, ...
    checkpoints/update-000031250.npz               summary.json      final evaluation of every run
    snapshots/update-000031250.npz  (checkpoint.snapshots > 0: the acting parameters, never pruned)

Checkpoints and snapshots are ``train.checkpoints``'; metrics.jsonl and TensorBoard ``train.logs``'.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..algos.medoe import FineTuneStart
from ..core.config import ConfigError, dump_yaml
from ..core.io import folder_lock, write_json, write_text
from ..core.monitor import Progress
from ..core.records import Final, PopulationRecord, PopulationRun, RunRow, SummaryRecord, read_summary
from ..core.runtime import machine_info, setup_jax
from ..core.stats import mean_ci95
from .checkpoints import Carried, Checkpoints
from .logs import Evaluation, RunLogs, RunningSums, evaluations, training_rows
from .trackers import announce_offline, external_trackers, population_of, require_packages
from .config import RunSpec, TrainConfig, load_config, per_point, point_label, population, run_identity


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


def _next_multiple(u: int, period: int) -> int:
    return (u // period + 1) * period


@dataclasses.dataclass
class LoopTiming:
    """Where a run's training loop spent its time (``summary.json``'s ``timing.loop``): counts and seconds of the
    chunks' pieces on the device, evaluations, checkpoints, snapshots, and what the host did besides."""
    chunks: int = 0
    pieces: int = 0
    chunks_s: float = 0.0
    evaluations: int = 0
    evaluation_s: float = 0.0
    checkpoints: int = 0
    checkpoint_s: float = 0.0
    snapshots: int = 0
    snapshot_s: float = 0.0
    host_s: float = 0.0


class StopRequest:
    """Ctrl-C (SIGINT) or SIGTERM (what SLURM and Kubernetes send before a kill) during training: the first asks
    the loop to stop at the next consistent point and save a checkpoint there (``requested``); a second stops
    at once. ``on_first`` is called with what arrived ("interrupt" or "SIGTERM"). Installed only in the main
    thread (signal handlers cannot be set elsewhere); restores the previous handlers on exit."""

    def __init__(self, on_first=None):
        self.requested, self._on_first, self._previous = False, on_first, {}

    def _handle(self, signum, frame):
        import signal

        from ..core.signals import note_stop_signal
        note_stop_signal(signum)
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
    """Trains one population of runs of one config, writing to ``out``: the outputs (``config.yaml``,
    ``population.json``, ``metrics.jsonl``, TensorBoard, checkpoints, snapshots, ``summary.json``), resume,
    the progress display, and the loop that interleaves chunks of updates with evaluation, logging,
    snapshots and checkpoints at the configured periods.

    How the updates and evaluations are computed is the ``stepper``'s (``steppers.Stepper``): compiled chunks
    of updates for JAX environments (``steppers.compiled``), or host-stepped environments with compiled
    acting and updates (``steppers.host``). ``trainers.make_trainer`` picks it for a config.

    By default the population is ``population(cfg)``, every run starting from fresh networks. Fine-tuning
    passes its own ``runs`` and ``start`` (``algos.medoe.FineTuneStart``: per run, the initial parameters, the
    behaviour prior and the DoE classifiers); ``keep_experience`` keeps PPO's experience buffer (the
    curriculum's source runs, whose buffers train the classifiers).
    """

    def __init__(self, cfg: TrainConfig, out: str | Path, stepper: type, resume: bool = False,
                 progress: str | None = None, runs: list[RunSpec] | None = None,
                 start: FineTuneStart | None = None, keep_experience: bool = False,
                 artefacts: Callable[[Path, SummaryRecord], list[Path]] | None = None, env=None):
        setup_jax()
        self.cfg, self.out, self.resume = cfg, Path(out), resume
        require_packages(cfg.log)                      # a tracker's missing package, before any work
        announce_offline(cfg.log, self.out)            # W&B without a key: said before compiling, not after
        # the run folder's lock, taken before any compiling (a second writer is refused at once) and held until
        # run() ends; a set-up that fails releases it and leaves no folder it made
        made = not self.out.exists()
        self._lock = folder_lock(self.out, "run folder").acquire()
        try:
            self._set_up(cfg, stepper, progress, runs, start, keep_experience, artefacts, env)
        except BaseException:
            self._lock.release()
            if made and self.out.is_dir() and not any(self.out.iterdir()):
                self.out.rmdir()
            raise

    def _set_up(self, cfg, stepper, progress, runs, start, keep_experience, artefacts, env) -> None:
        """Every attribute of the trainer, built here: the population, its stepper and compiled programs, the
        schedule, the checkpoints; and what a run fills in (its logs, the loop's timing, the final states)."""
        self.artefacts = artefacts
        self.progress_mode = progress or cfg.log.progress
        self.memory_estimate = None
        if stepper.memory_guarded:
            env, self.memory_estimate = self._guard_memory(cfg, runs, start, keep_experience, env)
        self.runs = runs if runs is not None else population(cfg)
        self.n_runs = len(self.runs)
        self.stepper = stepper(cfg, self.runs, start, algo_config(cfg, keep_experience), env)
        self.env, self.algo, self.padded = self.stepper.env, self.stepper.algo, self.stepper.padded
        self.algo.check_runs([r.hyper for r in self.runs], start)
        self.bounds = self.env.return_bounds()
        self._schedule()
        specs = self.runs + [self.runs[-1]] * (self.padded - self.n_runs)
        self.tables = population_tables(self.algo, specs, start)
        self.fresh_states, self.stat_names = self.stepper.build(self.tables)
        self.compile_time = self.stepper.compile_time
        self.checkpoints = Checkpoints(self.out, cfg, self.stepper, self.n_runs, self.steps_per_update, self._say)
        self._hp = self.stepper.place(self.tables.hyper)
        self._eval_keys = self.stepper.place(self.tables.eval_roots)
        self.logs: RunLogs | None = None          # a run's (``_run``)
        self.loop_timing: LoopTiming | None = None     # the last run's loop: its pieces' counts and seconds
        self.final_states = None                  # the population's state when the last run finished

    @staticmethod
    def _guard_memory(cfg, runs, start, keep_experience, env):
        """Refuse, before anything is built for the runs (their specs included), a population whose estimated
        peak memory exceeds what is available (``train.memory``); returns the env it built for the estimate."""
        from ..algos import make_algo
        from ..envs.build import build_env
        from . import memory
        from .config import sweep_points
        from .devices import resolve_batching, resolve_block, select_devices
        n_runs = len(runs) if runs is not None else len(sweep_points(cfg)) * cfg.seeds
        env = env if env is not None else build_env(cfg)
        algo = make_algo(algo_config(cfg, keep_experience), env, start, cfg.total_steps)
        platform = select_devices(cfg)[0].platform
        batching = resolve_batching(cfg, algo, platform)
        concurrent = {"vmap": n_runs, "blocks": min(n_runs, resolve_block(cfg, batching) or 1)}.get(batching, 1)
        first = None if start is None else jax.tree_util.tree_map(
            lambda x: jax.ShapeDtypeStruct(np.shape(x)[1:], np.asarray(x).dtype), start.state_tree())
        est = memory.estimate(algo, env, first, n_runs, concurrent)
        memory.check(est, memory.available_bytes(platform), cfg.seeds, max(1, n_runs // cfg.seeds),
                     f"seeds={cfg.seeds}" if runs is None else f"{n_runs:,} runs", force=not cfg.memory_guard)
        return env, est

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

    def _population_info(self) -> PopulationRecord:
        return PopulationRecord(
            runs=[PopulationRun(**dataclasses.asdict(r)) for r in self.runs], padded_to=self.padded,
            devices=[str(d) for d in self.stepper.devices], steps_per_update=self.steps_per_update,
            total_updates=self.total_updates, extra=dict(self.stepper.population_fields))

    # ---- checkpoints ---------------------------------------------------------------------------------------
    def _zero_acc(self) -> RunningSums:
        return RunningSums.zeros(self.stat_names, self.padded, self.env.n_agents)

    def _say(self, text: str) -> None:
        if self.progress_mode != "off":
            print(text, flush=True)

    # ---- a run ---------------------------------------------------------------------------------------------
    def run(self) -> SummaryRecord:
        """Train (or resume) the population (its ``summary.json`` record); the run folder is locked meanwhile (``io.folder_lock``: a second
        writer is refused, naming this process's host and pid)."""
        if not self._lock.held:
            self._lock.acquire()                  # a second run() of this trainer
        try:
            return self._run()
        except BaseException:
            if self.logs is not None:             # the trackers' runs closed as not finished
                self.logs.finish_tracking(interrupted=True)
            raise
        finally:
            try:
                self.checkpoints.close()          # every checkpoint and snapshot on disk before the lock goes
            finally:
                self._lock.release()

    def _run(self) -> SummaryRecord:
        spu = self.steps_per_update
        loaded, had_run = self._open_folder()
        if loaded is not None:                    # (a checkpoint taken inside a chunk: that chunk goes on)
            carried, states = loaded[0], self.stepper.restore(loaded[1])
        else:
            carried, states = Carried(0, self._zero_acc()), self.fresh_states
        start = carried.update
        keep_step = start * spu if loaded is not None else (-1 if self.resume else None)
        tracked = external_trackers(self.cfg.log)           # (the git commit is asked only for a tracker)
        self.logs = RunLogs(self.out, self.runs, self.cfg.log, keep_step,
                            population_of(self.cfg, self.out, machine_info()) if tracked else None)
        progress = Progress(self.total_updates * spu, self.n_runs, self.progress_mode, start * spu)
        self._say_start(progress, start, loaded, had_run)
        t_start = time.perf_counter()
        if start == 0 and self.cfg.eval.at_start and loaded is None:
            rows = self._evaluate(0, states)
            self.logs.emit(0, 0, [e.row() for e in rows], None)
            progress.message(f"[step 0] {self._summary_text(rows)}")
        if start == 0 and self.snapshot_every:
            self._lock.check()
            self.checkpoints.snapshot(0, states)
        progress.restart_clock()
        grace = self.cfg.log.stop_grace
        stop = StopRequest(lambda what: progress.message(
            f"{what}: stopping after the current piece of work to save a checkpoint, within about {grace:g} s "
            f"(log.stop_grace; Ctrl-C or SIGTERM again to stop at once)"))
        with stop:
            carried, states, final_eval = self._train_loop(carried, states, progress, stop)
        update = carried.update
        if stop.requested and update < self.total_updates:      # (a stop in the last chunk just finishes)
            self._lock.check()
            self.checkpoints.save(carried, states)  # inside a chunk: what its pieces summed so far, and its end
            self.checkpoints.wait()
            progress.message(f"interrupted: checkpoint saved at update {update:,} (step {update * spu:,}); "
                             f"resume continues from there")
            progress.close()
            self.logs.close()
            raise KeyboardInterrupt
        progress.close()
        self.final_states = states
        wall = time.perf_counter() - t_start
        self.logs.close()
        if final_eval is None and loaded is not None:      # resumed an already finished run
            final_eval = self._evaluate(update, states)
        self.checkpoints.wait()                      # the last checkpoint on disk before the summary says done
        summary = self._write_summary(final_eval, wall, (update - start) * spu)
        files = [self.out / "summary.json", *(self.artefacts(self.out, summary) if self.artefacts else [])]
        self.logs.finish_tracking(files)
        return summary

    def _open_folder(self) -> tuple[tuple[Carried, Any] | None, bool]:
        """The run folder made ready: on resume its config checked and its latest readable checkpoint loaded;
        config.yaml and population.json written. Returns (the checkpoint's (carried, state), or None; whether
        the folder held a run before)."""
        cfg, out = self.cfg, self.out
        out.mkdir(parents=True, exist_ok=True)
        loaded = None
        had_run = (out / "config.yaml").exists()
        if self.resume:
            self._check_resumed_population()
            saved = out / "config.yaml"
            extended_from = None
            if saved.exists() and saved.read_text() != dump_yaml(cfg):
                extended_from = self._check_resumed_config(load_config(saved))
            lengths = sorted({*_extended_lengths(out), *([extended_from] if extended_from is not None else [])})
            for earlier in lengths:                      # checkpoints from before an extension
                self.checkpoints.accept_config(dataclasses.replace(cfg, total_steps=int(earlier)))
            loaded = self.checkpoints.load_latest(jax.device_get(self.fresh_states), self._zero_acc())
            if loaded is not None and loaded[0].update > self.total_updates:
                raise ConfigError(f"--resume {out} total_steps={cfg.total_steps:,}: the run is at step "
                                  f"{loaded[0].update * self.steps_per_update:,} already; a resumed run can "
                                  f"be extended, not shortened")
            if extended_from is not None:                # recorded once the resume is accepted
                write_json(out / EXTENDED_FILE, lengths)
        write_text(out / "config.yaml", dump_yaml(cfg))
        write_json(out / "population.json", self._population_info().to_json())
        return loaded, had_run

    def _check_resumed_population(self) -> None:
        """A resumed folder's runs (its population.json) against the runs this trainer was given: a population
        that another command made (a curriculum stage's arms and teams) is refused, nothing written."""
        path = self.out / "population.json"
        if not path.is_file():
            return
        key = lambda r: (r["name"], r["seed"], r.get("hyper", {}), r.get("labels", {}))     # noqa: E731
        saved = [key(r) for r in json.loads(path.read_text()).get("runs", [])]
        given = [key(r) for r in self._population_info().to_json()["runs"]]
        if saved != given:
            arms = sorted({r[3]["arm"] for r in saved if "arm" in r[3]})
            what = (f"a curriculum stage's {len(saved)} runs (arms {', '.join(arms)})" if arms else
                    f"{len(saved)} runs that this config does not make ({len(given)})")
            raise ConfigError(f"--resume {self.out}: its population.json holds {what}; resume it with the "
                              f"command that made it (medoe curriculum run FILE, or medoe reproduce ENV), "
                              f"which skips it when done")

    def _check_resumed_config(self, saved: TrainConfig) -> int | None:
        """A resumed run's config against the one it was written with: the same run (None), or the same run
        extended (``total_steps`` alone changed, where nothing compiled reads the run's length: the algorithm's
        ``schedule_updates`` is None; its earlier ``total_steps``); anything else is refused, naming each field
        that differs. Writes nothing."""
        cfg, out = self.cfg, self.out
        differs = _differences(run_identity(saved), run_identity(cfg))
        if not differs:
            return None
        if differs == ["total_steps"]:
            if self.algo.schedule_updates is None:          # its checkpoints are this run's, shorter
                return saved.total_steps
            raise ConfigError(f"--resume {out} total_steps={cfg.total_steps:,}: this run's compiled program "
                              f"reads its length (algo.anneal_lr: the learning rate anneals to 0 at "
                              f"{saved.total_steps:,} steps), so it cannot be extended; start a new run")
        shown = ", ".join(f"{k} ({_at(run_identity(saved), k)!r} -> {_at(run_identity(cfg), k)!r})"
                          for k in differs[:4]) + (", ..." if len(differs) > 4 else "")
        raise ConfigError(f"--resume {out}: the overrides or config given change {shown} from the run's "
                          f"{out / 'config.yaml'}; resume with no overrides (or total_steps=N alone, to extend "
                          f"the run)")

    def _say_start(self, progress, start: int, loaded, had_run: bool) -> None:
        spu, out = self.steps_per_update, self.out
        if loaded is not None:
            progress.message(f"resuming from update {start:,} (step {start * spu:,}){self.stepper.resume_note}"
                             + ("; already complete" if start == self.total_updates else ""))
        elif self.resume and self.checkpoints.unreadable:
            names = self.checkpoints.unreadable
            progress.message(f"resume: none of {out}'s {len(names)} checkpoint(s) is readable "
                             f"({', '.join(names[:3])}{', ...' if len(names) > 3 else ''}); starting from step 0")
        elif self.resume and had_run:
            progress.message(f"resume: {out} has no readable checkpoint (none was written before it stopped); "
                             f"starting from step 0")
        progress.message(f"compiled in {self.compile_time:.1f}s; {self.stepper.describe()}")
        if self.total_updates * spu != self.cfg.total_steps:        # said before training, not at the end
            progress.message(f"total_steps={self.cfg.total_steps:,} is not a whole number of updates of {spu:,} "
                             f"env steps: each run trains {self.total_updates:,} updates = "
                             f"{self.total_updates * spu:,} steps")

    def _evaluate(self, update: int, states) -> list[Evaluation]:
        return evaluations(self.stepper.evaluate(states, self._hp, self._eval_keys, update), self.n_runs,
                         self.env.agents, self.bounds)

    def _summary_text(self, rows: list[Evaluation]) -> str:
        normalised = self.bounds is not None
        label = f"{'normalised' if normalised else 'team'} return"
        values = [e.metric(normalised) for e in rows]
        points = self._per_point(values)
        if points:         # a sweep: every point its own mean ± CI (the best first where they are many)
            shown = sorted(points, key=lambda p: -p["mean"])[:3] if len(points) > 3 else points
            more = f" (best 3 of {len(points)} points)" if len(points) > 3 else ""
            return f"{label}{more} " + "; ".join(f"{point_label(p['hyper'])}: {p['mean']:.3f} ± "
                                                 f"{p['ci95']:.3f}" for p in shown)
        m, ci = mean_ci95(values)
        if not normalised:
            return f"{label} {m:.3f} ± {ci:.3f}"
        team, team_ci = mean_ci95([e.team_return for e in rows])     # the authors' unit, beside ours
        return f"{label} {m:.3f} ± {ci:.3f}; team return {team:.3f} ± {team_ci:.3f}"

    # ---- the loop ------------------------------------------------------------------------------------------
    def _train_loop(self, carried: Carried, states, progress, stop):
        """Chunks of updates with evaluation, logging, snapshots and checkpoints at their periods, until the
        budget is spent or a stop is requested (then at a consistent point: the last finished piece).
        Returns (what the population carries, states, the last evaluation's rows)."""
        cfg, spu, hp = self.cfg, self.steps_per_update, self._hp
        final_eval: list[Evaluation] | None = None
        pieces = self.loop_timing = LoopTiming()
        clock = time.perf_counter
        t_loop = clock()
        while carried.update < self.total_updates:
            update = carried.update
            # a chunk ends where the next evaluation, checkpoint, snapshot or log row falls (or where the
            # unfinished chunk of a checkpoint taken mid-chunk ended); its pieces last at most half the grace
            target = carried.chunk_end or min(
                self.total_updates, update + cfg.log.max_chunk_updates, _next_multiple(update, self.eval_every),
                _next_multiple(update, self.ckpt_every), _next_multiple(update, self.snapshot_every or self.total_updates),
                _next_multiple(update, self.log_every))
            t = clock()
            for piece in self.stepper.advance(states, hp, update, target - update, cfg.log.stop_grace / 2,
                                              carried.chunk_sums):
                piece_s = clock() - t                          # the device's work, to its results on the host
                pieces.chunks_s += piece_s
                pieces.pieces += 1
                pieces.chunks += int(piece.last)
                states, update = piece.states, update + piece.updates
                carried = Carried(update, carried.sums.added(piece.updates, piece.sums, piece.episodes),
                                  None if piece.last else target, piece.chunk_sums)
                if update < target:
                    progress.heartbeat(update * spu, next_in=piece_s)
                if stop.requested:
                    break
                t = clock()
            if stop.requested and update < target:
                break
            done = update == self.total_updates
            train_rows = eval_rows = None
            if update % self.log_every == 0 or done:
                train_rows = training_rows(carried.sums, self.n_runs)
                carried = carried._replace(sums=self._zero_acc())
            if update % self.eval_every == 0 or done:
                t = clock()
                eval_rows = self._evaluate(update, states)
                pieces.evaluation_s += clock() - t
                pieces.evaluations += 1
            if train_rows or eval_rows:
                self.logs.emit(update * self.steps_per_update, update, eval_rows and [e.row() for e in eval_rows],
                               train_rows)
            if self.snapshot_every and (update % self.snapshot_every == 0 or done):
                t = clock()
                self._lock.check()                # still this folder's writer (io.FolderLock.check)
                self.checkpoints.snapshot(update, states)
                pieces.snapshot_s += clock() - t
                pieces.snapshots += 1
            if update % self.ckpt_every == 0 or done:
                t = clock()
                self._lock.check()
                self.checkpoints.save(carried, states)
                pieces.checkpoint_s += clock() - t
                pieces.checkpoints += 1
            progress.update(update * spu, self._summary_text(eval_rows) if eval_rows else "")
            if eval_rows:
                final_eval = eval_rows
            if stop.requested and not done:
                break
        pieces.host_s = max(0.0, clock() - t_loop - pieces.chunks_s - pieces.evaluation_s
                               - pieces.checkpoint_s - pieces.snapshot_s)
        return carried, states, final_eval

    def _memory_record(self) -> dict:
        """The memory guard's estimate beside this process's measured peak resident memory (Linux: ru_maxrss
        in kB), for ``benchmarks/memory_estimate.py``."""
        import resource
        out = {"peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}
        if self.memory_estimate is not None:
            out["memory_estimate_bytes"] = self.memory_estimate.total
            out["memory_estimate_pieces"] = dataclasses.asdict(self.memory_estimate)
        return out

    def _write_summary(self, final_eval: list[Evaluation] | None, wall: float, steps_done: int) -> SummaryRecord:
        normalised = self.bounds is not None
        key = "eval/normalised_return" if normalised else "eval/team_return"
        final_eval = final_eval or [None] * self.n_runs
        values = [float("nan") if e is None else e.metric(normalised) for e in final_eval]
        team = [float("nan") if e is None else e.team_return for e in final_eval]
        timing, machine = self.stepper.records(steps_done)
        timing = {"compile_s": self.compile_time, "train_s": wall,
                  "env_steps_per_s": steps_done * self.n_runs / wall if wall > 0 else None,
                  "loop": None if self.loop_timing is None else dataclasses.asdict(self.loop_timing), **timing}
        machine = {**machine_info(), **machine, **self._memory_record()}
        earlier = self.out / "summary.json"
        if steps_done == 0 and earlier.is_file():   # resumed an already finished run: its timing and machine
            try:                                     # are those of the training, not of this re-read
                before = read_summary(earlier)
                timing, machine = before.timing, before.machine
            except (ValueError, OSError):
                pass
        summary = SummaryRecord(
            name=self.cfg.name, env=self.cfg.env.id, algo=self.cfg.algo.name,
            steps_per_run=self.total_updates * self.steps_per_update, runs=self.n_runs,
            return_bounds=({"worst": float(self.bounds[0]), "best": float(self.bounds[1])} if normalised else None),
            final=Final.over(key, values),
            final_team_return=Final.over("eval/team_return", team), timing=timing,
            per_run=[RunRow(name=r.name, seed=r.seed, hyper=r.hyper,
                            extra={**r.labels, **({} if e is None else e.row())}) for r, e in zip(self.runs, final_eval)],
            machine=machine,
            per_point=self._per_point(values) or None)   # a sweep: "final" pools its points; each point's own row
        self._lock.check()
        write_json(self.out / "summary.json", summary.to_json())
        return summary

    def _per_point(self, values: list[float]) -> list[dict]:
        """``per_point`` of this population; [] for a fine-tuning population (its runs carry labels: arms and
        teams, which the curriculum reports)."""
        if any(r.labels for r in self.runs):
            return []
        return per_point([{"name": r.name, "seed": r.seed, "hyper": r.hyper} for r in self.runs], values)


__all__ = ["PopulationTrainer", "PopulationTables", "population_tables", "StopRequest", "algo_config"]


#: a run folder's record of the lengths it had before ``--resume DIR total_steps=N`` extended it (their
#: checkpoints carry those configs' hashes)
EXTENDED_FILE = "extended.json"


def _extended_lengths(out: Path) -> list[int]:
    """The ``total_steps`` a run folder had before it was extended (none: an empty list)."""
    path = out / EXTENDED_FILE
    return [int(t) for t in json.loads(path.read_text())] if path.exists() else []


def _differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """The dotted keys at which two plain-data configs differ (a list that differs: the list's key)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b), key=str)
                for d in _differences(a.get(k), b.get(k), f"{prefix}{k}.")]
    return [] if a == b else [prefix.rstrip(".")]


def _at(data: dict, key: str) -> Any:
    for part in key.split("."):
        data = data.get(part) if isinstance(data, dict) else None
    return data
