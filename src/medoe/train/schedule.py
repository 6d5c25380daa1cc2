"""A population's schedule, in updates: how many updates it trains, the periods of evaluation, checkpoints,
snapshots and log rows, where each chunk of updates ends and what falls due at its end (``Schedule``)."""

from __future__ import annotations

import math
from typing import NamedTuple


def next_multiple(update: int, period: int) -> int:
    """The first multiple of ``period`` after ``update``."""
    return (update // period + 1) * period


class Due(NamedTuple):
    """What falls due at the end of a chunk: the last update (``done``: everything falls due), a log row of
    the training statistics, an evaluation, a snapshot, a checkpoint."""
    done: bool
    log: bool
    evaluation: bool
    snapshot: bool
    checkpoint: bool


class Schedule(NamedTuple):
    """The updates of a population (``steps_per_update`` env steps each; ``total_updates`` in all) and its
    periods in updates: evaluation, checkpoints, snapshots (None: no snapshots) and log rows; a chunk lasts at
    most ``max_chunk`` updates (``log.max_chunk_updates``)."""
    steps_per_update: int
    total_updates: int
    eval_every: int
    ckpt_every: int
    snapshot_every: int | None
    log_every: int
    max_chunk: int

    @classmethod
    def of(cls, cfg, steps_per_update: int) -> "Schedule":
        """The schedule of ``cfg`` (a ``TrainConfig``) for an algorithm of ``steps_per_update`` env steps per
        update: a period given in env steps is rounded up to whole updates (none given: once, at the end)."""
        total_updates = math.ceil(cfg.total_steps / steps_per_update)

        def period(steps):
            return total_updates if not steps else max(1, math.ceil(steps / steps_per_update))
        snapshots = cfg.checkpoint.snapshots
        return cls(steps_per_update, total_updates, eval_every=period(cfg.eval.period),
                   ckpt_every=period(cfg.checkpoint.period),
                   snapshot_every=max(1, total_updates // snapshots) if snapshots else None,
                   log_every=period(cfg.log.period if cfg.log.period is not None else cfg.eval.period),
                   max_chunk=cfg.log.max_chunk_updates)

    def chunk_end(self, update: int) -> int:
        """Where the chunk from ``update`` ends: at the next evaluation, checkpoint, snapshot or log row, after at
        most ``max_chunk`` updates, at the last update."""
        return min(self.total_updates, update + self.max_chunk, next_multiple(update, self.eval_every),
                   next_multiple(update, self.ckpt_every),
                   next_multiple(update, self.snapshot_every or self.total_updates),
                   next_multiple(update, self.log_every))

    def due(self, update: int) -> Due:
        """What falls due at ``update``, a chunk's end."""
        done = update == self.total_updates
        return Due(done, update % self.log_every == 0 or done, update % self.eval_every == 0 or done,
                   bool(self.snapshot_every) and (update % self.snapshot_every == 0 or done),
                   update % self.ckpt_every == 0 or done)

    def length_note(self, total_steps: int) -> str | None:
        """What is said before training when ``total_steps`` is not a whole number of updates (else None)."""
        spu, total = self.steps_per_update, self.total_updates
        if total * spu == total_steps:
            return None
        return (f"total_steps={total_steps:,} is not a whole number of updates of {spu:,} env steps: each run "
                f"trains {total:,} updates = {total * spu:,} steps")


__all__ = ["Due", "Schedule", "next_multiple"]
