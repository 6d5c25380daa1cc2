"""The records medoe writes as JSON, typed and versioned, each with one reader.

* ``summary.json`` (a population's final evaluation; ``train/loop.py``): ``SummaryRecord``;
* ``stage.json`` (a fine-tuning stage's teams, arms and classifiers; ``curriculum/tasks.py``): ``StageRecord``;
* ``curriculum.json`` (a curriculum's stages, fine-tuning population and baselines; ``curriculum/__init__.py``):
  ``CurriculumRecord``.

``to_json()`` is the dict written to disk: the fields in order (a field marked ``omit_none`` only when set),
then any keys the reader did not know (``extra``, kept so that nothing read is lost), then ``"schema":
"medoe.<kind>/<version>"``. Each reader, ``read_summary`` / ``read_stage`` / ``read_curriculum``, takes a file,
the folder holding it, a dict or a record; a record without ``schema`` (written before records were versioned)
is version 1, and one of another kind or a version this medoe does not know is refused, naming the file.
"""

from __future__ import annotations

import dataclasses
import json
import os
import warnings
from pathlib import Path
from typing import Any, ClassVar

from .config import ConfigError
from .curves import NORMALISED_RETURN, TEAM_RETURN
from .stats import mean_ci95

SUMMARY_SCHEMA = "medoe.summary/1"
STAGE_SCHEMA = "medoe.stage/1"
CURRICULUM_SCHEMA = "medoe.curriculum/1"


def _optional(default=None):
    """A key written only when set (absent from records that have none)."""
    return dataclasses.field(default=default, metadata={"omit_none": True})


def _empty(factory=dict):
    return dataclasses.field(default_factory=factory)


def _part(cls):
    """A field holding a typed part (a dict on disk), or a list of them."""
    return {"part": cls}


def _json(value):
    if isinstance(value, _Part):
        return value.to_json()
    if isinstance(value, list):
        return [_json(v) for v in value]
    return value


@dataclasses.dataclass(kw_only=True)
class _Part:
    """A typed piece of a record: ``to_json()`` gives the dict written (the fields in order, a field marked
    ``omit_none`` only when set, nested parts as dicts, then the keys the reader did not know, ``extra``);
    ``from_json`` reads it back, nested parts typed."""
    extra: dict = _empty()

    def to_json(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "extra" or (value is None and f.metadata.get("omit_none")):
                continue
            out[f.name] = _json(value)
        out.update(self.extra)
        return out

    @classmethod
    def _name(cls) -> str:
        """What the messages call it."""
        return cls.__name__

    @classmethod
    def _opened(cls, data: dict, source: str) -> dict:
        """The fields of ``data`` (a copy) once anything around them is checked and taken off."""
        return data

    @classmethod
    def _from_fields(cls, data: dict, source: str):
        names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
        missing = [f.name for f in dataclasses.fields(cls) if f.name in names and f.name not in data
                   and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
        if missing:
            raise ConfigError(f"{source}: the {cls._name()} lacks {', '.join(map(repr, missing))}")
        known = {}
        for f in dataclasses.fields(cls):
            if f.name not in names or f.name not in data:
                continue
            value, part = data[f.name], f.metadata.get("part")
            if part is not None and value is not None:
                value = ([part.from_json(v, f"{source}: {f.name}") for v in value] if isinstance(value, list)
                         else part.from_json(value, f"{source}: {f.name}"))
            known[f.name] = value
        return cls(**known, extra={k: v for k, v in data.items() if k not in names})

    #: a record's file name (records read from a file or its folder), and what to do with one that cannot be read
    FILE: ClassVar[str]
    REMEDY: ClassVar[str] = "; restore it, or remove it and its stage is trained again"

    @classmethod
    def read(cls, source):
        """The record from a file, the folder holding it (``FILE``), a dict or a record."""
        if isinstance(source, cls):
            return source
        if isinstance(source, dict):
            return cls.from_json(source)
        path = Path(source)
        if path.is_dir():
            path = path / cls.FILE
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise ConfigError(f"{path}: not a readable {cls.FILE} ({err.msg} at line {err.lineno}, column "
                              f"{err.colno}: cut short or edited?){cls.REMEDY}") from None
        return cls.from_json(data, str(path))

    @classmethod
    def from_json(cls, data, source: str | None = None):
        if isinstance(data, cls):
            return data
        source = source or f"<{cls._name()}>"
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: expected a JSON object (a {cls._name()}), got {type(data).__name__}")
        return cls._from_fields(cls._opened(dict(data), source), source)


@dataclasses.dataclass(kw_only=True)
class _Record(_Part):
    #: ``medoe.<kind>/<version>`` written; the versions this code reads
    SCHEMA: ClassVar[str]
    READS: ClassVar[tuple[int, ...]] = (1,)

    def to_json(self) -> dict:
        out = super().to_json()
        out["schema"] = self.SCHEMA
        return out

    @classmethod
    def _name(cls) -> str:
        return f"{cls.FILE} record"

    @classmethod
    def _opened(cls, data: dict, source: str) -> dict:
        cls._check_schema(data.pop("schema", None), source)
        return data

    @classmethod
    def _check_schema(cls, schema, source: str) -> None:
        if schema is None:            # written before records were versioned: version 1
            return
        kind = cls.SCHEMA.rsplit("/", 1)[0]
        readable = ", ".join(f"{kind}/{v}" for v in cls.READS)
        head, _, version = str(schema).rpartition("/")
        if head != kind or not version.isdigit() or int(version) not in cls.READS:
            raise ConfigError(f"{source}: field 'schema' is {schema!r}; this medoe reads {cls.FILE} records of "
                              f"schema {readable} (or without 'schema', read as {kind}/1); a newer medoe wrote "
                              f"it, or it is not a {cls.FILE}")

@dataclasses.dataclass(kw_only=True)
class Final(_Part):
    """A population's final evaluation: the metric, its mean and 95% CI over runs."""
    metric: str
    mean: float
    ci95: float

    @classmethod
    def over(cls, metric: str, values) -> "Final":
        """``metric``'s mean and 95% CI (Student t) over ``values``, one per run."""
        m, ci = mean_ci95(values)
        return cls(metric=metric, mean=float(m), ci95=float(ci))


@dataclasses.dataclass(kw_only=True)
class RunRow(_Part):
    """One run's row of ``per_run``: name, seed, hyperparameters, then (in ``extra``, in the order written) its
    labels (a fine-tuning run's arm, team, finetune_seed) and final evaluation (``eval/...``)."""
    name: str
    seed: int
    hyper: dict = _empty()

    def value(self, metric: str, default: float = float("nan")) -> float:
        """The run's final ``metric`` (an ``eval/...`` key); ``default`` when it has none."""
        return self.extra.get(metric, default)

    def label(self, key: str):
        return self.extra.get(key)

    @property
    def arm(self) -> str | None:
        return self.extra.get("arm")

    @property
    def team(self) -> str | None:
        return self.extra.get("team")

    @property
    def evaluation(self) -> dict:
        return {k: v for k, v in self.extra.items() if k.startswith("eval/")}


@dataclasses.dataclass(kw_only=True)
class SummaryRecord(_Record):
    """``summary.json``: a population's final evaluation (``final``: its metric, mean and 95% CI over runs; and
    ``final_team_return``: the team return's, the sum over agents of their episode returns, the authors' unit,
    beside a normalised ``final``), every run's row (``per_run``: name, seed, hyper, labels, final evaluation),
    timing and machine; ``per_point`` for a sweep, ``machine_per_shard`` for a population merged from shards
    computed on different machines."""
    SCHEMA: ClassVar[str] = SUMMARY_SCHEMA
    FILE: ClassVar[str] = "summary.json"

    name: str
    env: str
    algo: str
    steps_per_run: int
    runs: int
    return_bounds: dict | None = None          # {"worst", "best"}; None (null) for an env without them
    final: Final = dataclasses.field(metadata=_part(Final))
    #: ``eval/team_return`` over runs (every env; the same as ``final`` for an env without return bounds);
    #: absent from records written before it was recorded (``team_return`` reads it from ``per_run`` then)
    final_team_return: Final | None = dataclasses.field(default=None, metadata={"omit_none": True, **_part(Final)})
    timing: dict = _empty()                    # compile_s, train_s, env_steps_per_s, loop, the stepper's own
    per_run: list[RunRow] = dataclasses.field(metadata=_part(RunRow))
    machine: dict = _empty()
    per_point: list[dict] | None = _optional()
    machine_per_shard: list[dict | None] | None = _optional()

    @property
    def metric(self) -> str:
        return self.final.metric

    def values(self, metric: str | None = None) -> list[float]:
        """Every run's final ``metric`` (default: the population's), in run order."""
        return [r.value(metric or self.final.metric) for r in self.per_run]

    @property
    def team_return(self) -> Final:
        """The final team return (the sum over agents) over runs: ``final_team_return``, or for a record written
        before it was recorded, from every run's ``eval/team_return``."""
        return self.final_team_return or Final.over(TEAM_RETURN, self.values(TEAM_RETURN))

    @property
    def compile_s(self) -> float | None:
        return self.timing.get("compile_s")

    @property
    def train_s(self) -> float | None:
        return self.timing.get("train_s")

    @property
    def env_steps_per_s(self) -> float | None:
        return self.timing.get("env_steps_per_s")

    def describe(self) -> list[str]:
        """What ``medoe train`` says of a finished population: the final evaluation (mean ± 95% CI over runs),
        the team return beside a normalised ``final``, each sweep point's row, and the rate start to end."""
        final = self.final
        label = "normalised return" if final.metric == NORMALISED_RETURN else "team return"
        spread = (f"{final.mean:.3f} ± {final.ci95:.3f} (95% CI over runs)" if self.runs > 1
                  else f"{final.mean:.3f} (one run: no confidence interval)")
        lines = [f"{self.runs} run(s) of {self.algo} on {self.env}, {self.steps_per_run:,} steps each: final "
                 f"{label} {spread}"]
        if final.metric == NORMALISED_RETURN:          # the authors' unit beside ours: the sum over agents
            team = self.team_return
            lines.append(f"final team return (the sum of the agents' returns) {team.mean:.3f}"
                         + (f" ± {team.ci95:.3f}" if self.runs > 1 else ""))
        if self.per_point:                             # a sweep: that pools its points; each point's own row
            lines.append(f"per sweep point ({len(self.per_point)} points; summary.json per_point):")
        for point in self.per_point or []:
            lines.append(f"  {point_label(point['hyper'])}: {point['mean']:.3f} ± {point['ci95']:.3f} "
                         f"({point['runs']} run(s): {', '.join(point['names'])})")
        if self.env_steps_per_s:
            lines.append(f"{self.env_steps_per_s:,.0f} env-steps/s start to end, all runs (evaluations and "
                         f"checkpoints included; the progress lines' rate is the training loop's alone; compile "
                         f"{self.compile_s:.1f}s, not included)")
        return lines


def point_label(hyper: dict) -> str:
    """A sweep point's hyperparameters in a line: ``lr_actor=0.01 ent_coef=0.001``."""
    return " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in hyper.items()) or "(defaults)"


def run_folder_listing(out: str | Path, tensorboard: bool) -> str:
    """What a run folder ``out`` holds, as ``medoe train`` lists it at the end (``tensorboard``: the run logged
    TensorBoard event files, with the command that shows them where tensorboard is installed)."""
    import importlib.util
    board = (f"tensorboard --logdir {out}/tensorboard" if importlib.util.find_spec("tensorboard")
             else "TensorBoard event files (pip install tensorboard to view them)")
    return (f"results: {out}/\n  summary.json           final evaluation of every run\n"
            f"  run-*/metrics.jsonl    evaluations and training statistics over time\n"
            f"  curves.png             the normalised (or team) return over training, mean and 95% band\n"
            f"  config.yaml            the resolved config\n"
            + (f"  tensorboard/           {board}" if tensorboard else ""))


@dataclasses.dataclass(kw_only=True)
class PopulationRun(_Part):
    """One run of ``population.json``: its slot, name, seed, per-run hyperparameters and labels (a fine-tuning
    run's arm, team and finetune_seed)."""
    index: int
    name: str
    seed: int
    hyper: dict = _empty()
    labels: dict = _empty()

    @property
    def arm(self) -> str | None:
        return self.labels.get("arm")

    @property
    def team(self) -> str | None:
        return self.labels.get("team")


@dataclasses.dataclass(kw_only=True)
class PopulationRecord(_Part):
    """``population.json``: a population's runs, the run slots they are padded to, the devices, env steps per
    update and updates in all; then (``extra``) the stepper's own fields (a host simulator's device and
    environments) and, for a population merged from shards, ``shards``. Unversioned (no ``schema`` key)."""
    FILE: ClassVar[str] = "population.json"
    REMEDY: ClassVar[str] = ""

    runs: list[PopulationRun] = dataclasses.field(metadata=_part(PopulationRun))
    padded_to: int
    devices: list[str] = _empty(list)
    steps_per_update: int
    total_updates: int

    @classmethod
    def _name(cls) -> str:
        return f"{cls.FILE} record"


@dataclasses.dataclass(kw_only=True)
class StageRecord(_Record):
    """``stage.json``: a fine-tuning stage's arms, target teams and the zoo teams they combine, seeds, the DoE
    classifiers' reports and warnings, profile and switches."""
    SCHEMA: ClassVar[str] = STAGE_SCHEMA
    FILE: ClassVar[str] = "stage.json"

    label: str
    arms: list[dict]
    teams: list[str]
    team_members: list[list[str]] = _empty(list)
    team_mappings: list[list[dict]] | None = _optional()      # {"ref", "mapping"}; absent in older records
    seeds: int
    classifiers: list[dict] = _empty(list)
    classifier_warnings: list[dict] = _empty(list)
    profile: str | None = None
    switches: list[str] = _empty(list)


@dataclasses.dataclass(kw_only=True)
class SourceEntry(_Part):
    """A source stage of ``curriculum.json``: its name, the zoo teams it made, its folder, N_tot of one team."""
    stage: str
    teams: list[str]
    dir: str
    steps: int


@dataclasses.dataclass(kw_only=True)
class FinetuneEntry(_Part):
    """The fine-tuning population of ``curriculum.json``: its label, folder, arms, target teams (and the zoo
    teams it saved, for a nested stage), its summary, the sub-task steps it starts after, classifier warnings."""
    label: str = ""                  # (absent from some early records)
    dir: str
    arms: list[str] = _empty(list)
    teams: list[str] = _empty(list)
    zoo_teams: list[str] | None = _optional()
    summary: SummaryRecord = dataclasses.field(metadata=_part(SummaryRecord))
    offset_steps: int = 0
    classifier_warnings: list[dict] = _empty(list)

    def runs_of(self, arm: str) -> list[RunRow]:
        return [r for r in self.summary.per_run if r.arm == arm]


@dataclasses.dataclass(kw_only=True)
class BaselineEntry(_Part):
    """A from-scratch baseline of ``curriculum.json``: its name, folder and summary."""
    label: str
    dir: str
    summary: SummaryRecord = dataclasses.field(metadata=_part(SummaryRecord))


@dataclasses.dataclass(kw_only=True)
class CurriculumRecord(_Record):
    """``curriculum.json``: the source stages (``SourceEntry``), the fine-tuning population (``FinetuneEntry``),
    the baselines (``BaselineEntry``), the sub-task steps and the wall time (``wall_s``, summed over every
    invocation that wrote the record, so a resumed curriculum keeps its earlier time). ``budget`` and
    ``provenance`` are absent from records written before they were recorded."""
    SCHEMA: ClassVar[str] = CURRICULUM_SCHEMA
    FILE: ClassVar[str] = "curriculum.json"

    name: str
    profile: str | None = None
    switches: list[str] = _empty(list)
    stages: list[SourceEntry] = dataclasses.field(default_factory=list, metadata=_part(SourceEntry))
    finetune: FinetuneEntry | None = dataclasses.field(default=None, metadata=_part(FinetuneEntry))
    baselines: list[BaselineEntry] = dataclasses.field(default_factory=list, metadata=_part(BaselineEntry))
    source_steps: int = 0
    wall_s: float | None = None
    budget: str | None = _optional()          # the curriculum file's budget: paper, or a budgets: name
    provenance: dict | None = _optional()     # {"medoe", "commit", "dirty", "finished"}: what wrote it, and when

    @property
    def main(self) -> FinetuneEntry | BaselineEntry | None:
        """The fine-tuning population, else the first baseline (None: neither)."""
        return self.finetune or (self.baselines[0] if self.baselines else None)

    def with_dirs(self, where) -> "CurriculumRecord":
        """This record with every folder it names (source stages, fine-tuning, baselines) mapped by ``where``."""
        return dataclasses.replace(
            self, stages=[dataclasses.replace(s, dir=where(s.dir)) for s in self.stages],
            finetune=None if self.finetune is None else dataclasses.replace(self.finetune,
                                                                            dir=where(self.finetune.dir)),
            baselines=[dataclasses.replace(b, dir=where(b.dir)) for b in self.baselines])

    def relative_to(self, folder: Path) -> "CurriculumRecord":
        """As written to disk: every folder relative to ``folder`` (the record's own), so that the study folder
        can be moved, copied or archived whole and still read its own stages."""
        base = Path(folder).resolve()
        return self.with_dirs(lambda d: Path(os.path.relpath(Path(d).resolve(), base)).as_posix())

    @classmethod
    def read(cls, source):
        """As ``_Part.read``; from a file, every folder it names resolved against the record's own folder
        (``recorded_dir``): a relative one beside the record, an absolute one (written before records were
        relative) tried beside the record first."""
        record = super().read(source)
        if isinstance(source, (dict, cls)):
            return record
        path = Path(source)
        path = path / cls.FILE if path.is_dir() else path
        return record.with_dirs(lambda d: recorded_dir(d, path))

    def populations(self) -> list[tuple[str, str, list[RunRow], int]]:
        """(label, folder, runs, steps before its first update) of every fine-tuning arm, then every baseline."""
        out = []
        if self.finetune is not None:
            ft = self.finetune
            out += [(arm, ft.dir, ft.runs_of(arm), ft.offset_steps) for arm in ft.arms]
        return out + [(b.label, b.dir, b.summary.per_run, 0) for b in self.baselines]


def recorded_dir(stored: str, record: Path) -> str:
    """A folder named in the record at ``record``, as an absolute path to read (whatever the working directory
    and however ``record`` was given, so that no reader joins it to the record's folder a second time): a
    relative one is relative to the record's folder; an absolute one (records written before they were
    relative) is tried beside the record first, by its last part (stage folders live in their curriculum's
    folder), and the absolute path is taken, with a warning, only when nothing is there. Neither there: the
    folder beside the record, so an error names where it belongs."""
    path, folder = Path(stored), Path(os.path.abspath(Path(record).parent))
    if not path.is_absolute():
        return os.path.normpath(folder / path)
    beside = folder / path.name
    if beside.exists() or not path.exists():
        return str(beside)
    warnings.warn(f"{record}: names {path} by its absolute path and it is not beside the record; reading that "
                  f"folder (a record written before records named folders relative to themselves: the report "
                  f"then reads another study's folder if this one was copied)", RecordPathWarning, stacklevel=3)
    return str(path)


class RecordPathWarning(UserWarning):
    """A record names a folder by an absolute path that is not beside it, and that path is read instead."""


def read_summary(source: Any) -> SummaryRecord:
    """A ``summary.json`` record (a file, its run folder, a dict or a record)."""
    return SummaryRecord.read(source)


def read_population(source: Any) -> PopulationRecord:
    """A ``population.json`` record (a file or its run folder)."""
    return PopulationRecord.read(source)


def read_stage(source: Any) -> StageRecord:
    """A ``stage.json`` record (a file, its stage folder, a dict or a record)."""
    return StageRecord.read(source)


def read_curriculum(source: Any) -> CurriculumRecord:
    """A ``curriculum.json`` record (a file, its results folder, a dict or a record)."""
    return CurriculumRecord.read(source)


__all__ = ["RecordPathWarning", "recorded_dir", "CURRICULUM_SCHEMA", "STAGE_SCHEMA", "SUMMARY_SCHEMA", "BaselineEntry", "CurriculumRecord", "Final",
           "FinetuneEntry", "PopulationRecord", "PopulationRun", "RunRow", "SourceEntry", "StageRecord", "SummaryRecord",
           "point_label", "read_curriculum", "read_population", "read_stage", "read_summary", "run_folder_listing"]
