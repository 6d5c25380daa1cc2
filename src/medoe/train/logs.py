"""Every run's metrics as they are written: ``metrics.jsonl`` (always) and TensorBoard (``log.tensorboard``),
one row per logged update, with the same names in both."""

from __future__ import annotations

from pathlib import Path

from ..core.io import JsonlWriter
from ..core.monitor import TensorBoardWriter


class RunLogs:
    """The logs of a population's ``runs`` in ``out``, kept up to env step ``keep_step`` (a resume; -1:
    nothing kept; None: a fresh folder), under the config section ``log``."""

    def __init__(self, out: Path, runs, log, keep_step: int | None):
        self.runs = runs
        self.jsonl = [JsonlWriter(out / r.name / "metrics.jsonl", keep_step) for r in runs]
        self.tensorboard = ([TensorBoardWriter(out / "tensorboard" / r.name,
                                               keep_step + 1 if keep_step is not None else None)
                             for r in runs] if log.tensorboard else [])

    def emit(self, step: int, update: int, eval_rows, train_rows) -> None:
        """One row per run at ``step`` (update ``update``): its training and evaluation metrics, where given."""
        for i, _ in enumerate(self.runs):
            row = {"step": step, "update": update}
            if train_rows:
                row.update(train_rows[i])
            if eval_rows:
                row.update(eval_rows[i])
            self.jsonl[i].write(row)
            if self.tensorboard:
                self.tensorboard[i].scalars(step, {k: v for k, v in row.items() if k not in ("step", "update")})
        for tb in self.tensorboard:
            tb.flush()

    def close(self) -> None:
        for w in [*self.jsonl, *self.tensorboard]:
            w.close()
