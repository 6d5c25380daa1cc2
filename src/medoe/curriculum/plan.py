"""A curriculum as a plan: the graph of tasks that makes its results, each named by a hash of what
determines it, with its inputs and outputs on disk.

``plan(cfg, base)`` walks the curriculum file -- every source stage (nested ones depth first), the DoE
classifiers of every target team, the fine-tuning population, the baselines -- and returns the tasks in an
order in which each comes after the tasks it reads from, plus what the curriculum's record needs to find
their results. Nothing is trained or read from the zoo here except by the tasks, so a plan can be made,
printed and handed to any executor before any work starts.

Populations larger than ``executor.max_runs_per_task`` become shards (runs ``[a, b)`` each, in
``<stage>/shards/``) and a merge task. On the JAX-native loop a run's numbers do not depend on the
population it trains in, so a sharded population's results equal the unsplit one's; on the host-stepped
loop (VMAS football) the simulator's random stream is shared by the population, so the shard layout is part
of the stage's hash there.
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

from ..core.config import ConfigError, config_hash, to_dict
from ..train.config import TrainConfig, config_of, population, read_config
from ..train.trainers import is_host_config
from .config import (SWITCH_TASK_OVERRIDES, ArmConfig, BaselineConfig, CurriculumConfig, StageConfig, TeamRef,
                     _arms, active_switches, arm_preset, task_hash)
from .tasks import ClassifierTask, FinetuneSpec, MergeTask, PopulationTask, Task


@dataclasses.dataclass
class PlannedSource:
    """A source stage: its name, the zoo teams it makes, the task whose result they are, N_tot of one team."""
    stage: str
    teams: list[str]
    task: str
    steps: int


@dataclasses.dataclass
class PlannedFinetune:
    """A fine-tuning population: its label, folder, arms, target teams, task; a nested stage's zoo teams; the
    sub-task steps before it (set for the curriculum's own fine-tuning population)."""
    label: str
    dir: str
    arms: list[str]
    teams: list[str]
    task: str
    zoo_teams: list[str] | None = None
    offset_steps: int = 0


@dataclasses.dataclass
class PlannedBaseline:
    label: str
    dir: str
    task: str


@dataclasses.dataclass
class Plan:
    tasks: list[Task]
    stages: list[PlannedSource]
    finetune: PlannedFinetune
    baselines: list[PlannedBaseline]
    source_steps: int
    target_cfg: TrainConfig
    target_title: str = ""           # the target environment's name (its plots' titles)

    def task(self, key: str) -> Task:
        return next(t for t in self.tasks if t.key == key)


class Planner:
    def __init__(self, cfg: CurriculumConfig, base: Path):
        self.cfg, self.base = cfg, base
        self.zoo = Path(cfg.zoo)
        self.out = Path(cfg.out_dir) / cfg.name
        self.switches = active_switches(cfg)
        self.tasks: list[Task] = []
        self.stages: list[PlannedSource] = []

    # ---- configs --------------------------------------------------------------------------------------------
    def task_config(self, task: str, overrides: list[str], where: str, name: str, kinds=("finetune",)) -> TrainConfig:
        """A stage's task config: the file, the reference switches that concern the stage's ``kinds`` (source,
        finetune, scratch; PPO stages only), the curriculum's task_overrides, the stage's own overrides."""
        path = (self.base / task) if not Path(task).is_absolute() else Path(task)
        if not path.is_file():
            raise ConfigError(f"{where}.task: {str(path)!r} does not exist")
        extra = [*self.cfg.task_overrides, *overrides, f"name={name}"]
        data = read_config(path)                 # the file read once, whatever the switches
        cfg = config_of(data, extra)
        if getattr(cfg.algo, "share_parameters", False) and set(kinds) & {"source", "finetune"}:
            raise ConfigError(f"{where}: {task} sets algo.share_parameters: true; in a curriculum every agent of "
                              f"the target team comes from its own zoo team and keeps its own network, so drills "
                              f"and fine-tuning train one network per agent (set it false; a from-scratch "
                              f"baseline may share)")
        if "finetune" in kinds and not cfg.algo.fine_tunes:
            from ..algos import CONFIGS
            able = ", ".join(n for c in CONFIGS if c.fine_tunes for n in c.names)
            raise ConfigError(f"{where}.task: {task} trains algo.name {cfg.algo.name!r}, which cannot start from "
                              f"zoo teams (fine-tuning); expected one that can: {able}")
        if not cfg.algo.fine_tunes or not self.switches:      # the switches are fine-tuning learners'
            return cfg
        kinds = set(kinds)
        if "scratch" in kinds and cfg.algo.name == "ippo" and cfg.algo.actor.kind == "tabular":
            kinds.add("scratch-tabular-ippo")
        switched = [o for s in self.switches if s in SWITCH_TASK_OVERRIDES and SWITCH_TASK_OVERRIDES[s][0] & kinds
                    for o in SWITCH_TASK_OVERRIDES[s][1]]
        return config_of(data, [*switched, *extra])

    # ---- the walk -------------------------------------------------------------------------------------------
    def plan(self) -> Plan:
        cfg = self.cfg
        ft_cfg = self.task_config(cfg.finetune.task, cfg.finetune.overrides, "finetune", f"{cfg.name}-finetune")
        from ..envs.build import build_env
        target_env = build_env(ft_cfg)
        if list(target_env.agents) != list(cfg.agents):
            raise ConfigError(f"agents: got {cfg.agents}; the target task {ft_cfg.env.id} has agents "
                              f"{list(target_env.agents)}")
        source_teams, deps, source_steps = [], [], 0
        for i, stage in enumerate(cfg.sources):
            teams, steps, key = self.stage(stage, f"sources[{i}]", cfg.agents)
            source_teams.append(teams)
            deps.append(key)
            source_steps += steps
        label = f"{cfg.name}-finetune"
        ft = self.finetune(label, ft_cfg, cfg.agents, source_teams, deps, cfg.combine, "combine", _arms(cfg),
                           cfg.finetune.seeds, cfg.finetune.seed, cfg.finetune.kl_coef)
        baselines = [self.baseline(b, i) for i, b in enumerate(cfg.baselines)]
        return Plan(self.tasks, self.stages, dataclasses.replace(ft, offset_steps=source_steps), baselines,
                    source_steps, ft_cfg, target_env.name)

    def stage(self, stage: StageConfig, where: str, parent_agents: list[str]) -> tuple[list[TeamRef], int, str]:
        """Plan a source stage. Returns (its teams, N_tot of one team, the key of the task that makes them)."""
        kinds = ("source", "finetune") if stage.sources else ("source",)
        cfg = self.task_config(stage.task, stage.overrides, where, stage.name, kinds)
        from ..envs.build import build_env
        env = build_env(cfg)
        used = [a for a in stage.team if a is not None]
        if len(stage.team) != env.n_agents or any(a not in parent_agents for a in used) or not used or \
                len(set(used)) != len(used):
            raise ConfigError(f"{where}.team: got {stage.team}; expected {env.n_agents} distinct agents of "
                              f"{parent_agents} (one per agent of {cfg.env.id}: {list(env.agents)})")
        if cfg.algo.name != "ippo":
            raise ConfigError(f"{where}: source teams train with algo.name 'ippo' (an actor and critic per agent); "
                              f"got {cfg.algo.name!r}")
        mapping = {a: b for a, b in zip(env.agents, stage.team) if b is not None}
        if stage.sources:
            sub_teams, sub_deps, sub_steps = [], [], 0
            for i, sub in enumerate(stage.sources):
                t, n, key = self.stage(sub, f"{where}.sources[{i}]", list(env.agents))
                sub_teams.append(t)
                sub_deps.append(key)
                sub_steps += n
            result = self.finetune(stage.name, cfg, list(env.agents), sub_teams, sub_deps, stage.combine,
                                   f"{where}.combine", [arm_preset(stage.arm)], stage.seeds, stage.seed,
                                   self.cfg.finetune.kl_coef, save_to_zoo=True)
            refs = [TeamRef(r, mapping) for r in result.zoo_teams]
            self.stages.append(PlannedSource(stage.name, result.zoo_teams, result.task, cfg.total_steps + sub_steps))
            return refs, cfg.total_steps + sub_steps, result.task

        h = task_hash(cfg)
        names = [f"{stage.name}-{h}-s{stage.seed + s}" for s in range(stage.seeds)]
        train_cfg = dataclasses.replace(cfg, seed=stage.seed, seeds=stage.seeds, sweep={})
        out = self.out / f"{stage.name}-{h}"
        key = self.population("source", f"source:{stage.name}-{h}", [], stage.name, train_cfg, out, stage.seeds,
                              zoo_names=names, provenance={"stage": stage.name},
                              note=f"[{stage.name}] training {stage.seeds} teams of {cfg.env.id}, "
                                   f"{cfg.total_steps:,} steps each")
        teams = [f"{cfg.env.id}/{n}" for n in names]
        self.stages.append(PlannedSource(stage.name, teams, key, cfg.total_steps))
        return [TeamRef(t, mapping) for t in teams], cfg.total_steps, key

    def population(self, kind: str, key: str, deps: list[str], label: str, cfg: TrainConfig, out: Path, n_runs: int,
                   **fields) -> str:
        """Add the tasks of one population (one task, or shards and their merge); returns the key whose result
        is the population's."""
        cap = self.cfg.executor.max_runs_per_task
        if cap is None or n_runs <= cap:
            self.tasks.append(PopulationTask(key, kind, deps, label=label, cfg=cfg, out=str(out), zoo=str(self.zoo),
                                             **fields))
            return key
        shards = [(a, min(a + cap, n_runs)) for a in range(0, n_runs, cap)]
        keys = []
        for a, b in shards:
            keys.append(f"{key}#runs-{a:03d}-{b:03d}")
            note = fields.get("note", "")
            self.tasks.append(PopulationTask(keys[-1], kind, deps, label=label, cfg=cfg, out=str(out),
                                             zoo=str(self.zoo), shard=(a, b),
                                             **{**fields, "note": f"{note} (runs {a}..{b - 1} of {n_runs})"}))
        self.tasks.append(MergeTask(key, "merge", keys, label=label, out=str(out), shards=shards,
                                    zoo_teams=bool(fields.get("zoo_names"))))
        return key

    # ---- combine, classify, fine-tune ---------------------------------------------------------------------
    def combinations(self, source_teams: list[list[TeamRef]], combine, where: str) -> list[tuple[TeamRef, ...]]:
        if combine == "all-pairs":
            return list(itertools.product(*source_teams))
        if isinstance(combine, str):
            raise ConfigError(f"{where}: got {combine!r}; expected 'all-pairs' or a list of team indices per source")
        combos = []
        for i, idx in enumerate(combine):
            if len(idx) != len(source_teams) or any(not 0 <= k < len(t) for k, t in zip(idx, source_teams)):
                raise ConfigError(f"{where}[{i}]: got {idx}; expected one index per source, each below that "
                                  f"source's team count {[len(t) for t in source_teams]}")
            combos.append(tuple(t[k] for k, t in zip(idx, source_teams)))
        return combos

    def finetune(self, label: str, cfg: TrainConfig, agents: list[str], source_teams, source_keys: list[str],
                 combine, where: str, arms: list[ArmConfig], seeds: int, seed: int, kl_default: float,
                 save_to_zoo: bool = False) -> PlannedFinetune:
        combos = self.combinations(source_teams, combine, where)
        covered = [a for t in combos[0] for a in t.mapping.values()] if combos else []
        if sorted(covered) != sorted(agents):
            raise ConfigError(f"{where}: the sources' teams cover {covered}; the task's agents are {agents}: "
                              f"every agent must come from exactly one source")
        use_doe = any(a.doe for a in arms)
        clf_cfg = self.cfg.classifier
        team_names = ["+".join(t.ref.rsplit("/", 1)[-1] for t in c) for c in combos]
        n_runs = len(arms) * len(combos) * seeds
        hashed = {"task": task_hash(cfg), "teams": [[t.ref for t in c] for c in combos],
                  "arms": [to_dict(a) for a in arms], "seeds": seeds, "seed": seed, "kl": kl_default,
                  "switches": self.switches, "classifier": to_dict(clf_cfg) if use_doe else None}
        hashed.update(self._shard_layout(cfg, n_runs))
        stage_hash = config_hash(hashed)[:8]
        out = self.out / f"{label}-{stage_hash}"
        deps = list(source_keys)
        if use_doe:
            for c, combo_name in zip(combos, team_names):
                key = f"classifier:{cfg.env.id}/{combo_name}"
                if not any(t.key == key for t in self.tasks):
                    self.tasks.append(ClassifierTask(key, "classifier", list(source_keys), cfg=cfg, zoo=str(self.zoo),
                                                     combo_name=combo_name, combo=list(c), agents=list(agents),
                                                     classifier=clf_cfg, curriculum_agents=list(self.cfg.agents)))
                deps.append(key)
        spec = FinetuneSpec([list(c) for c in combos], team_names, list(agents), list(arms), seeds, seed, kl_default,
                            list(self.switches), clf_cfg if use_doe else None, list(self.cfg.agents), self.cfg.profile)
        fields = {"finetune": spec, "provenance": {"stage": label},
                  "note": f"[{label}] fine-tuning {n_runs} runs ({len(arms)} arms x {len(combos)} teams x {seeds} "
                          f"seeds), {cfg.total_steps:,} steps each"}
        zoo_teams = None
        if save_to_zoo:
            runs = spec.runs()
            names = [f"{label}-{stage_hash}-{r.labels['arm']}-{r.labels['team']}-s{r.seed}" for r in runs]
            fields["zoo_names"] = names
            fields["zoo_sources"] = {n: [t.ref for t in combos[team_names.index(r.labels["team"])]]
                                     for n, r in zip(names, runs)}
            zoo_teams = [f"{cfg.env.id}/{n}" for n in names]
        key = self.population("finetune", f"finetune:{label}-{stage_hash}", deps, label, cfg, out, n_runs, **fields)
        return PlannedFinetune(label, str(out), [a.name for a in arms], team_names, key, zoo_teams)

    # ---- baselines ------------------------------------------------------------------------------------------
    def baseline(self, b: BaselineConfig, i: int) -> PlannedBaseline:
        cfg = self.task_config(b.task, b.overrides, f"baselines[{i}]", f"{self.cfg.name}-{b.name}", ("scratch",))
        cfg = dataclasses.replace(cfg, seeds=b.seeds, seed=b.seed)
        n_runs = len(population(cfg))
        hashed = {"task": task_hash(cfg), "seeds": b.seeds, "seed": b.seed, "sweep": cfg.sweep}
        hashed.update(self._shard_layout(cfg, n_runs))
        h = config_hash(hashed)[:8]
        out = self.out / f"baseline-{b.name}-{h}"
        key = self.population("baseline", f"baseline:{b.name}-{h}", [], b.name, cfg, out, n_runs,
                              note=f"[{b.name}] {b.seeds} runs from scratch, {cfg.total_steps:,} steps each")
        return PlannedBaseline(b.name, str(out), key)

    def _shard_layout(self, cfg: TrainConfig, n_runs: int) -> dict:
        """The shard layout, where it changes results (host-stepped populations), for the stage's hash."""
        cap = self.cfg.executor.max_runs_per_task
        if cap is None or n_runs <= cap or not is_host_config(cfg):
            return {}
        return {"shards": cap}


def plan(cfg: CurriculumConfig, base: Path) -> Plan:
    return Planner(cfg, base).plan()


__all__ = ["Plan", "PlannedBaseline", "PlannedFinetune", "PlannedSource", "Planner", "plan"]
