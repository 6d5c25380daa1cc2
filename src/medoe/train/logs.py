"""Every run's metrics as they are written: ``metrics.jsonl`` (always), TensorBoard (``log.tensorboard`` and
``tensorboard`` in ``log.trackers``) and the external trackers (``train.trackers``: W&B, MLflow), one row per
logged update, with the same names in all of them. TensorBoard fails as a tracker does (a full disk, a quota, a
folder it may not write): it warns once and stops, and the run, ``metrics.jsonl`` and the checkpoints go on."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..core.io import JsonlWriter, read_jsonl
from ..core.monitor import TensorBoardWriter, tensorboard_held_through
from .trackers import Member, Population, Trackers, external_trackers, warn_stopped


class RunningSums(NamedTuple):
    """The loop's running sums between log rows, per run slot (what a checkpoint keeps as ``acc``)."""
    updates: np.ndarray                 # [] updates summed
    stats: dict[str, np.ndarray]        # statistic -> [slots] its sum over those updates
    ep_return: np.ndarray               # [slots, n_agents] finished episodes' returns, summed
    ep_length: np.ndarray               # [slots] their lengths, summed
    ep_count: np.ndarray                # [slots] how many finished

    @classmethod
    def zeros(cls, stat_names, padded: int, n_agents: int) -> "RunningSums":
        return cls(np.zeros((), np.int64), {k: np.zeros(padded) for k in stat_names}, np.zeros((padded, n_agents)),
                   np.zeros(padded), np.zeros(padded))

    def added(self, n_updates: int, sums: dict | None = None, episodes=None) -> "RunningSums":
        """These sums with ``n_updates`` more updates, and a chunk's summed statistics and finished episodes
        (``rollout.EpisodeStats``) where given."""
        if sums is None:
            return self._replace(updates=self.updates + n_updates)
        return RunningSums(self.updates + n_updates, {k: v + sums[k] for k, v in self.stats.items()},
                           self.ep_return + episodes.return_sum, self.ep_length + episodes.length_sum,
                           self.ep_count + episodes.count)


class Evaluation(NamedTuple):
    """One run's evaluation: its team return's mean, spread and range over the episodes, each agent's mean
    return, and the normalised return (None for an env without return bounds)."""
    team_return: float
    team_return_std: float
    team_return_min: float
    team_return_max: float
    agent_returns: dict[str, float]       # agent -> its mean return
    normalised_return: float | None

    def metric(self, normalised: bool) -> float:
        """The population's metric of this run: the normalised return, or the team return."""
        return self.normalised_return if normalised else self.team_return

    def row(self) -> dict:
        """The ``eval/...`` fields of a metrics.jsonl row (and of summary.json's per_run)."""
        row = {"eval/team_return": self.team_return, "eval/team_return_std": self.team_return_std,
               "eval/team_return_min": self.team_return_min, "eval/team_return_max": self.team_return_max,
               **{f"eval/return/{agent}": value for agent, value in self.agent_returns.items()}}
        if self.normalised_return is not None:
            row["eval/normalised_return"] = self.normalised_return
        return row


def evaluations(returns: np.ndarray, n_runs: int, agents, bounds) -> list[Evaluation]:
    """Each run's evaluation from its returns ``[P, episodes, n_agents]``."""
    team = returns.sum(axis=-1)                 # [P, episodes]
    out = []
    for i in range(n_runs):
        mean = float(team[i].mean())
        normalised = None if bounds is None else (mean - bounds[0]) / (bounds[1] - bounds[0])
        out.append(Evaluation(mean, float(team[i].std()), float(team[i].min()), float(team[i].max()),
                              {agent: float(returns[i, :, a].mean()) for a, agent in enumerate(agents)},
                              normalised))
    return out


def _scalars(row: dict) -> dict:
    """A metrics.jsonl row's values as TensorBoard gets them (its step is the event's)."""
    return {k: v for k, v in row.items() if k not in ("step", "update")}


def training_rows(acc: RunningSums, n_runs: int) -> list[dict]:
    """Each run's training row: its statistics' means over the updates since the last row, and its episodes."""
    rows = []
    n_upd = max(int(acc.updates), 1)
    for i in range(n_runs):
        row = {f"train/{k}": float(v[i] / n_upd) for k, v in acc.stats.items()}
        count = acc.ep_count[i]
        row["train/episodes"] = int(count)
        if count > 0:
            row["train/team_return"] = float(acc.ep_return[i].sum() / count)
            row["train/episode_length"] = float(acc.ep_length[i] / count)
        rows.append(row)
    return rows


class RunLogs:
    """The logs of a population's ``runs`` in ``out``, kept up to env step ``keep_step`` (a resume; -1:
    nothing kept; None: a fresh folder), under the config section ``log``; ``population`` (with external
    trackers) is what their runs carry."""

    def __init__(self, out: Path, runs, log, keep_step: int | None, population: Population | None = None):
        self.runs = runs
        self.jsonl = [JsonlWriter(out / r.name / "metrics.jsonl", keep_step) for r in runs]
        self.tensorboard_dir = out / "tensorboard"
        self.tensorboard: list[TensorBoardWriter] = []       # emptied for good if a write to it fails
        if log.tensorboard and "tensorboard" in log.trackers:
            self._on_tensorboard(lambda: self._open_tensorboard(keep_step))
        self.trackers = None
        if external_trackers(log) and population is not None:      # (the rows kept: for a tracker lacking them)
            history = ([read_jsonl(w.path) for w in self.jsonl] if keep_step is not None and keep_step >= 0
                       else [[] for _ in runs])
            members = [Member(r.name, r.seed, dict(r.hyper), dict(r.labels)) for r in runs]
            self.trackers = Trackers(log, population, members, history)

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
                self._on_tensorboard(lambda: self.tensorboard[i].scalars(step, _scalars(row)))
            rows.append(row)
        self._on_tensorboard(lambda: [tb.flush() for tb in self.tensorboard])
        if self.trackers is not None:
            self.trackers.log(step, rows)

    def _open_tensorboard(self, keep_step: int | None) -> None:
        """Each run's TensorBoard writer. On a resume (``keep_step``: the env step of its checkpoint) the new
        session drops what its event files hold past that step, and first gets the rows of metrics.jsonl they
        lack (those after a write to them failed: a full disk, TensorBoard off until now), so they hold every
        row once."""
        for run, jsonl in zip(self.runs, self.jsonl):
            folder = self.tensorboard_dir / run.name
            held = tensorboard_held_through(folder) if keep_step is not None else None
            self.tensorboard.append(TensorBoardWriter(folder, None if held is None else min(held, keep_step) + 1))
            if held is not None and held < keep_step:
                for row in read_jsonl(jsonl.path):           # (kept up to keep_step)
                    if row.get("step", -1) > held:
                        self.tensorboard[-1].scalars(row["step"], _scalars(row))

    def _on_tensorboard(self, call) -> None:
        """``call()``, a write to the TensorBoard event files. One that fails with an OSError (a full disk, a quota,
        a folder it may not write) warns once, as a failed tracker does, and stops TensorBoard for the rest of
        this population's run; metrics.jsonl, the checkpoints and the run go on (a resume sends TensorBoard
        the rows it lacks)."""
        try:
            call()
        except OSError as err:
            failed, self.tensorboard = self.tensorboard, []
            warn_stopped("tensorboard", err, self.tensorboard_dir)
            for writer in failed:            # their files closed; what they buffered is lost with the space
                try:
                    writer.close()
                except (OSError, ValueError):    # (ValueError: one closed already, by close())
                    pass

    def close(self) -> None:
        """metrics.jsonl and TensorBoard closed (the trackers stay open for ``finish_tracking``)."""
        for w in self.jsonl:
            w.close()
        self._on_tensorboard(lambda: [tb.close() for tb in self.tensorboard])
        self.tensorboard = []

    def finish_tracking(self, files=(), interrupted: bool = False) -> None:
        """The trackers' runs given ``files`` and closed (marked preempted / killed when ``interrupted``)."""
        if self.trackers is not None:
            self.trackers.finish(files, interrupted)
            self.trackers = None
