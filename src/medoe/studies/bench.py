"""Benchmarks that print numbers: ``medoe bench chainball`` (speed), ``medoe bench chainball-learning``,
``chainball-curriculum`` (the paper's study) and ``qmix`` (QMIX from scratch).

Speed: populations of tabular IPPO with the paper's Chainball settings (8 envs per run, n_steps 4,
16 epochs), trained by the real runner with evaluation (100 episodes every 20k steps), TensorBoard and
metrics logging and checkpoints at their default periods. Reported per population size: aggregate
env-steps/s including the updates, the raw environment stepping rate (random actions, no learning), and the
compile time separately.

Learning: IPPO on the Att and Def drills (4 seeds, 100k steps), and IPPO and MAPPO from scratch on the
4-agent target (16 seeds, 1M steps), each as its config in ``configs/chainball/`` says.
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

from ..envs import make_env
from ..train.trainers import Trainer
from ..train.steppers import programs
from ..train.config import load_config
from ..core.records import read_summary
from ..core.runtime import setup_jax
from ..core.stats import mean_ci95
from ..core.curves import steps_to_level
from ..analysis.study import paired, pool, seed_arm, seed_rows, study_markdown

from .rates import CONFIGS, _config_path, best_rate, raw_env_rate  # noqa: F401  (the benches' shared pieces)


def chainball_speed(populations=(1, 16, 48, 256), steps_per_run: int | None = None, out: str | None = None):
    setup_jax()
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-bench-"))
    print(f"Chainball-11, tabular IPPO, 8 envs/run, n_steps 4, 16 epochs; eval 100 episodes every 20k steps, "
          f"logging and checkpoints on; {len(jax.devices('cpu'))} CPU device(s)")
    header = f"{'P':>5} {'steps/run':>10} {'compile s':>10} {'train s':>8} {'env-steps/s (with updates)':>27} " \
             f"{'per run':>9} {'raw env steps/s':>16}"
    print(header)
    rows = []
    for p in populations:
        steps = steps_per_run or int(np.clip(round(6_000_000 / p / 20_000) * 20_000, 40_000, 1_000_000))
        cfg = load_config(_config_path("chainball/ippo.yaml"), [f"seeds={p}", f"total_steps={steps}",
                                                              "log.progress=off"])
        with programs.compiling():                      # compile_s: a build from nothing
            trainer = Trainer(cfg, root / f"P{p}", progress="off")
        summary = trainer.run()
        rate = summary.env_steps_per_s
        raw = raw_env_rate(make_env(cfg.env), p * cfg.algo.n_envs)
        rows.append({"P": p, "steps_per_run": steps, "compile_s": trainer.compile_time,
                     "train_s": summary.train_s, "env_steps_per_s": rate, "raw_env_steps_per_s": raw})
        print(f"{p:>5} {steps:>10,} {trainer.compile_time:>10.1f} {summary.train_s:>8.1f} "
              f"{rate:>27,.0f} {rate / p:>9,.0f} {raw:>16,.0f}", flush=True)
    print(f"(runs written to {root})")
    return rows


def football_speed(sizes=(1024, 4096), training: bool = True, out: str | None = None, quick: bool = False,
                   fork: str | None = None, host: bool = False, train_steps: int = 1_000_000):
    """``medoe bench football``: the football backends side by side (``bench_football`` says what each column
    measures)."""
    from .bench_football import football
    return football(sizes=sizes, training=training, out=out, quick=quick, fork=fork, host=host,
                    train_steps=train_steps)


def overcooked_speed(env_counts=(1, 32, 1024, 4096, 8192), populations=(1, 4, 16), steps_per_run: int | None = None,
                     training: bool = True, out: str | None = None):
    """``medoe bench overcooked``: raw env-steps/s of the Overcooked target (random actions, with and without
    the observations) at each number of environments, and IPPO training env-steps/s with the paper's MLP
    settings at each population size (``bench_overcooked`` says what each column measures)."""
    from .bench_overcooked import overcooked
    return overcooked(env_counts, populations, steps_per_run=steps_per_run, training=training, out=out)


def last_evaluations(out: Path, run_names, k: int = 5) -> list[float]:
    """Each run's mean normalised return over its last ``k`` evaluations (less noisy than the last alone)."""
    from .tune import run_metric
    return [run_metric(Path(out) / name, "last-k", k) for name in run_names]


@dataclasses.dataclass
class LearningArm:
    """One arm of ``medoe bench chainball-learning`` / ``qmix``: its final normalised return (mean, 95% CI,
    range) and the mean of each run's last 5 evaluations, over its runs; QMIX's also its speed."""
    arm: str
    runs: int
    steps: int
    mean: float
    ci95: float
    min: float
    max: float
    last5_mean: float
    last5_ci95: float
    wall_s: float
    env_steps_per_s: float | None = None
    compile_s: float | None = None


def _arm(label: str, config: str, overrides: list[str], root: Path) -> LearningArm:
    cfg = load_config(_config_path(config), [*overrides, "log.progress=off"])
    t0 = time.perf_counter()
    name = "".join(c if c.isalnum() else "_" for c in label)
    summary = Trainer(cfg, root / name, progress="off").run()
    wall = time.perf_counter() - t0
    values = summary.values("eval/normalised_return")
    m, ci = mean_ci95(values)
    m5, ci5 = mean_ci95(last_evaluations(root / name, [r.name for r in summary.per_run]))
    row = LearningArm(label, len(values), summary.steps_per_run, float(m), float(ci), float(np.min(values)),
                    float(np.max(values)), float(m5), float(ci5), wall)
    print(f"{label:<48} {row.runs:>4} {row.steps:>10,} {m:>7.3f} ± {ci:.3f}  "
          f"[{row.min:.2f}, {row.max:.2f}] {m5:>7.3f} ± {ci5:.3f} {wall:>6.0f}s", flush=True)
    return row


def chainball_learning(out: str | None = None, quick: bool = False):
    setup_jax()
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-learning-"))
    src = ["seeds=2", "total_steps=40000"] if quick else []
    tgt = ["seeds=4", "total_steps=200000"] if quick else []
    print("Normalised return (R - R_min)/(R_max - R_min), each task normalised by its own exact optimum and worst "
          "case: final 100-episode evaluation, mean ± 95% CI over runs [min, max]; and the mean of each run's last "
          "5 evaluations, mean ± 95% CI")
    print(f"{'arm':<48} {'runs':>4} {'steps':>10} {'final':>15} {'range':>12} {'last 5 evals':>15} {'wall':>7}")
    rows = [
        _arm("Att drill, IPPO (as the authors' code ran)", "chainball/att.yaml", src, root),
        _arm("Def drill, IPPO (as the authors' code ran)", "chainball/def.yaml", src, root),
        _arm("Att drill, IPPO (paper: 16 epochs, lambda .95)", "chainball/att.yaml",
             [*src, "algo.n_epochs=16", "algo.gae_lambda=0.95"], root),
        _arm("Def drill, IPPO (paper: 16 epochs, lambda .95)", "chainball/def.yaml",
             [*src, "algo.n_epochs=16", "algo.gae_lambda=0.95"], root),
        _arm("Target, IPPO from scratch (paper: 16 epochs)", "chainball/ippo.yaml", tgt, root),
        _arm("Target, IPPO from scratch (as the code ran)", "chainball/ippo.yaml",
             [*tgt, "algo.n_epochs=1", "algo.gae_lambda=1.0"], root),
        _arm("Target, MAPPO from scratch", "chainball/mappo.yaml", tgt, root),
    ]
    print(f"(runs written to {root})")
    return rows


def qmix_learning(env: str = "chainball", out: str | None = None, quick: bool = False) -> list[LearningArm]:
    """``medoe bench qmix``: QMIX from scratch on ``configs/<env>/qmix.yaml`` (16 seeds, the paper's budget and
    QMIX values), the final normalised return (mean ± 95% CI over runs) and env-steps/s of the population.
    On Chainball also the 30k epsilon anneal of the paper's tuning grid beside the table's 30M."""
    setup_jax()
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-qmix-"))
    budget = ["seeds=4", "total_steps=100000"] if quick else []
    arms = [(f"{env} QMIX (paper values)", [])]
    if env == "chainball":
        arms.append((f"{env} QMIX, epsilon annealed over 30k steps", ["algo.epsilon_anneal_steps=30000"]))
    print(f"{'arm':<48} {'runs':>4} {'steps':>10} {'final':>15} {'range':>12} {'last 5 evals':>15} {'wall':>7}")
    rows = []
    for label, extra in arms:
        row = _arm(label, f"{env}/qmix.yaml", [*budget, *extra], root)
        summary = read_summary(root / "".join(c if c.isalnum() else "_" for c in label))
        row.env_steps_per_s, row.compile_s = summary.env_steps_per_s, summary.compile_s
        print(f"    {row.env_steps_per_s:,.0f} env-steps/s over {row.runs} runs "
              f"(compile {row.compile_s:.1f}s)", flush=True)
        rows.append(row)
    print(f"(runs written to {root})")
    return rows


def chainball_curriculum(out: str | None = None, quick: bool = False, ablation: bool = False,
                         table_seeds: list[int] | None = None, overrides=(), label: str = "") -> list[dict] | dict:
    """The paper's Chainball study from ``configs/chainball/curriculum.yaml``: zoo, Naive STC, STC + BP and
    MEDoE (48 runs each), IPPO, MAPPO and QMIX from scratch (16 each). With ``table_seeds``, once per table seed
    (``chainball_study``: per seed and pooled, with exact returns at a common temperature)."""
    from ..curriculum import ABLATION_CELLS
    overrides = ["budget=quick", *overrides] if quick else list(overrides)    # the file's budgets: quick
    if ablation:   # the paper's ablation: 8 cells x 16 pairings x 1 seed
        overrides += [f"finetune.arms=[naive,bp,{','.join(ABLATION_CELLS)}]", "finetune.seeds=1"]
    if table_seeds:
        return chainball_study(out, table_seeds, overrides, label=label)
    return curriculum_study("chainball/curriculum.yaml", overrides, out, "Chainball-11")


def chainball_study(out: str | None, table_seeds: list[int], overrides=(), config: str = "chainball/curriculum.yaml",
                    title: str = "Chainball-11", label: str = "") -> dict:
    """The Chainball curriculum once per table seed (``task_overrides: [env.table_seed=K]``), then per arm, per
    seed and pooled over the seeds: the final Monte-Carlo evaluation (each arm at its own evaluation
    temperature), the exact expected return of the final policies (``medoe.analysis.equilibrium``) at the arm's own
    temperature, at T = 1 for every arm (like for like) and greedily, and the N_tot steps at which the mean
    curve first reaches 0.9 (Monte-Carlo curve, and exact curve at T = 1 from snapshots). Writes
    ``study.json`` and ``study.md`` in the output folder."""
    from ..curriculum import Curriculum, load_curriculum
    from ..analysis.equilibrium import LEVEL, analyse_any, pool_table1
    from ..core.io import write_json, write_text
    setup_jax()
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-bench-study-"))
    t0 = time.perf_counter()
    per_seed, records = {}, {}
    for ts in table_seeds:
        cfg, base = load_curriculum(_config_path(config), [*overrides, f"name=chainball-t{ts}"],
                                    settings={"zoo": str(root / "zoo"), "out_dir": str(root / "runs")},
                                    task_overrides=[f"env.table_seed={ts}"])
        t_seed = time.perf_counter()
        record = Curriculum(cfg, base, progress="lines").run()
        records[ts] = record
        exact, finetune_analysis = {}, None
        for a in analyse_any(root / "runs" / cfg.name):
            exact.update(a.arms)
            if a.run_dir == record.finetune.dir:
                finetune_analysis = a
        rows = seed_rows(record, exact)
        per_seed[ts] = {"arms": rows, "wall_s": time.perf_counter() - t_seed, "analysis": finetune_analysis}
    analyses = [s.pop("analysis") for s in per_seed.values()]
    analyses = [a for a in analyses if a is not None]
    first = records[table_seeds[0]]
    table1 = {arm: pool_table1(analyses, arm).to_json() for arm in first.finetune.arms} if analyses else {}
    result = {"table_seeds": list(table_seeds), "overrides": list(overrides), "per_seed": per_seed,
              "pooled": pool(per_seed, LEVEL), "paired": paired(per_seed, first.finetune.arms),
              "table1": table1, "wall_s": time.perf_counter() - t0, "switches": first.switches,
              "source_steps": first.source_steps}
    stem = f"study-{label}" if label else "study"
    write_json(root / f"{stem}.json", result)
    text = study_markdown(result, f"{title} ({label})" if label else title, LEVEL)
    write_text(root / f"{stem}.md", text)
    print(text)
    return result


#: ``medoe bench chainball-switches``: per reference switch, what the cell with that switch alone runs (the arms
#: and baselines the switch concerns; every cell shares the study folder, so unchanged stages are reused).
_SCRATCH = "baselines=[{name: ippo, task: ippo.yaml, seeds: 16}, {name: mappo, task: mappo.yaml, seeds: 16}]"
SWITCH_CELLS = {
    "clip_eps_1": ["finetune.arms=[medoe]", "baselines=[]"],
    "policy_t1": ["finetune.arms=[medoe]", "baselines=[]"],
    "linear_behaviour_t": ["finetune.arms=[medoe]", "baselines=[]"],
    "first_n_buffer": ["finetune.arms=[medoe]", "baselines=[]"],
    "classifier_split": ["finetune.arms=[medoe]", "baselines=[]"],
    "gae_leak": [_SCRATCH],
    "scratch_ippo_c1": ["finetune.arms=[naive]", "finetune.seeds=1",
                        "baselines=[{name: ippo, task: ippo.yaml, seeds: 16}]"],
}

#: The arms whose runs a switch's cell pairs with the paper profile's (the others in a cell are context, e.g. the
#: one-seed Naive STC of the scratch_ippo_c1 cell, whose runs are not the paper profile's first ones).
SWITCH_ARMS = {**{sw: ["medoe"] for sw in ("clip_eps_1", "policy_t1", "linear_behaviour_t", "first_n_buffer",
                                            "classifier_split")}, "scratch_ippo_c1": ["ippo"]}


@dataclasses.dataclass
class SwitchRow:
    """One switch's cell against the paper profile, for one arm and measure (``switches.json``)."""
    switch: str
    arm: str
    measure: str
    paper: float              # the paper profile's pooled mean
    cell: float               # the cell's pooled mean
    diff: float               # paired difference, cell - paper: mean and 95% CI
    ci95: float
    pairs: int


def chainball_switches(out: str | None, table_seeds: list[int], overrides=()) -> list[SwitchRow]:
    """Attribute the difference between the paper and the reference profile switch by switch: the study in
    the paper profile, in the reference profile, and with each reference switch alone (``SWITCH_CELLS``), all
    in one folder; then per switch and arm the paired difference to the paper profile (same target team,
    fine-tuning seed and table seed). QMIX is left out (no switch concerns it)."""
    from ..curriculum import REFERENCE_SWITCHES
    from ..core.io import write_json, write_text
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-bench-switches-"))
    extra = list(overrides)
    paper = chainball_study(root, table_seeds, [*extra, _SCRATCH], label="paper-noqmix")
    cells = {"reference (all)": chainball_study(root, table_seeds, [*extra, "profile=reference", _SCRATCH],
                                                label="reference")}
    for sw in REFERENCE_SWITCHES:
        cells[sw] = chainball_study(root, table_seeds, [*extra, f"switches=[{sw}]", *SWITCH_CELLS[sw]],
                                    label=f"switch-{sw}")
    rows = []
    for name, cell in cells.items():
        for arm in SWITCH_ARMS.get(name, cell["pooled"]):
            for key in ("exact_own", "exact_t1"):
                diffs = [x - y for ts in table_seeds
                         for x, y in zip(seed_arm(cell, ts, arm).get(key, []), seed_arm(paper, ts, arm).get(key, []))]
                if not diffs:
                    continue
                m, ci = mean_ci95(diffs)
                rows.append(SwitchRow(name, arm, key, paper["pooled"][arm][key]["mean"],
                                      cell["pooled"][arm][key]["mean"], float(m), float(ci), len(diffs)))
    lines = [f"# Chainball: the reference profile switch by switch (table seeds {', '.join(map(str, table_seeds))})", "",
             "Exact final normalised return (own evaluation temperature; T = 1), paper profile against the cell with "
             "the switch (or all of them); difference: paired over runs that share a target team, fine-tuning seed "
             "and table seed, mean ± 95% CI.", "",
             "| cell | arm | measure | paper | cell | difference | pairs |", "|---|---|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r.switch} | {r.arm} | {r.measure.replace('exact_', '')} | {r.paper:.3f} | "
                     f"{r.cell:.3f} | {r.diff:+.3f} ± {r.ci95:.3f} | {r.pairs} |")
    text = "\n".join(lines) + "\n"
    write_json(root / "switches.json", [dataclasses.asdict(r) for r in rows])
    write_text(root / "switches.md", text)
    print(text)
    return rows


#: the study analysis lives in ``analysis/study.py``; its former names here
_seed_arm = seed_arm
_reach = steps_to_level
_pool = pool
_paired = paired


#: ``medoe bench overcooked-curriculum``: the paper's Overcooked budgets (zoo 3M, fine-tuning 10M, from scratch
#: 30M) divided by ``scale``; QMIX from scratch is left out here (``medoe bench qmix --env overcooked``).
def overcooked_overrides(quick: bool = False, scale: int = 30) -> list[str]:
    """The curriculum overrides of ``medoe bench overcooked-curriculum`` (see ``overcooked_curriculum``);
    ``quick``: the curriculum file's ``budgets: quick``."""
    if quick:
        return ["budget=quick"]
    zoo, ft, scratch = (3_000_000 // scale,) * 2, 10_000_000 // scale, 30_000_000 // scale
    seeds = {"sources": 4, "scratch": 16}

    def periods(total):
        return [f"total_steps={total}", f"eval.period={max(total // 20, 512)}", f"checkpoint.period={total // 4}"]
    overrides = [f"sources.{i}.seeds={seeds['sources']}" for i in range(2)]
    overrides += [f"sources.{i}.overrides=[{','.join(periods(zoo[i]))}]" for i in range(2)]
    overrides += [f"finetune.overrides=[{','.join(periods(ft))}]"]
    overrides += ["baselines=[{name: ippo, task: ippo.yaml, seeds: %d, overrides: [%s]}, "
                  "{name: mappo, task: mappo.yaml, seeds: %d, overrides: [%s]}]"
                  % (seeds["scratch"], ",".join(periods(scratch)), seeds["scratch"], ",".join(periods(scratch)))]
    return overrides


def overcooked_curriculum(out: str | None = None, quick: bool = False, scale: int = 30) -> list[dict]:
    """The paper's Overcooked study from ``configs/overcooked/curriculum.yaml`` with every budget divided by
    ``scale`` (30: zoo 100k, fine-tuning 333k, from scratch 1M steps): 8 source teams, 16 target teams x
    Naive STC / STC + BP / MEDoE, IPPO and MAPPO from scratch (16 seeds each).

    ``quick`` is the preset that runs on a 2-core laptop CPU in under an hour: 2 Left source runs of 1M steps
    (Left, the chop-and-plate drill, is the slow one to learn: nothing at 200k), 2 Right runs of 300k, the
    4 target teams x 3 arms fine-tuned for 300k, IPPO and MAPPO from scratch 2 seeds x 1.6M (the
    curriculum's total, sub-task steps included)."""
    title = ("Overcooked (quick: Left 1M, Right 300k, fine-tuning 300k, scratch 1.6M)" if quick
             else f"Overcooked (budgets / {scale})")
    return curriculum_study("overcooked/curriculum.yaml", overcooked_overrides(quick, scale), out, title, level=0.9)


def football_curriculum(out: str | None = None, quick: bool = False) -> list[dict]:
    """The paper's VMAS football study from ``configs/football/curriculum.yaml``: with ``quick`` its
    ``budget: quick`` (small networks, 2 teams per drill, 4 target teams x 3 arms, IPPO and MAPPO from scratch
    2 seeds each; under an hour on a 2-core CPU), else the paper's budgets (GPU-months)."""
    overrides = ["budget=quick"] if quick else []
    title = "VMAS football (quick budget)" if quick else "VMAS football (paper budgets)"
    return curriculum_study("football/curriculum.yaml", overrides, out, title, level=0.75)


def curriculum_study(config: str, overrides: list[str], out: str | None, title: str,
                     level: float = 0.9) -> list[dict]:
    """Run the curriculum ``configs/<config>`` (zoo, fine-tuning arms, baselines) and print per arm the final
    normalised return (mean, 95% CI over runs), the steps (sub-task steps included) at which the arm's mean
    curve first reaches ``level``, the curve at a few points, and the wall time of each stage; the curves go
    to ``curves.png`` beside ``curriculum.json``."""
    from ..curriculum import Curriculum, arm_curves, arm_table, load_curriculum
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-bench-curriculum-"))
    cfg, base = load_curriculum(_config_path(config), overrides,
                                settings={"zoo": str(root / "zoo"), "out_dir": str(root / "runs")})
    t0 = time.perf_counter()
    record = Curriculum(cfg, base, progress="lines").run()
    wall = time.perf_counter() - t0
    rows = arm_table(record, level)
    print(f"\n{title} curriculum ({cfg.profile} profile), results in {root}")
    print(f"{'arm':12s} {'kind':13s} {'runs':>4s} {'final normalised return':>24s} {f'steps to {level}':>13s}")
    for r in rows:
        reach = f"{r.steps_to_level:,}" if r.steps_to_level is not None else "never"
        print(f"{r.arm:12s} {r.kind:13s} {r.runs:4d} {r.final_mean:15.3f} ± {r.final_ci95:.3f} {reach:>13s}")
    print("normalised return over training (mean; steps include the sub-task steps):")
    for label, c in arm_curves(record).items():
        picks = np.unique(np.linspace(0, len(c.steps) - 1, 6).astype(int)) if c.steps else []
        print(f"  {label:12s} " + "  ".join(f"{c.steps[j]:>10,}: {c.mean[j]:.3f}" for j in picks))
    fts = record.finetune.summary
    print(f"curriculum steps include {record.source_steps:,} sub-task steps (N_tot); "
          f"fine-tuning population: {fts.runs} runs, {fts.train_s + fts.compile_s:.0f} s; whole study {wall:.0f} s")
    for b in record.baselines:
        print(f"  {b.label}: {b.summary.runs} runs, {b.summary.train_s + b.summary.compile_s:.0f} s")
    print(f"curves: {Path(cfg.out_dir) / cfg.name / 'curves.png'}")
    return rows


def chainball_identify(out: str | None = None, overrides=(), quick: bool = False) -> dict:
    """``medoe bench chainball-identify``: the identification study of ``configs/chainball/identify.yaml``
    (``medoe.studies.identify``); ``quick`` shrinks it to a smoke run of a few minutes."""
    from .identify import identify
    setup_jax()
    extra = list(QUICK_IDENTIFY if quick else []) + list(overrides)
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-identify-"))
    result = identify(_config_path("chainball/identify.yaml"), extra, root, progress="off")
    print((root / "identify.md").read_text())
    return result


#: ``--quick``: two candidates, one table seed, the paper profile, tiny budgets.
QUICK_IDENTIFY = ["table_seeds=[1]", "profiles=[paper]", "source_seeds=3", "pairs=2",
                  "factors.reading={differ: [env.outside_overlap=differ], share: [env.outside_overlap=share]}",
                  "factors.terminals={appendix: {att: ['env.terminal_states=[0, 1, 2, 3, 4, 5]'], "
                  "def: ['env.terminal_states=[7, 8, 9, 10, 11, 12]']}}",
                  "factors.spawns={9-3: {att: [env.spawn=9], def: [env.spawn=3]}}",
                  "factors.training={code: [algo.n_epochs=1, algo.gae_lambda=1.0]}",
                  "curriculum_overrides=['task_overrides=[total_steps=8000, eval.period=4000, eval.episodes=10, "
                  "checkpoint.period=4000, checkpoint.snapshots=2]']"]
