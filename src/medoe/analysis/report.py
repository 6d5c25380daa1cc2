"""``medoe report DIR``: the paper's figures, tables and claims from the results on disk, ours beside the paper's.

Everything comes from files: every ``curriculum.json`` under DIR (a curriculum's record: its fine-tuning
population with each run's arm and team, its from-scratch baselines, the sub-task steps), each run's
``metrics.jsonl`` and, where present, ``forgetting.json`` (``medoe forgetting``). Written beside them:

* ``results.csv``: the tidy table, one row per run x evaluation (study, env, arm, kind, team, seed, sub-task
  steps, steps, N_tot = sub-task + own steps, team return, normalised return);
* ``report.md`` with ``figure3.png`` (per environment every arm's mean and 95% band over runs, curriculum arms
  shifted right by their sub-task steps, a dashed line at the shift), ``figure5-ENV.png`` (the ablation cells,
  labelled as the paper: ``T-α-κ``, ``T--``, ...), ``figure4.png`` (forgetting), Table 1 (Chainball, ours
  beside the paper's), a summary table per environment and arm (final return mean ± 95% CI, steps to the
  level, area under the curve, wall time), the interquartile mean with stratified-bootstrap CIs over
  environments (``rliable``, the optional ``report`` extra), and the claims ledger: each claim of the paper's
  results sections (``medoe/data/paper.yaml``) with our numbers and a verdict.

Definitions. A run's *final* return is its last evaluation; its *AUC* is the mean of its evaluations (the area
under its curve divided by the span, evaluations being evenly spaced); *steps to level* is the first N_tot at
which the arm's mean curve reaches the environment's level (0.9; 0.75 on football, as our football study);
95% CIs are Student-t intervals over runs (``stats.mean_ci95``).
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
from ..core.records import CurriculumRecord, read_curriculum
from ..core.stats import mean_ci95
from .paper import paper_data

COLUMNS = ["study", "env", "arm", "kind", "team", "seed", "run", "subtask_steps", "step", "n_tot", "team_return",
           "normalised_return"]
PAPER_ARM_NAMES = {"naive": "Naive STC", "bp": "STC + BP", "medoe": "MEDoE", "ippo": "IPPO", "mappo": "MAPPO",
                   "qmix": "QMIX"}


def env_family(env_id: str) -> str:
    return env_id.split("-")[0]


def ablation_label(arm: str) -> str:
    """``medoe-Ta-`` -> ``T-α-`` (the paper's legend: a letter where the coefficient is modulated)."""
    slots = arm.split("-", 1)[1]
    names = {"T": "T", "a": "α", "k": "κ"}
    return "-".join(names.get(c, "") for c in slots)


# ---- the tidy table -----------------------------------------------------------------------------------------
def _stage_dir(stored: str, record_path: Path) -> Path:
    """A stage directory named in a record: as stored (relative to where the curriculum ran), else beside the
    record (a results folder moved, or reported from another working directory)."""
    path = Path(stored)
    return path if path.exists() else record_path.parent / path.name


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
        for kind, arm, run_dir, run, offset, wall in _runs_of(record, path):
            if wall is not None:
                walls[(env, arm)].add(round(float(wall), 1))
            for m in read_evaluations(run_dir, TEAM_RETURN):
                rows.append({"study": record.name, "env": env, "arm": arm, "kind": kind,
                             "team": run.get("team", ""), "seed": run.get("seed", ""),
                             "run": str(run_dir.relative_to(results)) if run_dir.is_relative_to(results)
                             else str(run_dir), "subtask_steps": offset,
                             "step": m["step"], "n_tot": m["step"] + offset, "team_return": m["eval/team_return"],
                             "normalised_return": m.get("eval/normalised_return", float("nan"))})
    return rows, {k: sum(v) for k, v in walls.items()}


def write_csv(rows: list[dict], path: str | Path) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS)
    w.writeheader()
    w.writerows(rows)
    atomic_write(path, buf.getvalue().encode())


def read_csv(path: str | Path) -> list[dict]:
    with open(path, newline="") as f:
        out = []
        for r in csv.DictReader(f):
            for k in ("subtask_steps", "step", "n_tot"):
                r[k] = int(r[k])
            for k in ("team_return", "normalised_return"):
                r[k] = float(r[k])
            out.append(r)
        return out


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
        level = levels.get(env, 0.9)
        out[(env, arm)] = {"env": env, "arm": arm, "kind": entry["kind"], "runs": len(finals), "metric": metric[env],
                           "final": float(m), "final_ci95": float(ci), "finals": finals, "auc": float(am),
                           "auc_ci95": float(aci), "level": level,
                           "steps_to_level": steps_to_level(steps, curve, level),
                           "subtask_steps": entry["subtask_steps"],
                           "wall_s": (walls or {}).get((env, arm))}
    return out


# ---- the claims ledger -------------------------------------------------------------------------------------
def welch_ci(a: list[float], b: list[float]) -> tuple[float, float]:
    """Mean difference a - b and its Welch 95% CI half-width."""
    from scipy import stats
    a, b = np.asarray(a, float), np.asarray(b, float)
    va, vb = (a.var(ddof=1) / a.size if a.size > 1 else 0.0), (b.var(ddof=1) / b.size if b.size > 1 else 0.0)
    diff, se = float(a.mean() - b.mean()), math.sqrt(va + vb)
    if se == 0:
        return diff, 0.0
    dof = (va + vb) ** 2 / ((va ** 2 / (a.size - 1) if a.size > 1 else 0) + (vb ** 2 / (b.size - 1) if b.size > 1 else 0)
                            or 1e-300)
    return diff, float(stats.t.ppf(0.975, dof) * se)


def _fmt_arm(s: dict) -> str:
    return f"{s['arm']} {s['final']:.3f} ± {s['final_ci95']:.3f} ({s['runs']})"


#: a comparison of arms whose every run ends below this normalised return is not evidence either way
NOTHING_LEARNED = 0.1


def verdict(claim: dict, summary: dict, forgetting: dict | None = None) -> tuple[str, str]:
    """(verdict, our numbers) of one claim on the per-arm summary: reproduced / not reproduced / not run at
    this budget."""
    c, env = claim["check"], claim["env"]

    def get(arm):
        return summary.get((env, arm))
    kind = c["kind"]
    named = [c[k] for k in ("arm", "other") if k in c] + list(c.get("others", [])) + list(c.get("arms", []))
    thin = [a for a in named if get(a) is not None and get(a)["runs"] < 2]
    if thin and kind in ("above", "not_above", "above_all", "below"):
        return "not run at this budget", f"fewer than 2 runs: {', '.join(thin)} (no confidence interval)"
    present = [get(a) for a in named if get(a) is not None]
    if kind in ("above", "not_above", "above_all") and present and \
            all(max(s["finals"]) < NOTHING_LEARNED for s in present):
        # comparing arms none of which learned says nothing about the claim
        return "not run at this budget", (f"nothing learned at this budget: every run of "
                                          f"{', '.join(a for a in named if get(a) is not None)} ends below "
                                          f"{NOTHING_LEARNED} normalised return")
    if kind in ("above", "not_above"):
        a, b = get(c["arm"]), get(c["other"])
        if a is None or b is None:
            return "not run at this budget", f"missing: {', '.join(x for x, s in ((c['arm'], a), (c['other'], b)) if s is None)}"
        d, h = welch_ci(a["finals"], b["finals"])
        ok = d - h > 0 if kind == "above" else not d - h > 0
        return ("reproduced" if ok else "not reproduced"), f"{_fmt_arm(a)} vs {_fmt_arm(b)}: {d:+.3f} ± {h:.3f}"
    if kind == "above_all":
        a = get(c["arm"])
        others = [(o, get(o)) for o in c["others"]]
        present = [(o, s) for o, s in others if s is not None]
        if a is None or not present:
            return "not run at this budget", f"missing: {c['arm'] if a is None else ', '.join(c['others'])}"
        diffs = [(o, *welch_ci(a["finals"], s["finals"])) for o, s in present]
        ok = all(d - h > 0 for _, d, h in diffs)
        text = f"{_fmt_arm(a)}; " + ", ".join(f"{o} {d:+.3f} ± {h:.3f}" for o, d, h in diffs)
        missing = [o for o, s in others if s is None]
        return ("reproduced" if ok else "not reproduced"), text + (f" (not run: {', '.join(missing)})" if missing else "")
    if kind in ("below", "at_least"):
        a = get(c["arm"])
        if a is None:
            return "not run at this budget", f"missing: {c['arm']}"
        ok = a["final"] + a["final_ci95"] < c["level"] if kind == "below" else a["final"] >= c["level"]
        return ("reproduced" if ok else "not reproduced"), f"{_fmt_arm(a)} (level {c['level']})"
    if kind == "never":
        got = [(o, get(o)) for o in c["arms"]]
        if any(s is None for _, s in got):
            return "not run at this budget", "missing: " + ", ".join(o for o, s in got if s is None)
        best = {o: max(s["finals"]) for o, s in got}
        ok = all(v <= c["level"] for v in best.values())
        return ("reproduced" if ok else "not reproduced"), ", ".join(f"{o}: best run {v:.3f}" for o, v in best.items())
    if kind == "faster":
        a = get(c["arm"])
        present = [(o, get(o)) for o in c["others"] if get(o) is not None]
        if a is None or not present:
            return "not run at this budget", "missing arms"
        inf = float("inf")
        if a["steps_to_level"] is None and all(s["steps_to_level"] is None for _, s in present):
            return "not run at this budget", (f"no arm reaches the level {a['level']} at this budget ("
                                              f"{', '.join([c['arm']] + [o for o, _ in present])})")
        mine = a["steps_to_level"] if a["steps_to_level"] is not None else inf
        ok = mine < inf and all(mine < (s["steps_to_level"] if s["steps_to_level"] is not None else inf)
                                for _, s in present)
        show = lambda s: f"{s['steps_to_level']:,}" if s["steps_to_level"] is not None else "never"  # noqa: E731
        return ("reproduced" if ok else "not reproduced"), \
            f"{c['arm']} {show(a)}; " + ", ".join(f"{o} {show(s)}" for o, s in present) + f" (level {a['level']})"
    if kind in ("forgets", "forgets_less"):
        if not forgetting:
            return "not run at this budget", "no forgetting study (medoe forgetting)"
        curves = forgetting.get(c["arm"])
        if curves is None or (kind == "forgets_less" and forgetting.get(c["other"]) is None):
            return "not run at this budget", "arm missing from the forgetting study"
        if kind == "forgets":
            ok = curves[-1] < curves[0]
            return ("reproduced" if ok else "not reproduced"), f"{c['arm']}: {curves[0]:.3f} -> {curves[-1]:.3f}"
        other = forgetting[c["other"]]
        ok = curves[-1] > other[-1]
        return ("reproduced" if ok else "not reproduced"), \
            f"last snapshot {c['arm']} {curves[-1]:.3f} vs {c['other']} {other[-1]:.3f}"
    raise ConfigError(f"claims: check kind {kind!r} unknown")


def ledger(summary: dict, claims: list[dict] | None = None, forgetting: dict | None = None) -> list[dict]:
    claims = claims if claims is not None else paper_data()["claims"]
    out = []
    for claim in claims:
        v, numbers = verdict(claim, summary, (forgetting or {}).get(claim["env"]))
        out.append({"id": claim["id"], "env": claim["env"], "claim": claim["claim"], "section": claim["section"],
                    "verdict": v, "ours": numbers})
    return out


# ---- forgetting --------------------------------------------------------------------------------------------
def forgetting_curves(results: Path) -> dict:
    """env -> arm -> mean source-task normalised return per snapshot, averaged over the source tasks (from every
    ``forgetting.json`` found; the env is that of the fine-tuning stage it sits in)."""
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
                per_arm[arm].append(entry["mean"])
        for arm, curves in per_arm.items():
            n = min(len(c) for c in curves)
            out.setdefault(env, {})[arm] = [float(np.mean([c[i] for c in curves])) for i in range(n)]
    return out


# ---- figures -----------------------------------------------------------------------------------------------
def figure3(rows: list[dict], path: Path, levels: dict) -> dict:
    """One panel per environment; every main arm's mean and 95% band; returns env -> the arms drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    per = arm_runs(rows)
    envs = sorted({env for env, _ in per})
    fig, axes = plt.subplots(1, len(envs), figsize=(5.2 * len(envs), 3.8), squeeze=False)
    drawn = {}
    for ax, env in zip(axes[0], envs):
        drawn[env] = []
        shift = 0
        for (e, arm), entry in sorted(per.items()):
            if e != env or arm.startswith("medoe-"):
                continue
            steps, m, ci = mean_curve(entry["runs"])
            line, = ax.plot(steps, m, label=f"{PAPER_ARM_NAMES.get(arm, arm)} ({len(entry['runs'])})")
            ax.fill_between(steps, m - ci, m + ci, alpha=0.2, color=line.get_color())
            drawn[env].append(arm)
            shift = max(shift, entry["subtask_steps"])
        if shift:
            ax.axvline(shift, color="grey", lw=0.8, ls="--")
        ax.axhline(levels.get(env, 0.9), color="grey", lw=0.5, ls=":")
        _dress(ax, env, "N_tot (curriculum arms include the sub-task steps)",
               env_metrics(rows)[env].replace("_", " "))
    fig.tight_layout()
    save_figure(fig, path)
    return drawn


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
    for arm, entry in sorted(per.items()):
        steps, m, _ = mean_curve(entry["runs"])
        ax.plot(steps, m, label=f"{ablation_label(arm)} ({len(entry['runs'])})")
    _dress(ax, f"{env}: MEDoE ablation (no error bars, as the paper)", "N_tot", "normalised return", ncol=2)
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
        for arm, values in arms.items():
            ax.plot(range(len(values)), values, label=PAPER_ARM_NAMES.get(arm, arm))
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
    arms = sorted({arm for e, arm in summary if not arm.startswith("medoe-") and e in envs})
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
def table1(results: Path) -> str | None:
    """Table 1 of every Chainball fine-tuning population under ``results``, pooled per arm, beside the paper's."""
    results = Path(results)
    from .equilibrium import ROW_TITLES, analyse, pool_table1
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
    arms = list(dict.fromkeys(a for an in analyses for a in an["arms"]))
    n = len(paper["suboptimal"])
    lines = ["| arm | row | " + " | ".join(str(i) for i in range(1, n + 1)) + " |",
             "|---|---|" + "---:|" * n]

    def cell(v):
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.0f}"
    for key, title in ROW_TITLES.items():
        lines.append(f"| paper, Naive STC (48) | {title} | " + " | ".join(cell(v) for v in paper[key]) + " |")
    for arm in arms:
        pooled = pool_table1([an for an in analyses if arm in an["arms"]], arm)
        for key, title in ROW_TITLES.items():
            lines.append(f"| {arm} ({pooled['runs']}) | {title} | " + " | ".join(cell(v) for v in pooled[key]) + " |")
    return "\n".join(lines)


# ---- the report --------------------------------------------------------------------------------------------
def report(results: str | Path) -> dict:
    results = Path(results)
    rows, walls = tidy_rows(results)
    write_csv(rows, results / "results.csv")
    data = paper_data()
    summary = summarise(rows, walls, data["levels"])
    forgetting = forgetting_curves(results)
    drawn = figure3(rows, results / "figure3.png", data["levels"])
    ablations = {env: figure5(rows, env, results / f"figure5-{env}.png") for env in drawn}
    has_fig4 = figure4(forgetting, results / "figure4.png")
    entries = ledger(summary, data["claims"], forgetting)
    iqm = aggregate_iqm(summary)
    t1 = table1(results) if "chainball" in drawn else None

    lines = [f"# Reproduction report: {results}", "",
             f"From {len(rows):,} evaluations of {sum(s['runs'] for s in summary.values())} runs "
             f"(`results.csv`). Final = a run's last evaluation; AUC = the mean of its evaluations; 95% CIs "
             f"over runs (Student t); steps to the level: the first N_tot at which the arm's mean curve reaches "
             f"it (curriculum arms include their sub-task steps).", "",
             "## Claims ledger", ""]
    paper_envs = {c["env"] for c in data["claims"]}
    counts = {v: sum(e["verdict"] == v for e in entries) for v in ("reproduced", "not reproduced",
                                                                   "not run at this budget")}
    if paper_envs & {env for env, _ in summary}:
        lines += ["| claim | section | ours | verdict |", "|---|---|---|---|"]
        for e in entries:
            lines.append(f"| {e['claim']} | {e['section']} | {e['ours']} | **{e['verdict']}** |")
        lines += ["", ", ".join(f"{n} {v}" for v, n in counts.items()) + "."]
    else:
        lines.append(f"The paper's claims concern {', '.join(sorted(paper_envs))}; none of them is in these "
                     f"results, so there is no ledger.")
    lines += ["", "## Figure 3: learning curves", "", "![figure 3](figure3.png)", ""]
    for env in sorted(drawn):
        raw = summary_is_raw(summary, env)
        reach_col = "steps to a level" if raw else f"steps to {data['levels'].get(env, 0.9):.2f}"
        lines += [f"## {env}: per arm", ""]
        if raw:
            lines += ["This environment has no return bounds: the table is of the team return (the sum of the "
                      "agents' returns), not normalised.", ""]
        lines += [f"| arm | kind | runs | final (mean ± 95% CI) | AUC | {reach_col} | wall s (stage) |",
                  "|---|---|---:|---:|---:|---:|---:|"]
        order = list(PAPER_ARM_NAMES)
        for (e, arm), s in sorted(summary.items(), key=lambda kv: (kv[0][1].startswith("medoe-"),
                                                                   order.index(kv[0][1]) if kv[0][1] in order
                                                                   else len(order), kv[0][1])):
            if e != env:
                continue
            reach = ("-" if raw else f"{s['steps_to_level']:,}" if s["steps_to_level"] is not None else "never")
            wall = f"{s['wall_s']:.0f}" if s["wall_s"] else "-"
            name = ablation_label(arm) if arm.startswith("medoe-") else PAPER_ARM_NAMES.get(arm, arm)
            lines.append(f"| {name} | {s['kind']} | {s['runs']} | {s['final']:.3f} ± {s['final_ci95']:.3f} | "
                         f"{s['auc']:.3f} ± {s['auc_ci95']:.3f} | {reach} | {wall} |")
        if ablations.get(env):
            lines += ["", f"Figure 5 ({env}): ![ablation](figure5-{env}.png)"]
        lines.append("")
    if t1:
        lines += ["## Table 1: equilibrium analysis (Chainball), ours beside the paper's", "",
                  "% of runs whose most likely joint action is sub-optimal, and of those the % that are (ε-)Nash "
                  "equilibria of the state's stage game (ε = 0.05). The paper's rows are its Naive STC.", "", t1, ""]
    if has_fig4:
        lines += ["## Figure 4: forgetting", "", "![figure 4](figure4.png)", ""]
    lines += ["## Aggregate over environments", ""]
    if isinstance(iqm, str):
        lines.append(iqm + ".")
    else:
        lines += ["Interquartile mean of the final normalised return, stratified bootstrap 95% CI (rliable), "
                  f"over {', '.join(next(iter(iqm.values()))['envs'])}:", "", "| arm | runs per env | IQM | 95% CI |",
                  "|---|---:|---:|---:|"]
        for arm, v in iqm.items():
            lines.append(f"| {PAPER_ARM_NAMES.get(arm, arm)} | {v['runs']} | {v['iqm']:.3f} | "
                         f"[{v['lo']:.3f}, {v['hi']:.3f}] |")
    text = "\n".join(lines) + "\n"
    write_text(results / "report.md", text)
    out = {"rows": len(rows), "summary": {f"{e}/{a}": {k: v for k, v in s.items() if k != "finals"}
                                         for (e, a), s in summary.items()},
           "ledger": entries, "iqm": iqm, "figures": drawn}
    atomic_write(results / "report.json", (json.dumps(out, indent=1, default=str) + "\n").encode())
    return out
