"""The tasks a curriculum's plan is made of, and what each does when it runs.

Every task is a plain, picklable dataclass that names its inputs and outputs on disk and the tasks it waits
for (``deps``); ``run`` does the work in the current process and returns a small JSON-able result, and does
nothing when its outputs are already there, so any executor may run a task again after a failure:

* ``PopulationTask`` -- one population (or a shard of one: a contiguous range of its runs) of a source
  stage, a fine-tuning stage or a baseline. A source stage saves one zoo team per run; a fine-tuning stage
  builds its runs' start parameters, behaviour priors and DoE classifiers from the zoo; a nested source
  stage is a fine-tuning stage that saves its runs to the zoo. Training resumes from the population's last
  checkpoint, so a task that is run again after its worker died continues where it stopped.
* ``ClassifierTask`` -- the DoE classifiers of one target team, trained from its members' experience
  buffers and stored beside them in the zoo.
* ``MergeTask`` -- the shards of a population put together in the layout of an unsplit one: the runs'
  folders, ``population.json``, ``snapshots/`` (runs concatenated), ``summary.json`` last.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
from pathlib import Path
from typing import Any, Callable

import jax
import numpy as np

from .. import zoo as zoo_lib
from ..algos import doe as doe_lib
from ..algos.doe import DEFAULT_HIDDEN
from ..algos.medoe import FineTuneStart, classifier_form
from ..algos.team import member_templates
from ..core.config import ConfigError, config_hash, to_dict
from ..core.records import Final, StageRecord, SummaryRecord, read_population, read_stage, read_summary
from ..core.io import folder_lock, save_pytree, unflatten, write_json, write_text
from ..train.loop import PopulationTrainer
from ..train.config import RunSpec, TrainConfig, per_point, population
from ..core.stats import mean_ci95
from ..train.trainers import make_trainer
from .config import ArmConfig, TeamRef, arm_hyper


@dataclasses.dataclass
class Context:
    """What a task needs from whoever runs it: the progress display and where its messages go."""
    progress: str | None = None
    log: Callable[[str], None] = print


@dataclasses.dataclass
class TaskResult:
    """What a task made: a population's folder and summary, or a classifier's zoo entry."""
    dir: str | None = None
    summary: SummaryRecord | None = None
    entry: str | None = None


@dataclasses.dataclass
class Task:
    key: str                         # unique within a plan, e.g. "source:def-1a2b3c4d"
    kind: str                        # source | classifier | finetune | baseline | merge
    deps: list[str]                  # keys of the tasks whose outputs this one reads

    def run(self, ctx: Context) -> TaskResult:
        raise NotImplementedError


@dataclasses.dataclass
class FinetuneSpec:
    """How a fine-tuning population's runs start: target teams from the zoo, arms, seeds, classifiers."""
    combos: list[list[TeamRef]]      # per target team, one zoo team per source
    team_names: list[str]
    agents: list[str]                # the stage's agents, in its task's order
    arms: list[ArmConfig]
    seeds: int
    seed: int
    kl_default: float
    switches: list[str]
    classifier: doe_lib.ClassifierConfig | None     # None: no arm uses the DoE classifiers
    curriculum_agents: list[str]
    profile: str

    def runs(self) -> list[RunSpec]:
        runs = []
        for arm in self.arms:
            hyper = arm_hyper(arm, self.kl_default, self.switches)
            for combo_name in self.team_names:
                for s in range(self.seeds):
                    i = len(runs)
                    runs.append(RunSpec(i, f"run-{i:03d}", self.seed + s, hyper,
                                        {"arm": arm.name, "team": combo_name, "finetune_seed": self.seed + s}))
        return runs


@dataclasses.dataclass
class PopulationTask(Task):
    label: str                       # log label: the stage or baseline name
    cfg: TrainConfig                 # the population's task config (seed and seeds set for sources/baselines)
    out: str                         # the population's folder (a shard: the stage's folder)
    zoo: str
    shard: tuple[int, int] | None = None           # runs [a, b) of the population; None: all of them
    zoo_names: list[str] | None = None             # per run of the population: the zoo team it becomes
    zoo_sources: dict[str, list[str]] | None = None  # per zoo name: the teams it was fine-tuned from
    provenance: dict = dataclasses.field(default_factory=dict)
    finetune: FinetuneSpec | None = None
    note: str = ""                   # said when training starts

    # ---- where things go ----------------------------------------------------------------------------------
    @property
    def dir(self) -> Path:
        if self.shard is None:
            return Path(self.out)
        return shard_dir(Path(self.out), self.shard)

    def all_runs(self) -> list[RunSpec]:
        if self.finetune is not None:
            return self.finetune.runs()
        return population(self.cfg)

    def my_runs(self) -> tuple[list[RunSpec] | None, list[int]]:
        """(the runs to give the trainer, None = the config's own population; their indices in the whole)."""
        every = self.all_runs()
        if self.shard is None:
            return (every if self.finetune is not None else None), list(range(len(every)))
        a, b = self.shard
        return [dataclasses.replace(r, index=j) for j, r in enumerate(every[a:b])], list(range(a, b))

    @property
    def whole_source(self) -> bool:
        """An unsplit source population: done when its zoo teams are, wherever they were trained."""
        return self.kind == "source" and self.shard is None

    def done(self) -> bool:
        folder = self.dir
        if self.whole_source:
            return all(not zoo_lib.verify(Path(self.zoo) / self.cfg.env.id / n) for n in self.zoo_names)
        if not (folder / "summary.json").exists():
            return False
        return not self.zoo_names or (folder / "zoo_teams.json").exists()

    # ---- the work -----------------------------------------------------------------------------------------
    def run(self, ctx: Context) -> TaskResult:
        folder = self.dir
        if self.done():
            return self._skipped(ctx, folder)
        with self._zoo_stage_lock() as lock:
            if self.done():          # finished by another process just now
                return self._skipped(ctx, folder)
            return self._train(ctx, folder, lock)

    def _zoo_stage_lock(self):
        """A stage that fills the zoo has one writer at a time (curricula with other results folders may share
        it): a lock file in the zoo, ``<zoo>/<task>/.<stage>.lock``, beside its entries."""
        if not self.zoo_names:
            return contextlib.nullcontext()
        stage = self.key.split(":", 1)[-1].replace("#", ".")
        return folder_lock(Path(self.zoo) / self.cfg.env.id, f"zoo stage {stage} in", name=f".{stage}.lock")

    def _train(self, ctx: Context, folder: Path, zoo_lock=None) -> TaskResult:
        runs, indices = self.my_runs()
        start = env = None
        if self.finetune is not None:
            start, env = self._finetune_start(indices, folder)
            for w in read_stage(folder / "stage.json").classifier_warnings:
                ctx.log(f"[{self.label}] {w['message']}")
        ctx.log(self.note)
        trainer = make_trainer(self.cfg, folder, resume=True, progress=ctx.progress, runs=runs, start=start,
                               keep_experience=bool(self.zoo_names), env=env)
        summary = trainer.run()
        result = TaskResult(dir=str(folder), summary=summary)
        if self.zoo_names:
            names = [self.zoo_names[i] for i in indices]
            if zoo_lock is not None:
                zoo_lock.check()             # still the zoo stage's writer (io.FolderLock.check)
            save_population(trainer, summary, Path(self.zoo), names,
                            {**self.provenance, "run_dir": relative_to_zoo(self.out, self.zoo)},
                            sources=None if self.zoo_sources is None else {n: self.zoo_sources[n] for n in names})
            if self.finetune is not None or self.shard is not None:
                write_json(folder / "zoo_teams.json", [f"{self.cfg.env.id}/{n}" for n in names])
        return result

    def _skipped(self, ctx: Context, folder: Path) -> TaskResult:
        if self.whole_source:
            ctx.log(f"[{self.label}] {len(self.zoo_names)} zoo teams present; skipped")
            # the teams may have been trained by another curriculum: its run directory is in their provenance
            entry = Path(self.zoo) / self.cfg.env.id / self.zoo_names[0]
            trained_in = zoo_lib.read_manifest(entry).get("provenance", {}).get("run_dir")
            if trained_in and not Path(trained_in).is_absolute():     # relative to the zoo (older: absolute)
                trained_in = os.path.abspath(Path(self.zoo) / trained_in)
            return TaskResult(dir=trained_in if trained_in and Path(trained_in).is_dir() else str(folder))
        if self.shard is None:
            ctx.log(f"[{self.label}] results present in {folder}; skipped")
        return TaskResult(dir=str(folder), summary=read_summary(folder / "summary.json"))

    def _finetune_start(self, indices: list[int], folder: Path):
        """What the given runs start from (team parameters, behaviour prior, classifiers), from the zoo, and the
        stage's environment (built here once, and handed to the trainer); writes the stage's ``stage.json``."""
        spec, cfg, zoo = self.finetune, self.cfg, Path(self.zoo)
        from ..envs.build import build_env
        env = build_env(cfg)
        need = zoo_lib.signature(env, cfg.algo.actor, cfg.algo.critic)
        doe_form = None if spec.classifier is None else classifier_form(cfg.algo.actor.kind)
        template = member_templates(cfg.algo, env)
        team_start, team_doe, doe_reports, doe_warnings = [], [], [], []
        loaded_teams = {}      # each zoo team is read and verified once, however many pairings use it
        for c, combo_name in zip(spec.combos, spec.team_names):
            members, groups = {}, {}
            for g, t in enumerate(c):
                if t.ref not in loaded_teams:
                    loaded_teams[t.ref] = load_member(zoo, t, template, need)
                for src_agent, dst_agent in t.mapping.items():
                    entry = loaded_teams[t.ref].agents[src_agent]
                    zoo_lib.check_fits(src_agent, t.ref, entry.signature, need, dst_agent)
                    members[dst_agent], groups[dst_agent] = entry, g
            team_start.append({"actor": stacked([members[a].actor for a in spec.agents]),
                               "critic": stacked([members[a].critic for a in spec.agents])})
            if spec.classifier is not None:
                entry = classifier_path(zoo, cfg.env.id, combo_name, c, [groups[a] for a in spec.agents],
                                        spec.classifier)
                if zoo_lib.verify(entry):
                    raise zoo_lib.ZooError(f"{entry}: the DoE classifiers of {combo_name} are missing or damaged; "
                                           f"the curriculum's classifier task trains them")
                params = doe_lib.from_bytes((entry / "doe.safetensors").read_bytes())
                report = zoo_lib.read_manifest(entry)["report"]
                doe_reports.append({"team": combo_name, **{k: report[k] for k in ("validation_accuracy",
                                                                                 "validation_loss", "epochs_run")}})
                sizes = [len(members[a].experience) if members[a].experience is not None else 0
                         for a in spec.agents]
                doe_warnings += doe_lib.chance_warnings(
                    combo_name, spec.agents, report["validation_accuracy"],
                    doe_lib.chance_accuracy(sizes, [groups[a] for a in spec.agents]))
                if doe_form == "table":
                    team_doe.append({"table": doe_lib.predict(params, spec.classifier.hidden, np.eye(env.obs_dim))})
                else:
                    team_doe.append({"mlp": params})
        every = spec.runs()
        team_of = [spec.team_names.index(every[i].labels["team"]) for i in indices]
        params = stacked([team_start[k] for k in team_of])
        start = FineTuneStart(
            params=params, prior=params["actor"],
            classifiers=None if spec.classifier is None else stacked([team_doe[k] for k in team_of]),
            classifier_form=doe_form,
            classifier_hidden=tuple(spec.classifier.hidden) if spec.classifier is not None else DEFAULT_HIDDEN)
        write_json(folder / "stage.json", StageRecord(
            label=self.label, arms=[to_dict(a) for a in spec.arms], teams=spec.team_names,
            team_members=[[t.ref for t in c] for c in spec.combos],
            team_mappings=[[{"ref": t.ref, "mapping": t.mapping} for t in c] for c in spec.combos],
            seeds=spec.seeds, classifiers=doe_reports, classifier_warnings=doe_warnings,
            profile=spec.profile, switches=spec.switches).to_json())
        return start, env


def stacked(trees: list) -> Any:
    """Trees of the same structure stacked leaf by leaf along a new first axis."""
    return jax.tree_util.tree_map(lambda *xs: np.stack(xs), *trees)


def shard_dir(out: Path, shard: tuple[int, int]) -> Path:
    return out / "shards" / f"runs-{shard[0]:03d}-{shard[1]:03d}"


@dataclasses.dataclass
class ClassifierTask(Task):
    """Train (or find) the DoE classifiers of one target team; stored in the zoo beside its members."""
    cfg: TrainConfig                 # the fine-tuning task (its networks read the members' weights)
    zoo: str
    combo_name: str
    combo: list[TeamRef]
    agents: list[str]                # the target's agents, in its task's order
    classifier: doe_lib.ClassifierConfig
    curriculum_agents: list[str]

    def run(self, ctx: Context) -> TaskResult:
        zoo = Path(self.zoo)
        groups_of = {dst: g for g, t in enumerate(self.combo) for dst in t.mapping.values()}
        groups = [groups_of[a] for a in self.agents]
        path = classifier_path(zoo, self.cfg.env.id, self.combo_name, self.combo, groups, self.classifier)
        if not zoo_lib.verify(path):          # present and intact: reuse
            return TaskResult(entry=str(path))
        from ..envs.build import build_env
        env = build_env(self.cfg)
        template = member_templates(self.cfg.algo, env)
        need = zoo_lib.signature(env, self.cfg.algo.actor, self.cfg.algo.critic)
        buffers = {}
        for t in self.combo:
            team = load_member(zoo, t, template, need)
            for src_agent, dst_agent in t.mapping.items():
                buffers[dst_agent] = team.agents[src_agent].experience
        missing = [a for a in self.agents if buffers[a] is None or len(buffers[a]) == 0]
        if missing:
            raise zoo_lib.ZooError(f"{self.combo_name}: no experience buffer for {missing}; MEDoE arms need the "
                                   f"source teams' buffers (algo.experience.size > 0)")
        params, report = doe_lib.train([buffers[a] for a in self.agents], groups, self.classifier)
        manifest = {"kind": "doe", "members": [t.ref for t in self.combo], "agent_groups": groups,
                    "classifier": to_dict(self.classifier),
                    "report": {k: v for k, v in report.items() if k != "history"},
                    "agents": self.curriculum_agents if len(groups) == len(self.curriculum_agents) else None}
        zoo_lib.save_entry(zoo, f"{self.cfg.env.id}/combined", path.name,
                           {"doe.safetensors": doe_lib.to_bytes(params),
                            "history.json": json.dumps(report["history"]).encode()}, manifest, overwrite=True)
        acc = ", ".join(f"{a:.3f}" for a in report["validation_accuracy"])
        ctx.log(f"  DoE classifiers for {self.combo_name}: validation accuracy {acc} after {report['epochs_run']} "
                f"epochs")
        chance = doe_lib.chance_accuracy([len(buffers[a]) for a in self.agents], groups)
        for w in doe_lib.chance_warnings(self.combo_name, self.agents, report["validation_accuracy"], chance):
            ctx.log(f"  {w['message']}")
        return TaskResult(entry=str(path))


def load_member(zoo: Path, team: TeamRef, template: tuple, need: zoo_lib.Signature) -> zoo_lib.ZooTeam:
    """A zoo team whose agents fill roles of a stage: each agent's spaces checked against its role first (a
    mismatch names both signatures), then the team loaded and verified."""
    agents_of = zoo_lib.read_manifest(zoo_lib.team_dir(zoo, team.ref)).get("agents", {})
    for src_agent, dst_agent in team.mapping.items():
        if src_agent in agents_of:
            zoo_lib.check_fits(src_agent, team.ref, zoo_lib.Signature.from_json(agents_of[src_agent]["signature"]),
                               need, dst_agent)
    return zoo_lib.load_team(zoo, team.ref, {a: template for a in team.mapping})


def classifier_path(zoo: Path, task: str, combo_name: str, combo: list[TeamRef], groups: list[int],
                    clf_cfg: doe_lib.ClassifierConfig) -> Path:
    """Where a target team's classifiers live: named by a hash of their settings and inputs (the members'
    files, as their manifests record them)."""
    inputs = [zoo_lib.read_manifest(zoo_lib.team_dir(zoo, t.ref))["files"] for t in combo]
    h = config_hash({"classifier": to_dict(clf_cfg), "inputs": inputs, "groups": groups,
                     "members": [t.ref for t in combo]})[:8]
    return zoo / task / "combined" / f"{combo_name}.doe-{h}"


@dataclasses.dataclass
class MergeTask(Task):
    """The shards of one population, put together as if it had run unsplit."""
    label: str
    out: str
    shards: list[tuple[int, int]]
    zoo_teams: bool = False          # the population saved zoo teams (write zoo_teams.json)

    def run(self, ctx: Context) -> TaskResult:
        out = Path(self.out)
        if (out / "summary.json").exists() and (not self.zoo_teams or (out / "zoo_teams.json").exists()):
            ctx.log(f"[{self.label}] results present in {out}; skipped")
            return TaskResult(dir=str(out), summary=read_summary(out / "summary.json"))
        parts = [shard_dir(out, s) for s in self.shards]
        summaries = [read_summary(p / "summary.json") for p in parts]
        runs, per_run = [], []
        for part, summary in zip(parts, summaries):
            info = read_population(part)
            runs += info.runs
            per_run += summary.per_run
            for r in info.runs:
                _copy_tree(part / r.name, out / r.name)
                if (part / "tensorboard" / r.name).is_dir():
                    _copy_tree(part / "tensorboard" / r.name, out / "tensorboard" / r.name)
        runs = [dataclasses.replace(r, index=i) for i, r in enumerate(runs)]
        first = read_population(parts[0])
        write_text(out / "config.yaml", (parts[0] / "config.yaml").read_text())
        merged = dataclasses.replace(first, runs=runs, padded_to=len(runs),
                                     extra={**first.extra, "shards": [str(p.relative_to(out)) for p in parts]})
        write_json(out / "population.json", merged.to_json())
        if (parts[0] / "stage.json").exists():
            write_text(out / "stage.json", (parts[0] / "stage.json").read_text())
        _merge_snapshots(parts, [len(s.per_run) for s in summaries], out / "snapshots")
        if self.zoo_teams:
            write_json(out / "zoo_teams.json", [t for p in parts for t in json.loads((p / "zoo_teams.json").read_text())])
        metric = summaries[0].metric
        values = [r.value(metric) for r in per_run]
        m, ci = mean_ci95(values)
        walls = [s.train_s for s in summaries]
        machines = [s.machine for s in summaries]
        points = [] if (parts[0] / "stage.json").exists() else per_point([r.to_json() for r in per_run], values)
        summary = dataclasses.replace(
            summaries[0], runs=len(per_run), final=Final(metric=metric, mean=float(m), ci95=float(ci)),
            final_team_return=(None if summaries[0].final_team_return is None      # (shards of an older medoe)
                               else Final.over("eval/team_return", [r.value("eval/team_return") for r in per_run])),
            timing={"compile_s": max(s.compile_s for s in summaries), "train_s": max(walls),
                    "train_s_per_shard": walls, "env_steps_per_s": sum(s.env_steps_per_s or 0 for s in summaries)},
            per_run=per_run, per_point=points or None,     # a sweep's rows are the whole population's, not shard 0's
            machine_per_shard=machines if any(m != machines[0] for m in machines) else None)  # other kinds of machine
        write_json(out / "summary.json", summary.to_json())
        return TaskResult(dir=str(out), summary=summary)


def _copy_tree(src: Path, dst: Path) -> None:
    if dst.exists():
        shutil.rmtree(dst)
    tmp = dst.parent / f".{dst.name}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    shutil.copytree(src, tmp)
    tmp.replace(dst)


def _merge_snapshots(parts: list[Path], real_runs: list[int], into: Path) -> None:
    names = sorted(p.name for p in (parts[0] / "snapshots").glob("update-*.npz")) if (parts[0] / "snapshots").is_dir() else []
    for name in names:
        arrays, meta = {}, None
        for part, n in zip(parts, real_runs):
            with np.load(part / "snapshots" / name, allow_pickle=False) as data:
                for k in data.files:
                    if k == "__meta__":
                        meta = meta if meta is not None else json.loads(bytes(data[k]).decode())
                    else:
                        arrays.setdefault(k, []).append(data[k][:n])
        tree = {k: np.concatenate(v) for k, v in arrays.items()}
        save_pytree(into / name, unflatten(tree), meta)


def save_population(trainer: PopulationTrainer, summary: SummaryRecord, root: Path, names: list[str], provenance: dict,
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
            agents[agent] = zoo_lib.ZooAgent(actor=jax.tree_util.tree_map(lambda x: x[i, a], states.params["actor"]),
                                             critic=jax.tree_util.tree_map(lambda x: x[i, a], states.params["critic"]),
                                             signature=sig, experience=experience)
        hyper = to_dict(cfg.algo)
        hyper.update(run.hyper)
        evaluation = summary.per_run[i].evaluation
        manifest = {"task": {"config": to_dict(cfg.env), "hash": config_hash(cfg.env)},
                    "config_hash": config_hash(cfg), "train_config": to_dict(cfg), "algorithm": cfg.algo.name,
                    "hyperparameters": hyper, "seed": run.seed, "steps": summary.steps_per_run,
                    "evaluation": evaluation, "labels": run.labels,
                    "experience": {"size": cfg.algo.experience.size, "mode": cfg.algo.experience.mode,
                                   "seen": int(exp.seen[i]) if exp is not None else 0},
                    "provenance": {**provenance, "run": run.name}}
        if sources is not None:
            manifest["sources"] = sources[name]
        zoo_lib.save_team(root, cfg.env.id, name, agents, manifest, overwrite=True)


def check_zoo_free(zoo: str | Path, cfg: TrainConfig) -> None:
    """``medoe train --zoo``: refuse, before any training (so nothing is lost), a zoo that holds a team of a name
    this population's runs would take (``NAME-run-KKK``)."""
    taken = [f"{cfg.name}-{r.name}" for r in population(cfg)
             if (Path(zoo) / cfg.env.id / f"{cfg.name}-{r.name}").exists()]
    if taken:
        raise ConfigError(f"--zoo {zoo}: holds team(s) {', '.join(taken[:3])} already; remove them "
                          f"(medoe zoo rm) or give another --zoo or name")


def save_trained(trainer: PopulationTrainer, summary: SummaryRecord, zoo: str | Path, out: str | Path) -> str:
    """``medoe train --zoo``: every run's team of a finished population into the zoo, named ``NAME-run-KKK``,
    as a curriculum's source stage stores them; the line that says so."""
    cfg = trainer.cfg
    names = [f"{cfg.name}-{r.name}" for r in trainer.runs]
    save_population(trainer, summary, Path(zoo), names,
                    {"command": "medoe train", "run_dir": relative_to_zoo(out, zoo)})
    return f"zoo: {len(names)} team(s) in {zoo}/{cfg.env.id}/ ({names[0]}, ...)"


__all__ = ["Context", "Task", "TaskResult", "PopulationTask", "FinetuneSpec", "ClassifierTask", "MergeTask", "save_population",
           "check_zoo_free", "save_trained", "classifier_path", "shard_dir"]


def relative_to_zoo(folder: str | Path, zoo: str | Path) -> str:
    """``folder`` relative to the zoo's root, as a zoo entry's provenance names its run folder: the study (zoo
    and runs together) can then be moved whole."""
    return Path(os.path.relpath(Path(folder).resolve(), Path(zoo).resolve())).as_posix()
