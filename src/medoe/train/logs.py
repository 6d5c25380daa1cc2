"""Every run's metrics as they are written: ``metrics.jsonl`` (always), TensorBoard (``log.tensorboard`` and
``tensorboard`` in ``log.trackers``) and the external trackers (``train.trackers``: W&B, MLflow), one row per
logged update, with the same names in all of them."""

from __future__ import annotations

from pathlib import Path

from ..core.io import JsonlWriter, read_jsonl
from ..core.monitor import TensorBoardWriter
from .trackers import Member, Population, Trackers, external_trackers


class RunLogs:
    """The logs of a population's ``runs`` in ``out``, kept up to env step ``keep_step`` (a resume; -1:
    nothing kept; None: a fresh folder), under the config section ``log``; ``population`` (with external
    trackers) is what their runs carry, ``say`` prints a line."""

    def __init__(self, out: Path, runs, log, keep_step: int | None, population: Population | None = None,
                 say=print):
        self.runs = runs
        self.jsonl = [JsonlWriter(out / r.name / "metrics.jsonl", keep_step) for r in runs]
        self.tensorboard = ([TensorBoardWriter(out / "tensorboard" / r.name,
                                               keep_step + 1 if keep_step is not None else None)
                             for r in runs] if log.tensorboard and "tensorboard" in log.trackers else [])
        history = ([read_jsonl(w.path) for w in self.jsonl] if keep_step is not None and keep_step >= 0
                   else [[] for _ in runs])
        members = [Member(r.name, r.seed, dict(r.hyper), dict(r.labels)) for r in runs]
        self.trackers = (Trackers(log, population, members, history, say)
                         if external_trackers(log) and population is not None else None)

    def emit(self, step: int, update: int, eval_rows, train_rows) -> None:
        """One row per run at ``step`` (update ``update``): its training and evaluation metrics, where given."""
        rows = []
        for i, _ in enumerate(self.runs):
            row = {"step": step, "update": update}
            if train_rows:
                row.update(train_rows[i])
            if eval_rows:
                row.update(eval_rows[i])
            self.jsonl[i].write(row)
            if self.tensorboard:
                self.tensorboard[i].scalars(step, {k: v for k, v in row.items() if k not in ("step", "update")})
            rows.append(row)
        for tb in self.tensorboard:
            tb.flush()
        if self.trackers is not None:
            self.trackers.log(step, rows)

    def close(self) -> None:
        """metrics.jsonl and TensorBoard closed (the trackers stay open for ``finish_tracking``)."""
        for w in [*self.jsonl, *self.tensorboard]:
            w.close()

    def finish_tracking(self, files=(), interrupted: bool = False) -> None:
        """The trackers' runs given ``files`` and closed (marked preempted / killed when ``interrupted``)."""
        if self.trackers is not None:
            self.trackers.finish(files, interrupted)
            self.trackers = None
