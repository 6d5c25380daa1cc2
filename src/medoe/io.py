"""Files the project writes: atomically (temporary file, fsync, rename), so a kill never leaves half a file.

* ``atomic_write`` / ``write_json`` / ``write_text`` for any file;
* ``save_pytree`` / ``load_pytree``: a pytree of arrays as one ``.npz`` keyed by tree path, with a JSON
  metadata record; loading checks the saved structure, shapes and dtypes against a template.
* ``JsonlWriter``: an append-only metrics log that, on resume, drops the rows after a given step and
  any torn last line.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterable

import jax
import numpy as np


def atomic_write(path: str | Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:   # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:
        pass


def write_text(path: str | Path, text: str) -> None:
    atomic_write(path, text.encode())


def write_json(path: str | Path, obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def _path_key(path) -> str:
    return "/".join(str(getattr(p, "key", getattr(p, "idx", getattr(p, "name", p)))) for p in path)


def flatten_named(tree: Any) -> dict[str, np.ndarray]:
    leaves, _ = jax.tree_util.tree_flatten_with_path(tree)
    return {_path_key(path) or "<root>": np.asarray(leaf) for path, leaf in leaves}


def save_pytree(path: str | Path, tree: Any, meta: dict | None = None) -> None:
    arrays = flatten_named(tree)
    buf = io.BytesIO()
    np.savez(buf, __meta__=np.frombuffer(json.dumps(meta or {}).encode(), dtype=np.uint8), **arrays)
    atomic_write(path, buf.getvalue())


class CheckpointError(RuntimeError):
    pass


def load_pytree(path: str | Path, template: Any) -> tuple[Any, dict]:
    """Load arrays saved by ``save_pytree`` into the structure of ``template`` (shapes and dtypes must match)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            stored = {k: data[k] for k in data.files}
    except Exception as err:   # truncated or not an npz
        raise CheckpointError(f"{path}: cannot be read ({err})") from None
    meta = json.loads(bytes(stored.pop("__meta__")).decode()) if "__meta__" in stored else {}
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    out = []
    for p, leaf in leaves:
        key = _path_key(p) or "<root>"
        if key not in stored:
            raise CheckpointError(f"{path}: missing array {key!r}")
        arr = stored[key]
        ref = np.asarray(leaf)
        if arr.shape != ref.shape or arr.dtype != ref.dtype:
            raise CheckpointError(f"{path}: {key!r} has shape {arr.shape} {arr.dtype}, expected "
                                  f"{ref.shape} {ref.dtype}")
        out.append(arr)
    return jax.tree_util.tree_unflatten(treedef, out), meta


class JsonlWriter:
    """One JSON object per line, flushed after every write."""

    def __init__(self, path: str | Path, keep_up_to_step: int | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if keep_up_to_step is None:
            self.path.write_text("")
        else:
            self._truncate(keep_up_to_step)
        self._file = open(self.path, "a")

    def _truncate(self, step: int) -> None:
        kept = []
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:    # a line torn by a kill
                    break
                if row.get("step", -1) <= step:
                    kept.append(line)
        write_text(self.path, "".join(line + "\n" for line in kept))

    def write(self, row: dict) -> None:
        self._file.write(json.dumps(row) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_jsonl(path: str | Path) -> list[dict]:
    rows = []
    for line in Path(path).read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return rows


def write_rows(path: str | Path, rows: Iterable[dict]) -> None:
    write_text(path, "".join(json.dumps(r) + "\n" for r in rows))


def unflatten(flat: dict[str, Any]) -> dict:
    """Nested dicts from keys joined by "/" (``flatten_named``'s inverse, list indices as string keys)."""
    tree: dict = {}
    for key, value in flat.items():
        node = tree
        *parents, leaf = key.split("/")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tree


def read_tree(path: str | Path) -> tuple[dict, dict]:
    """(nested dict of arrays, meta) of a file written by ``save_pytree``, without a template: keys split at
    "/" into nested dicts (list indices stay string keys)."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(bytes(arrays.pop("__meta__")).decode()) if "__meta__" in arrays else {}
    tree = unflatten(arrays)
    return tree, meta


def save_figure(fig, path: str | Path, dpi: int = 110) -> None:
    """A matplotlib figure as a PNG at ``path``, written atomically; the figure is closed."""
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    atomic_write(path, buf.getvalue())
