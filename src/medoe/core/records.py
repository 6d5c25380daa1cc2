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
from pathlib import Path
from typing import Any, ClassVar

from .config import ConfigError

SUMMARY_SCHEMA = "medoe.summary/1"
STAGE_SCHEMA = "medoe.stage/1"
CURRICULUM_SCHEMA = "medoe.curriculum/1"


def _optional(default=None):
    """A key written only when set (absent from records that have none)."""
    return dataclasses.field(default=default, metadata={"omit_none": True})


def _empty(factory=dict):
    return dataclasses.field(default_factory=factory)


@dataclasses.dataclass(kw_only=True)
class _Record:
    #: ``medoe.<kind>/<version>`` written; the versions this code reads; the file's usual name
    SCHEMA: ClassVar[str]
    READS: ClassVar[tuple[int, ...]] = (1,)
    FILE: ClassVar[str]

    extra: dict = _empty()

    def to_json(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "extra" or (value is None and f.metadata.get("omit_none")):
                continue
            out[f.name] = value
        out.update(self.extra)
        out["schema"] = self.SCHEMA
        return out

    @classmethod
    def from_json(cls, data: dict, source: str | None = None):
        source = source or f"<{cls.FILE} record>"
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: expected a JSON object (a {cls.FILE} record), got {type(data).__name__}")
        data = dict(data)
        cls._check_schema(data.pop("schema", None), source)
        names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
        missing = [f.name for f in dataclasses.fields(cls) if f.name in names and f.name not in data
                   and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
        if missing:
            raise ConfigError(f"{source}: the {cls.FILE} record lacks {', '.join(map(repr, missing))}")
        known = {k: v for k, v in data.items() if k in names}
        return cls(**known, extra={k: v for k, v in data.items() if k not in names})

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
                              f"{err.colno}: cut short or edited?); restore it, or remove it and its stage is "
                              f"trained again") from None
        return cls.from_json(data, str(path))


@dataclasses.dataclass(kw_only=True)
class SummaryRecord(_Record):
    """``summary.json``: a population's final evaluation (``final``: its metric, mean and 95% CI over runs), every
    run's row (``per_run``: name, seed, hyper, labels, final evaluation), timing and machine; ``per_point`` for
    a sweep, ``machine_per_shard`` for a population merged from shards computed on different machines."""
    SCHEMA: ClassVar[str] = SUMMARY_SCHEMA
    FILE: ClassVar[str] = "summary.json"

    name: str
    env: str
    algo: str
    steps_per_run: int
    runs: int
    return_bounds: dict | None = None          # {"worst", "best"}; None (null) for an env without them
    final: dict                                # {"metric", "mean", "ci95"}
    timing: dict = _empty()
    per_run: list[dict]
    machine: dict = _empty()
    per_point: list[dict] | None = _optional()
    machine_per_shard: list[dict | None] | None = _optional()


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
class CurriculumRecord(_Record):
    """``curriculum.json``: the stages (``{"stage", "teams", "dir", "steps"}``), the fine-tuning population
    (``{"label", "dir", "arms", "teams", "zoo_teams"?, "summary", "offset_steps", "classifier_warnings"}``), the
    baselines (``{"label", "dir", "summary"}``), the sub-task steps and the wall time (``wall_s``, summed over
    every invocation that wrote the record, so a resumed curriculum keeps its earlier time); the summaries are
    ``summary.json`` records (``read_summary`` reads them). ``budget`` and ``provenance`` are absent from
    records written before they were recorded."""
    SCHEMA: ClassVar[str] = CURRICULUM_SCHEMA
    FILE: ClassVar[str] = "curriculum.json"

    name: str
    profile: str | None = None
    switches: list[str] = _empty(list)
    stages: list[dict] = _empty(list)
    finetune: dict | None = None
    baselines: list[dict] = _empty(list)
    source_steps: int = 0
    wall_s: float | None = None
    budget: str | None = _optional()          # the curriculum file's budget: paper, or a budgets: name
    provenance: dict | None = _optional()     # {"medoe", "commit", "dirty", "finished"}: what wrote it, and when


def read_summary(source: Any) -> SummaryRecord:
    """A ``summary.json`` record (a file, its run folder, a dict or a record)."""
    return SummaryRecord.read(source)


def read_stage(source: Any) -> StageRecord:
    """A ``stage.json`` record (a file, its stage folder, a dict or a record)."""
    return StageRecord.read(source)


def read_curriculum(source: Any) -> CurriculumRecord:
    """A ``curriculum.json`` record (a file, its results folder, a dict or a record)."""
    return CurriculumRecord.read(source)


__all__ = ["CURRICULUM_SCHEMA", "STAGE_SCHEMA", "SUMMARY_SCHEMA", "CurriculumRecord", "StageRecord", "SummaryRecord",
           "read_curriculum", "read_stage", "read_summary"]
