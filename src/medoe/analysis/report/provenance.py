"""The provenance at the top of ``report.md``: versions, commits, date, budget, machine, wall time."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from ...core.records import CurriculumRecord, read_summary
from ..records import EvalRow
from ...core.style import arm_label
from ...core.paper import env_family, paper_data
from ..tables import _stage_dir


# ---- provenance --------------------------------------------------------------------------------------------
def _training_seconds(records: list[tuple[Path, CurriculumRecord]]) -> float:
    """compile_s + train_s summed over every population a curriculum record names (its source stages, the
    fine-tuning, the baselines), each counted once: the machine time of the training itself, which a
    curriculum re-run that skips finished stages does not change."""
    seen, total = set(), 0.0
    for path, r in records:
        dirs = [s.dir for s in r.stages] + [r.finetune.dir if r.finetune else None] + [b.dir for b in r.baselines]
        for d in dirs:
            if not d:
                continue
            folder = _stage_dir(d, path)
            if folder in seen or not (folder / "summary.json").is_file():
                continue
            seen.add(folder)
            summary = read_summary(folder)
            total += float(summary.compile_s or 0.0) + float(summary.train_s or 0.0)
    return total


def provenance(results: Path, records: list[tuple[Path, CurriculumRecord]], rows: list[EvalRow]) -> list[str]:
    """The report's first lines: what wrote it and the results, when, at which budget, on what machine, how
    long, and per stage our steps and runs beside the paper's."""
    lines = ["## Provenance", "", _this_report() + "."]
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
    seeds = sorted({r.table_seed for r in rows if r.has_table_seed})
    if seeds:
        lines.append(f"* Chainball table seeds: {ranges(seeds)} ({len(seeds)} table{'s' if len(seeds) > 1 else ''}).")
    lines += ["", "| curriculum | stage | env steps per run (ours) | paper | runs (ours) | paper | networks (ours) "
              "| paper | PPO epochs (ours) | paper | evaluation episodes (ours) | paper |",
              "|---|---|---:|---:|---:|---:|---|---|---:|---:|---:|---:|"]
    paper = paper_data().get("budgets", {})
    for path, r in records[:40]:
        main = r.main
        env = env_family(main.summary.env if main else "?")
        pb = paper.get(env, {})
        learner = lambda d, source=False: _learner_cells(_stage_dir(d, path) if d else None, pb, source)  # noqa: E731
        for s in r.stages:
            lines.append(f"| {r.name} | source {s.stage} | {int(s.steps or 0):,} | {_fmt(pb.get('sources'))} | "
                         f"{len(s.teams)} | {_fmt(pb.get('source_seeds'))} | {learner(s.dir, True)} |")
        if r.finetune:
            per_arm = defaultdict(int)
            for run in r.finetune.summary.per_run:
                per_arm[run.arm or "?"] += 1
            steps = r.finetune.summary.steps_per_run
            cells = any(a.startswith("medoe-") for a in per_arm)
            lines.append(f"| {r.name} | fine-tuning ({len(per_arm)} arms) | {steps:,} | {_fmt(pb.get('finetune'))} | "
                         f"{_span(per_arm.values())} per arm | "
                         f"{_fmt(pb.get('ablation_runs_per_cell' if cells else 'finetune_runs_per_arm'))} | "
                         f"{learner(r.finetune.dir)} |")
        for b in r.baselines:
            lines.append(f"| {r.name} | {arm_label(b.label)} from scratch | "
                         f"{b.summary.steps_per_run:,} | {_fmt(pb.get('from_scratch'))} | "
                         f"{len(b.summary.per_run)} | {_fmt(pb.get('from_scratch_seeds'))} | {learner(b.dir)} |")
    if len(records) > 40:
        lines.append(f"| ... | {len(records) - 40} more curricula | | | | | | | | | | |")
    return lines + [""]


def learner_of(config: dict) -> tuple[str, int | None, int | None]:
    """(networks, PPO epochs, evaluation episodes) of a population's saved ``config.yaml``: the actor's and
    critic's hidden sizes (one list where they agree; "tabular" for a table), or QMIX's agent network (no
    epochs)."""
    algo = config.get("algo") or {}

    def net(spec) -> str:
        spec = spec or {}
        return "tabular" if spec.get("kind") == "tabular" else str(list(spec.get("hidden") or []))
    if "agent" in algo:
        networks = f"agent {net(algo['agent'])}"
    else:
        actor, critic = net(algo.get("actor")), net(algo.get("critic"))
        networks = actor if actor == critic else f"actor {actor}, critic {critic}"
    epochs = algo.get("n_epochs") if "agent" not in algo else None
    return networks, epochs, (config.get("eval") or {}).get("episodes")


def _learner_cells(folder: Path | None, pb: dict, source: bool) -> str:
    """The table's last six cells: our networks, epochs and evaluation episodes (from the population's saved
    config) beside the paper's (``paper.yaml`` budgets), a departure in bold."""
    from ...core.config import load_yaml
    ours: tuple = (None, None, None)          # no saved config (an older or a hand-built folder): "–"
    if folder is not None and (folder / "config.yaml").is_file():
        ours = learner_of(load_yaml(folder / "config.yaml"))
    qmix = (ours[0] or "").startswith("agent ")
    theirs = (pb.get("qmix_networks" if qmix else "networks"), None if qmix else pb.get("epochs"),
              pb.get("source_eval_episodes" if source else "eval_episodes", pb.get("eval_episodes")))
    cells = []
    for mine, paper in zip(ours, theirs):
        text = _fmt(mine)
        if mine is not None and paper is not None and str(mine) != str(paper):
            text = f"**{text}**"
        cells += [text, _fmt(paper)]
    return " | ".join(cells)


def _this_report() -> str:
    """The provenance line of the report being written: which medoe, which commit, when."""
    from ...core.runtime import code_version
    import datetime
    import os
    me = code_version()
    when = datetime.datetime.now().astimezone()
    if os.environ.get("SOURCE_DATE_EPOCH", "").isdigit():     # the reproducible-builds convention: a fixed time
        when = datetime.datetime.fromtimestamp(int(os.environ["SOURCE_DATE_EPOCH"]), datetime.timezone.utc)
    return f"* This report: medoe {me['medoe']}, commit {_commit_text(me)}, written {when.strftime('%Y-%m-%d %H:%M %Z')}"


def provenance_of_rows(shipped: Path, rows: list[EvalRow]) -> list[str]:
    """The provenance of a report rebuilt from a shipped ``results.csv`` alone: what wrote this report, that the
    table is all it read, and per study and arm our steps per run and runs beside the paper's (from the rows)."""
    lines = ["## Provenance", "", f"{_this_report()}, rebuilt from "
             f"`{shipped.name}` alone: the study's run folders are not here, so what wrote the results, the "
             f"budget's name, the machine, the wall times, Table 1 and the episode GIFs are those of the report "
             f"that came with the results (this folder's history in git), not recomputed.",
             "", "| study | arm | env steps per run (ours) | paper | runs (ours) | paper |", "|---|---|---:|---:|---:|---:|"]
    paper = paper_data().get("budgets", {})
    seen: dict = {}
    for r in rows:
        key = (r.study, r.env, r.arm, r.kind)
        runs, steps = seen.setdefault(key, (set(), 0))
        runs.add(r.run)
        seen[key] = (runs, max(steps, r.step))
    for (study, env, arm, kind), (runs, steps) in seen.items():
        pb = paper.get(env, {})
        scratch = kind == "from scratch"
        cell = arm.startswith("medoe-")
        lines.append(f"| {study} | {arm_label(arm)}{' from scratch' if scratch else ''} | {steps:,} | "
                     f"{_fmt(pb.get('from_scratch' if scratch else 'finetune'))} | {len(runs)} | "
                     f"{_fmt(pb.get('from_scratch_seeds' if scratch else 'ablation_runs_per_cell' if cell else 'finetune_runs_per_arm'))} |")
    return lines + [""]


def _span(values) -> str:
    lo, hi = min(values), max(values)
    return f"{lo}" if lo == hi else f"{lo}–{hi}"


def _commit_text(v: dict) -> str:
    if not v.get("commit"):
        return "unknown (not a git checkout)"
    return v["commit"][:10] + (" with uncommitted changes" if v.get("dirty") else " (clean)")


def _fmt(v) -> str:
    return "–" if v is None else f"{v:,}" if isinstance(v, int) else str(v)


def ranges(values: list[int]) -> str:
    out, start = [], values[0]
    for a, b in zip(values, values[1:] + [None]):
        if b != a + 1:
            out.append(f"{start}" if start == a else f"{start}–{a}")
            start = b
    return ", ".join(out)


def _machines(records) -> list[str]:
    seen = []
    for _, r in records:
        for s in [r.finetune.summary] if r.finetune else []:
            m = s.machine or {}
            device = m.get("backend", "?")
            if m.get("device_kind") and m.get("device_kind") != device:
                device += f" ({m['device_kind']})"
            text = (f"{m.get('cpu', '?')} ({m.get('cpu_vector_isa', '?')}, {m.get('cpu_cores', '?')} cores), "
                    f"trained on {device}, JAX {m.get('jax', '?')}")
            if text not in seen:
                seen.append(text)
    return seen
