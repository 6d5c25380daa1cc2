"""The analysis of a study over table seeds (``medoe bench chainball-curriculum --table-seeds``,
``studies/bench.chainball_study``): per arm, pooled over the seeds' runs, each final measure's mean and 95% CI and the steps at which
the mean curve reaches a level (``pool``); the paired differences between arms (``paired``); the study as
Markdown (``study_markdown``).

A study's result holds ``per_seed``: table seed -> {"arms": arm -> row, "wall_s"}, a row holding the arm's runs,
its sub-task steps (``offset``), the final Monte-Carlo evaluations (``mc_final``), the Monte-Carlo mean curve
(``mc_steps``, ``mc_curve``) and, for tabular populations, the exact returns of the final policies
(``exact_own``, ``exact_t1``, ``exact_greedy``) and the exact curves from snapshots (``exact_steps``,
``exact_curve_t1``, ``exact_curve_own``).
"""

from __future__ import annotations

import numpy as np

from ..core.curves import NORMALISED_RETURN, run_mean, steps_to_level
from ..core.records import read_curriculum
from ..core.stats import mean_ci95
from ..curriculum.results import curves
from .equilibrium import PAPER_TABLE1, ROW_TITLES, row_distance


def seed_rows(record, exact: dict) -> dict:
    """One table seed's rows, per fine-tuning arm and baseline, from its curriculum record and the exact analyses
    of its populations (``equilibrium.analyse_any``: arm, or ``<curriculum>-<baseline>``, -> the arm's entry)."""
    record = read_curriculum(record)
    n_arms = len(record.finetune.arms)
    rows = {}
    for i, (arm_label, run_dir, runs, offset) in enumerate(record.populations()):
        exact_key = arm_label if i < n_arms else f"{record.name}-{arm_label}"
        steps, values = curves(run_dir, runs)
        e = exact.get(exact_key)
        row = {"runs": len(runs), "offset": offset, "mc_final": [r.value(NORMALISED_RETURN) for r in runs],
               "mc_steps": [int(x) + offset for x in steps], "mc_curve": run_mean(values).tolist()}
        if e is not None:
            row.update({f"exact_{k}": v for k, v in e.exact_per_run.items()})
            row["eval_temperature"] = e.eval_temperature
            if e.exact_curve is not None:
                curve = e.exact_curve
                row.update(exact_steps=[int(x) + offset for x in curve["steps"]], exact_curve_t1=curve["t1"],
                           exact_curve_own=curve["own"])
        rows[arm_label] = row
    return rows


def seed_arm(study: dict, ts: int, arm: str) -> dict:
    """One arm's row of table seed ``ts`` in a study's result (its seeds keyed by int, or by str once read back
    from ``study.json``); {} where it has none."""
    seeds = study["per_seed"]
    entry = seeds.get(ts) or seeds.get(str(ts)) or {"arms": {}}
    return entry["arms"].get(arm, {})


def pool(per_seed: dict, level: float) -> dict:
    """Per arm, over every seed's runs: mean ± 95% CI of each final measure, and steps to ``level`` of the
    mean of the seeds' mean curves (every seed has the same runs per arm and evaluation steps)."""
    arms = dict.fromkeys(label for s in per_seed.values() for label in s["arms"])
    out = {}
    for arm in arms:
        rows = [s["arms"][arm] for s in per_seed.values() if arm in s["arms"]]
        entry = {"runs": sum(r["runs"] for r in rows), "seeds": len(rows)}
        for key in ("mc_final", "exact_own", "exact_t1", "exact_greedy"):
            if all(key in r for r in rows):
                m, ci = mean_ci95([v for r in rows for v in r[key]])
                entry[key] = {"mean": float(m), "ci95": float(ci)}
        for steps_key, curve_key, name in (("mc_steps", "mc_curve", "mc"), ("exact_steps", "exact_curve_t1", "exact_t1")):
            if all(curve_key in r for r in rows):
                n = min(len(r[curve_key]) for r in rows)
                curve = run_mean([r[curve_key][:n] for r in rows])
                entry[f"steps_to_level_{name}"] = steps_to_level(rows[0][steps_key][:n], curve, level)
                entry[f"per_seed_steps_to_level_{name}"] = [steps_to_level(r[steps_key], r[curve_key], level)
                                                            for r in rows]
        out[arm] = entry
    return out


def paired(per_seed: dict, arms: list[str]) -> dict:
    """Per pair of curriculum arms: the mean ± 95% CI of the difference between their runs that share a target
    team, a fine-tuning seed and a table seed (every arm lists its runs in the same team-and-seed order)."""
    out = {}
    for i, a in enumerate(arms):
        for b in arms[i + 1:]:
            entry = {}
            for key in ("exact_own", "exact_t1", "exact_greedy", "mc_final"):
                diffs = [x - y for s in per_seed.values() if a in s["arms"] and b in s["arms"]
                         and key in s["arms"][a] and key in s["arms"][b]
                         for x, y in zip(s["arms"][b][key], s["arms"][a][key])]
                if diffs:
                    m, ci = mean_ci95(diffs)
                    entry[key] = {"mean": float(m), "ci95": float(ci), "pairs": len(diffs),
                                  "wins": int(np.sum(np.asarray(diffs) > 0))}
            out[f"{b} - {a}"] = entry
    return out


def study_markdown(result: dict, title: str, level: float) -> str:
    """A study's result (``medoe bench chainball-curriculum --table-seeds``) as Markdown: pooled per arm, the
    paired differences, per table seed, Table 1 beside the paper's, the wall time."""
    def cell(e, key):
        return f"{e[key]['mean']:.3f} ± {e[key]['ci95']:.3f}" if key in e else "-"

    def steps(v):
        return "never" if v is None else f"{v:,}"
    seeds = result["table_seeds"]
    lines = [f"# {title}: the study over table seeds {', '.join(map(str, seeds))}", "",
             f"Switches of the reference profile on: {', '.join(result['switches']) or 'none (paper profile)'}. "
             f"Normalised return, mean ± 95% CI over runs. MC: the final 100-episode evaluation, each arm at its own "
             f"evaluation temperature. Exact: expected return of the final policies (no sampling) at the arm's own "
             f"temperature, at T = 1 for every arm, and greedily. Steps to {level}: N_tot (curriculum arms include "
             f"the {result['source_steps']:,} sub-task steps) at which the mean curve first reaches {level}: MC "
             f"curve, and exact T = 1 curve from snapshots.", "",
             "## Pooled over table seeds", "",
             f"| arm | runs | MC final | exact (own T) | exact (T = 1) | exact (greedy) | steps to {level} (MC) | "
             f"steps to {level} (exact, T = 1) |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for arm, e in result["pooled"].items():
        lines.append(f"| {arm} | {e['runs']} | {cell(e, 'mc_final')} | {cell(e, 'exact_own')} | {cell(e, 'exact_t1')} | "
                     f"{cell(e, 'exact_greedy')} | {steps(e.get('steps_to_level_mc'))} | "
                     f"{steps(e.get('steps_to_level_exact_t1'))} |")
    if result.get("paired"):
        lines += ["", "Paired differences (runs that share a target team, a fine-tuning seed and a table seed; "
                  "mean ± 95% CI, and how many of the pairs the first arm wins):", "",
                  "| difference | pairs | exact (own T) | exact (T = 1) | exact (greedy) | MC final |",
                  "|---|---:|---:|---:|---:|---:|"]
        for name, e in result["paired"].items():
            cell = lambda k: (f"{e[k]['mean']:+.3f} ± {e[k]['ci95']:.3f} ({e[k]['wins']})" if k in e else "-")
            pairs = next((v["pairs"] for v in e.values()), 0)
            lines.append(f"| {name} | {pairs} | {cell('exact_own')} | {cell('exact_t1')} | {cell('exact_greedy')} | "
                         f"{cell('mc_final')} |")
    lines += ["", "## Per table seed", "", "| arm | " + " | ".join(f"seed {s}: MC final / exact T = 1" for s in seeds)
              + " |", "|---|" + "---:|" * len(seeds)]
    for arm in result["pooled"]:
        cells = []
        for s in seeds:
            r = result["per_seed"][s]["arms"].get(arm) if s in result["per_seed"] else \
                result["per_seed"][str(s)]["arms"].get(arm)
            if r is None:
                cells.append("-")
                continue
            m, ci = mean_ci95(r["mc_final"])
            ex = f" / {np.mean(r['exact_t1']):.3f}" if "exact_t1" in r else ""
            cells.append(f"{m:.3f} ± {ci:.3f}{ex}")
        lines.append(f"| {arm} | " + " | ".join(cells) + " |")
    if result.get("table1"):
        lines += ["", "## Table 1 (equilibrium analysis of the final policies), pooled, beside the paper's Naive STC",
                  "", "| arm | row | " + " | ".join(str(s) for s in range(1, 12)) + " | distance |",
                  "|---|---|" + "---:|" * 12]
        num = lambda v: "-" if v is None else f"{v:.0f}"
        for key, title in ROW_TITLES.items():
            lines.append(f"| paper (48) | {title} | " + " | ".join(num(v) for v in PAPER_TABLE1[key]) + " | |")
        for arm, rows in result["table1"].items():
            for key, title in ROW_TITLES.items():
                lines.append(f"| {arm} ({rows['runs']}) | {title} | " + " | ".join(num(v) for v in rows[key]) +
                             f" | {num(row_distance(rows[key], PAPER_TABLE1[key]))} |")
    lines += ["", f"Wall time: {result['wall_s']:.0f} s "
              "(" + ", ".join(f"seed {s}: {v['wall_s']:.0f} s" for s, v in result["per_seed"].items()) + ").", ""]
    return "\n".join(lines)


__all__ = ["paired", "pool", "seed_arm", "seed_rows", "study_markdown"]
