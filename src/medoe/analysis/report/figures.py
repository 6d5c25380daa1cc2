"""The report's figures: Figure 3 (learning curves), 4 (forgetting), 5 (ablation cells), the tables figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...core.curves import align
from ...core.io import save_figure
from ...core.style import arm_colour, arm_label, arm_sort_key, band
from ..verdicts import welch
from ..records import ArmRuns, EvalRow
from .rows import arm_runs, env_metrics


# ---- figures -----------------------------------------------------------------------------------------------
BAND_RULE = ("bands: the 95% CI of the mean (Student t) with 5 or more runs, the runs' min–max with 2 to 4, none "
             "for one run; clipped to [0, 1] for the normalised return")


def _band_of(entry: ArmRuns, bounds) -> tuple:
    steps, values = align(([s for s, _ in v], [x for _, x in v]) for v in entry.runs.values())
    mean, lo, hi, what = band(values, bounds)
    return steps, mean, lo, hi, what


def _level_line(ax, level) -> None:
    if level is not None:
        ax.axhline(level, color="grey", lw=0.6, ls=":", label=f"level {level:g} (steps to the level)")


def figure3(rows: list[EvalRow], path: Path, levels: dict) -> dict:
    """One panel per environment; every main arm's mean and band (``BAND_RULE``) in the arm's colour; returns
    env -> the arms drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    per = arm_runs(rows)
    metric = env_metrics(rows)
    envs = sorted({env for env, _ in per})
    fig, axes = plt.subplots(1, len(envs), figsize=(5.2 * len(envs), 3.8), squeeze=False)
    drawn = {}
    for ax, env in zip(axes[0], envs):
        drawn[env] = []
        shift = 0
        normalised = metric[env] == "normalised_return"
        for (e, arm), entry in sorted(per.items(), key=lambda kv: arm_sort_key(kv[0][1])):
            if e != env or arm.startswith("medoe-"):
                continue
            steps, m, lo, hi, _ = _band_of(entry, (0.0, 1.0) if normalised else None)
            colour = arm_colour(arm)
            ax.plot(steps, m, color=colour, label=f"{arm_label(arm)} ({len(entry.runs)})")
            ax.fill_between(steps, lo, hi, alpha=0.2, color=colour)
            drawn[env].append(arm)
            shift = max(shift, entry.subtask_steps)
        if shift:
            ax.axvline(shift, color="grey", lw=0.8, ls="--", label="sub-task steps")
        if normalised:
            _level_line(ax, levels.get(env))
        _dress(ax, env, "N_tot (curriculum arms include the sub-task steps)",
               "normalised return" if normalised else "team return")
    fig.tight_layout()
    save_figure(fig, path)
    return {env: sorted(arms) for env, arms in drawn.items()}


def _steps_label(x, _pos=None) -> str:
    return f"{x / 1e6:g}M" if abs(x) >= 1e6 else f"{x / 1e3:g}k" if abs(x) >= 1e3 else f"{x:g}"


def _dress(ax, title: str, xlabel: str, ylabel: str, steps_axis: bool = True, **legend) -> None:
    from matplotlib.ticker import FuncFormatter
    if steps_axis:
        ax.xaxis.set_major_formatter(FuncFormatter(_steps_label))
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, **legend)


def figure5(rows: list[EvalRow], env: str, path: Path) -> list[str] | None:
    """The ablation cells of ``env`` (arms ``medoe-XYZ``), one line each; None when it has none."""
    per = {arm: e for (en, arm), e in arm_runs(rows).items() if en == env and arm.startswith("medoe-")}
    if not per:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.8))
    for arm, entry in sorted(per.items(), key=lambda kv: arm_sort_key(kv[0])):
        steps, m, _, _, _ = _band_of(entry, None)
        ax.plot(steps, m, color=arm_colour(arm), label=f"{arm_label(arm)} ({len(entry.runs)})")
    _dress(ax, f"{env}: MEDoE ablation (no bands, as the paper)", "N_tot", "normalised return", ncol=2)
    fig.tight_layout()
    save_figure(fig, path)
    return sorted(per)


def figure4(forgetting: dict, path: Path) -> bool:
    if not forgetting:
        return False
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(forgetting), figsize=(5.2 * len(forgetting), 3.6), squeeze=False)
    for ax, (env, arms) in zip(axes[0], sorted(forgetting.items())):
        for arm, entry in sorted(arms.items(), key=lambda kv: arm_sort_key(kv[0])):
            ax.plot(range(len(entry.mean)), entry.mean, color=arm_colour(arm), label=arm_label(arm))
        _dress(ax, f"{env}: source-task return during fine-tuning", "snapshot", "normalised return in the source task",
               steps_axis=False)
    fig.tight_layout()
    save_figure(fig, path)
    return True

def figure_tables(tables, path: Path, best: list | tuple = ()) -> bool:
    """Per table seed, sorted: MEDoE − STC + BP (final return, Welch 95% CI) and MEDoE's final return (95% CI);
    the ``best`` (best-fitting) tables marked."""
    rows = []
    for ts in tables.seeds:
        s = tables.summaries[ts]
        medoe, bp = s.get(("chainball", "medoe")), s.get(("chainball", "bp"))
        if medoe is None or bp is None:
            continue
        d, h, _ = welch(medoe.finals, bp.finals)
        rows.append((ts, d, h, medoe.final, medoe.final_ci95))
    if not rows:
        return False
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for ax, (col, ci, title, ref) in zip(axes, ((1, 2, "MEDoE − STC + BP (final normalised return)", 0.0),
                                                (3, 4, "MEDoE's final normalised return", 0.95))):
        order = sorted(rows, key=lambda r: r[col])
        x = np.arange(len(order))
        ax.errorbar(x, [r[col] for r in order], yerr=[r[ci] for r in order], fmt="o", color=arm_colour("medoe"),
                    capsize=3)
        marked = [i for i, r in enumerate(order) if r[0] in best]
        if marked:
            ax.plot(marked, [order[i][col] for i in marked], "k*", ms=10, label="best-fitting table")
        ax.axhline(ref, color="grey", lw=0.8, ls=":", label=("no difference" if ref == 0 else
                                                             "level 0.95 ('near 1.0')"))
        ax.set_xticks(x, [str(r[0]) for r in order], fontsize=7)
        _dress(ax, title + ", per table, sorted", "table seed", "", steps_axis=False)
    fig.tight_layout()
    save_figure(fig, path)
    return True
