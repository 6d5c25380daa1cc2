"""Learning curves: a run's evaluations read from its ``metrics.jsonl``, runs cut to their shared evaluations,
the mean curve over runs, the steps at which a curve reaches a level, and the mean of the last evaluations.

It lives in ``core`` because the curriculum's own table (``curriculum/results.py``) uses it as well as the
analysis layer above it.

Two sums over runs are kept apart because they round differently beyond 8 runs: ``mean_curve`` takes each
evaluation's runs as one column (``stats.mean_ci95``, numpy's pairwise sum: the report, the plots, the
forgetting and equilibrium curves), ``run_mean`` sums whole curves one run after another (``mean(axis=0)``:
the curriculum's steps to a level and the study's Monte-Carlo curves). Each caller keeps the one it had.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .io import read_jsonl
from .stats import mean_ci95

NORMALISED_RETURN = "eval/normalised_return"
TEAM_RETURN = "eval/team_return"


def read_evaluations(run_dir: str | Path, metric: str = TEAM_RETURN) -> list[dict]:
    """The rows of ``run_dir/metrics.jsonl`` that hold ``metric`` (every evaluation holds the team return)."""
    return [row for row in read_jsonl(Path(run_dir) / "metrics.jsonl") if metric in row]


def eval_metric(rows: Iterable[dict]) -> str:
    """The return a run is scored by: the normalised return where the env defines it, else the team return."""
    return NORMALISED_RETURN if any(NORMALISED_RETURN in r for r in rows) else TEAM_RETURN


def eval_curve(run_dir: str | Path, metric: str | None = None) -> tuple[list, list]:
    """(steps, values) of one run's evaluations of ``metric`` (None: ``eval_metric`` of its rows)."""
    rows = read_jsonl(Path(run_dir) / "metrics.jsonl")
    metric = metric or eval_metric(rows)
    rows = [row for row in rows if metric in row]
    return [row["step"] for row in rows], [row[metric] for row in rows]


def align(curves: Iterable[tuple[Sequence, Sequence]]) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values ``[runs, evaluations]``) of several runs' (steps, values) curves, each cut to the
    shortest; the steps are the first run's (runs of one population are evaluated at the same steps)."""
    curves = [(list(s), list(v)) for s, v in curves]
    if not curves:
        return np.asarray([]), np.asarray([])
    n = min(len(s) for s, _ in curves)
    return np.asarray(curves[0][0][:n]), np.asarray([v[:n] for _, v in curves])


def mean_curve(values) -> tuple[np.ndarray, np.ndarray]:
    """(mean, 95% CI half-width) over runs at each evaluation of ``values`` ``[runs, evaluations]``: each
    evaluation's runs as one column (``stats.mean_ci95``)."""
    values = np.asarray(values)
    stats = [mean_ci95(values[:, j]) for j in range(values.shape[1])] if values.size else []
    return np.array([m for m, _ in stats]), np.array([c for _, c in stats])


def run_mean(values) -> np.ndarray:
    """The mean over runs of ``values`` ``[runs, evaluations]`` as one reduction over the runs' axis (summed
    run after run; see the module's note for how it differs from ``mean_curve``'s)."""
    return np.asarray(values).mean(axis=0)


def steps_to_level(steps: Sequence, curve: Sequence, level: float) -> int | None:
    """The first step at which ``curve`` reaches ``level`` (``>=``), None when it never does."""
    for step, value in zip(steps, curve):
        if value >= level:
            return int(step)
    return None


def last_k_mean(values: Sequence[float], k: int | None = None) -> float:
    """The mean of the last ``k`` values of a curve (None: all of them, the area under the curve over its span
    when evaluations are evenly spaced)."""
    return float(np.mean(values if k is None else values[-k:]))
