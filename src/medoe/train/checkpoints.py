"""A population's checkpoints and snapshots on disk: ``Checkpoints`` writes them (in the background, pruned to
``checkpoint.keep``) and loads the latest readable one on resume; ``load_checkpoint`` reads one for analysis.

A checkpoint holds the whole population state (parameters, optimiser, JAX environments, PRNG keys) and the
loop's running sums (``acc``), so a resume continues exactly where it left off.
"""

from __future__ import annotations

import copy
import sys
import warnings
from pathlib import Path
from typing import Any, Callable, NamedTuple

import jax
import numpy as np

from .. import __version__
from ..core.config import ConfigError, config_hash
from ..core.io import BackgroundWrites, CheckpointError, flatten_named, load_pytree, read_tree, save_pytree
from .config import TrainConfig, run_hashes
from .logs import RunningSums


class Carried(NamedTuple):
    """What a population carries from chunk to chunk, saved whole in every checkpoint: the updates done, the
    running sums since the last log row, and -- for a stop inside a chunk -- where that chunk ends and what
    its finished pieces have summed so far (the stepper's statistics [slots], numpy or on the device)."""
    update: int
    sums: RunningSums
    chunk_end: int | None = None
    chunk_sums: Any = None

    @property
    def inside_chunk(self) -> bool:
        return self.chunk_sums is not None

    def after(self, piece, chunk_end: int) -> "Carried":
        """What is carried after ``piece`` (``steppers.Advance``) of the chunk that ends at ``chunk_end``: its
        updates and sums added; before the chunk's last piece, its end and what its pieces have summed so far."""
        return Carried(self.update + piece.updates, self.sums.added(piece.updates, piece.sums, piece.episodes),
                       None if piece.last else chunk_end, piece.chunk_sums)


def _host_copy(tree):
    """``tree`` in host memory, as arrays of its own: ``np.array`` copies once, where ``device_get`` could
    return views (on a CPU) of device buffers that the next chunk, which donates them, overwrites."""
    return jax.tree_util.tree_map(np.array, tree)


class Checkpoints:
    """The checkpoints (``out/checkpoints/update-N.npz``) and snapshots (``out/snapshots/``) of one population
    of ``n_runs`` runs padded to ``padded`` slots, trained by ``stepper`` under ``cfg``; ``say`` prints a line;
    ``check_writer`` (where given) is called before each checkpoint and snapshot is taken: it raises if this
    process no longer writes the run folder (``io.FolderLock.check``)."""

    def __init__(self, out: Path, cfg: TrainConfig, stepper, n_runs: int, steps_per_update: int,
                 say: Callable[[str], None], check_writer: Callable[[], None] | None = None):
        self.out, self.cfg, self.stepper, self.say = out, cfg, stepper, say
        self.check_writer = check_writer or (lambda: None)
        self.n_runs, self.padded, self.steps_per_update = n_runs, stepper.padded, steps_per_update
        self.unreadable: list[str] = []           # checkpoints the last load_latest skipped
        self._background: BackgroundWrites | None = None
        self._hashes = run_hashes(cfg)            # the config hashes a checkpoint of this run may carry

    def accept_config(self, earlier: TrainConfig) -> None:
        """Also load checkpoints written under ``earlier``: the same run before it was extended."""
        self._hashes = self._hashes | run_hashes(earlier)

    def path(self, update: int) -> Path:
        return self.out / "checkpoints" / f"update-{update:09d}.npz"

    @property
    def writes(self) -> BackgroundWrites:
        if self._background is None:
            self._background = BackgroundWrites()
        return self._background

    def wait(self) -> None:
        self.writes.wait()

    def close(self) -> None:
        if self._background is not None:
            self._background.close()

    def save(self, carried: Carried, states) -> None:
        """Checkpoint ``carried.update`` (then the oldest beyond ``checkpoint.keep`` pruned), written in the
        background: the state is copied to host memory first (its device buffers are donated to the next chunk).
        A stop inside a chunk also keeps what its pieces have summed and where it ends."""
        self.check_writer()
        tree = {"state": _host_copy(states), "acc": copy.deepcopy(carried.sums)}
        meta = {"update": carried.update, "config_hash": config_hash(self.cfg), "version": __version__,
                **self.stepper.checkpoint_meta}
        if carried.inside_chunk:
            tree["carry"] = _host_copy(carried.chunk_sums)
            meta["chunk_end"] = int(carried.chunk_end)
        path, folder, keep = self.path(carried.update), self.out / "checkpoints", self.cfg.checkpoint.keep

        def write():
            save_pytree(path, tree, meta)
            for old in sorted(folder.glob("update-*.npz"))[:-keep]:
                old.unlink(missing_ok=True)
        self.writes.submit(write)

    def snapshot(self, update: int, states) -> None:
        """The acting parameters of every run (padded runs included) at ``update``: snapshots/update-N.npz
        (written in the background, as checkpoints)."""
        self.check_writer()
        path = self.out / "snapshots" / f"update-{update:09d}.npz"
        tree = {"actor": _host_copy(states.params["actor"])}
        meta = {"update": update, "step": update * self.steps_per_update, "config_hash": config_hash(self.cfg)}
        self.writes.submit(lambda: save_pytree(path, tree, meta))

    def load_latest(self, states, sums: RunningSums) -> tuple[Carried, Any] | None:
        """(what the population carried, its state) of the newest readable checkpoint, shaped as ``states`` and
        ``sums`` (numpy), or None; an unreadable one is named, set aside as ``.unreadable`` and skipped."""
        self.unreadable = []
        template = {"state": states, "acc": sums}
        for path in sorted((self.out / "checkpoints").glob("update-*.npz"), reverse=True):
            try:
                tree, meta = self._load_repadded(path, template)
                int(meta["update"])
                if "chunk_end" in meta:      # taken inside a chunk: its carried sums, shaped as acc's (and
                    carry = {k: np.zeros(self.padded, np.float32) for k in sums.stats}     # re-padded)
                    tree, _ = self._load_repadded(path, {**template, "carry": carry})
            except (CheckpointError, ValueError, KeyError, TypeError, OSError, EOFError) as err:
                self.unreadable.append(path.name)
                aside = path.with_name(path.name + ".unreadable")     # kept, but out of pruning's way
                print(f"skipping unreadable checkpoint {path}: {unreadable_reason(err, path)}; kept as "
                      f"{aside.name}", file=sys.stderr, flush=True)     # said whatever the progress mode
                try:
                    path.rename(aside)
                except OSError:
                    pass
                continue
            if meta.get("config_hash") not in self._hashes:
                raise ConfigError(f"{path} was written by a different config; resume with the run's own "
                                  f"config.yaml")
            inside = "chunk_end" in meta
            return Carried(int(meta["update"]), tree["acc"], int(meta["chunk_end"]) if inside else None,
                           tree["carry"] if inside else None), tree["state"]
        return None

    def _load_repadded(self, path: Path, template):
        """``load_pytree``; a checkpoint whose population was padded to another number of slots (written before
        blocks, or with another ``block_size``) is loaded as it is and re-padded: its real runs come first,
        the padding copies after them, in either layout."""
        try:
            return load_pytree(path, template)
        except CheckpointError as err:
            try:
                with np.load(path, allow_pickle=False) as data:
                    key = next(k for k in flatten_named(template) if k.startswith("state/"))
                    slots = data[key].shape[0] if key in data.files and data[key].ndim else None
            except Exception:                # unreadable: the original error says why
                raise err from None
            if slots is None or slots == self.padded or slots < self.n_runs:
                raise
        with_slots = lambda n: (lambda x: np.zeros((n,) + x.shape[1:], x.dtype) if np.ndim(x) else x)  # noqa: E731
        tree, meta = load_pytree(path, jax.tree_util.tree_map(with_slots(slots), template))
        extra = self.padded - self.n_runs
        tree = jax.tree_util.tree_map(
            lambda x: np.concatenate([x[:self.n_runs]] + [x[self.n_runs - 1:self.n_runs]] * extra) if np.ndim(x) else x,
            tree)
        self.say(f"{path.name}: its population was padded to {slots} slots, now {self.padded} "
                 f"(batching {getattr(self.stepper, 'batching', '?')}); re-padded. The runs continue from it "
                 f"exactly, but their later updates are computed by this code's program, so they match an "
                 f"uninterrupted run of the old code only to float rounding")
        return tree, meta


def unreadable_reason(err: BaseException, path: Path | None = None, limit: int = 160) -> str:
    """Why a file could not be read, in one short line: the underlying exception's type and the start of its
    message (a damaged npz can make numpy quote kilobytes of the file's raw bytes), the path not repeated."""
    cause = err.__context__ if isinstance(err, CheckpointError) and err.__context__ is not None else err
    text = str(err) if cause is err else str(cause)
    if path is not None:
        text = text.replace(f"{path}: ", "", 1).replace(str(path), path.name)
    text = " ".join("".join(c if c.isprintable() else " " for c in text).split())
    if len(text) > limit:
        text = text[:limit - 3].rstrip() + "..."
    return f"{type(cause).__name__}: {text}" if text else type(cause).__name__


def load_checkpoint(run_dir: str | Path, update: int | None = None) -> tuple[int, dict]:
    """(update, state) of a run directory's latest (or given) checkpoint, as numpy arrays with a leading run
    axis (padded runs included; population.json says which are real). A folder without one is a ConfigError
    naming what is missing and what to do (the CLI's one line)."""
    folder = Path(run_dir) / "checkpoints"
    found = sorted(folder.glob("update-*.npz"))
    paths = found if update is None else [p for p in found if p.name == f"update-{update:09d}.npz"]
    if not paths:
        if found:                                # others there: the updates it holds
            held = ", ".join(str(int(p.stem.split("-")[1])) for p in found)
            raise ConfigError(f"{folder}: no checkpoint at update {update}; it holds updates {held}")
        what = "is gone" if not folder.is_dir() else "holds no update-*.npz"
        raise ConfigError(f"{run_dir}: no checkpoint to load ({folder} {what}; a run's weights are kept only "
                          f"there); train it again with: medoe train --resume {run_dir} (it starts from step 0)")
    damaged = []
    for path in reversed(paths):                # the newest readable one; a damaged one is named, never used
        try:
            tree = read_tree(path)[0]
        except Exception as err:                # noqa: BLE001  (zipfile, numpy and OS errors alike)
            damaged.append(f"{path.name} ({unreadable_reason(err, path)})")
            continue
        if damaged:
            warnings.warn(f"{folder}: skipped the damaged checkpoint(s) {', '.join(damaged)}; using {path.name}",
                          stacklevel=2)
        return int(path.stem.split("-")[1]), tree
    raise ConfigError(f"{folder}: every checkpoint is damaged: {'; '.join(damaged)}")


__all__ = ["Carried", "Checkpoints", "load_checkpoint", "unreadable_reason"]
