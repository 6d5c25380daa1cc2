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
    budgets:                        # named sets of curriculum values, chosen with budget=quick
      quick: {sources.0.seeds: 2, finetune.overrides: [total_steps=200000]}

Stages train with the loop ``trainers.make_trainer`` picks for their environment (JAX-native, or
host-stepped for VMAS football). ``run`` does every stage in order. Every stage's work is named by a hash
of what determines it (task config, profile, seeds, and for fine-tuning the source teams, arms and
classifier settings): a stage whose zoo entries or results already exist for that hash is skipped, and one
that was interrupted resumes from its last checkpoint, so a curriculum can be killed and rerun at any moment.

Arms: ``naive`` (IPPO fine-tuning of the zoo agents), ``bp`` (plus kappa KL(pi || pi_BP)), ``medoe``
(modulated T, alpha, kappa with boosts 4, 36, 36), and the ablation cells ``medoe-<T|-><a|-><k|->``, e.g.
``medoe-T--`` modulates only the temperature; or any mapping of coefficients (see ``ArmConfig``). All arms
and all target teams of one fine-tuning stage train as one population.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import time
from pathlib import Path
from typing import Any, Literal

import jax
import numpy as np

from .algos import doe as doe_lib
from .algos.ppo import BOOSTS, PPOConfig
from .config import ConfigError, apply_overrides, config_hash, from_dict, load_yaml, param, to_dict
from .io import read_jsonl, write_json
from .trainers import make_trainer
from .runner import PopulationTrainer, RunSpec, TrainConfig, load_config
from .stats import mean_ci95
from . import zoo as zoo_lib


@dataclasses.dataclass(kw_only=True)
class ArmConfig:
    """A fine-tuning arm: coefficients that differ from the task config's (null = the task's value)."""
    name: str = param(doc="label in results and plots")
    kl_coef: float | None = param(None, ge=0, doc="behaviour-prior coefficient (null: 0, or finetune.kl_coef "
                                                  "when the arm uses the prior)")
    prior: bool = param(False, doc="use the behaviour prior at finetune.kl_coef (when kl_coef is null)")
    doe: bool = param(False, doc="a MEDoE arm: uses the DoE classifiers (reference profile: clip eps 1)")
    temp_boost: float = param(1.0, ge=1)
    ent_boost: float = param(1.0, ge=1)
    kl_boost: float = param(1.0, ge=1)
    clip_boost: float = param(1.0, ge=1)
    clip_eps: float | None = param(None, gt=0, doc="PPO clip (null: the task's; reference MEDoE arms: 1.0)")


def arm_preset(name: str) -> ArmConfig:
    if name == "naive":
        return ArmConfig(name="naive")
    if name == "bp":
        return ArmConfig(name="bp", prior=True)
    if name == "medoe":
        return ArmConfig(name="medoe", prior=True, doe=True, temp_boost=4, ent_boost=36, kl_boost=36)
    if name.startswith("medoe-") and len(name) == 9 and all(c in f"{m}-" for c, m in zip(name[6:], "Tak")):
        t, a, k = (c != "-" for c in name[6:])
        return ArmConfig(name=name, prior=True, doe=True, temp_boost=4 if t else 1, ent_boost=36 if a else 1,
                         kl_boost=36 if k else 1)
    raise ConfigError(f"finetune.arms: unknown arm {name!r}; expected naive, bp, medoe, an ablation cell "
                      f"medoe-XYZ with X in (T, -), Y in (a, -), Z in (k, -) such as medoe-T--, or a mapping "
                      f"with a name and coefficients")


ABLATION_CELLS = [f"medoe-{t}{a}{k}" for t in "T-" for a in "a-" for k in "k-"]


@dataclasses.dataclass(kw_only=True)
class StageConfig:
    """A source stage: its task, the target agents its sub-team becomes, and its seeds."""
    name: str = param(doc="stage name (part of zoo team names)")
    task: str = param(doc="train config of the sub-task (a path relative to the curriculum file)")
    team: list[str | None] = param(doc="the parent's agents this sub-team's agents become, in the sub-task's agent "
                                       "order; null: that agent of the sub-task does not go into the parent")
    overrides: list[str] = param([], doc="KEY=VALUE overrides of the task config")
    seeds: int = param(4, ge=1, doc="teams to train (seed, seed + 1, ...)")
    seed: int = param(0, ge=0)
    sources: list["StageConfig"] = param([], doc="sub-stages: then this stage is fine-tuned from them")
    combine: str | list[list[int]] = param("all-pairs", doc="nested stages: how sub-teams combine")
    arm: str = param("naive", doc="nested stages: the arm that fine-tunes this stage's teams")


@dataclasses.dataclass(kw_only=True)
class FinetuneConfig:
    task: str = param(doc="train config of the target task for fine-tuning (relative to the curriculum file)")
    overrides: list[str] = param([])
    arms: list[Any] = param(["naive", "bp", "medoe"], doc="arm names or mappings (see ArmConfig)")
    seeds: int = param(3, ge=1, doc="runs per arm and target team")
    seed: int = param(1, ge=0)
    kl_coef: float = param(0.005, ge=0, doc="kappa of arms with a behaviour prior")


@dataclasses.dataclass(kw_only=True)
class BaselineConfig:
    name: str = param(doc="label, e.g. ippo")
    task: str = param(doc="train config (relative to the curriculum file)")
    overrides: list[str] = param([])
    seeds: int = param(16, ge=1)
    seed: int = param(0, ge=0)


@dataclasses.dataclass(kw_only=True)
class CurriculumConfig:
    name: str = param("curriculum")
    profile: Literal["paper", "reference"] = param("paper", doc="paper semantics, or the authors' code's (every "
                                                                 "switch of REFERENCE_SWITCHES on)")
    switches: list[str] | None = param(None, doc="the reference switches to turn on, by name (null: those of the "
                                                 "profile: none for paper, all for reference)")
    budget: str = param("paper", doc="paper (the file as written), or a name in budgets: that set's values "
                                     "replace the file's before the command line's overrides")
    budgets: dict[str, dict[str, Any]] = param({}, doc="named budget sets, each a mapping of dotted curriculum "
                                                       "keys to values, e.g. quick: {sources.0.seeds: 2}")
    task_overrides: list[str] = param([], doc="KEY=VALUE overrides of every stage's task config (sources, "
                                              "fine-tuning, baselines), before each stage's own")
    zoo: str = param("zoo", doc="zoo folder (relative to the working directory)")
    out_dir: str = param("runs", doc="results folder (relative to the working directory)")
    agents: list[str] = param(doc="the target task's agents")
    sources: list[StageConfig] = param(doc="source stages")
    combine: str | list[list[int]] = param("all-pairs", doc="all-pairs, or a list of team indices per source")
    classifier: doe_lib.ClassifierConfig = param(default_factory=doe_lib.ClassifierConfig)
    finetune: FinetuneConfig = param(doc="the target's fine-tuning stage")
    baselines: list[BaselineConfig] = param([], doc="from-scratch runs on the target")


#: The authors' code's behaviour (reference spec §9-§10), one named switch at a time. ``profile: reference``
#: turns every one on; ``switches: [...]`` names the ones to turn on (e.g. one at a time, to attribute a
#: difference between the profiles).
REFERENCE_SWITCHES = {
    "clip_eps_1": "MEDoE arms clip the PPO ratio at eps = 1 (C7)",
    "policy_t1": "MEDoE arms learn and are evaluated at T = 1 rather than T_base (C9, P10)",
    "linear_behaviour_t": "importance weights against the linear update temperature T_base (b - (b - 1) D) (C5)",
    "first_n_buffer": "experience buffers keep the first N observations rather than a reservoir sample (C2)",
    "gae_leak": "GAE without episode masks, in every PPO stage (C6)",
    "classifier_split": "DoE classifiers trained one pass on a 10% split (C3, C4)",
    "scratch_ippo_c1": "tabular IPPO from scratch trains with 1 epoch and lambda 1 (C1)",
}
#: What a switch sets in the task configs of the PPO stages it concerns: stages that train source teams (and
#: fill their experience buffers), fine-tuning stages, from-scratch baselines (tabular IPPO only for C1).
SWITCH_TASK_OVERRIDES = {
    "gae_leak": ({"source", "finetune", "scratch"}, ["algo.reference_gae_leak=true"]),
    "first_n_buffer": ({"source"}, ["algo.experience.mode=first"]),
    "linear_behaviour_t": ({"finetune"}, ["algo.medoe.behaviour_temperature=reference_linear"]),
    "policy_t1": ({"finetune"}, ["algo.medoe.policy_temperature=one"]),
    "scratch_ippo_c1": ({"scratch-tabular-ippo"}, ["algo.n_epochs=1", "algo.gae_lambda=1.0"]),
}
REFERENCE_CLASSIFIER = {"split": "reference", "validation_fraction": 0.1, "max_epochs": 1}
REFERENCE_MEDOE_CLIP = 1.0


def active_switches(cfg: CurriculumConfig) -> list[str]:
    """The reference switches in effect, in REFERENCE_SWITCHES order."""
    if cfg.switches is None:
        return list(REFERENCE_SWITCHES) if cfg.profile == "reference" else []
    return [s for s in REFERENCE_SWITCHES if s in cfg.switches]


def load_curriculum(path: str | Path, overrides=()) -> tuple[CurriculumConfig, Path]:
    path = Path(path)
    written = load_yaml(path)
    data = apply_overrides(written, overrides)
    budget = data.get("budget", "paper")
    if budget != "paper":
        sets = data.get("budgets") or {}
        if budget not in sets:
            raise ConfigError(f"budget: got {budget!r}; expected paper or one of this file's budgets: "
                              f"{', '.join(sets) or '(none)'}")
        if not isinstance(sets[budget], dict):
            raise ConfigError(f"budgets.{budget}: expected a mapping of dotted keys to values")
        chosen = [f"{k}={json.dumps(v)}" for k, v in sets[budget].items()]
        data = apply_overrides(apply_overrides(written, chosen), overrides)
    data.setdefault("name", path.stem)
    cfg = from_dict(CurriculumConfig, data)
    for name in cfg.switches or []:
        if name not in REFERENCE_SWITCHES:
            raise ConfigError(f"switches: unknown switch {name!r}; expected any of {', '.join(REFERENCE_SWITCHES)}")
    if "classifier_split" in active_switches(cfg):
        given = data.get("classifier") or {}
        cfg.classifier = dataclasses.replace(cfg.classifier, **{k: v for k, v in REFERENCE_CLASSIFIER.items()
                                                                 if k not in given})
    return cfg, path.parent


def _arms(cfg: CurriculumConfig) -> list[ArmConfig]:
    arms = []
    for i, a in enumerate(cfg.finetune.arms):
        arm = arm_preset(a) if isinstance(a, str) else from_dict(ArmConfig, a, f"finetune.arms[{i}]")
        arms.append(arm)
    names = [a.name for a in arms]
    if len(set(names)) != len(names):
        raise ConfigError(f"finetune.arms: names must be distinct; got {names}")
    return arms


def arm_hyper(arm: ArmConfig, kl_default: float, switches=()) -> dict:
    hyper = {"kl_coef": arm.kl_coef if arm.kl_coef is not None else (kl_default if arm.prior else 0.0)}
    hyper.update({b: float(getattr(arm, b)) for b in BOOSTS})
    clip = arm.clip_eps if arm.clip_eps is not None else (REFERENCE_MEDOE_CLIP if "clip_eps_1" in switches and arm.doe
                                                          else None)
    if clip is not None:
        hyper["clip_eps"] = float(clip)
    return hyper


def task_hash(cfg: TrainConfig) -> str:
    """What determines a trained team: environment, algorithm, budget and evaluation protocol."""
    parts = {"env": cfg.env, "algo": cfg.algo, "total_steps": cfg.total_steps, "eval": cfg.eval}
    if cfg.obs_pad_to is not None:
        parts["obs_pad_to"] = cfg.obs_pad_to
    return config_hash(parts)[:8]


@dataclasses.dataclass
class TeamRef:
    ref: str                      # zoo reference task/name
    mapping: dict[str, str]       # agent in the zoo team -> agent of the stage it serves


class Curriculum:
    def __init__(self, cfg: CurriculumConfig, base: Path, progress: str | None = None, log=print):
        self.cfg, self.base, self.progress, self.log = cfg, base, progress, log
        self.zoo = Path(cfg.zoo)
        self.out = Path(cfg.out_dir) / cfg.name
        self.switches = active_switches(cfg)
        self.record: dict = {"name": cfg.name, "profile": cfg.profile, "switches": self.switches, "stages": []}

    # ---- configs --------------------------------------------------------------------------------------------
    def task_config(self, task: str, overrides: list[str], where: str, name: str, kinds=("finetune",)) -> TrainConfig:
        """A stage's task config: the file, the reference switches that concern the stage's ``kinds`` (source,
        finetune, scratch; PPO stages only), the curriculum's task_overrides, the stage's own overrides."""
        path = (self.base / task) if not Path(task).is_absolute() else Path(task)
        if not path.is_file():
            raise ConfigError(f"{where}.task: {str(path)!r} does not exist")
        extra = [*self.cfg.task_overrides, *overrides, f"name={name}"]
        cfg = load_config(path, extra)
        if not isinstance(cfg.algo, PPOConfig) or not self.switches:
            return cfg
        kinds = set(kinds)
        if "scratch" in kinds and cfg.algo.name == "ippo" and cfg.algo.actor.kind == "tabular":
            kinds.add("scratch-tabular-ippo")
        switched = [o for s in self.switches if s in SWITCH_TASK_OVERRIDES and SWITCH_TASK_OVERRIDES[s][0] & kinds
                    for o in SWITCH_TASK_OVERRIDES[s][1]]
        return load_config(path, [*switched, *extra])

    # ---- stages ---------------------------------------------------------------------------------------------
    def run(self) -> dict:
        t0 = time.perf_counter()
        cfg = self.cfg
        ft_cfg = self.task_config(cfg.finetune.task, cfg.finetune.overrides, "finetune", f"{cfg.name}-finetune")
        from .runner import build_env
        target_env = build_env(ft_cfg)
        if list(target_env.agents) != list(cfg.agents):
            raise ConfigError(f"agents: got {cfg.agents}; the target task {ft_cfg.env.id} has agents "
                              f"{list(target_env.agents)}")
        source_teams, source_steps = [], 0
        for i, stage in enumerate(cfg.sources):
            teams, steps = self.stage(stage, f"sources[{i}]", cfg.agents)
            source_teams.append(teams)
            source_steps += steps
        result = self.finetune(f"{cfg.name}-finetune", ft_cfg, cfg.agents, source_teams, cfg.combine, "combine",
                               _arms(cfg), cfg.finetune.seeds, cfg.finetune.seed, cfg.finetune.kl_coef)
        result["offset_steps"] = source_steps
        self.record["finetune"] = result
        self.record["baselines"] = [self.baseline(b, i) for i, b in enumerate(cfg.baselines)]
        self.record["source_steps"] = source_steps
        self.record["wall_s"] = time.perf_counter() - t0
        write_json(self.out / "curriculum.json", self.record)
        plot_arm_curves(self.record, self.out / "curves.png", f"{cfg.name}: {target_env.name}")
        return self.record

    def stage(self, stage: StageConfig, where: str, parent_agents: list[str]) -> tuple[list[TeamRef], int]:
        """Train (or find) a source stage's teams. Returns (teams, N_tot of one team)."""
        kinds = ("source", "finetune") if stage.sources else ("source",)
        cfg = self.task_config(stage.task, stage.overrides, where, stage.name, kinds)
        from .runner import build_env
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
            sub_teams, sub_steps = [], 0
            for i, sub in enumerate(stage.sources):
                t, n = self.stage(sub, f"{where}.sources[{i}]", list(env.agents))
                sub_teams.append(t)
                sub_steps += n
            arm = arm_preset(stage.arm)
            result = self.finetune(stage.name, cfg, list(env.agents), sub_teams, stage.combine, f"{where}.combine",
                                   [arm], stage.seeds, stage.seed, self.cfg.finetune.kl_coef, save_to_zoo=True)
            refs = [TeamRef(r, mapping) for r in result["zoo_teams"]]
            self.record["stages"].append({"stage": stage.name, "teams": result["zoo_teams"], "dir": result["dir"],
                                          "steps": cfg.total_steps + sub_steps})
            return refs, cfg.total_steps + sub_steps

        h = task_hash(cfg)
        names = [f"{stage.name}-{h}-s{stage.seed + s}" for s in range(stage.seeds)]
        task_dir = cfg.env.id
        present = [not zoo_lib.verify(self.zoo / task_dir / n) for n in names]
        out = self.out / f"{stage.name}-{h}"
        if all(present):
            self.log(f"[{stage.name}] {len(names)} zoo teams present; skipped")
            # the teams may have been trained by another curriculum: its run directory is in their provenance
            trained_in = zoo_lib.read_manifest(self.zoo / task_dir / names[0]).get("provenance", {}).get("run_dir")
            if trained_in and Path(trained_in).is_dir():
                out = Path(trained_in)
        else:
            self.log(f"[{stage.name}] training {stage.seeds} teams of {cfg.env.id}, {cfg.total_steps:,} steps each")
            train_cfg = dataclasses.replace(cfg, seed=stage.seed, seeds=stage.seeds, sweep={})
            trainer = make_trainer(train_cfg, out, resume=True, progress=self.progress, keep_experience=True)
            summary = trainer.run()
            save_population(trainer, summary, self.zoo, names, {"stage": stage.name, "run_dir": str(out)})
        self.record["stages"].append({"stage": stage.name, "teams": [f"{task_dir}/{n}" for n in names],
                                      "dir": str(out), "steps": cfg.total_steps})
        return [TeamRef(f"{task_dir}/{n}", mapping) for n in names], cfg.total_steps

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

    def finetune(self, label: str, cfg: TrainConfig, agents: list[str], source_teams, combine, where: str,
                 arms: list[ArmConfig], seeds: int, seed: int, kl_default: float, save_to_zoo: bool = False) -> dict:
        combos = self.combinations(source_teams, combine, where)
        covered = [a for t in combos[0] for a in t.mapping.values()] if combos else []
        if sorted(covered) != sorted(agents):
            raise ConfigError(f"{where}: the sources' teams cover {covered}; the task's agents are {agents}: "
                              f"every agent must come from exactly one source")
        from .runner import build_env
        env = build_env(cfg)
        from .algos.ppo import PPO
        probe = PPO(cfg.algo, env)
        need = zoo_lib.signature(env, cfg.algo.actor, cfg.algo.critic)
        use_doe = any(a.doe for a in arms)
        doe_form = None if not use_doe else ("table" if probe.actor.tabular else "mlp")
        clf_cfg = self.cfg.classifier
        team_names = ["+".join(t.ref.rsplit("/", 1)[-1] for t in c) for c in combos]
        stage_hash = config_hash({"task": task_hash(cfg), "teams": [[t.ref for t in c] for c in combos],
                                  "arms": [to_dict(a) for a in arms], "seeds": seeds, "seed": seed,
                                  "kl": kl_default, "switches": self.switches,
                                  "classifier": to_dict(clf_cfg) if use_doe else None})[:8]
        out = self.out / f"{label}-{stage_hash}"
        result = {"label": label, "dir": str(out), "arms": [a.name for a in arms], "teams": team_names}
        if (out / "summary.json").exists() and (not save_to_zoo or (out / "zoo_teams.json").exists()):
            self.log(f"[{label}] results present in {out}; skipped")
            result["summary"] = json.loads((out / "summary.json").read_text())
            if save_to_zoo:
                result["zoo_teams"] = json.loads((out / "zoo_teams.json").read_text())
            return result

        # start parameters, priors and classifiers of every target team
        template = {"actor": probe.actor.init(jax.random.PRNGKey(0)), "critic": probe.critic.init(jax.random.PRNGKey(0))}
        team_start, team_doe, doe_reports = [], [], []
        loaded_teams = {}      # each zoo team is read and verified once, however many pairings use it
        for c, combo_name in zip(combos, team_names):
            members = {}
            buffers, groups = {}, {}
            for g, t in enumerate(c):
                if t.ref not in loaded_teams:
                    loaded_teams[t.ref] = zoo_lib.load_team(self.zoo, t.ref, {a: (template["actor"], template["critic"])
                                                                              for a in t.mapping})
                loaded = loaded_teams[t.ref]
                for src_agent, dst_agent in t.mapping.items():
                    entry = loaded["agents"][src_agent]
                    zoo_lib.check_fits(src_agent, t.ref, entry["signature"], need, dst_agent)
                    members[dst_agent] = entry
                    buffers[dst_agent], groups[dst_agent] = entry.get("experience"), g
            stack = lambda key: jax.tree_util.tree_map(lambda *xs: np.stack(xs), *[members[a][key] for a in agents])
            team_start.append({"actor": stack("actor"), "critic": stack("critic")})
            if use_doe:
                missing = [a for a in agents if buffers[a] is None or len(buffers[a]) == 0]
                if missing:
                    raise zoo_lib.ZooError(f"{combo_name}: no experience buffer for {missing}; MEDoE arms need the "
                                           f"source teams' buffers (algo.experience.size > 0)")
                params, report = self.classifier(cfg.env.id, combo_name, c, [buffers[a] for a in agents],
                                                 [groups[a] for a in agents])
                doe_reports.append({"team": combo_name, **{k: report[k] for k in ("validation_accuracy",
                                                                                 "validation_loss", "epochs_run")}})
                if doe_form == "table":
                    team_doe.append({"table": doe_lib.predict(params, clf_cfg.hidden, np.eye(env.obs_dim))})
                else:
                    team_doe.append({"mlp": params})

        runs, starts = [], []
        for arm in arms:
            hyper = arm_hyper(arm, kl_default, self.switches)
            for k, combo_name in enumerate(team_names):
                for s in range(seeds):
                    i = len(runs)
                    runs.append(RunSpec(i, f"run-{i:03d}", seed + s, hyper,
                                        {"arm": arm.name, "team": combo_name, "finetune_seed": seed + s}))
                    frozen = {"prior": team_start[k]["actor"]}
                    if use_doe:
                        frozen["doe"] = team_doe[k]
                    starts.append({"params": team_start[k], "frozen": frozen})
        start = jax.tree_util.tree_map(lambda *xs: np.stack(xs), *starts)
        self.log(f"[{label}] fine-tuning {len(runs)} runs ({len(arms)} arms x {len(combos)} teams x {seeds} seeds), "
                 f"{cfg.total_steps:,} steps each")
        write_json(out / "stage.json", {"label": label, "arms": [to_dict(a) for a in arms], "teams": team_names,
                                        "team_members": [[t.ref for t in c] for c in combos],
                                        "team_mappings": [[{"ref": t.ref, "mapping": t.mapping} for t in c]
                                                          for c in combos], "seeds": seeds,
                                        "classifiers": doe_reports, "profile": self.cfg.profile,
                                        "switches": self.switches})
        trainer = make_trainer(cfg, out, resume=True, progress=self.progress, runs=runs, start=start,
                               doe=doe_form, doe_hidden=tuple(clf_cfg.hidden), keep_experience=save_to_zoo)
        summary = trainer.run()
        result["summary"] = summary
        if save_to_zoo:
            names = [f"{label}-{stage_hash}-{r.labels['arm']}-{r.labels['team']}-s{r.seed}" for r in runs]
            save_population(trainer, summary, self.zoo, names, {"stage": label, "run_dir": str(out)},
                            sources={n: [t.ref for t in combos[team_names.index(r.labels["team"])]]
                                     for n, r in zip(names, runs)})
            result["zoo_teams"] = [f"{cfg.env.id}/{n}" for n in names]
            write_json(out / "zoo_teams.json", result["zoo_teams"])
        return result

    def classifier(self, task: str, combo_name: str, combo, buffers, groups):
        """Train (or reuse) the DoE classifiers of one target team; stored beside it in the zoo."""
        clf_cfg = self.cfg.classifier
        inputs = [zoo_lib.read_manifest(zoo_lib.team_dir(self.zoo, t.ref))["files"] for t in combo]
        h = config_hash({"classifier": to_dict(clf_cfg), "inputs": inputs, "groups": groups,
                         "members": [t.ref for t in combo]})[:8]
        name = f"{combo_name}.doe-{h}"
        path = self.zoo / task / "combined" / name
        if not zoo_lib.verify(path):          # present and intact: reuse
            return doe_lib.from_bytes((path / "doe.safetensors").read_bytes()), zoo_lib.read_manifest(path)["report"]
        params, report = doe_lib.train(buffers, groups, clf_cfg)
        blob = doe_lib.to_bytes(params)
        manifest = {"kind": "doe", "members": [t.ref for t in combo], "agent_groups": groups,
                    "classifier": to_dict(clf_cfg), "report": {k: v for k, v in report.items() if k != "history"},
                    "agents": self.cfg.agents if len(groups) == len(self.cfg.agents) else None}
        zoo_lib.save_entry(self.zoo, f"{task}/combined", name, {"doe.safetensors": blob,
                                                  "history.json": json.dumps(report["history"]).encode()},
                           manifest, overwrite=True)
        acc = ", ".join(f"{a:.3f}" for a in report["validation_accuracy"])
        self.log(f"  DoE classifiers for {combo_name}: validation accuracy {acc} after {report['epochs_run']} epochs")
        return params, report

    # ---- baselines ------------------------------------------------------------------------------------------
    def baseline(self, b: BaselineConfig, i: int) -> dict:
        cfg = self.task_config(b.task, b.overrides, f"baselines[{i}]", f"{self.cfg.name}-{b.name}", ("scratch",))
        cfg = dataclasses.replace(cfg, seeds=b.seeds, seed=b.seed)
        h = config_hash({"task": task_hash(cfg), "seeds": b.seeds, "seed": b.seed, "sweep": cfg.sweep})[:8]
        out = self.out / f"baseline-{b.name}-{h}"
        if (out / "summary.json").exists():
            self.log(f"[{b.name}] results present in {out}; skipped")
            summary = json.loads((out / "summary.json").read_text())
        else:
            self.log(f"[{b.name}] {b.seeds} runs from scratch, {cfg.total_steps:,} steps each")
            summary = make_trainer(cfg, out, resume=True, progress=self.progress).run()
        return {"label": b.name, "dir": str(out), "summary": summary}


def save_population(trainer: PopulationTrainer, summary: dict, root: Path, names: list[str], provenance: dict,
                    sources: dict | None = None) -> None:
    """One zoo team per run of a finished population."""
    states = jax.device_get(trainer.final_states)
    cfg, env, algo = trainer.cfg, trainer.env, trainer.algo
    sig = zoo_lib.signature(env, cfg.algo.actor, cfg.algo.critic, cfg.obs_pad_to)
    for i, (run, name) in enumerate(zip(trainer.runs, names)):
        agents = {}
        exp = states.experience
        for a, agent in enumerate(env.agents):
            experience = None
            if exp is not None:
                n_kept = int(min(exp.seen[i], exp.data.shape[1]))
                rows = np.asarray(exp.data[i, :n_kept, a])
                experience = np.eye(env.obs_dim, dtype=np.float32)[rows] if algo.actor.tabular else rows
            agents[agent] = {"actor": jax.tree_util.tree_map(lambda x: x[i, a], states.params["actor"]),
                             "critic": jax.tree_util.tree_map(lambda x: x[i, a], states.params["critic"]),
                             "experience": experience, "signature": sig}
        hyper = to_dict(cfg.algo)
        hyper.update(run.hyper)
        evaluation = {k: v for k, v in summary["per_run"][i].items() if k.startswith("eval/")}
        manifest = {"task": {"config": to_dict(cfg.env), "hash": config_hash(cfg.env)},
                    "config_hash": config_hash(cfg), "train_config": to_dict(cfg), "algorithm": cfg.algo.name,
                    "hyperparameters": hyper, "seed": run.seed, "steps": summary["steps_per_run"],
                    "evaluation": evaluation, "labels": run.labels,
                    "experience": {"size": cfg.algo.experience.size, "mode": cfg.algo.experience.mode,
                                   "seen": int(exp.seen[i]) if exp is not None else 0},
                    "provenance": {**provenance, "run": run.name}}
        if sources is not None:
            manifest["sources"] = sources[name]
        zoo_lib.save_team(root, cfg.env.id, name, agents, manifest, overwrite=True)


# ---- results ---------------------------------------------------------------------------------------------------
def curves(run_dir: str | Path, runs: list[dict], metric: str = "eval/normalised_return"):
    """(steps, values [runs, evals]) of the given runs' evaluation curves."""
    steps, values = None, []
    for r in runs:
        rows = [row for row in read_jsonl(Path(run_dir) / r["name"] / "metrics.jsonl") if metric in row]
        s = [row["step"] for row in rows]
        steps = s if steps is None or len(s) < len(steps) else steps
        values.append([row[metric] for row in rows])
    n = len(steps or [])
    return np.asarray(steps or []), np.asarray([v[:n] for v in values])


def steps_to_reach(steps: np.ndarray, values: np.ndarray, level: float) -> int | None:
    """The first evaluation step at which the mean curve reaches ``level`` (None: never)."""
    if values.size == 0:
        return None
    hit = np.nonzero(values.mean(axis=0) >= level)[0]
    return int(steps[hit[0]]) if hit.size else None


def arm_table(record: dict, level: float = 0.9) -> list[dict]:
    """Per arm and baseline: runs, final return mean and 95% CI, steps (N_tot) to reach ``level``."""
    rows = []
    ft = record["finetune"]
    per_run = ft["summary"]["per_run"]
    metric = ft["summary"]["final"]["metric"]
    for arm in ft["arms"]:
        runs = [r for r in per_run if r.get("arm") == arm]
        steps, values = curves(ft["dir"], runs, metric)
        m, ci = mean_ci95([r[metric] for r in runs])
        reach = steps_to_reach(steps, values, level)
        rows.append({"arm": arm, "kind": "curriculum", "runs": len(runs), "final_mean": m, "final_ci95": ci,
                     "steps_to_level": None if reach is None else reach + ft["offset_steps"],
                     "offset_steps": ft["offset_steps"]})
    for b in record.get("baselines", []):
        per_run = b["summary"]["per_run"]
        steps, values = curves(b["dir"], per_run, metric)
        m, ci = mean_ci95([r[metric] for r in per_run])
        rows.append({"arm": b["label"], "kind": "from scratch", "runs": len(per_run), "final_mean": m,
                     "final_ci95": ci, "steps_to_level": steps_to_reach(steps, values, level), "offset_steps": 0})
    return rows


def arm_curves(record: dict) -> dict:
    """Per fine-tuning arm and baseline: {"steps": steps shifted by the sub-task steps (N_tot), "mean", "ci95",
    "runs"} of the normalised-return evaluation curve over runs."""
    out = {}
    ft = record["finetune"]
    metric = ft["summary"]["final"]["metric"]
    groups = [(arm, ft["dir"], [r for r in ft["summary"]["per_run"] if r.get("arm") == arm], ft["offset_steps"])
              for arm in ft["arms"]]
    groups += [(b["label"], b["dir"], b["summary"]["per_run"], 0) for b in record.get("baselines", [])]
    for label, run_dir, runs, offset in groups:
        steps, values = curves(run_dir, runs, metric)
        stats = [mean_ci95(values[:, j]) for j in range(values.shape[1])] if values.size else []
        out[label] = {"steps": [int(s) + offset for s in steps], "mean": [float(m) for m, _ in stats],
                      "ci95": [float(c) for _, c in stats], "runs": len(runs), "metric": metric}
    return out


def plot_population(run_dir: str | Path, summary: dict) -> Path:
    """``medoe train``'s ``curves.png``: the evaluation curve of a population, mean and 95% band over seeds,
    one line per sweep point (the runs' hyperparameters)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import save_figure
    metric = summary["final"]["metric"]
    groups: dict[str, list[dict]] = {}
    for r in summary["per_run"]:
        label = ", ".join(f"{k} {v:.4g}" for k, v in sorted(r.get("hyper", {}).items())) or summary["name"]
        groups.setdefault(label, []).append(r)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for label, runs in list(groups.items())[:12]:
        steps, values = curves(run_dir, runs, metric)
        if not values.size:
            continue
        stats = [mean_ci95(values[:, j]) for j in range(values.shape[1])]
        m, ci = np.array([a for a, _ in stats]), np.array([b for _, b in stats])
        ax.plot(steps, m, label=f"{label} ({len(runs)} runs)")
        if len(runs) > 1:
            ax.fill_between(steps, m - ci, m + ci, alpha=0.2)
    ax.set_xlabel("env steps per run")
    ax.set_ylabel(metric.split("/", 1)[1].replace("_", " "))
    ax.set_title(f"{summary['name']}: {summary['algo']} on {summary['env']}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(run_dir) / "curves.png"
    save_figure(fig, path)
    return path


def plot_arm_curves(record: dict, path: str | Path, title: str = "") -> dict:
    """Learning curves of every arm and baseline with 95% confidence bands, curriculum arms shifted right by
    their sub-task steps, as a PNG at ``path``; returns the curves."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import save_figure
    data = arm_curves(record)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for label, c in data.items():
        steps, m, ci = np.array(c["steps"]), np.array(c["mean"]), np.array(c["ci95"])
        if not steps.size:
            continue
        ax.plot(steps, m, label=f"{label} ({c['runs']} runs)")
        ax.fill_between(steps, m - ci, m + ci, alpha=0.2)
    if record.get("source_steps"):
        ax.axvline(record["source_steps"], color="grey", lw=0.8, ls="--", label="sub-task steps")
    ax.set_xlabel("env steps (curriculum arms include the sub-task steps)")
    ax.set_ylabel("normalised return")
    ax.set_title(title or record.get("name", ""), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    return data
