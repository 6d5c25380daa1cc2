"""A curriculum's results: evaluation curves, the per-arm table (final return, steps to a level) and plots."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..core.paper import paper_level
from ..core.curves import NORMALISED_RETURN, align, eval_curve, mean_curve, run_mean, steps_to_level
from ..core.records import RunRow, read_curriculum, read_summary
from ..core.stats import mean_ci95
from ..core.style import MIN_RUNS_FOR_CI, arm_colour, arm_label, arm_sort_key, band

BAND_NOTE = f"bands: 95% CI with {MIN_RUNS_FOR_CI}+ runs, else min–max"


def curves(run_dir: str | Path, runs: list[RunRow], metric: str = "eval/normalised_return"):
    """(steps, values [runs, evals]) of the given runs' evaluation curves."""
    return align(eval_curve(Path(run_dir) / r.name, metric) for r in runs)


def steps_to_reach(steps: np.ndarray, values: np.ndarray, level: float) -> int | None:
    """The first evaluation step at which the mean curve reaches ``level`` (None: never)."""
    if values.size == 0:
        return None
    return steps_to_level(steps, run_mean(values), level)


@dataclasses.dataclass
class ArmRow:
    """One arm or baseline of a curriculum: runs, final return mean and 95% CI, N_tot to reach a level."""
    arm: str
    kind: str                        # "curriculum" | "from scratch"
    runs: int
    final_mean: float
    final_ci95: float
    steps_to_level: int | None
    offset_steps: int


@dataclasses.dataclass
class ArmCurve:
    """An arm's or baseline's evaluation curve over runs: steps (shifted by the sub-task steps), mean, 95% CI,
    and the band drawn (``core.style.band``: ``lo``, ``hi``, ``what``)."""
    steps: list[int]
    mean: list[float]
    ci95: list[float]
    runs: int
    metric: str
    lo: list[float]
    hi: list[float]
    band: str


def arm_table(record, level: float | None = 0.9) -> list[ArmRow]:
    """Per arm and baseline: runs, final return mean and 95% CI, steps (N_tot) to reach ``level`` (None: no
    level, e.g. a raw team return; every ``steps_to_level`` is then None)."""
    record = read_curriculum(record)
    rows = []
    metric = record.finetune.summary.metric
    n_arms = len(record.finetune.arms)
    for i, (label, run_dir, runs, offset) in enumerate(record.populations()):
        steps, values = curves(run_dir, runs, metric)
        m, ci = mean_ci95([r.value(metric) for r in runs])
        reach = steps_to_reach(steps, values, level) if level is not None else None
        rows.append(ArmRow(label, "curriculum" if i < n_arms else "from scratch", len(runs), m, ci,
                           None if reach is None else reach + offset, offset))
    return rows


def arm_table_lines(record) -> list[str]:
    """``medoe curriculum run``'s table: per arm and baseline its runs, final return (95% CI) and, where the paper
    gives a level for the environment (normalised returns only), the steps to reach it."""
    record = read_curriculum(record)
    metric = record.finetune.summary.metric
    level = (paper_level(record.finetune.summary.env)
             if metric == NORMALISED_RETURN else None)          # a level only where the paper gives one
    head = f"steps to {level:g}" if level is not None else ""
    what = metric.split("/", 1)[1].replace("_", " ")
    lines = [f"{'arm':14s} {'runs':>5s} {'final (95% CI)':>18s} {head:>14s}   ({what})"]
    for row in arm_table(record, level):
        reach = ("" if level is None else f"{row.steps_to_level:,}" if row.steps_to_level is not None
                 else "never")
        lines.append(f"{row.arm:14s} {row.runs:5d} {row.final_mean:8.3f} ± {row.final_ci95:.3f}  {reach:>14s}")
    lines.append(f"(curriculum arms' steps include the {record.source_steps:,} source-task steps)")
    return lines


def arm_curves(record) -> dict[str, ArmCurve]:
    """Per fine-tuning arm and baseline, its evaluation curve over runs (steps shifted by the sub-task steps)."""
    record = read_curriculum(record)
    out = {}
    metric = record.finetune.summary.metric
    bounds = (0.0, 1.0) if metric == NORMALISED_RETURN else None
    for label, run_dir, runs, offset in record.populations():
        steps, values = curves(run_dir, runs, metric)
        mean, ci = mean_curve(values)
        _, lo, hi, what = band(values, bounds)
        out[label] = ArmCurve([int(s) + offset for s in steps], [float(m) for m in mean], [float(c) for c in ci],
                              len(runs), metric, [float(x) for x in lo], [float(x) for x in hi], what)
    return out


def plot_population(run_dir: str | Path, summary) -> Path:
    """``medoe train``'s ``curves.png``: the evaluation curve of a population, mean and 95% band over seeds,
    one line per sweep point (the runs' hyperparameters)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..core.io import save_figure
    summary = read_summary(summary)
    metric = summary.metric
    groups: dict[str, list[RunRow]] = {}
    for r in summary.per_run:
        label = ", ".join(f"{k} {v:.4g}" for k, v in sorted(r.hyper.items())) or summary.name
        groups.setdefault(label, []).append(r)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    bounds = (0.0, 1.0) if metric == NORMALISED_RETURN else None
    for label, runs in list(groups.items())[:12]:
        steps, values = curves(run_dir, runs, metric)
        if not values.size:
            continue
        m, lo, hi, what = band(values, bounds)
        line, = ax.plot(steps, m, label=f"{label} ({len(runs)} runs)")
        if len(runs) > 1:
            ax.fill_between(steps, lo, hi, alpha=0.2, color=line.get_color())
    ax.set_xlabel(f"env steps per run ({BAND_NOTE})")
    ax.set_ylabel(metric.split("/", 1)[1].replace("_", " "))
    ax.set_title(f"{summary.name}: {summary.algo} on {summary.env}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(run_dir) / "curves.png"
    save_figure(fig, path)
    return path


def plot_arm_curves(record, path: str | Path, title: str = "", level: float | None = None) -> dict:
    """Learning curves of every arm and baseline with 95% confidence bands, curriculum arms shifted right by
    their sub-task steps, as a PNG at ``path``, in the project's arm colours and band rule (``core.style``),
    with ``level`` marked (normalised returns only); returns the curves."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..core.io import save_figure
    record = read_curriculum(record)
    data = arm_curves(record)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    metric = NORMALISED_RETURN
    for label, c in sorted(data.items(), key=lambda kv: arm_sort_key(kv[0])):
        steps, m = np.array(c.steps), np.array(c.mean)
        if not steps.size:
            continue
        metric = c.metric
        colour = arm_colour(label)
        ax.plot(steps, m, color=colour, label=f"{arm_label(label)} ({c.runs} runs)")
        ax.fill_between(steps, c.lo, c.hi, alpha=0.2, color=colour)
    if record.source_steps:
        ax.axvline(record.source_steps, color="grey", lw=0.8, ls="--", label="sub-task steps")
    if metric == NORMALISED_RETURN and level is not None:
        ax.axhline(level, color="grey", lw=0.6, ls=":", label=f"level {level:g}")
    ax.set_xlabel(f"env steps (curriculum arms include the sub-task steps; {BAND_NOTE})", fontsize=8)
    ax.set_ylabel("normalised return" if metric == NORMALISED_RETURN else "team return")
    ax.set_title(title or record.name, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    return data
