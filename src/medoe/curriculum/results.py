"""A curriculum's results: evaluation curves, the per-arm table (final return, steps to a level) and plots."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.curves import NORMALISED_RETURN, align, eval_curve, mean_curve, run_mean, steps_to_level
from ..core.records import read_curriculum, read_summary
from ..core.stats import mean_ci95
from ..core.style import MIN_RUNS_FOR_CI, arm_colour, arm_label, arm_sort_key, band

BAND_NOTE = f"bands: 95% CI with {MIN_RUNS_FOR_CI}+ runs, else min–max"


def curves(run_dir: str | Path, runs: list[dict], metric: str = "eval/normalised_return"):
    """(steps, values [runs, evals]) of the given runs' evaluation curves."""
    return align(eval_curve(Path(run_dir) / r["name"], metric) for r in runs)


def steps_to_reach(steps: np.ndarray, values: np.ndarray, level: float) -> int | None:
    """The first evaluation step at which the mean curve reaches ``level`` (None: never)."""
    if values.size == 0:
        return None
    return steps_to_level(steps, run_mean(values), level)


def arm_table(record, level: float | None = 0.9) -> list[dict]:
    """Per arm and baseline: runs, final return mean and 95% CI, steps (N_tot) to reach ``level`` (None: no
    level, e.g. a raw team return; every ``steps_to_level`` is then None)."""
    record = read_curriculum(record)
    rows = []
    ft = record.finetune
    per_run = ft["summary"]["per_run"]
    metric = ft["summary"]["final"]["metric"]
    for arm in ft["arms"]:
        runs = [r for r in per_run if r.get("arm") == arm]
        steps, values = curves(ft["dir"], runs, metric)
        m, ci = mean_ci95([r[metric] for r in runs])
        reach = steps_to_reach(steps, values, level) if level is not None else None
        rows.append({"arm": arm, "kind": "curriculum", "runs": len(runs), "final_mean": m, "final_ci95": ci,
                     "steps_to_level": None if reach is None else reach + ft["offset_steps"],
                     "offset_steps": ft["offset_steps"]})
    for b in record.baselines:
        per_run = b["summary"]["per_run"]
        steps, values = curves(b["dir"], per_run, metric)
        m, ci = mean_ci95([r[metric] for r in per_run])
        rows.append({"arm": b["label"], "kind": "from scratch", "runs": len(per_run), "final_mean": m,
                     "final_ci95": ci, "steps_to_level": steps_to_reach(steps, values, level) if level is not None
                     else None, "offset_steps": 0})
    return rows


def arm_curves(record) -> dict:
    """Per fine-tuning arm and baseline: {"steps": steps shifted by the sub-task steps (N_tot), "mean", "ci95",
    "runs"} of the normalised-return evaluation curve over runs."""
    record = read_curriculum(record)
    out = {}
    ft = record.finetune
    metric = ft["summary"]["final"]["metric"]
    groups = [(arm, ft["dir"], [r for r in ft["summary"]["per_run"] if r.get("arm") == arm], ft["offset_steps"])
              for arm in ft["arms"]]
    groups += [(b["label"], b["dir"], b["summary"]["per_run"], 0) for b in record.baselines]
    bounds = (0.0, 1.0) if metric == NORMALISED_RETURN else None
    for label, run_dir, runs, offset in groups:
        steps, values = curves(run_dir, runs, metric)
        mean, ci = mean_curve(values)
        _, lo, hi, what = band(values, bounds)
        out[label] = {"steps": [int(s) + offset for s in steps], "mean": [float(m) for m in mean],
                      "ci95": [float(c) for c in ci], "runs": len(runs), "metric": metric,
                      "band": {"lo": [float(x) for x in lo], "hi": [float(x) for x in hi], "what": what}}
    return out


def plot_population(run_dir: str | Path, summary) -> Path:
    """``medoe train``'s ``curves.png``: the evaluation curve of a population, mean and 95% band over seeds,
    one line per sweep point (the runs' hyperparameters)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..core.io import save_figure
    summary = read_summary(summary)
    metric = summary.final["metric"]
    groups: dict[str, list[dict]] = {}
    for r in summary.per_run:
        label = ", ".join(f"{k} {v:.4g}" for k, v in sorted(r.get("hyper", {}).items())) or summary.name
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
        steps, m = np.array(c["steps"]), np.array(c["mean"])
        if not steps.size:
            continue
        metric = c["metric"]
        colour = arm_colour(label)
        ax.plot(steps, m, color=colour, label=f"{arm_label(label)} ({c['runs']} runs)")
        ax.fill_between(steps, c["band"]["lo"], c["band"]["hi"], alpha=0.2, color=colour)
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
