"""What a population's evaluations come to: the one-line summary of an evaluation on the progress display
(``summary_text``), a sweep's rows per point (``per_point_of``), where the loop spent its time (``LoopTiming``)
and ``summary.json``, the final record of every run (``final_summary``)."""

from __future__ import annotations

import contextlib
import dataclasses
import time

from ..core.records import Final, RunRow, SummaryRecord, read_summary
from ..core.runtime import machine_info
from ..core.stats import mean_ci95
from .config import RunSpec, per_point, point_label
from .logs import Evaluation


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

    @contextlib.contextmanager
    def timed(self, what: str):
        """One evaluation, checkpoint or snapshot (``what``) counted, and its seconds added (when it returns)."""
        t = time.perf_counter()
        yield
        setattr(self, f"{what}_s", getattr(self, f"{what}_s") + (time.perf_counter() - t))
        setattr(self, f"{what}s", getattr(self, f"{what}s") + 1)

    def piece(self, seconds: float, last: bool) -> None:
        """A piece of a chunk on the device, of ``seconds`` to its results on the host (``last``: the chunk's)."""
        self.chunks_s += seconds
        self.pieces += 1
        self.chunks += int(last)

    def close(self, loop_s: float) -> None:
        """The host's seconds: the loop's (``loop_s``) less the device's and those of the timed pieces."""
        self.host_s = max(0.0, loop_s - self.chunks_s - self.evaluation_s - self.checkpoint_s - self.snapshot_s)


def per_point_of(runs: list[RunSpec], values: list[float]) -> list[dict]:
    """``per_point`` of a population's ``runs``; [] for a fine-tuning population (its runs carry labels: arms and
    teams, which the curriculum reports)."""
    if any(r.labels for r in runs):
        return []
    return per_point([{"name": r.name, "seed": r.seed, "hyper": r.hyper} for r in runs], values)


def summary_text(rows: list[Evaluation], runs: list[RunSpec], bounds) -> str:
    """An evaluation's line on the progress display: the (normalised, where ``bounds``) return's mean ± 95% CI
    over the runs, or per sweep point."""
    normalised = bounds is not None
    label = f"{'normalised' if normalised else 'team'} return"
    values = [e.metric(normalised) for e in rows]
    points = per_point_of(runs, values)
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


def memory_record(memory_estimate) -> dict:
    """The memory guard's estimate (``train.memory.Estimate``, or None) beside this process's measured peak
    resident memory (Linux: ru_maxrss in kB), for ``benchmarks/memory_estimate.py``."""
    import resource
    out = {"peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}
    if memory_estimate is not None:
        out["memory_estimate_bytes"] = memory_estimate.total
        out["memory_estimate_pieces"] = dataclasses.asdict(memory_estimate)
    return out


def summary_of(trainer, final_eval: list[Evaluation] | None, wall: float, steps_done: int) -> SummaryRecord:
    """``summary.json`` of a ``PopulationTrainer`` whose run trained ``steps_done`` env steps per run in ``wall``
    seconds (``final_eval``: every run's last evaluation; None: none was made)."""
    timing, machine = run_timing(trainer, wall, steps_done)
    return final_summary(trainer.cfg, trainer.runs, trainer.bounds, final_eval,
                         trainer.total_updates * trainer.steps_per_update, timing, machine)


def run_timing(trainer, wall: float, steps_done: int) -> tuple[dict, dict]:
    """``summary.json``'s timing and machine of a ``PopulationTrainer`` that trained ``steps_done`` env steps per
    run in ``wall`` seconds; a resumed run that was finished already (no step done) keeps those of its
    training, not of this re-read."""
    timing, machine = trainer.stepper.records(steps_done)
    timing = {"compile_s": trainer.compile_time, "train_s": wall,
              "env_steps_per_s": steps_done * trainer.n_runs / wall if wall > 0 else None,
              "loop": None if trainer.loop_timing is None else dataclasses.asdict(trainer.loop_timing), **timing}
    machine = {**machine_info(), **machine, **memory_record(trainer.memory_estimate)}
    earlier = trainer.out / "summary.json"
    if steps_done == 0 and earlier.is_file():
        try:
            before = read_summary(earlier)
            timing, machine = before.timing, before.machine
        except (ValueError, OSError):
            pass
    return timing, machine


def final_summary(cfg, runs: list[RunSpec], bounds, final_eval: list[Evaluation] | None, steps_per_run: int,
                  timing: dict, machine: dict) -> SummaryRecord:
    """``summary.json`` of a population of ``runs`` trained under ``cfg``: every run's last evaluation
    (``final_eval``; None: none was made), pooled in ``final`` and, for a sweep, per point."""
    normalised = bounds is not None
    key = "eval/normalised_return" if normalised else "eval/team_return"
    final_eval = final_eval or [None] * len(runs)
    values = [float("nan") if e is None else e.metric(normalised) for e in final_eval]
    team = [float("nan") if e is None else e.team_return for e in final_eval]
    return SummaryRecord(
        name=cfg.name, env=cfg.env.id, algo=cfg.algo.name, steps_per_run=steps_per_run, runs=len(runs),
        return_bounds=({"worst": float(bounds[0]), "best": float(bounds[1])} if normalised else None),
        final=Final.over(key, values),
        final_team_return=Final.over("eval/team_return", team), timing=timing,
        per_run=[RunRow(name=r.name, seed=r.seed, hyper=r.hyper,
                        extra={**r.labels, **({} if e is None else e.row())}) for r, e in zip(runs, final_eval)],
        machine=machine,
        per_point=per_point_of(runs, values) or None)   # a sweep: "final" pools its points; each point's own row


__all__ = ["LoopTiming", "final_summary", "memory_record", "per_point_of", "run_timing", "summary_of",
           "summary_text"]
