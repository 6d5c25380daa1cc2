"""The tidy table (``results.csv``: one row per run x evaluation), per-arm summaries, forgetting curves."""

from __future__ import annotations

import csv
import io
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from ...core.config import ConfigError, load_yaml
from ...core import curves as curves_lib
from ...core.curves import TEAM_RETURN, align, last_k_mean, read_evaluations, steps_to_level
from ...core.io import atomic_write
from ...core.records import CurriculumRecord, read_curriculum
from ...core.style import ARM_NAMES, arm_label
from ...core.stats import mean_ci95
from ...core.paper import env_family, paper_data
from ..records import COLUMNS, ArmRuns, ArmSummary, EvalRow, ForgettingCurve
from ..tables import _stage_dir, table_seed_of

PAPER_ARM_NAMES = ARM_NAMES


# ---- the tidy table -----------------------------------------------------------------------------------------
def _runs_of(record: CurriculumRecord, record_path: Path):
    """(kind, arm, run dir, per-run row, sub-task steps, stage wall s) of every run of a curriculum record."""
    ft = record.finetune
    if ft:
        for r in ft.summary.per_run:
            yield ("curriculum", r.arm or "?", _stage_dir(ft.dir, record_path) / r.name, r, ft.offset_steps,
                   ft.summary.train_s)
    for b in record.baselines:
        for r in b.summary.per_run:
            yield "from scratch", b.label, _stage_dir(b.dir, record_path) / r.name, r, 0, b.summary.train_s


def shipped_csv(results: str | Path) -> Path | None:
    """A results folder's ``results.csv`` (or ``results.csv.xz``), for a folder that holds no curriculum.json:
    a study shipped without its run folders (``docs/results/``), which the report rebuilds from that table."""
    results = Path(results)
    for name in ("results.csv", "results.csv.xz"):
        if (results / name).is_file():
            return results / name
    return None


def read_results_csv(path: str | Path) -> list[EvalRow]:
    """``results.csv`` (``.xz`` too) back as typed rows, in the order written."""
    import lzma
    path = Path(path)
    with (lzma.open(path, "rt", newline="") if path.suffix == ".xz" else open(path, newline="")) as f:
        text = f.read()
    as_int = lambda v: int(v) if v not in ("", None) else ""          # noqa: E731
    rows = []
    for r in csv.DictReader(io.StringIO(text)):
        missing = [c for c in COLUMNS if c not in r and c != "table_seed"]
        if missing:
            raise ConfigError(f"{path}: no column {missing[0]!r}; expected the columns {', '.join(COLUMNS)}")
        rows.append(EvalRow(study=r["study"], env=r["env"], arm=r["arm"], kind=r["kind"], team=r["team"],
                            seed=as_int(r["seed"]), run=r["run"], subtask_steps=int(r["subtask_steps"]),
                            step=int(r["step"]), n_tot=int(r["n_tot"]), team_return=float(r["team_return"]),
                            normalised_return=float(r["normalised_return"]), table_seed=as_int(r.get("table_seed", ""))))
    return rows


def check_results_folder(results: str | Path) -> Path:
    """``results`` as a folder to read, or a one-line error: it does not exist, or is a file."""
    results = Path(results)
    if not results.is_dir():
        raise ConfigError(f"{results}: {'is a file, not a folder' if results.exists() else 'does not exist'}; "
                          f"expected the results folder of `medoe curriculum run` or `medoe reproduce` (e.g. "
                          f"reproduce/chainball-quick/runs), or a folder holding a study's shipped results.csv")
    return results


def tidy_rows(results: str | Path) -> tuple[list[EvalRow], dict]:
    """The tidy rows of every curriculum under ``results``, and per (env, arm) the stage wall times; of a
    shipped study without its run folders, its ``results.csv`` (``shipped_csv``), without wall times."""
    rows, walls = [], defaultdict(set)
    results = check_results_folder(results)
    records = sorted(results.rglob("curriculum.json"))
    if not records:
        shipped = shipped_csv(results)
        if shipped is not None:
            return read_results_csv(shipped), {}
        raise ConfigError(f"{results}: no curriculum.json under it, and no results.csv; expected the results "
                          f"folder of `medoe curriculum run` or `medoe reproduce`, or a study's shipped results.csv")
    for path in records:
        record = read_curriculum(path)
        main = record.main
        env = env_family(main.summary.env if main else "unknown")
        table_seed = table_seed_of(_stage_dir(main.dir, path)) if main and main.dir else None
        for kind, arm, run_dir, run, offset, wall in _runs_of(record, path):
            if wall is not None:
                walls[(env, arm)].add(round(float(wall), 1))
            for m in read_evaluations(run_dir, TEAM_RETURN):
                rows.append(EvalRow(
                    study=record.name, env=env, arm=arm, kind=kind, team=run.label("team") or "", seed=run.seed,
                    run=str(run_dir.relative_to(results)) if run_dir.is_relative_to(results) else str(run_dir),
                    subtask_steps=offset, step=m["step"], n_tot=m["step"] + offset,
                    team_return=m["eval/team_return"], normalised_return=m.get("eval/normalised_return", float("nan")),
                    table_seed="" if table_seed is None else table_seed))
    return rows, {k: sum(v) for k, v in walls.items()}


def unfinished_exploration(records: list[tuple[Path, CurriculumRecord]]) -> dict:
    """(env, arm) -> why, for from-scratch arms whose runs stop before their exploration schedule ends (QMIX:
    epsilon still above its floor at the last step): a comparison with them is not a test of the claim.
    ``records``: (path, record) of every curriculum the report reads."""
    from ...train.config import load_config
    out = {}
    for path, record in records:
        for b in record.baselines:
            saved = _stage_dir(b.dir, path) / "config.yaml"
            if not saved.is_file():
                continue
            cfg = load_config(saved)
            anneal = cfg.algo.exploration_anneal_steps
            if anneal and cfg.total_steps < anneal:
                env = env_family(b.summary.env)
                out[(env, b.label)] = (f"{arm_label(b.label)} stops at {cfg.total_steps:,} steps, before its "
                                          f"epsilon schedule reaches its floor at {anneal:,}: not tested at this "
                                          f"budget")
    return out


def write_csv(rows: list[EvalRow], path: str | Path) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS)
    w.writeheader()
    w.writerows(vars(r) for r in rows)
    atomic_write(path, buf.getvalue().encode())


# ---- per arm -----------------------------------------------------------------------------------------------
def env_metrics(rows: list[EvalRow]) -> dict[str, str]:
    """env -> the return the report reads: ``normalised_return`` where the env defines its return bounds
    (ours), else ``team_return`` (e.g. a user's environment)."""
    out = {}
    for r in rows:
        if r.normalised:
            out[r.env] = "normalised_return"
        else:
            out.setdefault(r.env, "team_return")
    return out


def arm_runs(rows: list[EvalRow]) -> dict[tuple[str, str], ArmRuns]:
    """(env, arm) -> its runs' curves of ``env_metrics``' return for the env."""
    out: dict = {}
    metric = env_metrics(rows)
    for r in rows:
        entry = out.setdefault((r.env, r.arm), ArmRuns(r.kind, r.subtask_steps, defaultdict(list)))
        entry.runs[r.run].append((r.n_tot, r.value(metric[r.env])))
    for entry in out.values():
        for key in entry.runs:
            entry.runs[key].sort()
    return out


def mean_curve(runs: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N_tot, mean, 95% CI half-width) over runs at the evaluation points they share (``curves.mean_curve``
    of the runs' (N_tot, return) curves)."""
    steps, values = align(([s for s, _ in v], [x for _, x in v]) for v in runs.values())
    return (steps, *curves_lib.mean_curve(values))


def summarise(rows: list[EvalRow], walls: dict | None = None,
              levels: dict | None = None) -> dict[tuple[str, str], ArmSummary]:
    """(env, arm) -> runs, final mean ± CI, the finals, the starts (each run's first evaluation), AUC mean ± CI,
    steps to the level, wall s."""
    levels = levels or paper_data()["levels"]
    out, metric = {}, env_metrics(rows)
    for (env, arm), entry in arm_runs(rows).items():
        finals = [v[-1][1] for v in entry.runs.values()]
        starts = [v[0][1] for v in entry.runs.values()]
        aucs = [last_k_mean([x for _, x in v]) for v in entry.runs.values()]
        m, ci = mean_ci95(finals)
        am, aci = mean_ci95(aucs)
        steps, curve, _ = mean_curve(entry.runs)
        level = levels.get(env) if metric[env] == "normalised_return" else None   # a level only where given
        out[(env, arm)] = ArmSummary(
            env=env, arm=arm, kind=entry.kind, runs=len(finals), metric=metric[env], final=float(m),
            final_ci95=float(ci), finals=finals, auc=float(am), auc_ci95=float(aci), level=level,
            steps_to_level=steps_to_level(steps, curve, level) if level is not None else None,
            subtask_steps=entry.subtask_steps, wall_s=(walls or {}).get((env, arm)),
            steps=max(int(v[-1][0]) for v in entry.runs.values()) - entry.subtask_steps, starts=starts)
    return out

# ---- forgetting --------------------------------------------------------------------------------------------
def forgetting_curves(results: Path) -> dict[str, dict[str, ForgettingCurve]]:
    """env -> arm -> its forgetting curve, averaged over the source tasks, from every ``forgetting.json`` found
    (the env is that of the fine-tuning stage it sits in)."""
    out: dict = {}
    for path in sorted(results.rglob("forgetting.json")):
        data = json.loads(path.read_text())
        env = "overcooked"
        if (path.parent / "config.yaml").exists():
            env = env_family((load_yaml(path.parent / "config.yaml") or {}).get("env", {}).get("id", env))
        per_arm = defaultdict(list)
        for arms in data.get("curves", {}).values():
            for arm, entry in arms.items():
                per_arm[arm].append(entry)
        for arm, entries in per_arm.items():
            curves = [ForgettingCurve(**{k: e[k] for k in ("mean", "first", "last") if k in e}) for e in entries]
            n = min(len(c.mean) for c in curves)
            got = ForgettingCurve([float(np.mean([c.mean[i] for c in curves])) for i in range(n)])
            if all(c.first is not None and c.last is not None for c in curves):
                got.first = [float(x) for x in np.mean([c.first for c in curves], axis=0)]
                got.last = [float(x) for x in np.mean([c.last for c in curves], axis=0)]
            out.setdefault(env, {})[arm] = got
    return out
