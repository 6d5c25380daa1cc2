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

The trainer's other jobs are their own modules': the population built (the env and the algorithm once, the
memory guard's call, the run slots and their tables) ``train.build``; the schedule of updates ``train.schedule``;
the run folder and resume ``train.resume``; a stop request ``train.stopping``; ``summary.json`` and the
evaluations' lines ``train.summary``. Checkpoints and snapshots are ``train.checkpoints``'; metrics.jsonl and
TensorBoard ``train.logs``'; the external trackers ``train.trackers``'.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from ..core.io import folder_lock, write_json
from ..core.monitor import Progress
from ..core.runtime import setup_jax
from .build import PopulationTables, algo_config, build_population, population_tables
from .checkpoints import Carried, Checkpoints
from .logs import Evaluation, RunLogs, RunningSums, evaluations, training_rows
from .resume import RunFolder, population_record
from .schedule import Schedule
from .stopping import StopRequest, stop_notice, stopped_note
from .summary import LoopTiming, summary_of, summary_text
from .trackers import check_trackers, tracked_population

if TYPE_CHECKING:
    from ..algos.medoe import FineTuneStart
    from ..core.records import SummaryRecord
    from .config import RunSpec, TrainConfig


class PopulationTrainer:
    """Trains one population of runs of one config, writing to ``out``: the outputs (``config.yaml``,
    ``population.json``, ``metrics.jsonl``, TensorBoard, checkpoints, snapshots, ``summary.json``), resume,
    the progress display, and the loop that interleaves chunks of updates with evaluation, logging,
    snapshots and checkpoints at the configured periods. How the updates and evaluations are computed is the
    ``stepper``'s (``steppers.Stepper``: compiled or host-stepped; ``trainers.make_trainer`` picks it).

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
        # a tracker's missing package, and W&B without a key: refused or said before any work (before compiling)
        check_trackers(cfg.log, self.out)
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
        """Every attribute of the trainer, built here: the population (``build.build_population``: its env and
        algorithm, its stepper and compiled programs), the schedule, the run folder and the checkpoints; and what
        a run fills in (its logs, the loop's timing, the final states)."""
        self.artefacts = artefacts
        self.progress_mode = progress or cfg.log.progress
        (self.runs, self.stepper, self.bounds, self.tables, self.fresh_states, self.stat_names,
         self.memory_estimate) = build_population(cfg, stepper, runs, start, keep_experience, env)
        self.n_runs = len(self.runs)
        self.env, self.algo, self.padded = self.stepper.env, self.stepper.algo, self.stepper.padded
        self.schedule = Schedule.of(cfg, self.algo.steps_per_update)
        self.steps_per_update, self.total_updates = self.schedule.steps_per_update, self.schedule.total_updates
        self.compile_time = self.stepper.compile_time
        self.checkpoints = Checkpoints(self.out, cfg, self.stepper, self.n_runs, self.steps_per_update, self._say,
                                       check_writer=self._lock.check)     # still this folder's writer
        record = population_record(self.runs, self.stepper, self.steps_per_update, self.total_updates)
        self.folder = RunFolder(cfg, self.out, record, self.checkpoints, self.algo.schedule_updates is None)
        self._hp = self.stepper.place(self.tables.hyper)
        self._eval_keys = self.stepper.place(self.tables.eval_roots)
        self.logs: RunLogs | None = None          # a run's (``_run``)
        self.loop_timing: LoopTiming | None = None     # the last run's loop: its pieces' counts and seconds
        self.final_states = None                  # the population's state when the last run finished

    def _zero_acc(self) -> RunningSums:
        return RunningSums.zeros(self.stat_names, self.padded, self.env.n_agents)

    def _say(self, text: str) -> None:
        if self.progress_mode != "off":
            print(text, flush=True)

    def _evaluate(self, update: int, states) -> list[Evaluation]:
        return evaluations(self.stepper.evaluate(states, self._hp, self._eval_keys, update), self.n_runs,
                           self.env.agents, self.bounds)

    # ---- a run ---------------------------------------------------------------------------------------------
    def run(self) -> SummaryRecord:
        """Train (or resume) the population (its ``summary.json`` record); the run folder is locked meanwhile
        (``io.folder_lock``: a second writer is refused, naming this process's host and pid)."""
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
        loaded = self.folder.open(self.resume, self.fresh_states, self._zero_acc())
        carried, states = ((loaded[0], self.stepper.restore(loaded[1])) if loaded is not None    # (a checkpoint
                           else (Carried(0, self._zero_acc()), self.fresh_states))  # inside a chunk: it goes on)
        start = carried.update
        keep_step = start * spu if loaded is not None else (-1 if self.resume else None)
        self.logs = RunLogs(self.out, self.runs, self.cfg.log, keep_step, tracked_population(self.cfg, self.out))
        progress = Progress(self.total_updates * spu, self.n_runs, self.progress_mode, start * spu)
        for line in (self.folder.message(self.resume, self.stepper.resume_note),
                     f"compiled in {self.compile_time:.1f}s; {self.stepper.describe()}",
                     self.schedule.length_note(self.cfg.total_steps)):      # said before training, not at the end
            if line is not None:
                progress.message(line)
        t_start = time.perf_counter()
        if start == 0 and self.cfg.eval.at_start and loaded is None:
            rows = self._evaluate(0, states)
            self.logs.emit(0, 0, [e.row() for e in rows], None)
            progress.message(f"[step 0] {summary_text(rows, self.runs, self.bounds)}")
        if start == 0 and self.schedule.snapshot_every:
            self.checkpoints.snapshot(0, states)
        progress.restart_clock()
        grace = self.cfg.log.stop_grace
        stop = StopRequest(lambda what: progress.message(stop_notice(what, grace)))
        with stop:
            carried, states, final_eval = self._train_loop(carried, states, progress, stop)
        update = carried.update
        if stop.requested and update < self.total_updates:      # (a stop in the last chunk just finishes)
            self.checkpoints.save(carried, states)  # inside a chunk: what its pieces summed so far, and its end
            self.checkpoints.wait()
            progress.message(stopped_note(update, spu))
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
        summary = summary_of(self, final_eval, wall, (update - start) * spu)
        self._lock.check()
        write_json(self.out / "summary.json", summary.to_json())
        files = [self.out / "summary.json", *(self.artefacts(self.out, summary) if self.artefacts else [])]
        self.logs.finish_tracking(files)
        return summary

    # ---- the loop ------------------------------------------------------------------------------------------
    def _train_loop(self, carried: Carried, states, progress, stop):
        """Chunks of updates with evaluation, logging, snapshots and checkpoints at their periods, until the
        budget is spent or a stop is requested (then at a consistent point: the last finished piece).
        Returns (what the population carries, states, the last evaluation's rows)."""
        final_eval: list[Evaluation] | None = None
        self.loop_timing = LoopTiming()
        t_loop = time.perf_counter()
        while carried.update < self.total_updates:
            # a chunk ends where the next evaluation, checkpoint, snapshot or log row falls (or where the
            # unfinished chunk of a checkpoint taken mid-chunk ended)
            target = carried.chunk_end or self.schedule.chunk_end(carried.update)
            carried, states = self._advance(carried, states, target, progress, stop)
            update = carried.update
            if stop.requested and update < target:
                break
            carried, eval_rows = self._at_chunk_end(carried, states)
            progress.update(update * self.steps_per_update,
                            summary_text(eval_rows, self.runs, self.bounds) if eval_rows else "")
            if eval_rows:
                final_eval = eval_rows
            if stop.requested and update != self.total_updates:
                break
        self.loop_timing.close(time.perf_counter() - t_loop)
        return carried, states, final_eval

    def _advance(self, carried: Carried, states, target: int, progress, stop) -> tuple[Carried, object]:
        """The chunk to update ``target``, in pieces that last at most half the stop's grace, until it ends or a
        stop is requested. Returns (what the population carries after the last piece, its states)."""
        timing, update, clock = self.loop_timing, carried.update, time.perf_counter
        t = clock()
        for piece in self.stepper.advance(states, self._hp, update, target - update, self.cfg.log.stop_grace / 2,
                                          carried.chunk_sums):
            piece_s = clock() - t                          # the device's work, to its results on the host
            timing.piece(piece_s, piece.last)
            states, carried = piece.states, carried.after(piece, target)
            if carried.update < target:
                progress.heartbeat(carried.update * self.steps_per_update, next_in=piece_s)
            if stop.requested:
                break
            t = clock()
        return carried, states

    def _at_chunk_end(self, carried: Carried, states) -> tuple[Carried, list[Evaluation] | None]:
        """What falls due at a chunk's end (``Schedule.due``): the log row of the statistics summed since the last
        (the sums start again from zero), the evaluation, the snapshot, the checkpoint. Returns (what the
        population carries on, the evaluation's rows or None)."""
        update, timing, due = carried.update, self.loop_timing, self.schedule.due(carried.update)
        train_rows = eval_rows = None
        if due.log:
            train_rows = training_rows(carried.sums, self.n_runs)
            carried = carried._replace(sums=self._zero_acc())
        if due.evaluation:
            with timing.timed("evaluation"):
                eval_rows = self._evaluate(update, states)
        if train_rows or eval_rows:
            self.logs.emit(update * self.steps_per_update, update, eval_rows and [e.row() for e in eval_rows],
                           train_rows)
        if due.snapshot:
            with timing.timed("snapshot"):
                self.checkpoints.snapshot(update, states)
        if due.checkpoint:
            with timing.timed("checkpoint"):
                self.checkpoints.save(carried, states)
        return carried, eval_rows


__all__ = ["PopulationTrainer", "PopulationTables", "population_tables", "StopRequest", "algo_config"]
