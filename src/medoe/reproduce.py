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
the start it prints the work: per curriculum its stages, runs and env steps. ``--budget paper`` is the files as
written; ``quick`` the preset that runs on a 2-core laptop CPU (Chainball: 2 source seeds, 1 fine-tuning seed
over 4 pairings, 200k fine-tuning and from-scratch steps; Overcooked and football: the quick presets of their
``medoe bench *-curriculum --quick``; football's quick ablation: 2 of the 4 pairings, 262,144 steps each); any
other NAME is a ``budgets:`` entry of the curriculum file.
"""

from __future__ import annotations

import time
from pathlib import Path

from .config import ConfigError
from .estimate import fmt_duration

ENVS = ("chainball", "overcooked", "football")


def budget_overrides(env: str, budget: str) -> list[str]:
    """The curriculum overrides of ``budget`` for ``env``'s main curriculum."""
    if budget == "paper":
        return []
    if budget != "quick":
        return [f"budget={budget}"]
    if env == "chainball":
        return (["sources.0.seeds=2", "sources.1.seeds=2", "finetune.seeds=1", "finetune.overrides=[total_steps=200000]"]
                + [f"baselines.{i}.{k}" for i in range(3) for k in ("seeds=4", "overrides=[total_steps=200000]")])
    if env == "overcooked":
        from .bench import overcooked_overrides
        return overcooked_overrides(quick=True)
    return ["budget=quick"]


def plan(env: str, budget: str) -> list[tuple[str, list[str]]]:
    """(curriculum name, overrides) of the curricula the reproduction runs, in order."""
    from .curriculum import ABLATION_CELLS
    main = budget_overrides(env, budget)
    ablation = [*main, f"name={env}-ablation", f"finetune.arms=[{','.join(ABLATION_CELLS)}]", "finetune.seeds=1",
                "baselines=[]"]
    if env == "football" and budget == "quick":     # 2 of the 4 pairings x 16 updates: the hour holds
        ablation += ["combine=[[0, 0], [1, 1]]", "finetune.overrides=[total_steps=262144, eval.period=131072]"]
    return [(env, main), (f"{env}-ablation", ablation)]


def describe(cfg, base, sources_reused: bool = False, items: list | None = None) -> tuple[str, int, int]:
    """A curriculum's work: (text, runs, env steps); nested source stages counted with their own sources;
    ``sources_reused``: they come from an earlier curriculum's zoo, so they are listed but not counted.
    ``items``, when given, receives one (line index, task config, runs) per population it counts."""
    items = [] if items is None else items
    from .curriculum import Curriculum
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
            items.append((len(lines) - 1, t, stage.seeds))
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
    items.append((len(lines) - 1, ft, n))
    runs, steps = runs + n, steps + n * ft.total_steps
    for i, b in enumerate(cfg.baselines):
        t = cur.task_config(b.task, b.overrides, f"baselines[{i}]", b.name, kinds=("scratch",))
        lines.append(f"  from scratch {b.name}: {b.seeds} runs x {t.total_steps:,} steps")
        items.append((len(lines) - 1, t, b.seeds))
        runs, steps = runs + b.seeds, steps + b.seeds * t.total_steps
    return "\n".join(lines), runs, steps


def reproduce(env: str, budget: str = "paper", out: str | Path | None = None, progress: str | None = None,
              estimate: bool = True, plan_only: bool = False, executor: str | None = None,
              address: str | None = None) -> dict:
    if env not in ENVS:
        raise ConfigError(f"reproduce: env got {env!r}; allowed: {', '.join(ENVS)}")
    from .bench import _config_path
    from .curriculum import load_curriculum
    root = Path(out) if out else Path("reproduce") / f"{env}-{budget}"
    steps_all, cfgs, eta = 0, [], {}
    print(f"medoe reproduce {env} --budget {budget}: results in {root}/")
    if estimate:
        print("calibrating: a short timing of every population on this machine (kept for reruns)", flush=True)
    for i, (name, overrides) in enumerate(plan(env, budget)):
        cfg, base = load_curriculum(_config_path(f"{env}/curriculum.yaml"), overrides)
        cfg.zoo, cfg.out_dir = str(root / "zoo"), str(root / "runs")
        if executor:
            cfg.executor.kind = executor
        if address:
            cfg.executor.address = address
        items: list = []
        text, runs, steps = describe(cfg, base, sources_reused=i > 0, items=items)
        if estimate:
            text, eta[name] = _with_estimates(text, items)
        print(f"{name}: {runs} runs, {steps:,} env steps" + (f", about {fmt_duration(eta[name])}" if estimate
                                                               else "") + f"\n{text}")
        steps_all += steps
        cfgs.append((name, cfg, base))
    print(f"in all {steps_all:,} env steps (stages already done are skipped)"
          + (f"; estimated {fmt_duration(sum(eta.values()))} on this machine, before the report"
             + (" and the forgetting study" if env == "overcooked" else "") if estimate else ""), flush=True)
    if plan_only:
        return {"estimates": eta, "walls": {}}
    if executor == "ray":                    # one Ray session for every curriculum of the study
        from .curriculum.execute import ray_session
        with ray_session(cfgs[0][1].executor):
            return _run(env, root, cfgs, eta, progress)
    return _run(env, root, cfgs, eta, progress)


def _run(env, root, cfgs, eta, progress) -> dict:
    from .curriculum import Curriculum
    from .report import report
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
        from .forgetting import forgetting
        t = time.perf_counter()
        print(f"\n[{len(cfgs) + 1}/{len(cfgs) + 2}] forgetting", flush=True)
        ft_dir = records[env]["finetune"]["dir"]
        forgetting([ft_dir], zoo=root / "zoo")
        walls["forgetting"] = time.perf_counter() - t
    print("\n[report]", flush=True)
    result = report(root / "runs")
    walls["all"] = time.perf_counter() - t0
    print(f"report: {root / 'runs' / 'report.md'}; wall " + ", ".join(f"{k} {v:.0f} s" for k, v in walls.items()))
    return {"report": result, "walls": walls, "estimates": eta}


def _with_estimates(text: str, items: list) -> tuple[str, float]:
    """The plan's lines with each population's estimated time appended; and their sum."""
    from .estimate import estimate
    lines, total = text.split("\n"), 0.0
    for index, cfg, runs in items:
        seconds = estimate(cfg, runs)
        lines[index] += f"  (~{fmt_duration(seconds)})"
        total += seconds
    return "\n".join(lines), total
