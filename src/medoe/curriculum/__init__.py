"""Sub-task curricula as data: sources -> zoo -> combine -> DoE classifiers -> fine-tune; and baselines.

A curriculum file names the target's agents, its source stages (each a task config, the target agents its
sub-team becomes, and a number of seeds; a stage may have sources of its own, to any depth, and is then
itself fine-tuned from them), how zoo teams are combined into target teams, the fine-tuning arms, and the
from-scratch baselines::

    name: chainball
    profile: paper                  # or reference: the authors' code's behaviour, switch by switch
    agents: [alice, bob, carol, dave]
    sources:
      - {name: def, task: def.yaml, team: [alice, bob], seeds: 4}
      - {name: att, task: att.yaml, team: [carol, dave], seeds: 4}
    combine: all-pairs              # or explicit: [[0, 0], [1, 3]] (a team index per source)
    finetune: {task: finetune.yaml, arms: [naive, bp, medoe], seeds: 3}
    baselines:
      - {name: ippo, task: ippo.yaml, seeds: 16}
    task_overrides: [device=cpu]    # KEY=VALUE for every stage's task config
    executor: {kind: local}         # or ray (a cluster; see execute.py); never changes results
    budgets:                        # named sets of curriculum values, chosen with budget=quick
      quick: {sources.0.seeds: 2, finetune.overrides: [total_steps=200000]}

Stages train with the loop ``trainers.make_trainer`` picks for their environment (JAX-native, VMAS football
included, or host-stepped for football's vmas backend and PettingZoo). ``run`` makes the plan (``plan.py``: the
graph of tasks -- source populations, classifiers, fine-tuning and baseline populations or their shards) and hands
it to the executor (``execute.py``: ``local``, or ``ray`` for a cluster), then writes the record and the plot
(``results.py``). Every stage's work is named by a hash
of what determines it (task config, profile, seeds, and for fine-tuning the source teams, arms and
classifier settings): a stage whose zoo entries or results already exist for that hash is skipped, and one
that was interrupted resumes from its last checkpoint, so a curriculum can be killed and rerun at any moment.

Arms: ``naive`` (IPPO fine-tuning of the zoo agents), ``bp`` (plus kappa KL(pi || pi_BP)), ``medoe``
(modulated T, alpha, kappa with boosts 4, 36, 36), and the ablation cells ``medoe-<T|-><a|-><k|->``, e.g.
``medoe-T--`` modulates only the temperature; or any mapping of coefficients (see ``ArmConfig``). All arms
and all target teams of one fine-tuning stage train as one population.
"""

from __future__ import annotations

import time
from pathlib import Path

from ..core.io import write_json
from ..core.records import BaselineEntry, CurriculumRecord, FinetuneEntry, SourceEntry, read_curriculum, read_stage
from ..core.paper import paper_level
from ..core.runtime import code_version
from .config import (ABLATION_CELLS, REFERENCE_CLASSIFIER, REFERENCE_MEDOE_CLIP, REFERENCE_SWITCHES,
                     SWITCH_TASK_OVERRIDES, ArmConfig, BaselineConfig, CurriculumConfig, ExecutorConfig,
                     FinetuneConfig, ResourceConfig, StageConfig, TeamRef, active_switches, arm_hyper, arm_preset,
                     load_curriculum, task_hash)
from .execute import execute
from .plan import Plan, Planner
from .results import arm_curves, arm_table, arm_table_lines, curves, plot_arm_curves, plot_population, steps_to_reach
from .tasks import Context, save_population


def _now() -> str:
    import datetime
    return datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M:%S %Z")


class Curriculum:
    """One curriculum: ``plan()`` its tasks, ``run()`` them with the configured executor and write the record
    (``curriculum.json``) and ``curves.png``; ``baseline(b, i)`` runs one baseline alone."""

    def __init__(self, cfg: CurriculumConfig, base: Path, progress: str | None = None, log=print):
        self.cfg, self.base, self.progress, self.log = cfg, base, progress, log
        self.out = Path(cfg.out_dir) / cfg.name
        self.switches = active_switches(cfg)
        self.planner = Planner(cfg, base)

    def task_config(self, task: str, overrides: list[str], where: str, name: str, kinds=("finetune",)):
        return self.planner.task_config(task, overrides, where, name, kinds)

    def plan(self) -> Plan:
        return Planner(self.cfg, self.base).plan()

    def run(self) -> CurriculumRecord:
        t0 = time.perf_counter()
        cfg = self.cfg
        plan = self.plan()
        results = execute(plan.tasks, cfg.executor, Context(self.progress, self.log))
        stages = [SourceEntry(stage=s.stage, teams=s.teams, dir=results[s.task].dir, steps=s.steps)
                  for s in plan.stages]
        planned, made = plan.finetune, results[plan.finetune.task]
        stage = Path(made.dir) / "stage.json"     # DoE classifiers at chance
        ft = FinetuneEntry(label=planned.label, dir=planned.dir, arms=planned.arms, teams=planned.teams,
                           zoo_teams=planned.zoo_teams, summary=made.summary, offset_steps=planned.offset_steps,
                           classifier_warnings=read_stage(stage).classifier_warnings if stage.is_file() else [])
        for w in ft.classifier_warnings:
            self.log(w["message"])
        baselines = [self._baseline_entry(b, results) for b in plan.baselines]
        record = CurriculumRecord(name=cfg.name, profile=cfg.profile, switches=self.switches, stages=stages,
                                  finetune=ft, baselines=baselines, source_steps=plan.source_steps,
                                  wall_s=self._earlier_wall_s() + time.perf_counter() - t0, budget=cfg.budget,
                                  provenance={**code_version(), "finished": _now()})
        write_json(self.out / "curriculum.json", record.relative_to(self.out).to_json())
        plot_arm_curves(record, self.out / "curves.png", f"{cfg.name}: {plan.target_title}",
                        level=paper_level(plan.target_cfg.env.id))
        from ..train.trackers import track_files
        track_files(plan.target_cfg.log, cfg.name, self.out, "curriculum",
                    [self.out / "curriculum.json", self.out / "curves.png"])
        return record

    def _earlier_wall_s(self) -> float:
        """The wall time the curriculum.json already here records: ``wall_s`` is summed over every invocation
        that wrote it, so a resumed (or re-read) curriculum keeps the time of the work done before."""
        path = self.out / "curriculum.json"
        try:
            return float(read_curriculum(path).wall_s or 0.0) if path.is_file() else 0.0
        except (ValueError, OSError):        # an unreadable old record: count from here
            return 0.0

    def baseline(self, b: BaselineConfig, i: int) -> BaselineEntry:
        """Run (or find) one baseline of the curriculum alone."""
        planner = Planner(self.cfg, self.base)
        planned = planner.baseline(b, i)
        return self._baseline_entry(planned, execute(planner.tasks, self.cfg.executor,
                                                     Context(self.progress, self.log)))

    @staticmethod
    def _baseline_entry(planned, results) -> BaselineEntry:
        return BaselineEntry(label=planned.label, dir=planned.dir, summary=results[planned.task].summary)


__all__ = ["ABLATION_CELLS", "REFERENCE_CLASSIFIER", "REFERENCE_MEDOE_CLIP", "REFERENCE_SWITCHES",
           "SWITCH_TASK_OVERRIDES", "ArmConfig", "BaselineConfig", "Curriculum", "CurriculumConfig", "ExecutorConfig",
           "FinetuneConfig", "Plan", "Planner", "ResourceConfig", "StageConfig", "TeamRef", "active_switches",
           "arm_curves", "arm_hyper", "arm_preset", "arm_table", "arm_table_lines", "curves", "load_curriculum",
           "plot_arm_curves", "plot_population", "save_population", "steps_to_reach", "task_hash"]
