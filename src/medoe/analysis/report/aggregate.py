"""Tables of numbers: the per-arm summary, the interquartile mean (rliable), Chainball's Table 1."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...core.config import ConfigError
from ...core.records import read_curriculum
from ...core.style import arm_label, arm_sort_key
from ...core.paper import env_family, paper_data
from ..tables import _stage_dir


# ---- aggregate ---------------------------------------------------------------------------------------------
def summary_is_raw(summary: dict, env: str) -> bool:
    return any(s.metric == "team_return" for (e, _), s in summary.items() if e == env)


def iqm(scores) -> float:
    """The interquartile mean of all ``scores``: rliable's ``metrics.aggregate_iqm`` (scipy's ``trim_mean`` at
    0.25 over every score), by the same numpy operations, so bit for bit the same number, without scipy's
    per-call dispatch (0.4 ms a call, which 2,000 bootstrap samples per arm paid: most of a report's time)."""
    a = np.asarray(scores).ravel()
    low = int(0.25 * a.size)
    high = a.size - low
    trimmed = np.partition(a, (low, high - 1))[low:high]
    return np.mean(trimmed.astype(np.result_type(trimmed.dtype, np.float16)))     # floating, as scipy makes it


def aggregate_iqm(summary: dict, reps: int = 2000, seed: int = 0) -> dict | str:
    """Per main arm: interquartile mean of the final normalised returns over environments (one task each),
    with rliable's stratified-bootstrap 95% CI; a message when rliable is not installed."""
    try:
        from rliable import library
    except ImportError:
        return "rliable is not installed (pip install -e '.[report]'); the aggregate is left out"
    envs = sorted({env for env, _ in summary if not summary_is_raw(summary, env)})
    if not envs:
        return "no environment here has a normalised return (its return bounds), so there is no aggregate"
    arms = sorted({arm for e, arm in summary if not arm.startswith("medoe-") and e in envs}, key=arm_sort_key)
    scores = {}
    for arm in arms:
        cols = [summary[(env, arm)].finals for env in envs if (env, arm) in summary]
        if len(cols) != len(envs):
            continue
        n = min(len(c) for c in cols)
        scores[arm] = np.array([c[:n] for c in cols]).T          # [runs, tasks]
    if not scores:
        return "no arm was run in every environment"
    np.random.seed(seed)
    point, interval = library.get_interval_estimates(scores, lambda x: np.array([iqm(x)]), reps=reps)
    return {arm: {"iqm": float(point[arm][0]), "lo": float(interval[arm][0][0]), "hi": float(interval[arm][1][0]),
                  "runs": int(scores[arm].shape[0]), "envs": envs} for arm in scores}


# ---- Table 1 -----------------------------------------------------------------------------------------------
TABLE1_ROWS_NOTE = ["Rows, per state of the chain (1–11):",
                    "* **sub-optimal**: % of runs whose most likely joint action is not the state's optimal one;",
                    "* **PD NE**: of those, % whose joint action is a Nash equilibrium of the state's stage game "
                    "that the optimal joint action Pareto-dominates (no agent gains by deviating alone);",
                    "* **PD ε-NE**: of those, % that are such an equilibrium to within ε = 0.05 forward "
                    "probability (no agent gains more than ε by deviating alone)."]


def analyse_once():
    """``equilibrium.analyse`` remembering its result per population folder, for one report."""
    from ..equilibrium import analyse
    done: dict = {}

    def once(run_dir):
        key = Path(run_dir).resolve()
        if key not in done:
            done[key] = analyse(run_dir)
        return done[key]
    return once


def table1(results: Path, figure: Path | None = None, analyse=None) -> str | None:
    """Table 1 of every Chainball fine-tuning population under ``results``, pooled per arm, beside the paper's;
    with ``figure``, also the policy picture there (``policy_picture``). ``analyse``: ``equilibrium.analyse``
    or a memo of it."""
    results = Path(results)
    from ..equilibrium import ROW_TITLES, pool_table1
    if analyse is None:
        from ..equilibrium import analyse
    analyses = []
    for path in sorted(results.rglob("curriculum.json")):
        ft = read_curriculum(path).finetune
        if ft and env_family(ft.summary.env) == "chainball":
            try:
                analyses.append(analyse(_stage_dir(ft.dir, path)))
            except (ConfigError, OSError, KeyError):      # not a tabular population, or files missing
                continue
    if not analyses:
        return None
    paper = paper_data()["table1"]
    arms = sorted(dict.fromkeys(a for an in analyses for a in an.arms), key=arm_sort_key)
    n = len(paper["suboptimal"])
    lines = ["| arm | row | " + " | ".join(str(i) for i in range(1, n + 1)) + " |",
             "|---|---|" + "---:|" * n]

    def cell(v):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.0f}"
    for key, title in ROW_TITLES.items():
        lines.append(f"| paper, Naive STC (48) | {title} | " + " | ".join(cell(v) for v in paper[key]) + " |")
    optimal = {}
    for arm in arms:
        pooled = pool_table1([an for an in analyses if arm in an.arms], arm)
        optimal[arm] = ([100.0 - v for v in pooled.suboptimal], pooled.runs)
        for key, title in ROW_TITLES.items():
            lines.append(f"| {arm_label(arm)} ({pooled.runs}) | {title} | "
                         + " | ".join(cell(v) for v in pooled.row(key)) + " |")
    if figure is not None:
        policy_picture(optimal, [100.0 - v for v in paper["suboptimal"]], figure)
    return "\n".join(lines)


def policy_picture(optimal: dict, paper: list, path: Path) -> Path:
    """Table 1 at a glance: per arm (rows, the paper's Naive STC first) and chain state (columns), the % of runs
    whose most likely joint action is the state's optimal one (100 − the sub-optimal row), as a heatmap."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    labels = ["paper: Naive STC (48)"] + [f"{arm_label(a)} ({n})" for a, (_, n) in optimal.items()]
    grid = np.array([paper] + [v for v, _ in optimal.values()], float)
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * grid.shape[1], 0.9 + 0.42 * grid.shape[0]))
    im = ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=100, aspect="auto")
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            ax.text(j, i, f"{grid[i, j]:.0f}", ha="center", va="center", fontsize=7)
    ax.set_xticks(range(grid.shape[1]), [str(s) for s in range(1, grid.shape[1] + 1)])
    ax.set_yticks(range(grid.shape[0]), labels)
    ax.set_xlabel("chain state")
    ax.set_title("% of runs whose most likely joint action is the state's optimum", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.03)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path

# ---- the report --------------------------------------------------------------------------------------------
def arm_summary_lines(summary: dict, env: str, levels: dict) -> list[str]:
    raw = summary_is_raw(summary, env)
    level = levels.get(env) if not raw else None
    reach_col = f"steps to {level:g}" if level is not None else "steps to a level"
    lines = [f"## {env}: per arm", ""]
    if raw:
        lines += ["This environment has no return bounds: the table is of the team return (the sum of the "
                  "agents' returns), not normalised, and no level is set, so there are no steps to a level.", ""]
    lines += [f"| arm | kind | runs | final (mean ± 95% CI) | AUC | {reach_col} | wall s (stage) |",
              "|---|---|---:|---:|---:|---:|---:|"]
    for (e, arm), s in sorted(summary.items(), key=lambda kv: arm_sort_key(kv[0][1])):
        if e != env:
            continue
        reach = ("-" if level is None else f"{s.steps_to_level:,}" if s.steps_to_level is not None else "never")
        wall = f"{s.wall_s:.0f}" if s.wall_s else "-"
        lines.append(f"| {arm_label(arm)} | {s.kind} | {s.runs} | {s.final:.3f} ± {s.final_ci95:.3f} | "
                     f"{s.auc:.3f} ± {s.auc_ci95:.3f} | {reach} | {wall} |")
    return lines
