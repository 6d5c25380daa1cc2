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
``medoe bench *-curriculum --quick``); any other NAME is a ``budgets:`` entry of the curriculum file.
"""

from __future__ import annotations

import time
from pathlib import Path

from .config import ConfigError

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
    return [(env, main), (f"{env}-ablation", ablation)]


def describe(cfg, base, sources_reused: bool = False) -> tuple[str, int, int]:
    """A curriculum's work: (text, runs, env steps); nested source stages counted with their own sources;
    ``sources_reused``: they come from an earlier curriculum's zoo, so they are listed but not counted."""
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
    runs, steps = runs + n, steps + n * ft.total_steps
    for i, b in enumerate(cfg.baselines):
        t = cur.task_config(b.task, b.overrides, f"baselines[{i}]", b.name, kinds=("scratch",))
        lines.append(f"  from scratch {b.name}: {b.seeds} runs x {t.total_steps:,} steps")
        runs, steps = runs + b.seeds, steps + b.seeds * t.total_steps
    return "\n".join(lines), runs, steps


def reproduce(env: str, budget: str = "paper", out: str | Path | None = None, progress: str | None = None) -> dict:
    if env not in ENVS:
        raise ConfigError(f"reproduce: env got {env!r}; allowed: {', '.join(ENVS)}")
    from .bench import _config_path
    from .curriculum import Curriculum, load_curriculum
    from .report import report
    root = Path(out) if out else Path("reproduce") / f"{env}-{budget}"
    steps_all, cfgs = 0, []
    print(f"medoe reproduce {env} --budget {budget}: results in {root}/")
    for i, (name, overrides) in enumerate(plan(env, budget)):
        cfg, base = load_curriculum(_config_path(f"{env}/curriculum.yaml"), overrides)
        cfg.zoo, cfg.out_dir = str(root / "zoo"), str(root / "runs")
        text, runs, steps = describe(cfg, base, sources_reused=i > 0)
        print(f"{name}: {runs} runs, {steps:,} env steps\n{text}")
        steps_all += steps
        cfgs.append((name, cfg, base))
    print(f"in all {steps_all:,} env steps (stages already done are skipped)", flush=True)
    t0, walls, records = time.perf_counter(), {}, {}
    for i, (name, cfg, base) in enumerate(cfgs, 1):
        t = time.perf_counter()
        print(f"\n[{i}/{len(cfgs) + (env == 'overcooked') + 1}] curriculum {name}", flush=True)
        records[name] = Curriculum(cfg, base, progress=progress or "lines").run()
        walls[name] = time.perf_counter() - t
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
    return {"report": result, "walls": walls}
