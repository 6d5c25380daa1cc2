"""Identify the unpublished Chainball drill tables from the paper's own numbers: ``medoe bench chainball-identify``.

The spec (``configs/chainball/identify.yaml``) names factors whose every combination is a candidate reading of
the drills: a set of overrides of the curriculum's two drill stages. Per candidate, table seed and profile the
study trains ``source_seeds`` teams per drill, fine-tunes the first ``pairs`` x ``pairs`` of them with the
``finetune_arms`` (Naive STC and STC + BP: never MEDoE, the outcome the identification must not look at) as
one population, and measures

* (a) the drills' exact final team returns (``equilibrium.TabularPopulation``) against the authors' recorded
  zoo returns: Welch's t per drill over all teams of all table seeds against the four recorded values;
  consistent when both |t| stay below the two-sided 95% critical value;
* (b) the Table 1 row (% of runs whose most likely joint action is sub-optimal, per state) of each arm,
  pooled over the table seeds, against the paper's Naive STC row: the mean absolute difference in percentage
  points over the 11 states (``equilibrium.row_distance``), beside the distance two samples of the same
  policies would show by chance (``noise_floor``); the arm with the smaller distance is the one the paper's
  "Naive STC" fits;
* (c) that arm's exact final normalised return (at its evaluation temperature) against the paper's "above
  every from-scratch baseline, short of 1.0": above the best from-scratch baseline's and below ``short_of``.

Candidates are ranked per profile: those consistent with (a) and (c) first, then by (b). Every stage is a
curriculum stage (hashed, skipped when done), so the study resumes where it was stopped. Results:
``identify.json`` and ``identify.md`` in the output folder; one curriculum file per candidate in
``candidates/``.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..core.config import ConfigError, apply_overrides, from_dict, load_yaml, param
from ..analysis.equilibrium import (PAPER_TABLE1, ROW_TITLES, Equilibrium, TabularPopulation, Table1Rows, analyse,
                                    distance_spread, noise_floor, pool_table1, row_distance)
from ..analysis.tables import WelchT, welch_t
from ..core.curves import NORMALISED_RETURN
from ..core.io import write_json, write_text
from ..core.stats import mean_ci95

DRILLS = ("att", "def")


@dataclasses.dataclass(kw_only=True)
class IdentifyConfig:
    curriculum: str = param(doc="the curriculum file whose drill stages the candidates override (relative to this "
                                "file)")
    table_seeds: list[int] = param([1, 2, 3], doc="Chainball table seeds (the published table is unknown)")
    profiles: list[Literal["paper", "reference"]] = param(["paper", "reference"])
    source_seeds: int = param(16, ge=1, doc="teams per drill and table seed, for (a)")
    pairs: int = param(4, ge=1, doc="teams of each drill paired all-pairs for fine-tuning")
    finetune_arms: list[str] = param(["naive", "bp"], doc="the arms fine-tuned (never MEDoE)")
    finetune_seeds: int = param(1, ge=1, doc="fine-tuning runs per target team and table seed")
    baselines: list[str] = param(["ippo", "mappo"], doc="from-scratch baselines of the curriculum, by name, for (c)")
    short_of: float = param(0.95, gt=0, le=1, doc="(c): the arm's final normalised return stays below this")
    curriculum_overrides: list[str] = param([], doc="overrides of every candidate's curriculum")
    source_overrides: list[str] = param([], doc="overrides of both drill stages, after the candidate's")
    recorded_zoo_returns: dict[str, list[float]] = param(doc="att and def: the authors' recorded team returns")
    factors: dict[str, dict[str, Any]] = param(doc="factor -> value name -> overrides (a list for both drills, "
                                                   "or {att: [...], def: [...]})")

    def validate(self, path: str) -> None:
        if self.pairs > self.source_seeds:
            raise ConfigError(f"pairs: got {self.pairs}; expected at most source_seeds = {self.source_seeds}")
        if sorted(self.recorded_zoo_returns) != sorted(DRILLS) or any(len(v) < 2 for v in
                                                                       self.recorded_zoo_returns.values()):
            raise ConfigError("recorded_zoo_returns: expected att and def, each a list of at least two returns")
        if "medoe" in " ".join(self.finetune_arms):
            raise ConfigError(f"finetune_arms: got {self.finetune_arms}; the identification must not look at MEDoE")
        if not self.factors:
            raise ConfigError("factors: expected at least one factor with at least one value")
        for factor, values in self.factors.items():
            if not isinstance(values, dict) or not values:
                raise ConfigError(f"factors.{factor}: expected a mapping of value names to overrides")
            for name, value in values.items():
                ok = isinstance(value, list) or (isinstance(value, dict) and set(value) <= set(DRILLS))
                if not ok:
                    raise ConfigError(f"factors.{factor}.{name}: got {value!r}; expected a list of KEY=VALUE "
                                      f"overrides or a mapping with keys att and/or def")


@dataclasses.dataclass
class Candidate:
    name: str
    choice: dict[str, str]                 # factor -> value name
    overrides: dict[str, list[str]]        # drill -> stage overrides


def load_spec(path: str | Path, overrides=()) -> tuple[IdentifyConfig, Path]:
    path = Path(path)
    return from_dict(IdentifyConfig, apply_overrides(load_yaml(path), overrides)), path.parent


def candidates(spec: IdentifyConfig) -> list[Candidate]:
    """Every combination of the factors' values, in the spec's order."""
    names = list(spec.factors)
    out = []
    for combo in itertools.product(*(list(spec.factors[f]) for f in names)):
        over = {d: [] for d in DRILLS}
        for factor, value in zip(names, combo):
            v = spec.factors[factor][value]
            for d in DRILLS:
                over[d] += list(v) if isinstance(v, list) else list(v.get(d, []))
        out.append(Candidate("-".join(str(c) for c in combo), dict(zip(names, combo)), over))
    return out


def candidate_curriculum(spec: IdentifyConfig, base: Path, cand: Candidate) -> dict:
    """The curriculum of one candidate: the spec's curriculum with the drill stages overridden, every source
    team trained, the first ``pairs`` of each drill paired, only the identification's arms, no baselines."""
    data = load_yaml(base / spec.curriculum)
    cur_base = (base / spec.curriculum).parent
    stages = {s["name"]: i for i, s in enumerate(data.get("sources", []))}
    if sorted(stages) != sorted(DRILLS):
        raise ConfigError(f"curriculum: {spec.curriculum} must have the source stages att and def; got "
                          f"{sorted(stages)}")
    for d, i in stages.items():
        stage = data["sources"][i]
        stage["task"] = str((cur_base / stage["task"]).resolve())
        stage["seeds"] = spec.source_seeds
        stage["overrides"] = [*stage.get("overrides", []), *cand.overrides[d], *spec.source_overrides]
    data["finetune"]["task"] = str((cur_base / data["finetune"]["task"]).resolve())
    order = sorted(stages, key=stages.get)
    data["combine"] = [list(ix) for ix in itertools.product(range(spec.pairs), repeat=len(order))]
    data["finetune"]["arms"] = list(spec.finetune_arms)
    data["finetune"]["seeds"] = spec.finetune_seeds
    data["baselines"] = []
    data["name"] = cand.name
    return apply_overrides(data, spec.curriculum_overrides)


#: Welch's t of our drill returns against the authors' recorded ones (shared with the target-table ranking)
welch = welch_t


@dataclasses.dataclass
class Drill:
    """A drill's zoo teams in one candidate curriculum: the stage's folder, each team's exact final return."""
    dir: str
    team_return: list[float]
    optimum: float


@dataclasses.dataclass
class ArmResult:
    """A fine-tuned arm of one candidate curriculum: its Table 1 rows and each run's exact final return."""
    table1: Table1Rows
    exact: list[float]


@dataclasses.dataclass
class CandidateRun:
    """One candidate curriculum (candidate, profile, table seed): its drills, fine-tuned arms and analysis."""
    candidate: str
    profile: str
    table_seed: int
    drills: dict[str, Drill]
    finetune_dir: str = ""
    arms: dict[str, ArmResult] = dataclasses.field(default_factory=dict)
    analysis: Equilibrium | None = None

    def to_json(self) -> dict:
        """As ``identify.json``'s ``runs`` hold it (without the analysis, which is in the stage's folder)."""
        return {"candidate": self.candidate, "profile": self.profile, "table_seed": self.table_seed,
                "drills": {d: dataclasses.asdict(v) for d, v in self.drills.items()},
                "finetune_dir": self.finetune_dir,
                "arms": {arm: {"table1": r.table1.to_json(), "exact": r.exact} for arm, r in self.arms.items()}}


@dataclasses.dataclass
class Scratch:
    """A from-scratch baseline of one profile and table seed: its folder, exact (own T) and MC final returns."""
    dir: str
    exact_own: list[float]
    mc_final: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class MeanCI:
    mean: float
    ci95: float
    n: int


@dataclasses.dataclass
class ArmFit:
    """(b) of one arm: its pooled Table 1 rows, their distance to the paper's, the noise floor and the spread of
    the distance; its exact final return over runs and per table seed."""
    rows: Table1Rows
    distance: dict[str, float | None]
    noise_floor: float
    distance_sd: float
    final: MeanCI
    final_per_seed: dict[int, float]


@dataclasses.dataclass
class ScratchCheck:
    """(c): the fitting arm's final return against the best from-scratch baseline and ``short_of``."""
    arm: str
    final: float
    best_scratch: str
    best_scratch_mean: float
    above_scratch: bool
    short_of_one: bool

    @property
    def consistent(self) -> bool:
        return self.above_scratch and self.short_of_one


@dataclasses.dataclass
class Ranked:
    """A candidate under one profile: (a), (b), (c) and its rank."""
    candidate: str
    choice: dict[str, str]
    a: dict[str, WelchT]
    a_score: float
    a_consistent: bool
    b: dict[str, ArmFit]
    fit_arm: str
    b_distance: float
    c: ScratchCheck
    table_seeds: list[int]
    rank: int = 0

    def to_json(self) -> dict:
        return {"candidate": self.candidate, "choice": self.choice, "a": {d: w.to_json() for d, w in self.a.items()},
                "a_score": self.a_score, "a_consistent": self.a_consistent,
                "b": {arm: {**dataclasses.asdict(f), "rows": f.rows.to_json()} for arm, f in self.b.items()},
                "fit_arm": self.fit_arm, "b_distance": self.b_distance,
                "c": {**dataclasses.asdict(self.c), "consistent": self.c.consistent},
                "table_seeds": self.table_seeds, "rank": self.rank}


@dataclasses.dataclass
class Ranking:
    candidates: list[Ranked]
    scratch: dict[str, MeanCI]
    fit_arm_votes: dict[str, int]


@dataclasses.dataclass
class Identified:
    """The identification: its spec, the paper's Table 1, the ranking per profile, every candidate curriculum."""
    spec: IdentifyConfig
    paper_table1: dict
    ranking: dict[str, Ranking]
    runs: list[CandidateRun]
    wall_s: float | None = None

    def to_json(self) -> dict:
        """``identify.json``."""
        out = {"spec": dataclasses.asdict(self.spec), "paper_table1": self.paper_table1,
               "ranking": {p: {"candidates": [e.to_json() for e in r.candidates],
                               "scratch": {k: dataclasses.asdict(v) for k, v in r.scratch.items()},
                               "fit_arm_votes": r.fit_arm_votes} for p, r in self.ranking.items()},
               "runs": [r.to_json() for r in self.runs]}
        if self.wall_s is not None:
            out["wall_s"] = self.wall_s
        return out


class Identification:
    def __init__(self, spec: IdentifyConfig, base: Path, out: Path, progress: str | None = "lines", log=print):
        self.spec, self.base, self.out, self.progress, self.log = spec, base, Path(out), progress, log
        self.cands = candidates(spec)

    def _curriculum(self, path: Path, profile: str, table_seed: int, name: str, extra=()):
        from ..curriculum import Curriculum, load_curriculum
        data = apply_overrides(load_yaml(path), extra)
        task = [*data.get("task_overrides", []), f"env.table_seed={table_seed}"]
        cfg, cbase = load_curriculum(path, [*extra, f"profile={profile}", f"task_overrides={json.dumps(task)}",
                                            f"zoo={self.out / 'zoo'}", f"out_dir={self.out / 'runs'}", f"name={name}"])
        return Curriculum(cfg, cbase, progress=self.progress, log=self.log)

    def baselines(self, profile: str, table_seed: int) -> dict[str, Scratch]:
        """The from-scratch baselines of one profile and table seed: exact final returns (T = 1) per run."""
        cur = self._curriculum(self.base / self.spec.curriculum, profile, table_seed, f"scratch-{profile}-t{table_seed}",
                               self.spec.curriculum_overrides)
        out = {}
        for i, b in enumerate(cur.cfg.baselines):
            if b.name not in self.spec.baselines:
                continue
            res = cur.baseline(b, i)
            arm = next(iter(analyse(res.dir).arms.values()))
            out[b.name] = Scratch(res.dir, arm.exact_per_run.own, res.summary.values(NORMALISED_RETURN))
        missing = [b for b in self.spec.baselines if b not in out]
        if missing:
            raise ConfigError(f"baselines: {missing} are not baselines of {self.spec.curriculum}")
        return out

    def candidate(self, cand: Candidate, profile: str, table_seed: int) -> CandidateRun:
        path = self.out / "candidates" / f"{cand.name}.yaml"
        cur = self._curriculum(path, profile, table_seed, f"{cand.name}-{profile}-t{table_seed}")
        record = cur.run()
        drills = {}
        for stage in record.stages:
            pop = TabularPopulation(stage.dir)
            lo, hi = pop.bounds
            norm = pop.exact_returns(pop.final_logits).own
            drills[stage.stage] = Drill(stage.dir, [float(v) for v in norm * (hi - lo) + lo], hi)
        eq = analyse(record.finetune.dir)
        return CandidateRun(cand.name, profile, table_seed, drills, record.finetune.dir,
                            {arm: ArmResult(e.table1, e.exact_per_run.own) for arm, e in eq.arms.items()}, eq)

    def run(self) -> Identified:
        import yaml
        spec, t0 = self.spec, time.perf_counter()
        (self.out / "candidates").mkdir(parents=True, exist_ok=True)
        for cand in self.cands:
            write_text(self.out / "candidates" / f"{cand.name}.yaml",
                       yaml.safe_dump(candidate_curriculum(spec, self.base, cand), sort_keys=False))
        total = len(spec.profiles) * len(spec.table_seeds) * len(self.cands)
        self.log(f"identification: {len(self.cands)} candidates x {len(spec.table_seeds)} table seeds x "
                 f"{len(spec.profiles)} profiles = {total} curricula, each {spec.source_seeds} teams per drill and "
                 f"{len(spec.finetune_arms)} arms x {spec.pairs ** 2} teams x {spec.finetune_seeds} seed(s) "
                 f"fine-tuned; results in {self.out}")
        rows, scratch, done = [], {}, 0
        for profile in spec.profiles:
            for ts in spec.table_seeds:
                scratch[(profile, ts)] = self.baselines(profile, ts)
                for cand in self.cands:
                    rows.append(self.candidate(cand, profile, ts))
                    done += 1
                    elapsed = time.perf_counter() - t0
                    self.log(f"[identify] {done}/{total} done ({cand.name}, {profile}, table seed {ts}); "
                             f"{elapsed:.0f} s so far, about {elapsed / done * (total - done):.0f} s to go")
        result = rank(spec, self.cands, rows, scratch)
        result.wall_s = time.perf_counter() - t0
        write_json(self.out / "identify.json", result.to_json())
        write_text(self.out / "identify.md", markdown(result))
        return result


def rank(spec: IdentifyConfig, cands: list[Candidate], rows: list[CandidateRun],
         scratch: dict[tuple[str, int], dict[str, Scratch]]) -> Identified:
    """(a), (b), (c) per candidate and profile, and the ranking (see the module's docstring)."""
    by = {(r.candidate, r.profile): [] for r in rows}
    for r in rows:
        by[(r.candidate, r.profile)].append(r)
    ranking = {}
    for profile in spec.profiles:
        best_scratch = {}
        for name in spec.baselines:
            best_scratch[name] = _ci([v for ts in spec.table_seeds for v in scratch[(profile, ts)][name].exact_own])
        best_name = max(best_scratch, key=lambda k: best_scratch[k].mean)
        entries = []
        for cand in cands:
            group = by.get((cand.name, profile), [])
            if not group:
                continue
            a = {d: welch([v for g in group for v in g.drills[d].team_return], spec.recorded_zoo_returns[d])
                 for d in DRILLS}
            for d in DRILLS:
                a[d].optimum = float(np.mean([g.drills[d].optimum for g in group]))
            a_score = math.sqrt(np.mean([a[d].t ** 2 for d in DRILLS]))
            b = {}
            for arm in spec.finetune_arms:
                pooled = pool_table1([g.analysis for g in group], arm)
                b[arm] = ArmFit(pooled, {k: row_distance(pooled.row(k), PAPER_TABLE1[k]) for k in PAPER_TABLE1},
                                noise_floor(pooled.suboptimal, pooled.runs),
                                distance_spread(pooled.suboptimal, pooled.runs, PAPER_TABLE1["suboptimal"]),
                                _ci([v for g in group for v in g.arms[arm].exact]),
                                {g.table_seed: float(np.mean(g.arms[arm].exact)) for g in group})
            fit = min(b, key=lambda arm: b[arm].distance["suboptimal"])
            final = b[fit].final.mean
            best = best_scratch[best_name].mean
            c = ScratchCheck(fit, final, best_name, best, final > best, final < spec.short_of)
            entries.append(Ranked(cand.name, cand.choice, a, a_score, all(a[d].consistent for d in DRILLS), b, fit,
                                  b[fit].distance["suboptimal"], c, sorted(g.table_seed for g in group)))
        entries.sort(key=lambda e: (not e.a_consistent, not e.c.consistent, e.b_distance))
        for i, e in enumerate(entries):
            e.rank = i + 1
        arm_votes = {arm: sum(e.fit_arm == arm for e in entries) for arm in spec.finetune_arms}
        ranking[profile] = Ranking(entries, best_scratch, arm_votes)
    return Identified(spec, PAPER_TABLE1, ranking, rows)


def _ci(values) -> MeanCI:
    m, ci = mean_ci95(values)
    return MeanCI(float(m), float(ci), len(values))


def _num(v) -> str:
    return "-" if v is None else f"{v:.0f}"


def markdown(result: Identified) -> str:
    spec = result.spec
    rec = spec.recorded_zoo_returns
    lines = ["# Chainball drill identification", "",
             f"{len(spec.table_seeds)} table seeds ({', '.join(map(str, spec.table_seeds))}); per candidate and "
             f"table seed {spec.source_seeds} teams per drill and {spec.pairs ** 2} target teams x "
             f"{spec.finetune_seeds} seed(s) per arm. (a): exact final drill team returns, Welch's t against the "
             f"recorded (Att mean {np.mean(rec['att']):.2f}, Def mean {np.mean(rec['def']):.2f}); (b): Table 1 "
             f"sub-optimal row, mean |ours - paper| in points over states 1-11, ± its bootstrap standard deviation "
             f"(noise floor: what two samples of the same policies differ by; the PD NE / eps-NE rows' distances are shown for the fitting arm, not ranked "
             f"on: they are percentages of the few sub-optimal runs of a state); (c): the fitting arm's exact final normalised return against the best "
             f"from-scratch baseline and {spec.short_of}. Ranked: (a) and (c) consistent first, then by (b).", ""]
    for profile, r in result.ranking.items():
        sc = ", ".join(f"{k} {v.mean:.3f} ± {v.ci95:.3f}" for k, v in r.scratch.items())
        lines += [f"## {profile} profile", "", f"From scratch (exact final, T = 1): {sc}. The paper's Naive STC "
                  f"row fits better: " + ", ".join(f"{k} in {v} candidates" for k, v in r.fit_arm_votes.items())
                  + ".", "",
                  "| rank | candidate | Att return (t) | Def return (t) | (a) | (b) naive | (b) bp | floor | fit | "
                  "NE / eps-NE rows | (c) final | (c) |", "|---:|---|---:|---:|:-:|---:|---:|---:|---|---:|---:|:-:|"]
        for e in r.candidates:
            a, b, c = e.a, e.b, e.c
            fit = b[e.fit_arm]
            bd = lambda arm: (f"{b[arm].distance['suboptimal']:.1f} ± {b[arm].distance_sd:.1f}" if arm in b
                              else "-")
            att, dfn = a["att"], a["def"]
            lines.append(
                f"| {e.rank} | {e.candidate} | {att.mean:.2f} ({att.t:+.1f}) | {dfn.mean:.2f} ({dfn.t:+.1f}) | "
                f"{'yes' if e.a_consistent else 'no'} | {bd('naive')} | {bd('bp')} | {fit.noise_floor:.1f} | "
                f"{e.fit_arm} | {_num(fit.distance['pd_ne'])} / {_num(fit.distance['pd_eps_ne'])} | "
                f"{c.final:.3f} ± {fit.final.ci95:.3f} | {'yes' if c.consistent else 'no'} |")
        top = r.candidates[0] if r.candidates else None
        if top:
            rows = top.b[top.fit_arm].rows
            lines += ["", f"Table 1 of the first-ranked candidate ({top.candidate}, {top.fit_arm} arm, "
                      f"{rows.runs} runs) beside the paper's:", "",
                      "| row | " + " | ".join(str(s) for s in range(1, 12)) + " |", "|---|" + "---:|" * 11]
            for key, title in ROW_TITLES.items():
                cell = lambda v: "-" if v is None else f"{v:.0f}"
                lines.append(f"| {title}, ours | " + " | ".join(cell(v) for v in rows.row(key)) + " |")
                lines.append(f"| {title}, paper | " + " | ".join(cell(v) for v in result.paper_table1[key]) + " |")
        lines.append("")
    if result.wall_s is not None:
        lines.append(f"Wall time: {result.wall_s:.0f} s.")
    return "\n".join(lines)


def identify(spec_path: str | Path, overrides=(), out: str | Path | None = None, progress: str | None = "lines",
             log=print) -> "Identified":
    spec, base = load_spec(spec_path, overrides)
    out = Path(out) if out else Path("runs") / "chainball-identify"
    return Identification(spec, base, out, progress=progress, log=log).run()
