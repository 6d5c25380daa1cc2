"""A run folder opened to train or resume in (``RunFolder``): on ``resume`` its population and config are
checked against those given (the same run, or the same run extended by ``total_steps=N`` alone; anything else
refused, nothing written), its latest readable checkpoint loaded (those from before an extension included);
then ``config.yaml`` and ``population.json`` written, and ``extended.json`` once an extension is accepted."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import jax

from ..core.config import ConfigError, dump_yaml
from ..core.io import write_json, write_text
from ..core.records import PopulationRecord, PopulationRun
from .checkpoints import Carried, Checkpoints
from .config import RunSpec, TrainConfig, load_config, run_identity
from .logs import RunningSums

#: a run folder's record of the lengths it had before ``--resume DIR total_steps=N`` extended it (their
#: checkpoints carry those configs' hashes)
EXTENDED_FILE = "extended.json"


def population_record(runs: list[RunSpec], stepper, steps_per_update: int, total_updates: int) -> PopulationRecord:
    """``population.json`` of ``runs`` laid out by ``stepper`` (its slots, devices and own fields)."""
    return PopulationRecord(
        runs=[PopulationRun(**dataclasses.asdict(r)) for r in runs], padded_to=stepper.padded,
        devices=[str(d) for d in stepper.devices], steps_per_update=steps_per_update,
        total_updates=total_updates, extra=dict(stepper.population_fields))


class RunFolder:
    """The run folder ``out`` of a population (``record``: its ``population.json``) trained under ``cfg``, with its
    ``checkpoints``; ``extendable``: nothing compiled reads the run's length (the algorithm's
    ``schedule_updates`` is None), so a resume may extend it. ``open`` fills in ``loaded`` (the latest readable
    checkpoint's (carried, state), or None) and ``had_run`` (the folder held a run before)."""

    def __init__(self, cfg: TrainConfig, out: Path, record: PopulationRecord, checkpoints: Checkpoints,
                 extendable: bool):
        self.cfg, self.out, self.record, self.checkpoints, self.extendable = cfg, out, record, checkpoints, extendable
        self.loaded: tuple[Carried, Any] | None = None
        self.had_run = False

    def open(self, resume: bool, fresh_states, zero_sums: RunningSums) -> tuple[Carried, Any] | None:
        """The folder made ready: on ``resume`` its config checked and its latest readable checkpoint loaded
        (``fresh_states`` and ``zero_sums`` its templates); config.yaml and population.json written. Returns
        the checkpoint's (carried, state), or None."""
        cfg, out = self.cfg, self.out
        out.mkdir(parents=True, exist_ok=True)
        self.loaded = None
        self.had_run = (out / "config.yaml").exists()
        if resume:
            self.check_population()
            saved = out / "config.yaml"
            extended_from = None
            if saved.exists() and saved.read_text() != dump_yaml(cfg):
                extended_from = self.check_config(load_config(saved))
            lengths = sorted({*extended_lengths(out), *([extended_from] if extended_from is not None else [])})
            for earlier in lengths:                      # checkpoints from before an extension
                self.checkpoints.accept_config(dataclasses.replace(cfg, total_steps=int(earlier)))
            self.loaded = self.checkpoints.load_latest(jax.device_get(fresh_states), zero_sums)
            if self.loaded is not None and self.loaded[0].update > self.record.total_updates:
                raise ConfigError(f"--resume {out} total_steps={cfg.total_steps:,}: the run is at step "
                                  f"{self.loaded[0].update * self.record.steps_per_update:,} already; a resumed "
                                  f"run can be extended, not shortened")
            if extended_from is not None:                # recorded once the resume is accepted
                write_json(out / EXTENDED_FILE, lengths)
        write_text(out / "config.yaml", dump_yaml(cfg))
        write_json(out / "population.json", self.record.to_json())
        return self.loaded

    def check_population(self) -> None:
        """A resumed folder's runs (its population.json) against the runs this trainer was given: a population
        that another command made (a curriculum stage's arms and teams) is refused, nothing written."""
        path = self.out / "population.json"
        if not path.is_file():
            return
        key = lambda r: (r["name"], r["seed"], r.get("hyper", {}), r.get("labels", {}))     # noqa: E731
        saved = [key(r) for r in json.loads(path.read_text()).get("runs", [])]
        given = [key(r) for r in self.record.to_json()["runs"]]
        if saved != given:
            arms = sorted({r[3]["arm"] for r in saved if "arm" in r[3]})
            what = (f"a curriculum stage's {len(saved)} runs (arms {', '.join(arms)})" if arms else
                    f"{len(saved)} runs that this config does not make ({len(given)})")
            raise ConfigError(f"--resume {self.out}: its population.json holds {what}; resume it with the "
                              f"command that made it (medoe curriculum run FILE, or medoe reproduce ENV), "
                              f"which skips it when done")

    def check_config(self, saved: TrainConfig) -> int | None:
        """A resumed run's config against the one it was written with: the same run (None), or the same run
        extended (``total_steps`` alone changed, where the run is ``extendable``: its earlier ``total_steps``);
        anything else is refused, naming each field that differs. Writes nothing."""
        cfg, out = self.cfg, self.out
        differs = differences(run_identity(saved), run_identity(cfg))
        if not differs:
            return None
        if differs == ["total_steps"]:
            if self.extendable:                          # its checkpoints are this run's, shorter
                return saved.total_steps
            raise ConfigError(f"--resume {out} total_steps={cfg.total_steps:,}: this run's compiled program "
                              f"reads its length (algo.anneal_lr: the learning rate anneals to 0 at "
                              f"{saved.total_steps:,} steps), so it cannot be extended; start a new run")
        shown = ", ".join(f"{k} ({at(run_identity(saved), k)!r} -> {at(run_identity(cfg), k)!r})"
                          for k in differs[:4]) + (", ..." if len(differs) > 4 else "")
        raise ConfigError(f"--resume {out}: the overrides or config given change {shown} from the run's "
                          f"{out / 'config.yaml'}; resume with no overrides (or total_steps=N alone, to extend "
                          f"the run)")

    def message(self, resume: bool, resume_note: str) -> str | None:
        """What is said of the folder before training: the update a resume continues from (``resume_note``: the
        stepper's, of what it does not restore), or why a resume starts from step 0; None for a fresh run."""
        out, names = self.out, self.checkpoints.unreadable
        if self.loaded is not None:
            start, spu = self.loaded[0].update, self.record.steps_per_update
            return (f"resuming from update {start:,} (step {start * spu:,}){resume_note}"
                    + ("; already complete" if start == self.record.total_updates else ""))
        if resume and names:
            return (f"resume: none of {out}'s {len(names)} checkpoint(s) is readable "
                    f"({', '.join(names[:3])}{', ...' if len(names) > 3 else ''}); starting from step 0")
        if resume and self.had_run:
            return (f"resume: {out} has no readable checkpoint (none was written before it stopped); "
                    f"starting from step 0")
        return None


def extended_lengths(out: Path) -> list[int]:
    """The ``total_steps`` a run folder had before it was extended (none: an empty list)."""
    path = out / EXTENDED_FILE
    return [int(t) for t in json.loads(path.read_text())] if path.exists() else []


def differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """The dotted keys at which two plain-data configs differ (a list that differs: the list's key)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b), key=str)
                for d in differences(a.get(k), b.get(k), f"{prefix}{k}.")]
    return [] if a == b else [prefix.rstrip(".")]


def at(data: dict, key: str) -> Any:
    """The value at the dotted ``key`` of nested dicts (None where a part is missing)."""
    for part in key.split("."):
        data = data.get(part) if isinstance(data, dict) else None
    return data


__all__ = ["EXTENDED_FILE", "RunFolder", "at", "differences", "extended_lengths", "population_record"]
