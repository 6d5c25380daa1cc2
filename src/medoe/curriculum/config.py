"""A curriculum file's configuration: stages, arms, the reference profile's switches, budgets, the executor."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Literal

from ..algos import doe as doe_lib
from ..algos.medoe import BOOSTS
from ..core.style import ABLATION_CELLS  # noqa: F401  (the cells medoe-XYZ, named in one place)
from ..core.config import ConfigError, apply_overrides, config_hash, from_dict, load_yaml, param
from ..train.config import TrainConfig

TASK_KINDS = ("source", "classifier", "finetune", "baseline")


@dataclasses.dataclass(kw_only=True)
class ResourceConfig:
    """What one task asks of a Ray node."""
    cpus: float = param(1.0, ge=0, doc="CPUs a task holds")
    gpus: float = param(0.0, ge=0, doc="GPUs a task holds (fractions share one)")


@dataclasses.dataclass(kw_only=True)
class ExecutorConfig:
    """Where the curriculum's tasks run. ``local``: one after another in this process (the default). ``ray``:
    as Ray tasks in dependency order on the cluster at ``address`` (null: ``RAY_ADDRESS``, else a Ray started
    here). Results are the same either way (see ``medoe.curriculum.execute``)."""
    kind: Literal["local", "ray"] = param("local", doc="local, or ray (pip install 'medoe[ray]')")
    address: str | None = param(None, doc="ray: the cluster's address (null: RAY_ADDRESS, else a local Ray)")
    max_runs_per_task: int | None = param(None, ge=1, doc="split a population of more runs into shards of at "
                                                          "most this many, one task each (null: never split)")
    max_retries: int = param(3, ge=0, doc="ray: times a task whose worker died is run again; it resumes "
                                          "from its last checkpoint")
    resources: dict[str, ResourceConfig] = param({}, doc="ray: per task kind (source, classifier, finetune, "
                                                         "baseline), e.g. finetune: {cpus: 2, gpus: 1}")
    default_resources: ResourceConfig = param(default_factory=ResourceConfig, doc="ray: what other tasks ask")

    def validate(self, path: str) -> None:
        for kind in self.resources:
            if kind not in TASK_KINDS:
                raise ConfigError(f"{path}.resources: unknown task kind {kind!r}; expected any of "
                                  f"{', '.join(TASK_KINDS)}")

    def resources_of(self, kind: str) -> ResourceConfig:
        return self.resources.get(kind, self.default_resources)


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
class AblationGroup:
    """Ablation cells that ``medoe reproduce`` fine-tunes together, over the same target teams at one seed."""
    cells: list[str] = param(doc="ablation cells medoe-XYZ (X in T, -; Y in a, -; Z in k, -)")
    combine: str | list[list[int]] = param("all-pairs", doc="the target teams: all-pairs, or team indices per "
                                                            "source, e.g. [[0, 0], [1, 1]]")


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
    executor: ExecutorConfig = param(default_factory=ExecutorConfig, doc="where the tasks run (local or ray); "
                                                                        "never changes results")
    ablation: list[AblationGroup] = param([], added="0.2", doc="medoe reproduce's ablation grid: groups of "
                                          "cells, each over its own target teams at one seed ([]: the 8 cells "
                                          "over every pairing)")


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


def load_curriculum(path: str | Path, overrides=(), settings: dict[str, Any] | None = None,
                    task_overrides=()) -> tuple[CurriculumConfig, Path]:
    """The curriculum file at ``path`` (and the folder its task paths are relative to), validated and final:
    its ``budget``'s values, then the KEY=VALUE ``overrides``, then ``settings`` (dotted key -> value, taken as
    given rather than parsed, e.g. the command line's ``{"zoo": "my zoo", "executor.kind": "ray"}``), then
    ``task_overrides`` appended to its own, all applied before it is validated, so that nothing changes it after."""
    path = Path(path)
    overrides = [*overrides, *(f"{k}={json.dumps(v, ensure_ascii=False)}" for k, v in (settings or {}).items())]
    written = load_yaml(path)
    if isinstance(written, dict) and {"env", "algo"} & set(written) and not {"sources", "finetune"} & set(written):
        raise ConfigError(f"{path}: this is a training config (it has {', '.join(sorted({'env', 'algo'} & set(written)))}"
                          f"; a curriculum has sources and finetune): run it with medoe train {path}")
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
    if task_overrides and isinstance(data.get("task_overrides", []), list):    # (another kind: refused below)
        data["task_overrides"] = [*data.get("task_overrides", []), *task_overrides]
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
    if cfg.batching != "auto":       # vmap, loop and blocks of another size round arithmetic differently
        parts["batching"] = cfg.batching
    if cfg.block_size is not None:
        parts["block_size"] = cfg.block_size
    return config_hash(parts)[:8]


@dataclasses.dataclass
class TeamRef:
    ref: str                      # zoo reference task/name
    mapping: dict[str, str]       # agent in the zoo team -> agent of the stage it serves
