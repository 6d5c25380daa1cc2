"""``medoe export RESULTS --format marl-eval|csv-long [--out DIR]``: a study's evaluations in the field's formats.

* ``marl-eval``: the JSON that InstaDeep's marl-eval reads (``data_process_pipeline``; used by JaxMARL and Mava):
  ``{env: {task: {algorithm: {run: {"step_0": {"step_count": N, metric: [values]}, ..., "absolute_metrics":
  {metric: [values]}}}}}}``. Here env is the paper's environment (chainball, overcooked, football), task
  ``target`` (its target task: marl-eval compares every algorithm of a task, and the main curriculum and the
  ablation curricula train on the same target), algorithm the arm (naive, bp, medoe, medoe-XYZ, ippo, mappo, qmix), run
  ``run_K`` in results.csv's order of runs, and ``step_count`` N_tot, the steps of the sub-tasks included, as
  the report's curves. marl-eval expects one value per evaluation episode; results.csv holds each
  evaluation's mean over its episodes, so each list has that one value (a mean, not episodes: marl-eval's
  confidence intervals over runs are right, its per-episode spreads are not available). ``absolute_metrics``
  is the run's last evaluation. Metrics: ``normalised_return`` (where the env has return bounds) and
  ``episode_return`` (the team return).
* ``csv-long``: a tidy table for pandas or seaborn, one row per evaluation and metric: study, env, arm, kind,
  team, seed, run, subtask_steps, step, n_tot, table_seed, metric, value.

Reads what ``medoe report`` reads: the results folder's curricula, or a shipped results.csv (.xz) alone.
``--arms`` keeps only the arms named: marl-eval's ``create_matrices_for_rliable`` wants every algorithm with the
same runs and evaluation steps, which a study's arms do not all have (4 IPPO runs beside 16 of each curriculum
arm, ablation cells at fewer): ``--arms naive,bp,medoe`` gives it one such set.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import defaultdict
from pathlib import Path

from ..core.config import ConfigError
from ..core.io import atomic_write
from .records import EvalRow
from .report.rows import tidy_rows

TASK = "target"
FORMATS = {"marl-eval": "marl-eval.json", "csv-long": "results-long.csv"}
#: results.csv's column -> the metric's name in the export (marl-eval's own name for a team's return)
METRICS = {"normalised_return": "normalised_return", "team_return": "episode_return"}


def marl_eval(rows: list[EvalRow]) -> dict:
    """The marl-eval structure of the rows (see the module's docstring)."""
    runs: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(dict)))
    for r in rows:
        runs[r.env][TASK][r.arm].setdefault(r.run, []).append(r)
    out: dict = {}
    for env, studies in runs.items():
        for study, arms in studies.items():
            for arm, by_run in arms.items():
                if "," in arm:
                    raise ConfigError(f"export: arm {arm!r} has a comma, which marl-eval refuses in algorithm names")
                target = out.setdefault(env, {}).setdefault(study, {}).setdefault(arm, {})
                for k, (run, evals) in enumerate(by_run.items()):
                    evals = sorted(evals, key=lambda e: e.n_tot)
                    entry = {f"step_{i}": {"step_count": int(e.n_tot), **_metrics(e)} for i, e in enumerate(evals)}
                    entry["absolute_metrics"] = _metrics(evals[-1])
                    target[f"run_{k}"] = entry
    return out


def _metrics(row: EvalRow) -> dict:
    values = {}
    for column, name in METRICS.items():
        v = getattr(row, column)
        if not (isinstance(v, float) and math.isnan(v)):
            values[name] = [float(v)]
    return values


LONG_COLUMNS = ["study", "env", "arm", "kind", "team", "seed", "run", "subtask_steps", "step", "n_tot",
                "table_seed", "metric", "value"]


def csv_long(rows: list[EvalRow]) -> str:
    """The tidy table (see the module's docstring) as CSV text."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(LONG_COLUMNS)
    for r in rows:
        for column, name in METRICS.items():
            v = getattr(r, column)
            if isinstance(v, float) and math.isnan(v):
                continue
            w.writerow([r.study, r.env, r.arm, r.kind, r.team, r.seed, r.run, r.subtask_steps, r.step, r.n_tot,
                        r.table_seed, name, repr(float(v))])
    return buf.getvalue()


def export(results: str | Path, fmt: str, out: str | Path | None = None, arms: list[str] | None = None) -> Path:
    """Write ``results``' evaluations in ``fmt`` (``FORMATS``) into the folder ``out`` (default: ``results``
    itself) as marl-eval.json or results-long.csv, atomically; ``arms``: only these arms. Returns the file."""
    if fmt not in FORMATS:
        raise ConfigError(f"export --format: got {fmt!r}; expected one of {', '.join(FORMATS)}")
    rows, _ = tidy_rows(results)
    if arms:
        present = sorted({r.arm for r in rows})
        unknown = [a for a in arms if a not in present]
        if unknown:
            raise ConfigError(f"export --arms: {', '.join(unknown)} not in these results; they have "
                              f"{', '.join(present)}")
        rows = [r for r in rows if r.arm in arms]
    path = Path(out if out is not None else results) / FORMATS[fmt]
    text = json.dumps(marl_eval(rows), indent=1) + "\n" if fmt == "marl-eval" else csv_long(rows)
    atomic_write(path, text.encode())
    return path


__all__ = ["FORMATS", "LONG_COLUMNS", "csv_long", "export", "marl_eval"]
