"""Experiment trackers beside ``metrics.jsonl``: Weights & Biases and MLflow (``log.trackers``).

One tracker run per population member, the unit a tracker compares, grouped by population:

* **W&B**: ``group`` the population (``NAME/FOLDER``, or ``log.wandb.group``), ``job_type`` the member's arm
  (fine-tuning), sweep point, or ``train``; tags: its arm, team and point;
* **MLflow**: one parent run per population, a child run per member, tagged the same way.

Each run holds the resolved config and its hash, the hyperparameters (a sweep point's values first), the
seed, medoe's version, the git commit and the ``machine`` record; every row of ``metrics.jsonl`` at its env
step, with the same names; at the end ``summary.json`` and the population's other files (``curves.png``).

Resume continues the same tracker runs: their ids are kept in ``trackers.json`` in the run folder with the
last step each was sent. Rows are sent from the first step past that, so no step is sent twice and none is
missing, a tracker added on resume included (its history is sent from ``metrics.jsonl``). After a kill -9,
MLflow is asked what it holds, so no step is sent twice; W&B cannot be asked (offline) and loses what it had
buffered, so every row on disk is sent again, with the same values (W&B keeps a step's first).

All of it runs on one background thread, once per chunk, so training never waits on a tracker. A tracker
that fails (no network, a full disk, a bad URI) warns once with its own message and is dropped; the run and
its files go on unharmed.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import os
import queue
import re
import secrets
import sys
import threading
import time
from pathlib import Path
from typing import Any

from ..core.config import ConfigError, config_hash, to_dict
from ..core.io import write_json

EXTERNAL = ("wandb", "mlflow")
INSTALL = {"wandb": "pip install 'medoe[wandb]'", "mlflow": "pip install 'medoe[mlflow]'"}
LEDGER = "trackers.json"


def external_trackers(log) -> list[str]:
    """The trackers of ``log`` (a ``LogConfig``) that send runs elsewhere, in their order, once each."""
    return [name for name in dict.fromkeys(log.trackers) if name in EXTERNAL]


def require_packages(log) -> None:
    """Refuse, in one line with the install command, a tracker whose package is not installed."""
    for name in external_trackers(log):
        if importlib.util.find_spec(name) is None:
            raise ConfigError(f"log.trackers: {name!r} needs its package, which is not installed; {INSTALL[name]}")


@dataclasses.dataclass(frozen=True)
class Member:
    """One population member as a tracker sees it."""
    name: str
    seed: int
    hyper: dict
    labels: dict

    def kind(self) -> str:
        """W&B's job type: the arm, else the sweep point, else ``train``."""
        if self.labels.get("arm"):
            return str(self.labels["arm"])[:64]
        if self.hyper:
            return ",".join(f"{k.split('.')[-1]}={v:.3g}" if isinstance(v, float) else f"{k.split('.')[-1]}={v}"
                            for k, v in self.hyper.items())[:64]
        return "train"

    def tags(self) -> dict[str, str]:
        tags = {f"medoe.{k}": str(v) for k, v in self.labels.items()}
        if self.hyper:
            tags["medoe.point"] = json.dumps(self.hyper, sort_keys=True)
        return tags


@dataclasses.dataclass(frozen=True)
class Population:
    """What every tracker run of a population carries: its name and folder, the resolved config, and where the
    numbers come from."""
    name: str
    folder: Path
    config: dict
    config_hash: str
    code: dict             # core.runtime.code_version(): medoe's version, the commit, dirty
    machine: dict

    @property
    def title(self) -> str:
        return f"{self.name}/{self.folder.name}"

    def member_config(self, m: Member) -> dict:
        """A member's config for a tracker: its hyperparameters first, then who it is, then the config."""
        return {"hyper": dict(m.hyper), "seed": m.seed, **m.labels,
                "config_hash": self.config_hash, "medoe_version": self.code.get("medoe"),
                "git_commit": self.code.get("commit"), "git_dirty": self.code.get("dirty"),
                "population": self.title, "machine": self.machine, "config": self.config}


def population_of(cfg, out: Path, machine: dict) -> Population:
    return Population(cfg.name, Path(out), to_dict(cfg), config_hash(cfg), _code(), machine)


def check_trackers(log, folder) -> None:
    """At a trainer's start, before any work: a tracker's missing package refused (``require_packages``), and
    W&B's offline notice (``announce_offline``: said before compiling, not after)."""
    require_packages(log)
    announce_offline(log, folder)


def tracked_population(cfg, out: Path) -> Population | None:
    """What the tracker runs of the population of ``cfg`` in ``out`` carry (``population_of``), or None where
    ``log.trackers`` names no external tracker (the git commit and the machine are asked only for one)."""
    if not external_trackers(cfg.log):
        return None
    from ..core.runtime import machine_info
    return population_of(cfg, out, machine_info())


class Ledger:
    """``trackers.json``: each tracker's run ids and the last env step sent to each member (written atomically)."""

    def __init__(self, folder: Path):
        self.path = folder / LEDGER
        try:
            self.data = json.loads(self.path.read_text())
        except (OSError, ValueError):
            self.data = {}

    def section(self, tracker: str) -> dict:
        return self.data.setdefault(tracker, {"runs": {}})

    def save(self) -> None:
        write_json(self.path, self.data)


def _flat(prefix: str, value: Any, out: dict) -> dict:
    if isinstance(value, dict) and value:
        for k, v in value.items():
            _flat(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value if isinstance(value, (int, float, str, bool)) or value is None else json.dumps(value)
    return out


def _metrics(row: dict) -> dict[str, float]:
    """A metrics.jsonl row's numbers by name (``step`` is the axis; ``update`` last: MLflow's resume marker)."""
    values = {k: float(v) for k, v in row.items() if k not in ("step", "update") and isinstance(v, (int, float))}
    values["update"] = float(row.get("update", 0))
    return values


class WandbTracker:
    """One W&B run per member (``wandb.init(reinit="create_new")``), files under ``FOLDER/wandb/``."""
    name = "wandb"

    def __init__(self, settings, pop: Population, members: list[Member], ledger: Ledger):
        import wandb
        mode = settings.mode
        if mode is None:
            mode = "online" if _wandb_key() else "offline"
            if mode == "offline":
                _say_offline(pop.folder)
        section = ledger.section(self.name)
        self.members, self.ledger, self.runs = members, ledger, []
        self.group = settings.group or pop.title
        # What W&B holds is certain only up to a run it closed: a process killed with kill -9 loses what W&B
        # had buffered, so after one every row on disk is sent again (W&B keeps a step's first values).
        self.sent = {m.name: section["runs"].get(m.name, {}).get("step", -1)
                     if section["runs"].get(m.name, {}).get("closed") else -1 for m in members}
        run_settings = wandb.Settings(silent=True, console="off", x_disable_stats=True, save_code=False,
                                      disable_git=True, disable_job_creation=True)
        for m in members:                    # ids on disk before the runs exist: a kill between keeps them
            known = section["runs"].setdefault(m.name, {})
            known.setdefault("id", secrets.token_hex(4))
            known["closed"] = False
        ledger.save()
        for m in members:
            known = section["runs"][m.name]
            self.runs.append(wandb.init(
                project=settings.project or "medoe", entity=settings.entity, group=self.group,
                job_type=m.kind(), name=m.name, id=known["id"], resume="allow", mode=mode,
                tags=[*settings.tags, *[str(v)[:64] for v in m.labels.values()]], config=pop.member_config(m),
                dir=str(pop.folder), reinit="create_new", settings=run_settings))
        ledger.save()

    def log(self, step: int, rows: list[dict]) -> None:
        section = self.ledger.section(self.name)["runs"]
        for m, run, row in zip(self.members, self.runs, rows):
            if step <= self.sent[m.name]:
                continue
            run.log(_metrics(row), step=step)
            self.sent[m.name] = section[m.name]["step"] = step
        self.ledger.save()

    def finish(self, files: list[Path], interrupted: bool) -> None:
        import wandb
        for m, run in zip(self.members, self.runs):
            if files:                        # an artifact per run: copied at once (W&B stages it for upload)
                artifact = wandb.Artifact(re.sub(r"[^A-Za-z0-9_.-]+", "-", f"{self.group}-{m.name}")[:128],
                                          type="medoe-outputs")
                for path in files:
                    artifact.add_file(str(path), name=path.name)
                run.log_artifact(artifact)
            if interrupted:
                run.mark_preempting()
            run.finish(exit_code=1 if interrupted else 0)
            self.ledger.section(self.name)["runs"][m.name]["closed"] = True
        self.ledger.save()


_said_offline: list[bool] = []


def _say_offline(folder) -> None:
    """W&B's offline notice, once per process (a curriculum has many populations)."""
    if not _said_offline:
        _said_offline.append(True)
        print(f"medoe: wandb: no API key (WANDB_API_KEY or wandb login), so W&B runs offline, in each run "
              f"folder's wandb/ (here {folder}/wandb); upload later with: wandb sync RUN_DIR/wandb/offline-run-*",
              file=sys.stderr, flush=True)


def announce_offline(log, folder) -> None:
    """At a trainer's start, before it compiles: W&B's offline notice when W&B is a tracker, its mode is left to
    medoe and no API key is found (``WandbTracker`` would say it only when it starts, after compiling)."""
    if "wandb" in external_trackers(log) and log.wandb.mode is None and not _wandb_key():
        _say_offline(folder)


def _wandb_key() -> bool:
    if os.environ.get("WANDB_API_KEY"):
        return True
    netrc = Path(os.environ.get("NETRC", Path.home() / ".netrc"))
    try:
        return "api.wandb.ai" in netrc.read_text()
    except OSError:
        return False


class MlflowTracker:
    """A parent MLflow run per population and a child run per member, through ``MlflowClient``."""
    name = "mlflow"

    def __init__(self, settings, pop: Population, members: list[Member], ledger: Ledger):
        from mlflow.tracking import MlflowClient
        uri = settings.tracking_uri or os.environ.get("MLFLOW_TRACKING_URI")
        artefacts = None
        if not uri:                          # a local store beside the run folder
            store = pop.folder.parent / "mlruns"
            store.mkdir(parents=True, exist_ok=True)
            uri, artefacts = f"sqlite:///{(store / 'mlflow.db').absolute()}", (store / "artifacts").absolute().as_uri()
        elif uri.startswith("sqlite:///"):    # the artefacts beside the database, not in the working directory
            artefacts = (Path(uri[len("sqlite:///"):]).absolute().parent / "artifacts").as_uri()
        if uri.startswith("file:") or "://" not in uri:      # MLflow 3 keeps its file store only on request
            os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
        self.client = client = MlflowClient(tracking_uri=uri)
        section = ledger.section(self.name)
        experiment = settings.experiment or pop.name
        found = client.get_experiment_by_name(experiment)
        self.experiment = found.experiment_id if found else client.create_experiment(experiment, artefacts)
        section["uri"], section["experiment"] = uri, experiment
        if not section.get("parent"):
            parent = client.create_run(self.experiment, run_name=pop.title, tags={"medoe.population": pop.title})
            section["parent"] = parent.info.run_id
            ledger.save()
        if not section.get("parent_params"):
            self._params(section["parent"], _flat("", {"config_hash": pop.config_hash,
                                                       "medoe_version": pop.code.get("medoe"),
                                                       "git_commit": pop.code.get("commit"), "config": pop.config}, {}))
            client.log_dict(section["parent"], pop.machine, "machine.json")
            client.log_dict(section["parent"], pop.config, "config.json")
            section["parent_params"] = True
        self.parent, self.members, self.ledger, self.ids = section["parent"], members, ledger, []
        #: per run that existed before (a resume), {key: the last step MLflow holds}, each key asked once;
        #: None for a run made now, which holds nothing
        self.held: dict[str, dict | None] = {}
        orphans = None                       # children made but not recorded (a kill between the two)
        for m in members:
            known = section["runs"].setdefault(m.name, {})
            made = False
            if not known.get("id"):
                if orphans is None:
                    orphans = {r.info.run_name: r.info.run_id for r in client.search_runs(
                        [self.experiment], filter_string=f"tags.mlflow.parentRunId = '{self.parent}'")}
                made = m.name not in orphans
                known["id"] = (client.create_run(self.experiment, run_name=m.name,
                                                 tags={"mlflow.parentRunId": self.parent,
                                                       "medoe.population": pop.title, **m.tags()}).info.run_id
                               if made else orphans[m.name])
                ledger.save()
            self.ids.append(known["id"])
            self.held[known["id"]] = None if made else {}
        for m, run_id in zip(members, self.ids):     # params once per run, even if a kill came between
            known = section["runs"][m.name]             # its creation and its params
            if not known.get("params"):               # (the config is the parent's: the same for every member)
                self._params(run_id, _flat("", {k: v for k, v in pop.member_config(m).items()
                                                if k not in ("config", "machine")}, {}))
                known["params"] = True
        ledger.save()

    def _params(self, run_id: str, values: dict) -> None:
        from mlflow.entities import Param
        params = [Param(k[:250], "" if v is None else str(v)[:6000]) for k, v in values.items()]
        for i in range(0, len(params), 100):
            self.client.log_batch(run_id, params=params[i:i + 100])

    def _held(self, run_id: str, key: str) -> int:
        """The last step of ``key`` that MLflow holds for ``run_id`` (-1: none; asked once per key on resume)."""
        held = self.held[run_id]
        if held is None:
            return -1
        if key not in held:
            history = self.client.get_metric_history(run_id, key)
            held[key] = max((m.step for m in history), default=-1)
        return held[key]

    def log(self, step: int, rows: list[dict]) -> None:
        from mlflow.entities import Metric
        now = int(time.time() * 1000)
        section = self.ledger.section(self.name)["runs"]
        for m, run_id, row in zip(self.members, self.ids, rows):
            metrics = [Metric(k, v, now, step) for k, v in _metrics(row).items() if step > self._held(run_id, k)]
            if metrics:
                self.client.log_batch(run_id, metrics=metrics)
            section[m.name]["step"] = step
        self.ledger.save()

    def finish(self, files: list[Path], interrupted: bool) -> None:
        status = "KILLED" if interrupted else "FINISHED"
        for run_id in [*self.ids, self.parent]:
            for path in files:
                self.client.log_artifact(run_id, str(path))
            self.client.set_terminated(run_id, status)


TRACKER_CLASSES = {"wandb": WandbTracker, "mlflow": MlflowTracker}


def warn_stopped(name: str, err: BaseException, where: Path | None = None) -> None:
    """A failed tracker's one warning line: its name (and ``where`` it wrote), the error, and that tracking to it
    stops while the run goes on (the callers say it once per tracker and population)."""
    text = " ".join(str(err).split())[:300]
    place = f" ({where})" if where is not None else ""
    print(f"medoe: warning: {name}{place}: {type(err).__name__}: {text}; tracking to {name} stops, the run goes "
          f"on (its files are unharmed)", file=sys.stderr, flush=True)


class Trackers:
    """The external trackers of one population, on one background thread in the order they were asked.

    ``history``: per member, the metrics.jsonl rows already on disk (a resume), sent to any tracker that has
    not had them."""

    def __init__(self, log, pop: Population, members: list[Member], history: list[list[dict]]):
        self.names = external_trackers(log)
        self.active, self._warned = [], set()
        self._jobs: queue.Queue = queue.Queue()
        self._thread = None
        if not self.names:
            return
        require_packages(log)
        self._thread = threading.Thread(target=self._work, name="medoe-trackers", daemon=True)
        self._thread.start()
        self._submit(lambda: self._start(log, pop, members, history))

    def _start(self, log, pop, members, history) -> None:
        ledger = Ledger(pop.folder)
        for name in self.names:
            try:
                self.active.append(TRACKER_CLASSES[name](getattr(log, name), pop, members, ledger))
            except Exception as err:       # noqa: BLE001  (a tracker's own errors: network, URI, disk)
                self._warn(name, err)
        by_step = [{row["step"]: row for row in rows} for rows in history]
        for step in sorted({step for rows in by_step for step in rows}):   # metrics.jsonl, to a tracker lacking it
            self._log(step, [rows.get(step, {"step": step}) for rows in by_step])

    def _work(self) -> None:
        try:        # the lowest CPU priority (Linux: per thread; W&B's service process inherits it): a tracker
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)     # takes only what training leaves
        except (AttributeError, OSError):
            pass
        while True:
            job = self._jobs.get()
            if job is None:
                return
            job()

    def _submit(self, job) -> None:
        self._jobs.put(job)

    def _warn(self, name: str, err: BaseException) -> None:
        if name not in self._warned:
            self._warned.add(name)
            warn_stopped(name, err)

    def _each(self, call) -> None:
        for tracker in list(self.active):
            try:
                call(tracker)
            except Exception as err:       # noqa: BLE001
                self.active.remove(tracker)
                self._warn(tracker.name, err)

    def _log(self, step: int, rows: list[dict]) -> None:
        rows = [{k: v for k, v in r.items() if not (isinstance(v, float) and math.isnan(v))} for r in rows]
        self._each(lambda t: t.log(step, rows))

    def log(self, step: int, rows: list[dict]) -> None:
        """Send one row per member at env ``step`` (queued; the training loop does not wait)."""
        if self._thread is not None:
            rows = [dict(r) for r in rows]
            self._submit(lambda: self._log(step, rows))

    def finish(self, files: list[Path] = (), interrupted: bool = False) -> None:
        """Attach ``files`` (those that exist) to every run, close the runs, and wait for all of it."""
        if self._thread is None:
            return
        files = [Path(f) for f in files if Path(f).is_file()]
        self._submit(lambda: self._each(lambda t: t.finish(files, interrupted)))
        self._submit(None)
        self._thread.join()
        self._thread = None


def track_files(log, name: str, folder: Path, kind: str, files: list[Path]) -> None:
    """One tracker run of kind ``kind`` (``curriculum``, ``reproduction``) named ``name`` holding ``files``
    (a curriculum's record and curves; a reproduction's report, figures and episode GIFs)."""
    names = external_trackers(log)
    if not names:
        return
    pop = Population(name, Path(folder), {}, "", _code(), {})
    trackers = Trackers(log, pop, [Member(kind, 0, {}, {"kind": kind})], [])
    trackers.finish(files)


def _code() -> dict:
    from ..core.runtime import code_version
    return code_version()


__all__ = ["Trackers", "Member", "Population", "population_of", "external_trackers", "require_packages",
           "check_trackers", "tracked_population", "track_files", "warn_stopped", "EXTERNAL", "INSTALL"]
