"""``medoe reproduce ENV [--budget paper|quick|NAME] [--out DIR]``: everything the paper shows for one
environment, from the shipped files, then ``medoe report``.

For ENV in chainball, overcooked, football it runs, in OUT (zoo in ``OUT/zoo``, results in ``OUT/runs``):

1. the curriculum ``configs/ENV/curriculum.yaml`` -- sources, classifiers, Naive STC / STC + BP / MEDoE over
   every pairing and seed, and the from-scratch baselines it lists (IPPO, MAPPO, QMIX);
2. the ablation: the 8 cells ``medoe-XYZ`` (``curriculum.ABLATION_CELLS``) over every pairing at one seed (16
   runs per cell on Chainball and Overcooked, 4 on football, as the paper), as a second curriculum named
   ``ENV-ablation`` that reuses the zoo teams and classifiers;
3. Overcooked: the forgetting study (``medoe forgetting`` on the fine-tuning stage);
4. the report (``medoe report OUT/runs``; on Chainball with Table 1).

Each step is a curriculum or an analysis whose stages are hashed and skipped when done, so a rerun resumes. At
the start it prints the work (``print_plan``): per curriculum its stages, runs and env steps, which populations
are already done (skipped), and the estimated time of the rest from a calibration capped at
``MEDOE_CALIBRATION_S`` (``estimate.Estimator``). ``--budget paper`` is the files as written; any other NAME is a
``budgets:`` entry of ``configs/ENV/curriculum.yaml``, checked before anything else. Every shipped file has
``quick``, the preset that runs on a 2-core laptop CPU (Chainball: 2 source seeds, 1 fine-tuning seed over 4
pairings, 200k fine-tuning and from-scratch steps; Overcooked and football: see the files), the same one
``medoe curriculum run FILE budget=quick`` and ``medoe bench *-curriculum --quick`` use; football's quick
ablation takes 2 of the 4 pairings, 262,144 steps each.
"""

from __future__ import annotations

import time
from pathlib import Path

from ..core.config import ConfigError
from .estimate import fmt_duration

ENVS = ("chainball", "overcooked", "football")


def budget_overrides(env: str, budget: str) -> list[str]:
    """The curriculum overrides of ``budget`` for ``env``'s main curriculum: none for paper, else the file's
    ``budgets:`` entry (``quick`` and any other name live in ``configs/ENV/curriculum.yaml``)."""
    return [] if budget == "paper" else [f"budget={budget}"]


def budgets(env: str) -> list[str]:
    """The budgets ``env``'s curriculum file offers: paper, then its ``budgets:`` names."""
    from .rates import _config_path
    from ..core.config import load_yaml
    sets = load_yaml(_config_path(f"{env}/curriculum.yaml")).get("budgets") or {}
    return ["paper", *sets]


def check_budget(env: str, budget: str) -> None:
    """Refuse a budget the curriculum file does not offer, naming those it does (before any work)."""
    allowed = budgets(env)
    if budget not in allowed:
        raise ConfigError(f"reproduce --budget: got {budget!r}; allowed for {env}: {', '.join(allowed)}")


def plan(env: str, budget: str) -> list[tuple[str, list[str]]]:
    """(curriculum name, overrides) of the curricula the reproduction runs, in order: the main curriculum, then
    the ablation: the 8 cells over every pairing at one seed (``ENV-ablation``), or, where the budget declares
    ``ablation:`` groups, one curriculum per group (``ENV-ablation``, ``ENV-ablation-2``, ...), each its cells
    over its own target teams."""
    import json

    from .rates import _config_path
    from ..curriculum import ABLATION_CELLS, load_curriculum
    main = budget_overrides(env, budget)
    groups = load_curriculum(_config_path(f"{env}/curriculum.yaml"), main)[0].ablation
    if not groups:
        cells, combine = list(ABLATION_CELLS), None
        if env == "football":        # the paper's 4 runs per cell (paper.yaml): 4 of the 16 pairings, each team
            combine = [[i, i] for i in range(4)]        # once; quick: 2 of them x 16 updates, so the hour holds
            if budget == "quick":
                combine = combine[:2]
        groups = [(cells, combine)]
    else:
        groups = [(g.cells, None if g.combine == "all-pairs" else g.combine) for g in groups]
    out = [(env, main)]
    for i, (cells, combine) in enumerate(groups):
        name = f"{env}-ablation" + (f"-{i + 1}" if i else "")
        overrides = [*main, f"name={name}", f"finetune.arms=[{','.join(cells)}]", "finetune.seeds=1", "baselines=[]",
                     "ablation=[]"]
        if combine is not None:
            overrides.append(f"combine={json.dumps(combine)}")
        if env == "football" and budget == "quick":
            overrides.append("finetune.overrides=[total_steps=262144, eval.period=131072]")
        out.append((name, overrides))
    return out


def describe(cfg, base, sources_reused: bool = False, items: list | None = None) -> tuple[str, int, int]:
    """A curriculum's work: (text, runs, env steps); nested source stages counted with their own sources;
    ``sources_reused``: they come from an earlier curriculum's zoo, so they are listed but not counted.
    ``items``, when given, receives one (line index, task config, runs, population) per population it counts;
    population: ("stage", stage name) or ("baseline", baseline name), as ``done_runs`` keys them."""
    items = [] if items is None else items
    from ..curriculum import Curriculum
    cur = Curriculum(cfg, base)
    lines: list[str] = []

    def stage_work(stage, where, indent="  ") -> tuple[int, int]:
        runs = steps = 0
        for j, sub in enumerate(stage.sources):
            r, s = stage_work(sub, f"{where}.sources[{j}]", indent + "  ")
            runs, steps = runs + r, steps + s
        t = cur.task_config(stage.task, stage.overrides, where, stage.name, kinds=("source",))
        lines.append(f"{indent}source {stage.name}: {stage.seeds} runs x {t.total_steps:,} steps")
        if not sources_reused:
            items.append((len(lines) - 1, t, stage.seeds, ("stage", stage.name)))
        return runs + stage.seeds, steps + stage.seeds * t.total_steps

    runs = steps = 0
    for i, src in enumerate(cfg.sources):
        r, s = stage_work(src, f"sources[{i}]")
        if sources_reused:
            lines[-1] += " (the zoo teams above, reused)"
        else:
            runs, steps = runs + r, steps + s
    teams = 1
    if cfg.combine == "all-pairs":
        for src in cfg.sources:
            teams *= src.seeds
    else:
        teams = len(cfg.combine)
    ft = cur.task_config(cfg.finetune.task, cfg.finetune.overrides, "finetune", "finetune")
    n = teams * len(cfg.finetune.arms) * cfg.finetune.seeds
    lines.append(f"  fine-tuning: {teams} target teams x {len(cfg.finetune.arms)} arms x {cfg.finetune.seeds} "
                 f"seed(s) = {n} runs x {ft.total_steps:,} steps")
    items.append((len(lines) - 1, ft, n, ("stage", f"{cfg.name}-finetune")))
    runs, steps = runs + n, steps + n * ft.total_steps
    for i, b in enumerate(cfg.baselines):
        t = cur.task_config(b.task, b.overrides, f"baselines[{i}]", b.name, kinds=("scratch",))
        lines.append(f"  from scratch {b.name}: {b.seeds} runs x {t.total_steps:,} steps")
        items.append((len(lines) - 1, t, b.seeds, ("baseline", b.name)))
        runs, steps = runs + b.seeds, steps + b.seeds * t.total_steps
    return "\n".join(lines), runs, steps


def done_runs(cfg, base) -> dict[tuple[str, str], tuple[int, int]]:
    """Per population of the curriculum (``("stage", label)`` or ``("baseline", label)``): (runs whose
    results are already on disk, runs), by the same test the run uses to skip a stage."""
    from ..curriculum.plan import Planner
    from ..curriculum.tasks import MergeTask, PopulationTask
    tasks = Planner(cfg, base).plan().tasks
    merged = {t.key for t in tasks if isinstance(t, MergeTask) and (Path(t.out) / "summary.json").exists()
              and (not t.zoo_teams or (Path(t.out) / "zoo_teams.json").exists())}
    out: dict[tuple[str, str], tuple[int, int]] = {}
    for t in tasks:
        if not isinstance(t, PopulationTask):
            continue
        n = (t.shard[1] - t.shard[0]) if t.shard else len(t.all_runs())
        finished = t.key.split("#", 1)[0] in merged or t.done()
        key = ("baseline" if t.kind == "baseline" else "stage", t.label)
        have, total = out.get(key, (0, 0))
        out[key] = (have + n * finished, total + n)
    return out


def print_plan(curricula: list[tuple], estimate: bool = True, log=print) -> dict[str, float]:
    """Print the work of ``curricula`` ((name, config, base folder, sources reused from an earlier one)): per
    curriculum its stages, runs and env steps, which populations are done (their stages are skipped) and,
    with ``estimate``, the estimated time of the rest (``estimate.Estimator``: a capped calibration; what was
    extrapolated or left out is said). Returns per curriculum the estimated seconds of its populations still
    to run (those that have an estimate)."""
    from .estimate import Estimator
    estimator = Estimator(log=log) if estimate else None           # refuses a bad MEDOE_CALIBRATION_S first
    parts, pops = [], []
    for name, cfg, base, reused in curricula:
        items: list = []
        text, runs, steps = describe(cfg, base, sources_reused=reused, items=items)
        done = done_runs(cfg, base)
        rows = []
        for index, tcfg, n, key in items:
            have, total = done.get(key, (0, 0))
            left = 1.0 if not total else (total - have) / total
            rows.append((index, tcfg, n, left))
            if left > 0:
                pops.append((tcfg, n))
        parts.append((name, text, runs, steps, rows))
    estimator = estimator if pops else None
    estimates = iter(estimator.estimate_all(pops) if estimator is not None else [])
    eta, tally = {}, _PlanTally()
    for name, text, runs, steps, rows in parts:
        log(_curriculum_plan(name, text, runs, steps, rows, estimator, estimates, eta, tally))
    log(_plan_total(tally, estimator, eta, len(pops)))
    if estimator is not None:
        log(_calibration_note(estimator, tally))
    return eta


class _PlanTally:
    """Counts over every curriculum of a plan."""

    def __init__(self):
        self.steps_all = self.steps_left = self.pops = self.done = self.unknown = self.extrapolated = 0
        self.unknown_steps = 0           # env steps of the populations left unestimated


def _curriculum_plan(name, text, runs, steps, rows, estimator, estimates, eta, tally) -> str:
    """One curriculum's lines of the plan: its head (runs, steps, what is done, its estimate) and its
    populations, each marked done, partly done, estimated or not estimated."""
    lines, seconds, done_here, left_steps, unknown_here = text.split("\n"), 0.0, 0, 0, 0
    for index, tcfg, n, left in rows:
        tally.pops += 1
        left_steps += round(n * left) * tcfg.total_steps
        if left == 0:
            done_here += 1
            lines[index] += "  (done: skipped)"
            continue
        partly = f"{round(n * (1 - left))} of {n} runs done; " if left < 1 else ""
        if estimator is None:
            if partly:
                lines[index] += f"  ({partly.rstrip('; ')})"
            continue
        e = next(estimates)
        if e.seconds is None:
            unknown_here += 1
            tally.unknown_steps += round(n * left) * tcfg.total_steps
            lines[index] += f"  ({partly}not estimated)"
            continue
        tally.extrapolated += e.how == "extrapolated"
        seconds += e.seconds * left
        lines[index] += f"  ({partly}~{fmt_duration(e.seconds * left)}" + (f", {e.note}" if e.note else "") + ")"
    tally.done, tally.unknown = tally.done + done_here, tally.unknown + unknown_here
    tally.steps_all, tally.steps_left = tally.steps_all + steps, tally.steps_left + left_steps
    head = f"{name}: {runs} runs, {steps:,} env steps"
    if done_here == len(rows):
        head += f"; {'every population' if done_here > 1 else 'its population'} done (skipped): nothing to run"
    elif done_here:
        head += f"; {done_here} of {len(rows)} populations done (skipped), {left_steps:,} env steps to run"
    if estimator is not None and done_here + unknown_here == len(rows) and unknown_here:
        head += ", not estimated"
    elif estimator is not None and done_here < len(rows):
        eta[name] = seconds
        head += (f", about {fmt_duration(seconds)}" + (" to go" if done_here else "")
                 + (f" and {unknown_here} population(s) not estimated" if unknown_here else ""))
    return f"{head}\n" + "\n".join(lines)


def _plan_total(tally: _PlanTally, estimator, eta: dict, n_to_run: int) -> str:
    total = f"in all {tally.steps_all:,} env steps"
    if tally.done == tally.pops:
        total += "; every population already done (skipped): nothing to train"
    elif tally.done:
        total += (f"; {tally.done} of {tally.pops} populations already done (skipped), {tally.steps_left:,} env "
                  f"steps to run")
    else:
        total += " (stages already done are skipped)"
    if estimator is not None and tally.unknown == n_to_run:
        total += f"; no estimate ({tally.unknown} population(s) to run, none timed)"
    elif estimator is not None:
        total += (f"; estimated {fmt_duration(sum(eta.values()))} on this machine for what is left"
                  + (f", leaving out {tally.unknown} population(s) not estimated ({tally.unknown_steps:,} of the "
                     f"{tally.steps_left:,} env steps to run)" if tally.unknown else ""))
    return total


def _calibration_note(estimator, tally: _PlanTally) -> str:
    """What the estimates rest on: populations timed now or cached, extrapolated, left out; the load."""
    unknown, extrapolated = tally.unknown, tally.extrapolated
    timed = (f"{estimator.measured} population(s) timed in {estimator.spent:.0f} s (budget {estimator.budget:g} s, "
             f"MEDOE_CALIBRATION_S), {estimator.cached} from the cache" if estimator.measured
             else f"{estimator.cached} population(s) from the cache, none timed now")
    note = (f"calibration: {timed}"
            + (f", {extrapolated} extrapolated from other populations' timings (times per update and "
               f"evaluation scaled to the runs: rougher)" if extrapolated else "")
            + ((f", {unknown} left out (MEDOE_CALIBRATION_S=0: cached timings only)" if not estimator.budget
                else f", {unknown} left out (for them: the same command again, as timings are kept and each "
                     f"plan times more, or MEDOE_CALIBRATION_S=300)") if unknown else "")
            + "; not estimated: the DoE classifiers, the report")
    loaded = [(l, c) for l, c in estimator.loads if c and l > 0.75 * c]
    if loaded:
        l, c = max(loaded)
        note += (f"; measured under load (load average {l:.1f} on {c} CPUs): times scale with the load the "
                 f"run meets")
    return note


def reproduce(env: str, budget: str = "paper", out: str | Path | None = None, progress: str | None = None,
              estimate: bool = True, plan_only: bool = False, executor: str | None = None,
              address: str | None = None, device: str | None = None, tracking: list[str] = ()) -> dict:
    """``device`` (cpu, gpu, auto): every stage's task config's ``device`` (``task_overrides``), so that the
    plan is calibrated, and the study run, there; None: the files' own (cpu). ``tracking``: ``log.*``
    overrides of every task (``--wandb``, ``--mlflow``); the report's files go to the trackers at the end."""
    if env not in ENVS:
        raise ConfigError(f"reproduce: env got {env!r}; allowed: {', '.join(ENVS)}")
    check_budget(env, budget)                  # before any output or work
    if device not in (None, "cpu", "gpu", "auto"):
        raise ConfigError(f"reproduce --device: got {device!r}; allowed: cpu, gpu, auto")
    if estimate:
        from .estimate import calibration_budget
        calibration_budget()
    from .rates import _config_path
    from ..curriculum import load_curriculum
    root = Path(out) if out else Path("reproduce") / f"{env}-{budget}"
    cfgs = []
    for i, (name, overrides) in enumerate(plan(env, budget)):
        settings = {"zoo": str(root / "zoo"), "out_dir": str(root / "runs"),
                    **({"executor.kind": executor} if executor else {}),
                    **({"executor.address": address} if address else {})}
        cfg, base = load_curriculum(_config_path(f"{env}/curriculum.yaml"), overrides, settings=settings,
                                    task_overrides=[*([f"device={device}"] if device else []), *tracking])
        cfgs.append((name, cfg, base))
    print(f"medoe reproduce {env} --budget {budget}: results in {root}/", flush=True)
    eta = print_plan([(name, cfg, base, i > 0) for i, (name, cfg, base) in enumerate(cfgs)], estimate=estimate,
                     log=lambda line: print(line, flush=True))
    if estimate and env == "overcooked":
        print("(the forgetting study after the curricula is not estimated)", flush=True)
    if plan_only:
        return {"estimates": eta, "walls": {}}
    if executor == "ray":                    # one Ray session for every curriculum of the study
        from ..curriculum.execute import ray_session
        with ray_session(cfgs[0][1].executor):
            result = _run(env, root, cfgs, eta, progress)
    else:
        result = _run(env, root, cfgs, eta, progress)
    if tracking:                             # the report, its figures and episodes: one tracker run
        from ..train.config import load_config
        from ..train.trackers import track_files
        runs = root / "runs"
        track_files(load_config(None, list(tracking)).log, f"reproduce-{env}-{budget}", runs, "reproduction",
                    [runs / "report.md", runs / "results.csv", *sorted(runs.glob("figure*.png")),
                     *sorted(runs.glob("episode-*.gif"))])
    return result


def _run(env, root, cfgs, eta, progress) -> dict:
    from ..curriculum import Curriculum
    from ..analysis.report import report
    t0, walls, records = time.perf_counter(), {}, {}
    for i, (name, cfg, base) in enumerate(cfgs, 1):
        t = time.perf_counter()
        print(f"\n[{i}/{len(cfgs) + (env == 'overcooked') + 1}] curriculum {name}", flush=True)
        records[name] = Curriculum(cfg, base, progress=progress or "lines").run()
        walls[name] = time.perf_counter() - t
        if name in eta:
            print(f"curriculum {name}: {fmt_duration(walls[name])} (estimated {fmt_duration(eta[name])})",
                  flush=True)
    if env == "overcooked":
        from ..analysis.forgetting import forgetting
        t = time.perf_counter()
        print(f"\n[{len(cfgs) + 1}/{len(cfgs) + 2}] forgetting", flush=True)
        ft_dir = records[env].finetune.dir
        forgetting([ft_dir], zoo=root / "zoo")
        walls["forgetting"] = time.perf_counter() - t
    print("\n[report]", flush=True)
    result = report(root / "runs")
    walls["all"] = time.perf_counter() - t0
    print(f"report: {root / 'runs' / 'report.md'}; wall " + ", ".join(f"{k} {v:.0f} s" for k, v in walls.items()))
    return {"report": result, "walls": walls, "estimates": eta}
