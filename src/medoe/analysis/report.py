"""``medoe report DIR``: the paper's figures, tables and claims from the results on disk, ours beside the paper's.

Everything comes from files: every ``curriculum.json`` under DIR (a curriculum's record: its fine-tuning
population with each run's arm and team, its from-scratch baselines, the sub-task steps, the budget and the
code that wrote it), each run's ``metrics.jsonl`` and, where present, ``forgetting.json`` (``medoe
forgetting``). Written beside them:

* ``results.csv``: the tidy table, one row per run x evaluation (study, env, arm, kind, team, seed, sub-task
  steps, steps, N_tot = sub-task + own steps, team return, normalised return, Chainball table seed);
* ``report.md``: first the provenance (medoe version and commit of the report and of the results, date,
  budget, machine, wall time, Chainball table seeds, and per stage our steps and runs beside the paper's);
  the claims ledger (each claim of ``medoe/data/paper.yaml`` with the paper's value or "direction only", our
  numbers and effect, and a verdict: ``verdicts``); with several Chainball tables, the claims table by table
  and which tables fit the published numbers (``tables``); ``figure3.png`` (per environment every arm's mean
  and band over runs, curriculum arms shifted right by their sub-task steps), ``figure5-ENV.png`` (the
  ablation cells ``medoe-XYZ``), ``figure4.png`` (forgetting), ``figure-tables.png`` (per table, sorted), a
  summary table per environment and arm (final return mean ± 95% CI, steps to the level, area under the
  curve, wall time), Table 1 (Chainball, ours beside the paper's, its rows explained), and the interquartile
  mean with stratified-bootstrap CIs over environments (``rliable``, the optional ``report`` extra).

Definitions. A run's *final* return is its last evaluation; its *AUC* is the mean of its evaluations (the area
under its curve divided by the span, evaluations being evenly spaced); *steps to level* is the first N_tot at
which the arm's mean curve reaches the environment's level (``paper.yaml``'s ``levels``: 0.9; 0.75 on
football; none for an environment without return bounds or a level); 95% CIs are Student-t intervals over
runs (``stats.mean_ci95``). Names, arm order, colours and bands follow ``core.style`` everywhere.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml

from ..core.config import ConfigError
from ..core import curves as curves_lib
from ..core.curves import TEAM_RETURN, align, last_k_mean, read_evaluations, steps_to_level
from ..core.io import atomic_write, save_figure, write_text
from ..core.records import CurriculumRecord, read_curriculum, read_summary
from ..core.style import (ABLATION_LEGEND, ARM_NAMES, arm_colour, arm_label, arm_sort_key, band)
from ..core.stats import mean_ci95
from ..core.paper import env_family, paper_data
from .tables import _stage_dir, fit_markdown, table_fit, table_seed_of
from .verdicts import VERDICTS, verdict, welch

COLUMNS = ["study", "env", "arm", "kind", "team", "seed", "run", "subtask_steps", "step", "n_tot", "team_return",
           "normalised_return", "table_seed"]
PAPER_ARM_NAMES = ARM_NAMES


# ---- the tidy table -----------------------------------------------------------------------------------------
def _runs_of(record: CurriculumRecord, record_path: Path):
    """(kind, arm, run dir, per-run summary, sub-task steps, stage wall s) of every run of a curriculum record."""
    ft = record.finetune
    if ft:
        wall = ft["summary"].get("timing", {}).get("train_s")
        for r in ft["summary"]["per_run"]:
            yield ("curriculum", r.get("arm", "?"), _stage_dir(ft["dir"], record_path) / r["name"], r,
                   ft["offset_steps"], wall)
    for b in record.baselines:
        wall = b["summary"].get("timing", {}).get("train_s")
        for r in b["summary"]["per_run"]:
            yield "from scratch", b["label"], _stage_dir(b["dir"], record_path) / r["name"], r, 0, wall


def tidy_rows(results: str | Path) -> tuple[list[dict], dict]:
    """The tidy rows of every curriculum under ``results``, and per (env, arm) the stage wall times."""
    rows, walls = [], defaultdict(set)
    results = Path(results)
    records = sorted(results.rglob("curriculum.json"))
    if not records:
        raise ConfigError(f"{results}: no curriculum.json under it; expected the results folder of "
                          f"`medoe curriculum run` or `medoe reproduce`")
    for path in records:
        record = read_curriculum(path)
        ft = record.finetune or (record.baselines or [{}])[0]
        env = env_family(ft.get("summary", {}).get("env", "unknown"))
        table_seed = table_seed_of(_stage_dir(ft["dir"], path)) if ft.get("dir") else None
        for kind, arm, run_dir, run, offset, wall in _runs_of(record, path):
            if wall is not None:
                walls[(env, arm)].add(round(float(wall), 1))
            for m in read_evaluations(run_dir, TEAM_RETURN):
                rows.append({"study": record.name, "env": env, "table_seed": "" if table_seed is None else table_seed,
                             "arm": arm, "kind": kind,
                             "team": run.get("team", ""), "seed": run.get("seed", ""),
                             "run": str(run_dir.relative_to(results)) if run_dir.is_relative_to(results)
                             else str(run_dir), "subtask_steps": offset,
                             "step": m["step"], "n_tot": m["step"] + offset, "team_return": m["eval/team_return"],
                             "normalised_return": m.get("eval/normalised_return", float("nan"))})
    return rows, {k: sum(v) for k, v in walls.items()}


def unfinished_exploration(results: str | Path) -> dict:
    """(env, arm) -> why, for from-scratch arms whose runs stop before their exploration schedule ends (QMIX:
    epsilon still above its floor at the last step): a comparison with them is not a test of the claim."""
    from ..train.config import load_config
    out, results = {}, Path(results)
    for path in sorted(results.rglob("curriculum.json")):
        record = read_curriculum(path)
        for b in record.baselines:
            saved = _stage_dir(b["dir"], path) / "config.yaml"
            if not saved.is_file():
                continue
            cfg = load_config(saved)
            anneal = cfg.algo.exploration_anneal_steps
            if anneal and cfg.total_steps < anneal:
                env = env_family(b.get("summary", {}).get("env", cfg.env.id))
                out[(env, b["label"])] = (f"{arm_label(b['label'])} stops at {cfg.total_steps:,} steps, before its "
                                          f"epsilon schedule reaches its floor at {anneal:,}: not tested at this "
                                          f"budget")
    return out


def write_csv(rows: list[dict], path: str | Path) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS)
    w.writeheader()
    w.writerows(rows)
    atomic_write(path, buf.getvalue().encode())


# ---- per arm -----------------------------------------------------------------------------------------------
def env_metrics(rows: list[dict]) -> dict[str, str]:
    """env -> the return the report reads: ``normalised_return`` where the env defines its return bounds
    (ours), else ``team_return`` (e.g. a user's environment)."""
    out = {}
    for r in rows:
        if r["normalised_return"] == r["normalised_return"]:          # not NaN
            out[r["env"]] = "normalised_return"
        else:
            out.setdefault(r["env"], "team_return")
    return out


def arm_runs(rows: list[dict]) -> dict:
    """(env, arm) -> {"kind", "subtask_steps", "runs": {run key: [(n_tot, return), ...]}}, the return being
    ``env_metrics``' choice for the env."""
    out: dict = {}
    metric = env_metrics(rows)
    for r in rows:
        entry = out.setdefault((r["env"], r["arm"]), {"kind": r["kind"], "subtask_steps": r["subtask_steps"],
                                                      "runs": defaultdict(list)})
        entry["runs"][r["run"]].append((r["n_tot"], r[metric[r["env"]]]))
    for entry in out.values():
        for key in entry["runs"]:
            entry["runs"][key].sort()
    return out


def mean_curve(runs: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N_tot, mean, 95% CI half-width) over runs at the evaluation points they share (``curves.mean_curve``
    of the runs' (N_tot, return) curves)."""
    steps, values = align(([s for s, _ in v], [x for _, x in v]) for v in runs.values())
    return (steps, *curves_lib.mean_curve(values))


def summarise(rows: list[dict], walls: dict | None = None, levels: dict | None = None) -> dict:
    """(env, arm) -> runs, final mean ± CI, the finals, AUC mean ± CI, steps to the level, wall s."""
    levels = levels or paper_data()["levels"]
    out, metric = {}, env_metrics(rows)
    for (env, arm), entry in arm_runs(rows).items():
        finals = [v[-1][1] for v in entry["runs"].values()]
        aucs = [last_k_mean([x for _, x in v]) for v in entry["runs"].values()]
        m, ci = mean_ci95(finals)
        am, aci = mean_ci95(aucs)
        steps, curve, _ = mean_curve(entry["runs"])
        level = levels.get(env) if metric[env] == "normalised_return" else None   # a level only where given
        out[(env, arm)] = {"env": env, "arm": arm, "kind": entry["kind"], "runs": len(finals), "metric": metric[env],
                           "final": float(m), "final_ci95": float(ci), "finals": finals, "auc": float(am),
                           "auc_ci95": float(aci), "level": level,
                           "steps_to_level": steps_to_level(steps, curve, level) if level is not None else None,
                           "subtask_steps": entry["subtask_steps"],
                           "wall_s": (walls or {}).get((env, arm))}
    return out


# ---- the claims ledger -------------------------------------------------------------------------------------
def ledger(summary: dict, claims: list[dict] | None = None, forgetting: dict | None = None) -> list[dict]:
    """Per claim of ``paper.yaml`` (or ``claims``): its verdict on ``summary`` (``verdicts.verdict``), our
    numbers and effect, the paper's value ("direction only" where it states none), and for an inconclusive
    comparison the runs per arm it would need."""
    claims = claims if claims is not None else paper_data()["claims"]
    out = []
    for claim in claims:
        v = verdict(claim, summary, (forgetting or {}).get(claim["env"]))
        out.append({"id": claim["id"], "env": claim["env"], "claim": claim["claim"], "section": claim["section"],
                    "paper": claim.get("paper", "direction only"), "verdict": v.verdict,
                    "ours": v.ours or v.why, "effect": v.effect, "runs_needed": v.runs_needed, "why": v.why})
    return out


def ledger_markdown(entries: list[dict]) -> list[str]:
    lines = ["| claim | section | paper | ours | our effect | verdict | runs per arm to decide |",
             "|---|---|---|---|---|---|---:|"]
    for e in entries:
        need = (f"{e['runs_needed']:,}" if e["runs_needed"] is not None else
                "never (no effect seen)" if e["verdict"] == "inconclusive" else "")
        ours = e["ours"] + (f" ({e['why']})" if e["why"] and e["why"] not in e["ours"] else "")
        lines.append(f"| {e['claim']} | {e['section']} | {e['paper']} | {ours} | {e['effect']} | "
                     f"**{e['verdict']}** | {need} |")
    counts = {v: sum(e["verdict"] == v for e in entries) for v in VERDICTS}
    return lines + ["", ", ".join(f"{n} {v}" for v, n in counts.items() if n) + "."]


LEDGER_NOTE = ("Verdicts: **reproduced** when the 95% CI of the difference the claim is about excludes 0 in the "
               "claimed direction (for a level: the CI of the arm's mean lies on the claimed side of it), "
               "**contradicted** when it excludes 0 the other way, **inconclusive** when it holds 0, **not run** "
               "when an arm or study the claim needs is absent, **nothing learned at this budget** when every "
               "run of the arms compared ends below 0.1. Differences: Welch's CI (unequal variances); our "
               "effect: the difference ± its CI and Cohen's d. *Runs per arm to decide*: the least n per arm at "
               "which a Welch 95% CI would exclude 0 if the observed difference and per-arm standard deviations "
               "held (t at Welch's degrees of freedom for n runs each; against a level, Student t at n - 1). "
               "The paper column gives the value the paper states, or *direction only* where it states none.")


# ---- forgetting --------------------------------------------------------------------------------------------
def forgetting_curves(results: Path) -> dict:
    """env -> arm -> {"mean": the source-task normalised return per snapshot, averaged over the source tasks,
    "first" / "last": per run, at the first and last snapshot (averaged over the source tasks; absent in a
    forgetting.json written before they were recorded)}, from every ``forgetting.json`` found (the env is
    that of the fine-tuning stage it sits in)."""
    out: dict = {}
    for path in sorted(results.rglob("forgetting.json")):
        data = json.loads(path.read_text())
        env = "overcooked"
        if (path.parent / "config.yaml").exists():
            env = env_family((yaml.safe_load((path.parent / "config.yaml").read_text()) or {})
                             .get("env", {}).get("id", env))
        per_arm = defaultdict(list)
        for arms in data.get("curves", {}).values():
            for arm, entry in arms.items():
                per_arm[arm].append(entry)
        for arm, entries in per_arm.items():
            n = min(len(e["mean"]) for e in entries)
            got = {"mean": [float(np.mean([e["mean"][i] for e in entries])) for i in range(n)]}
            if all("first" in e and "last" in e for e in entries):
                got["first"] = [float(x) for x in np.mean([e["first"] for e in entries], axis=0)]
                got["last"] = [float(x) for x in np.mean([e["last"] for e in entries], axis=0)]
            out.setdefault(env, {})[arm] = got
    return out


# ---- figures -----------------------------------------------------------------------------------------------
BAND_RULE = ("bands: the 95% CI of the mean (Student t) with 5 or more runs, the runs' min–max with 2 to 4, none "
             "for one run; clipped to [0, 1] for the normalised return")


def _band_of(entry: dict, bounds) -> tuple:
    steps, values = align(([s for s, _ in v], [x for _, x in v]) for v in entry["runs"].values())
    mean, lo, hi, what = band(values, bounds)
    return steps, mean, lo, hi, what


def _level_line(ax, level) -> None:
    if level is not None:
        ax.axhline(level, color="grey", lw=0.6, ls=":", label=f"level {level:g} (steps to the level)")


def figure3(rows: list[dict], path: Path, levels: dict) -> dict:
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
            ax.plot(steps, m, color=colour, label=f"{arm_label(arm)} ({len(entry['runs'])})")
            ax.fill_between(steps, lo, hi, alpha=0.2, color=colour)
            drawn[env].append(arm)
            shift = max(shift, entry["subtask_steps"])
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


def figure5(rows: list[dict], env: str, path: Path) -> list[str] | None:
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
        ax.plot(steps, m, color=arm_colour(arm), label=f"{arm_label(arm)} ({len(entry['runs'])})")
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
            ax.plot(range(len(entry["mean"])), entry["mean"], color=arm_colour(arm), label=arm_label(arm))
        _dress(ax, f"{env}: source-task return during fine-tuning", "snapshot", "normalised return in the source task",
               steps_axis=False)
    fig.tight_layout()
    save_figure(fig, path)
    return True


# ---- aggregate ---------------------------------------------------------------------------------------------
def summary_is_raw(summary: dict, env: str) -> bool:
    return any(s["metric"] == "team_return" for (e, _), s in summary.items() if e == env)


def aggregate_iqm(summary: dict, reps: int = 2000, seed: int = 0) -> dict | str:
    """Per main arm: interquartile mean of the final normalised returns over environments (one task each),
    with rliable's stratified-bootstrap 95% CI; a message when rliable is not installed."""
    try:
        from rliable import library, metrics
    except ImportError:
        return "rliable is not installed (pip install -e '.[report]'); the aggregate is left out"
    envs = sorted({env for env, _ in summary if not summary_is_raw(summary, env)})
    if not envs:
        return "no environment here has a normalised return (its return bounds), so there is no aggregate"
    arms = sorted({arm for e, arm in summary if not arm.startswith("medoe-") and e in envs}, key=arm_sort_key)
    scores = {}
    for arm in arms:
        cols = [summary[(env, arm)]["finals"] for env in envs if (env, arm) in summary]
        if len(cols) != len(envs):
            continue
        n = min(len(c) for c in cols)
        scores[arm] = np.array([c[:n] for c in cols]).T          # [runs, tasks]
    if not scores:
        return "no arm was run in every environment"
    np.random.seed(seed)
    point, interval = library.get_interval_estimates(
        scores, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=reps)
    return {arm: {"iqm": float(point[arm][0]), "lo": float(interval[arm][0][0]), "hi": float(interval[arm][1][0]),
                  "runs": int(scores[arm].shape[0]), "envs": envs} for arm in scores}


# ---- Table 1 -----------------------------------------------------------------------------------------------
TABLE1_ROWS_NOTE = ["Rows, per state of the chain (1–11):",
                    "* **sub-optimal**: % of runs whose most likely joint action is not the state's optimal one;",
                    "* **PD NE**: of those, % whose joint action is a Nash equilibrium of the state's stage game "
                    "that the optimal joint action Pareto-dominates (no agent gains by deviating alone);",
                    "* **PD ε-NE**: of those, % that are such an equilibrium to within ε = 0.05 forward "
                    "probability (no agent gains more than ε by deviating alone)."]


def _analyse_once():
    """``equilibrium.analyse`` remembering its result per population folder, for one report."""
    from .equilibrium import analyse
    done: dict[Path, dict] = {}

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
    from .equilibrium import ROW_TITLES, pool_table1
    if analyse is None:
        from .equilibrium import analyse
    analyses = []
    for path in sorted(results.rglob("curriculum.json")):
        ft = read_curriculum(path).finetune
        if ft and env_family(ft["summary"]["env"]) == "chainball":
            try:
                analyses.append(analyse(_stage_dir(ft["dir"], path)))
            except (ConfigError, OSError, KeyError):      # not a tabular population, or files missing
                continue
    if not analyses:
        return None
    paper = paper_data()["table1"]
    arms = sorted(dict.fromkeys(a for an in analyses for a in an["arms"]), key=arm_sort_key)
    n = len(paper["suboptimal"])
    lines = ["| arm | row | " + " | ".join(str(i) for i in range(1, n + 1)) + " |",
             "|---|---|" + "---:|" * n]

    def cell(v):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.0f}"
    for key, title in ROW_TITLES.items():
        lines.append(f"| paper, Naive STC (48) | {title} | " + " | ".join(cell(v) for v in paper[key]) + " |")
    optimal = {}
    for arm in arms:
        pooled = pool_table1([an for an in analyses if arm in an["arms"]], arm)
        optimal[arm] = ([100.0 - v for v in pooled["suboptimal"]], pooled["runs"])
        for key, title in ROW_TITLES.items():
            lines.append(f"| {arm_label(arm)} ({pooled['runs']}) | {title} | "
                         + " | ".join(cell(v) for v in pooled[key]) + " |")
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


# ---- provenance --------------------------------------------------------------------------------------------
def _training_seconds(records: list[tuple[Path, CurriculumRecord]]) -> float:
    """compile_s + train_s summed over every population a curriculum record names (its source stages, the
    fine-tuning, the baselines), each counted once: the machine time of the training itself, which a
    curriculum re-run that skips finished stages does not change."""
    seen, total = set(), 0.0
    for path, r in records:
        dirs = [s.get("dir") for s in r.stages] + [(r.finetune or {}).get("dir")] + [b.get("dir") for b in r.baselines]
        for d in dirs:
            if not d:
                continue
            folder = _stage_dir(d, path)
            if folder in seen or not (folder / "summary.json").is_file():
                continue
            seen.add(folder)
            timing = read_summary(folder).timing
            total += float(timing.get("compile_s", 0.0)) + float(timing.get("train_s", 0.0))
    return total


def provenance(results: Path, records: list[tuple[Path, CurriculumRecord]], rows: list[dict]) -> list[str]:
    """The report's first lines: what wrote it and the results, when, at which budget, on what machine, how
    long, and per stage our steps and runs beside the paper's."""
    from ..core.runtime import code_version
    import datetime
    me = code_version()
    lines = ["## Provenance", "",
             f"* This report: medoe {me['medoe']}, commit {_commit_text(me)}, written "
             f"{datetime.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')}."]
    written = {(r.provenance or {}).get("commit") for _, r in records}
    produced = [f"{r.name}: medoe {r.provenance.get('medoe', '?')}, commit {_commit_text(r.provenance)}, "
                f"{r.provenance.get('finished', '?')}" for _, r in records if r.provenance]
    if produced:
        more = f"; and {len(produced) - 4} more" if len(produced) > 4 else ""
        lines.append(f"* The results: {'; '.join(produced[:4])}{more}.")
    if len(produced) < len(records):
        lines.append(f"* {len(records) - len(produced)} of {len(records)} curriculum records do not say which "
                     f"medoe wrote them (written before records carried it).")
    if len(written - {None}) > 1:
        lines.append("* **The results come from more than one commit.**")
    budgets = sorted({r.budget or "not recorded" for _, r in records})
    lines.append(f"* Budget: {', '.join(budgets)}.")
    machines = _machines(records)
    if machines:
        lines.append(f"* Machine: {'; '.join(machines)}.")
    wall = sum(r.wall_s or 0.0 for _, r in records)
    train = _training_seconds(records)
    lines.append(f"* Wall time of the curricula: {wall:,.0f} s ({wall / 3600:.2f} h) over {len(records)} "
                 f"curriculum record(s); their populations' own compile and training time (summary.json): "
                 f"{train:,.0f} s ({train / 3600:.2f} h).")
    seeds = sorted({r["table_seed"] for r in rows if r.get("table_seed") not in ("", None)})
    if seeds:
        lines.append(f"* Chainball table seeds: {_ranges(seeds)} ({len(seeds)} table{'s' if len(seeds) > 1 else ''}).")
    lines += ["", "| curriculum | stage | env steps per run (ours) | paper | runs (ours) | paper |",
              "|---|---|---:|---:|---:|---:|"]
    paper = paper_data().get("budgets", {})
    for _, r in records[:40]:
        env = env_family((r.finetune or (r.baselines or [{}])[0]).get("summary", {}).get("env", "?"))
        pb = paper.get(env, {})
        for s in r.stages:
            lines.append(f"| {r.name} | source {s['stage']} | {_steps_of(s):,} | {_fmt(pb.get('sources'))} | "
                         f"{len(s.get('teams', []))} | {_fmt(pb.get('source_seeds'))} |")
        if r.finetune:
            per_arm = defaultdict(int)
            for run in r.finetune["summary"]["per_run"]:
                per_arm[run.get("arm", "?")] += 1
            steps = r.finetune["summary"].get("steps_per_run", 0)
            cells = any(a.startswith("medoe-") for a in per_arm)
            lines.append(f"| {r.name} | fine-tuning ({len(per_arm)} arms) | {steps:,} | {_fmt(pb.get('finetune'))} | "
                         f"{_span(per_arm.values())} per arm | "
                         f"{_fmt(pb.get('ablation_runs_per_cell' if cells else 'finetune_runs_per_arm'))} |")
        for b in r.baselines:
            lines.append(f"| {r.name} | {arm_label(b['label'])} from scratch | "
                         f"{b['summary'].get('steps_per_run', 0):,} | {_fmt(pb.get('from_scratch'))} | "
                         f"{len(b['summary']['per_run'])} | {_fmt(pb.get('from_scratch_seeds'))} |")
    if len(records) > 40:
        lines.append(f"| ... | {len(records) - 40} more curricula | | | | |")
    return lines + [""]


def _span(values) -> str:
    lo, hi = min(values), max(values)
    return f"{lo}" if lo == hi else f"{lo}–{hi}"


def _commit_text(v: dict) -> str:
    if not v.get("commit"):
        return "unknown (not a git checkout)"
    return v["commit"][:10] + (" with uncommitted changes" if v.get("dirty") else " (clean)")


def _steps_of(stage: dict) -> int:
    steps = stage.get("steps", 0)
    return steps if isinstance(steps, int) else int(steps or 0)


def _fmt(v) -> str:
    return "–" if v is None else f"{v:,}" if isinstance(v, int) else str(v)


def _ranges(values: list[int]) -> str:
    out, start = [], values[0]
    for a, b in zip(values, values[1:] + [None]):
        if b != a + 1:
            out.append(f"{start}" if start == a else f"{start}–{a}")
            start = b
    return ", ".join(out)


def _machines(records) -> list[str]:
    seen = []
    for _, r in records:
        for s in [r.finetune["summary"]] if r.finetune else []:
            m = s.get("machine") or {}
            device = m.get("backend", "?")
            if m.get("device_kind") and m.get("device_kind") != device:
                device += f" ({m['device_kind']})"
            text = (f"{m.get('cpu', '?')} ({m.get('cpu_vector_isa', '?')}, {m.get('cpu_cores', '?')} cores), "
                    f"trained on {device}, JAX {m.get('jax', '?')}")
            if text not in seen:
                seen.append(text)
    return seen


# ---- many tables ---------------------------------------------------------------------------------------------
def per_table(rows: list[dict], levels: dict, claims: list[dict]) -> dict | None:
    """Chainball over several table seeds: per claim, its verdict on each table; None with one table or none."""
    seeds = sorted({r["table_seed"] for r in rows if r["env"] == "chainball" and r.get("table_seed") not in ("", None)})
    if len(seeds) < 2:
        return None
    chainball = [c for c in claims if c["env"] == "chainball"]
    verdicts, summaries = {}, {}
    for ts in seeds:
        summaries[ts] = summarise([r for r in rows if r["env"] == "chainball" and r.get("table_seed") == ts],
                                  None, levels)
        verdicts[ts] = {e["id"]: e for e in ledger(summaries[ts], chainball)}
    return {"seeds": seeds, "claims": chainball, "verdicts": verdicts, "summaries": summaries}


def per_table_markdown(tables: dict, fit: dict | None) -> list[str]:
    seeds, best = tables["seeds"], (fit or {}).get("best_fitting") or []
    lines = [f"Each Chainball claim's verdict on each of the {len(seeds)} target tables (table seeds "
             f"{_ranges(seeds)}), and on the best-fitting tables by the declared rule (below).", "",
             "| claim | reproduced | contradicted | inconclusive | other | on the best-fitting tables |",
             "|---|---:|---:|---:|---:|---|"]
    for c in tables["claims"]:
        got = [tables["verdicts"][ts][c["id"]]["verdict"] for ts in seeds]
        count = {v: got.count(v) for v in VERDICTS}
        other = len(got) - count["reproduced"] - count["contradicted"] - count["inconclusive"]
        on_best = ", ".join(f"{ts}: {tables['verdicts'][ts][c['id']]['verdict']}" for ts in best) or "–"
        lines.append(f"| {c['claim']} | {count['reproduced']} of {len(seeds)} | {count['contradicted']} | "
                     f"{count['inconclusive']} | {other} | {on_best} |")
    return lines


def figure_tables(tables: dict, path: Path, best: list | tuple = ()) -> bool:
    """Per table seed, sorted: MEDoE − STC + BP (final return, Welch 95% CI) and MEDoE's final return (95% CI);
    the ``best`` (best-fitting) tables marked."""
    rows = []
    for ts in tables["seeds"]:
        s = tables["summaries"][ts]
        medoe, bp = s.get(("chainball", "medoe")), s.get(("chainball", "bp"))
        if medoe is None or bp is None:
            continue
        d, h, _ = welch(medoe["finals"], bp["finals"])
        rows.append((ts, d, h, medoe["final"], medoe["final_ci95"]))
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


# ---- the report --------------------------------------------------------------------------------------------
def _arm_table(summary: dict, env: str, levels: dict) -> list[str]:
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
        reach = ("-" if level is None else f"{s['steps_to_level']:,}" if s["steps_to_level"] is not None else "never")
        wall = f"{s['wall_s']:.0f}" if s["wall_s"] else "-"
        lines.append(f"| {arm_label(arm)} | {s['kind']} | {s['runs']} | {s['final']:.3f} ± {s['final_ci95']:.3f} | "
                     f"{s['auc']:.3f} ± {s['auc_ci95']:.3f} | {reach} | {wall} |")
    return lines


def episode_gifs(records: list[tuple[Path, CurriculumRecord]], results: Path) -> tuple[list[str], float]:
    """Per environment (its first curriculum), one GIF of a final MEDoE team and one of the same target team
    under Naive STC, the evaluation's episode with seed 0 (``medoe.render``): report.md's lines and the seconds
    it took. Environments medoe cannot draw are named, not drawn."""
    import json
    import time
    from ..render import render
    t0, lines, done = time.perf_counter(), [], set()
    for path, r in records:
        ft = r.finetune or {}
        env = env_family(ft.get("summary", {}).get("env", "")) if ft else ""
        if not ft or env in done:
            continue
        folder = _stage_dir(ft["dir"], path)
        try:
            runs = json.loads((folder / "population.json").read_text())["runs"]
        except (OSError, ValueError, KeyError):
            continue
        first = {}
        for i, run in enumerate(runs):
            key = (run["labels"].get("arm"), run["labels"].get("team"))
            first.setdefault(key, i)
        pairs = [(team, first.get(("medoe", team)), first.get(("naive", team))) for _, team in first]
        pair = next(((t, m, n) for t, m, n in pairs if m is not None and n is not None), None)
        if pair is None:            # (an ablation grid: its arms are MEDoE's variants; the next curriculum)
            continue
        done.add(env)
        team, medoe_run, naive_run = pair
        try:
            shown = []
            for arm, run in (("medoe", medoe_run), ("naive", naive_run)):
                gif, frames, _ = render(folder, run=run, episodes=1, seed=0,
                                        out=results / f"episode-{env}-{arm}.gif", mp4=False)
                shown.append(f"[{arm_label(arm)}]({gif.name}) ({len(frames)} steps)")
            lines.append(f"* {env}, target team {team}, seed 0: " + ", ".join(shown))
        except (ConfigError, OSError, RuntimeError, KeyError, ValueError) as err:   # no checkpoint, a host env, ...
            lines.append(f"* {env}: not drawn ({type(err).__name__}: {err})")
    return lines, time.perf_counter() - t0


def report(results: str | Path, render_episodes: bool = True) -> dict:
    """Everything ``medoe report`` writes under ``results``; ``render_episodes`` False skips the episode GIFs
    (``--no-render``)."""
    results = Path(results)
    rows, walls = tidy_rows(results)
    write_csv(rows, results / "results.csv")
    records = [(p, read_curriculum(p)) for p in sorted(results.rglob("curriculum.json"))]
    data = paper_data()
    summary = summarise(rows, walls, data["levels"])
    for key, why in unfinished_exploration(results).items():
        if key in summary:
            summary[key]["unfinished"] = why
    forgetting = forgetting_curves(results)
    drawn = figure3(rows, results / "figure3.png", data["levels"])
    ablations = {env: figure5(rows, env, results / f"figure5-{env}.png") for env in drawn}
    has_fig4 = figure4(forgetting, results / "figure4.png")
    entries = ledger(summary, data["claims"], forgetting)
    iqm = aggregate_iqm(summary)
    analyse = _analyse_once()       # Table 1 and the table fit read the same populations: each analysed once
    t1 = table1(results, results / "figure-policy.png", analyse) if "chainball" in drawn else None
    tables = per_table(rows, data["levels"], data["claims"])
    fit = table_fit(results, analyse=analyse) if tables else None
    has_tables_fig = (figure_tables(tables, results / "figure-tables.png", (fit or {}).get("best_fitting", ()))
                      if tables else False)

    lines = [f"# Reproduction report: {results}", "", *provenance(results, records, rows),
             f"From {len(rows):,} evaluations of {sum(s['runs'] for s in summary.values())} runs "
             f"(`results.csv`). Final = a run's last evaluation; AUC = the mean of its evaluations; 95% CIs "
             f"over runs (Student t); steps to the level: the first N_tot at which the arm's mean curve reaches "
             f"it (curriculum arms include their sub-task steps). Figures: one colour per arm throughout; "
             f"{BAND_RULE}.", "", f"Names: {', '.join(f'{k} = {v}' for k, v in ARM_NAMES.items())}. "
             f"{ABLATION_LEGEND}", "", "## Claims ledger", ""]
    paper_envs = {c["env"] for c in data["claims"]}
    if paper_envs & {env for env, _ in summary}:
        if tables:
            lines += [f"Pooled over every run of the {len(tables['seeds'])} Chainball tables (each table is its own "
                      f"task: see *Chainball over many tables* for the claims table by table).", ""]
        lines += [*ledger_markdown(entries), "", LEDGER_NOTE]
    else:
        lines.append(f"The paper's claims concern {', '.join(sorted(paper_envs))}; none of them is in these "
                     f"results, so there is no ledger.")
    if tables:
        lines += ["", "## Chainball over many tables", "", *per_table_markdown(tables, fit), ""]
        if has_tables_fig:
            lines += ["![per table](figure-tables.png)", ""]
        if fit:
            lines += ["### Which tables fit the published numbers", "", *fit_markdown(fit), ""]
    lines += ["", "## Figure 3: learning curves", "", "![figure 3](figure3.png)", ""]
    for env in sorted(drawn):
        lines += _arm_table(summary, env, data["levels"])
        if ablations.get(env):
            lines += ["", f"Figure 5 ({env}): ![ablation](figure5-{env}.png)"]
        lines.append("")
    if t1:
        lines += ["## Table 1: equilibrium analysis (Chainball), ours beside the paper's", "", *TABLE1_ROWS_NOTE,
                  "", "The paper's rows are its Naive STC (48 runs).", "", t1, "",
                  "At a glance, per arm and state, the share of runs whose most likely joint action is optimal "
                  "(100 − the sub-optimal row):", "", "![policy picture](figure-policy.png)", ""]
    if has_fig4:
        lines += ["## Figure 4: forgetting", "", "![figure 4](figure4.png)", ""]
    if render_episodes:
        gifs, seconds = episode_gifs(records, results)
        if gifs:
            lines += ["## Episodes", "", "One evaluation episode (seed 0) of a final MEDoE team and of the same "
                      f"target team under Naive STC, as `medoe render` draws them ({seconds:.1f} s to render; "
                      "`medoe report --no-render` skips this):", "", *gifs, ""]
    lines += ["## Aggregate over environments", ""]
    if isinstance(iqm, str):
        lines.append(iqm + ".")
    else:
        lines += ["Interquartile mean of the final normalised return, stratified bootstrap 95% CI (rliable), "
                  f"over {', '.join(next(iter(iqm.values()))['envs'])}:", "", "| arm | runs per env | IQM | 95% CI |",
                  "|---|---:|---:|---:|"]
        for arm, v in iqm.items():
            lines.append(f"| {arm_label(arm)} | {v['runs']} | {v['iqm']:.3f} | [{v['lo']:.3f}, {v['hi']:.3f}] |")
    text = "\n".join(lines) + "\n"
    write_text(results / "report.md", text)
    out = {"rows": len(rows), "summary": {f"{e}/{a}": {k: v for k, v in s.items() if k != "finals"}
                                         for (e, a), s in summary.items()},
           "ledger": entries, "iqm": iqm, "figures": drawn,
           "per_table": ({str(ts): {k: e["verdict"] for k, e in v.items()} for ts, v in tables["verdicts"].items()}
                         if tables else None),
           "table_fit": fit}
    atomic_write(results / "report.json", (json.dumps(out, indent=1, default=str) + "\n").encode())
    return out
