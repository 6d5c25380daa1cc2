"""Chainball over many target tables: which table seeds fit the published numbers (the rule in
docs/chainball.md, "Which target table?", declared before the 16-table study ran), and the per-table
distribution of the key results.

The rule never looks at MEDoE's runs, nor at Naive STC's or the baselines': per table seed,

* (a) the drills' exact final team returns of the zoo teams (``equilibrium.TabularPopulation``) against the
  authors' recorded zoo returns (``paper.yaml``: ``chainball_zoo_returns``), Welch's t per drill; consistent
  when both |t| stay below the two-sided 95% critical value;
* (b) the STC + BP arm's Table 1 row (% of runs whose most likely joint action is sub-optimal, per state)
  against the paper's: the mean absolute difference in percentage points (``equilibrium.row_distance``), and
  the distance two samples of as many runs of the same policies would show by chance
  (``equilibrium.noise_floor``);

ranked: consistent with (a) first, then by (b). The best-fitting tables are those within one noise floor of
the smallest (b) distance; when that is every table, the fit cannot tell the tables apart.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..core.config import load_yaml
from ..core.records import read_curriculum
from ..core.stats import t_quantile_975
from ..core.paper import paper_data

#: the arm whose Table 1 row the rule compares with the paper's "Naive STC" row (docs/chainball.md)
FIT_ARM = "bp"


def table_seed_of(stage_dir: Path) -> int | None:
    """The Chainball table seed a stage trained on (its config.yaml's ``env.table_seed``), else None."""
    path = Path(stage_dir) / "config.yaml"
    if not path.is_file():
        return None
    env = (load_yaml(path) or {}).get("env", {})      # as data: a report must not fail on a config this medoe
    return env.get("table_seed") if str(env.get("id", "")).startswith("chainball") else None   # cannot build


@dataclasses.dataclass
class WelchT:
    """Our returns against recorded ones: our mean, sd and count, the recorded mean, Welch's t, its degrees of
    freedom and two-sided 95% critical value, and whether |t| stays below it; ``optimum``: the task's exact
    optimum, where the drill identification records it."""
    mean: float
    sd: float
    n: int
    recorded_mean: float
    t: float
    df: float
    critical: float
    consistent: bool
    optimum: float | None = None

    def to_json(self) -> dict:
        out = dataclasses.asdict(self)
        if self.optimum is None:
            del out["optimum"]
        return out


def welch_t(ours, recorded) -> WelchT:
    """Welch's t of our mean against the recorded values' mean, its degrees of freedom and the two-sided 95%
    critical value (``consistent``: |t| below it). Also the drill identification's test (``identify.welch``)."""
    a, b = np.asarray(ours, np.float64), np.asarray(recorded, np.float64)
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    t = (a.mean() - b.mean()) / math.sqrt(va + vb) if va + vb > 0 else float("inf")
    df = (va + vb) ** 2 / (va ** 2 / (a.size - 1) + vb ** 2 / (b.size - 1)) if va + vb > 0 else 1.0
    crit = t_quantile_975(max(1, int(math.floor(df))))
    return WelchT(float(a.mean()), float(a.std(ddof=1)), int(a.size), float(b.mean()), float(t), float(df), crit,
                  bool(abs(t) < crit))


def table_fit(results: str | Path, log=print, analyse=None) -> "Fit | None":
    """(a) and (b) of every Chainball curriculum under ``results`` that names its table seed, and the ranking;
    None when there are fewer than two table seeds. ``analyse``: ``equilibrium.analyse`` or a memo of it (the
    report's, shared with Table 1)."""
    from .equilibrium import PAPER_TABLE1, TabularPopulation, noise_floor, row_distance
    if analyse is None:
        from .equilibrium import analyse
    recorded = paper_data()["chainball_zoo_returns"]
    entries = {}
    for path in sorted(Path(results).rglob("curriculum.json")):
        record = read_curriculum(path)
        ft = record.finetune
        if not ft or not ft.summary.env.startswith("chainball"):
            continue
        stage_dir = _stage_dir(ft.dir, path)
        ts = table_seed_of(stage_dir)
        if ts is None or ts in entries:
            continue
        drills = {}
        for stage in record.stages:
            pop = TabularPopulation(_stage_dir(stage.dir, path))
            lo, hi = pop.bounds
            own = pop.exact_returns(pop.final_logits).own
            drills[stage.stage] = welch_t(own * (hi - lo) + lo, recorded[stage.stage])
        eq = analyse(stage_dir)
        if FIT_ARM not in eq.arms:
            continue
        row = eq.arms[FIT_ARM].table1.suboptimal
        runs = eq.arms[FIT_ARM].runs
        entries[ts] = TableFit(ts, record.name, drills, all(d.consistent for d in drills.values()), row,
                               row_distance(row, PAPER_TABLE1["suboptimal"]), noise_floor(row, runs), runs)
    if len(entries) < 2:
        return None
    ranked = sorted(entries.values(), key=lambda e: (not e.a_consistent, e.b_distance))
    for i, e in enumerate(ranked, 1):
        e.rank = i
    pool = [e for e in ranked if e.a_consistent] or ranked
    best = pool[0]
    fits = [e.table_seed for e in pool if e.b_distance <= best.b_distance + best.noise_floor]
    return Fit(FIT_ARM, ranked, fits, len(fits) == len(ranked), [e.table_seed for e in ranked if e.a_consistent])


@dataclasses.dataclass
class TableFit:
    """One table seed under the fitting rule: (a) per drill, (b) the fitting arm's row, its distance to the
    paper's and the noise floor of its runs, and its rank."""
    table_seed: int
    curriculum: str
    a: dict[str, WelchT]
    a_consistent: bool
    b_row: list[float]
    b_distance: float
    noise_floor: float
    runs: int
    rank: int = 0

    def to_json(self) -> dict:
        return {**dataclasses.asdict(self), "a": {d: w.to_json() for d, w in self.a.items()}}


@dataclasses.dataclass
class Fit:
    """The ranking of the table seeds: by the rule, the best-fitting ones, whether the fit tells them apart."""
    fit_arm: str
    ranked: list[TableFit]
    best_fitting: list[int]
    indistinguishable: bool
    a_consistent: list[int]

    def to_json(self) -> dict:
        return {**dataclasses.asdict(self), "ranked": [e.to_json() for e in self.ranked]}


def _stage_dir(stored: str, record_path: Path) -> Path:
    """A stage directory named in a record read by ``read_curriculum`` (which resolved it against the record's
    folder, ``core.records.recorded_dir``); a relative one, from a record given as a dict, beside the record."""
    path = Path(stored)
    return path if path.is_absolute() else record_path.parent / path


def fit_markdown(fit: Fit) -> list[str]:
    """The ranking as Markdown lines."""
    lines = [f"Per table seed: (a) the drills' zoo returns against the authors' recorded ones (Welch's t; ✓ when "
             f"|t| is below the 95% critical value), (b) the distance of STC + BP's Table 1 row to the paper's "
             f"(mean |Δ| in points over the 11 states) beside the noise floor of {fit.ranked[0].runs} runs. "
             f"Ranked by the rule declared before the study (docs/chainball.md): (a) first, then (b). MEDoE's "
             f"runs are not used.", "",
             "| rank | table seed | Att t | Def t | (a) | (b) distance | noise floor |",
             "|---:|---:|---:|---:|:-:|---:|---:|"]
    nan = float("nan")
    for e in fit.ranked:
        t = {d: w.t for d, w in e.a.items()}
        lines.append(f"| {e.rank} | {e.table_seed} | {t.get('att', nan):+.1f} | {t.get('def', nan):+.1f} | "
                     f"{'✓' if e.a_consistent else '✗'} | {e.b_distance:.1f} | {e.noise_floor:.1f} |")
    if fit.indistinguishable:
        lines += ["", f"**The fit cannot tell the tables apart**: every table's (b) distance is within one noise "
                      f"floor of the best ({len(fit.best_fitting)} of {len(fit.ranked)} tables), so the "
                      f"published numbers do not identify the table."]
    else:
        lines += ["", f"Best-fitting tables (within one noise floor of the best): "
                      f"{', '.join(map(str, fit.best_fitting))}."]
    if len(fit.a_consistent) < len(fit.ranked):
        lines.append(f"Consistent with the drills' recorded returns (a): {len(fit.a_consistent)} of "
                     f"{len(fit.ranked)} tables.")
    return lines


__all__ = ["FIT_ARM", "Fit", "TableFit", "WelchT", "table_seed_of", "table_fit", "fit_markdown", "welch_t"]
