"""Files the project writes: atomically (temporary file, fsync, rename), so a kill never leaves half a file.

* ``atomic_write`` / ``write_json`` / ``write_text`` for any file;
* ``save_pytree`` / ``load_pytree``: a pytree of arrays as one ``.npz`` keyed by tree path, with a JSON
  metadata record; loading checks the saved structure, shapes and dtypes against a template.
* ``JsonlWriter``: an append-only metrics log that, on resume, drops the rows after a given step and
  any torn last line;
* ``folder_lock``: one writer per folder (a run folder, a zoo stage, a tune folder), by ``flock`` on a lock
  file naming the holder's host and pid (the kernel frees it when the holder dies); a lock-file fallback
  where the file system has no flock.

Files come out as ``open`` makes them: mode 0o666 less the umask (0644 under umask 022, 0640 under 027), or
as the folder's default ACL says, so a zoo or results folder on a shared file system is readable by whoever
the user's umask lets read it.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import secrets
import socket
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .config import ConfigError


class WriteError(OSError):
    """A file could not be written (a full disk, a quota, an I/O error): its message names the file and the
    system's error; what was written before it is whole (every write is atomic), and the same command resumes
    once the cause is gone."""

    def __init__(self, path: str | Path, err: OSError):
        super().__init__(err.errno, f"cannot write {path}: {err.strerror or err}", str(path))

    def __str__(self) -> str:
        return self.strerror


def _create_temp(path: Path) -> tuple[int, str]:
    """A new, uniquely named file beside ``path``, open for writing. Created with mode 0o666 for the kernel
    to apply the umask (or the folder's default ACL) to, as ``open`` does: ``tempfile.mkstemp`` would give
    0600, which the rename into place keeps."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(4)}.tmp"
        try:
            return os.open(tmp, flags, 0o666), str(tmp)
        except FileExistsError:
            continue
    raise FileExistsError(f"{path.parent}: no free temporary name for {path.name}")


def atomic_write(path: str | Path, data: bytes) -> None:
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def _fsync_dir(folder: Path) -> None:
    try:
        dir_fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:
        pass


@contextlib.contextmanager
def atomic_output(path: str | Path):
    """A temporary path beside ``path`` to write ``path``'s content into (``atomic_write``; or another program:
    ffmpeg), made with mode 0o666 less the umask; on success it is synced, renamed into place and the rename made
    durable, on any error removed."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = _create_temp(path)
        os.close(fd)
    except OSError as err:
        raise (err if isinstance(err, WriteError) else WriteError(path, err)) from err
    try:
        yield Path(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException as err:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(err, OSError) and not isinstance(err, WriteError):   # a full disk, say: named, one line
            raise WriteError(path, err) from err
        raise
    _fsync_dir(path.parent)     # make the rename itself durable


def write_text(path: str | Path, text: str) -> None:
    atomic_write(path, text.encode())


def write_json(path: str | Path, obj: Any) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def _path_key(path) -> str:
    return "/".join(str(getattr(p, "key", getattr(p, "idx", getattr(p, "name", p)))) for p in path)


def flatten_named(tree: Any) -> dict[str, np.ndarray]:
    import jax                       # (here: a lock or a JSON file needs no JAX)
    leaves, _ = jax.tree_util.tree_flatten_with_path(tree)
    return {_path_key(path) or "<root>": np.asarray(leaf) for path, leaf in leaves}


def save_pytree(path: str | Path, tree: Any, meta: dict | None = None) -> None:
    """``tree``'s arrays by name (``flatten_named``) and ``meta`` in an .npz, written atomically and streamed to
    the file: no second copy of the arrays in memory (a QMIX replay ring is gigabytes)."""
    arrays = flatten_named(tree)
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, __meta__=np.frombuffer(json.dumps(meta or {}).encode(), dtype=np.uint8), **arrays)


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
    import jax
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
        try:
            self._file.write(json.dumps(row) + "\n")
            self._file.flush()
        except OSError as err:       # (a resume drops a torn last line)
            raise WriteError(self.path, err) from err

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


# ---- one writer per folder ------------------------------------------------------------------------------------
LOCK_FILE = ".lock"
_lock_owner: str | None = None


class FolderBusy(ConfigError):
    """Another process writes the folder (its lock file names the host and pid)."""


class FolderLost(ConfigError):
    """This process held the folder's lock, and a retry of the same job took it over: it must write no more."""


def set_lock_owner(token: str | None) -> None:
    """Name the job this process works for (a Ray task's id): a lock left by the same job on another node
    (a retry after its worker died) is taken over, as a dead pid's on this host is."""
    global _lock_owner
    _lock_owner = token


def _process_start(pid: int) -> str | None:
    """The process's start time (Linux: /proc/PID/stat), telling a live holder from a reused pid; None where
    unknown. A zombie (killed, not yet reaped) counts as gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return "zombie" if fields[0] == "Z" else fields[19]


def _holder_gone(info: dict) -> bool:
    """True when the lock's holder certainly no longer runs: a dead (or reused) pid on this host, or a retry of
    the same job."""
    if _lock_owner is not None and info.get("owner") == _lock_owner:
        return True
    if info.get("host") != socket.gethostname() or not isinstance(info.get("pid"), int):
        return False
    pid = info["pid"]
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:          # alive, another user's
        pass
    start = _process_start(pid)
    return start == "zombie" or (start is not None and info.get("pid_start") not in (None, start))


def _parse_lock(text: str) -> dict:
    try:
        info = json.loads(text)
    except ValueError:
        return {}
    return info if isinstance(info, dict) else {}


def _read_lock(lock: Path) -> dict:
    """The lock's record ({} if unreadable); FileNotFoundError if there is none."""
    try:
        return _parse_lock(lock.read_text())
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError):
        return {}


def _busy(folder: Path, what: str, lock: Path, info: dict) -> FolderBusy:
    if not info.get("host"):
        who = "an unknown process (its lock file is unreadable)"
    else:
        since = info.get("started")
        since = (time.strftime(", since %Y-%m-%d %H:%M:%S", time.localtime(since))
                 if isinstance(since, (int, float)) else "")
        who = f"another medoe process (host {info['host']}, pid {info.get('pid')}{since})"
    return FolderBusy(f"{what} {folder} is in use by {who}; wait for it to end, or if that process is gone, remove "
                      f"{lock}")


_warned_no_flock: list[str] = []


class FolderLock:
    """``folder/name`` locked with ``fcntl.flock`` (the kernel releases it when its holder dies, kill -9
    included), holding the holder's identity (JSON: host, pid, its start time, when, what, a token) for the
    refusal's message. On a file system without flock it falls back to ``_LinkLock`` (on ``NAME.held``) and warns
    once. The file is removed on ``release``; an acquirer that locked a file removed meanwhile tries again.
    Fenced: every acquire writes the holder's token to ``NAME.fence``; a same-job takeover (a Ray retry beside
    a first attempt still alive) writes its own, and the earlier holder's ``check`` before each write stops it
    (``FolderLost``), so the folder has one writer."""

    def __init__(self, folder: str | Path, what: str = "run folder", name: str = LOCK_FILE):
        self.folder, self.what = Path(folder), what
        self.path = self.folder / name
        self.fence = self.folder / f"{name}.fence"
        self.token = secrets.token_hex(8)
        self.held, self._fd, self._fallback = False, None, None

    def _write_fence(self) -> None:
        """The fencing token: the holder's token, written on every acquire (a takeover included); the writer
        whose token it is not has lost the folder (``check``)."""
        atomic_write(self.fence, json.dumps({"token": self.token, "host": socket.gethostname(),
                                             "pid": os.getpid(), "since": time.time()}).encode())

    def check(self) -> None:
        """Before a checkpoint, a record or a zoo write: stop (``FolderLost``, one line) if another process of
        the same job has taken the folder over since this one acquired it."""
        if not self.held:
            return
        try:
            fence = _parse_lock(self.fence.read_text())
        except (OSError, UnicodeDecodeError):
            fence = {"token": "(removed: its new writer has finished)"}   # this holder wrote one at acquire
        if fence.get("token") != self.token:
            raise FolderLost(f"{self.what} {self.folder}: taken over by pid {fence.get('pid')} on "
                             f"{fence.get('host')} (a retry of the same job); this process stops without writing "
                             f"more")

    def _body(self) -> bytes:
        return json.dumps({"host": socket.gethostname(), "pid": os.getpid(),
                           "pid_start": _process_start(os.getpid()), "started": time.time(), "what": self.what,
                           "owner": _lock_owner, "token": self.token}).encode()

    def acquire(self) -> "FolderLock":
        import fcntl
        self.folder.mkdir(parents=True, exist_ok=True)
        for _ in range(20):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                info = {}
                for _ in range(20):              # (a holder that has just locked writes who it is at once)
                    info = _parse_lock(os.pread(fd, 65536, 0).decode(errors="replace"))
                    if info:
                        break
                    time.sleep(0.01)
                os.close(fd)
                if _lock_owner is not None and info.get("owner") == _lock_owner:
                    print(f"medoe: {self.what} {self.folder}: taking over the lock left by pid {info.get('pid')} on "
                          f"{info.get('host')} (a retry of the same job, {_lock_owner})", file=sys.stderr, flush=True)
                    self.held = True                 # its holder was this job's earlier attempt, on a lost node
                    self._write_fence()              # which stops at its next write (``check``)
                    return self
                raise _busy(self.folder, self.what, self.path, info) from None
            except OSError as err:           # no flock on this file system: the link-based lock
                os.close(fd)
                if str(self.folder) not in _warned_no_flock:
                    _warned_no_flock.append(str(self.folder))
                    print(f"medoe: warning: {self.path}: no flock on this file system ({err.strerror}); using a "
                          f"lock file checked by host and pid instead", file=sys.stderr, flush=True)
                # (a file of its own: every flock attempt creates an empty .lock, which is not a link lock)
                self._fallback = _LinkLock(self.folder, self.what, f"{self.path.name}.held").acquire()
                self.held = True
                self._write_fence()
                return self
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:                     # released and removed between our open and our lock: again
                os.close(fd)
                continue
            left = _parse_lock(os.pread(fd, 65536, 0).decode(errors="replace"))
            if left.get("pid") not in (None, os.getpid()) or left.get("host") not in (None, socket.gethostname()):
                print(f"medoe: {self.what} {self.folder}: taking over the lock left by pid {left.get('pid')} on "
                      f"{left.get('host')} (that process is gone)", file=sys.stderr, flush=True)
            body = self._body()
            os.ftruncate(fd, 0)
            os.pwrite(fd, body, 0)
            self._fd, self.held = fd, True
            self._write_fence()
            return self
        raise _busy(self.folder, self.what, self.path, {})

    def release(self) -> None:
        if not self.held:
            return
        self.held = False
        try:
            if _parse_lock(self.fence.read_text()).get("token") == self.token:
                self.fence.unlink(missing_ok=True)     # ours: no writer is left to fence off
        except (OSError, UnicodeDecodeError):
            pass
        if self._fallback is not None:
            self._fallback.release()
            self._fallback = None
            try:                                       # the empty file the flock attempts made: no lock here
                if self.path.stat().st_size == 0:
                    self.path.unlink()
            except OSError:
                pass
            return
        if self._fd is not None:
            try:
                self.path.unlink(missing_ok=True)      # still ours: we hold its lock
            finally:
                os.close(self._fd)                     # (closing releases the lock)
                self._fd = None

    def __enter__(self) -> "FolderLock":
        return self.acquire()

    def __exit__(self, *exc) -> bool:
        self.release()
        return False

    def __del__(self):
        if getattr(self, "_fd", None) is not None:
            self.release()


class _LinkLock:
    """The lock of a file system without ``flock``: the lock file made atomically (written aside, then
    hard-linked into place, which fails if one exists; O_EXCL where links are not supported), taken over when
    its holder is gone (a dead pid on this host, a retry of the same job), removed on ``release`` if it is
    still this one."""

    def __init__(self, folder: str | Path, what: str = "run folder", name: str = LOCK_FILE):
        self.folder, self.what = Path(folder), what
        self.path = self.folder / name
        self.token = secrets.token_hex(8)
        self.held = False

    def _create(self, body: bytes) -> bool:
        aside = self.path.with_name(f"{self.path.name}.{self.token}.new")
        fd = os.open(aside, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(body)
                f.flush()
                os.fsync(f.fileno())
            try:
                os.link(aside, self.path)
                return True
            except FileExistsError:
                return False
            except OSError:          # no hard links here: O_EXCL (a reader may briefly see it empty)
                pass
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            except FileExistsError:
                return False
            with os.fdopen(fd, "wb") as f:
                f.write(body)
                f.flush()
                os.fsync(f.fileno())
            return True
        finally:
            aside.unlink(missing_ok=True)

    def _set_aside(self, text: str) -> None:
        """Remove a stale lock whose content was ``text``, unless it changed meanwhile (then put it back)."""
        aside = self.path.with_name(f"{self.path.name}.{self.token}.stale")
        try:
            os.rename(self.path, aside)
        except FileNotFoundError:
            return
        try:
            if aside.read_text() != text:
                try:
                    os.link(aside, self.path)
                except OSError:
                    pass
        finally:
            aside.unlink(missing_ok=True)

    def acquire(self) -> "FolderLock":
        self.folder.mkdir(parents=True, exist_ok=True)
        body = json.dumps({"host": socket.gethostname(), "pid": os.getpid(), "pid_start": _process_start(os.getpid()),
                           "started": time.time(), "what": self.what, "owner": _lock_owner,
                           "token": self.token}).encode()
        for _ in range(5):
            if self._create(body):
                self.held = True
                return self
            try:
                text = self.path.read_text()
            except FileNotFoundError:        # released meanwhile: try again
                continue
            except (OSError, UnicodeDecodeError):
                text = ""
            info = _parse_lock(text)
            if not _holder_gone(info):
                raise _busy(self.folder, self.what, self.path, info)
            retried = _lock_owner is not None and info.get("owner") == _lock_owner
            how = f"a retry of the same job, {_lock_owner}" if retried else "that process is gone"
            print(f"medoe: {self.what} {self.folder}: taking over the lock left by pid {info.get('pid')} on "
                  f"{info.get('host')} ({how})", file=sys.stderr, flush=True)
            self._set_aside(text)
        try:
            info = _read_lock(self.path)
        except FileNotFoundError:
            info = {}
        raise _busy(self.folder, self.what, self.path, info)

    def release(self) -> None:
        if not self.held:
            return
        self.held = False
        try:
            info = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return
        if isinstance(info, dict) and info.get("token") == self.token:
            self.path.unlink(missing_ok=True)



def folder_lock(folder: str | Path, what: str = "run folder", name: str = LOCK_FILE) -> FolderLock:
    """``with folder_lock(folder, what):`` -- the block is the folder's only writer: a second process is
    refused with one line naming the folder and the holder's host and pid (``FolderBusy``, a ``ConfigError``).
    The lock is released when the block ends, by an exception or Ctrl-C too, and by the kernel when its
    holder dies (kill -9): the next writer takes it at once, saying on stderr whose lock file it found."""
    return FolderLock(folder, what, name)


class BackgroundWrites:
    """Files written by one background thread, one at a time, in order, so that a trainer's device goes on
    computing while its checkpoints and snapshots reach the disk (on a GPU, writing a 48-run checkpoint (90 MB)
    would otherwise idle the device for about half a second: benchmarks/README.md, "The GPU check").

    ``submit(fn)`` waits for the write before it (so at most one is in flight and files appear in order), then
    starts ``fn`` in the thread; ``wait()`` returns when the last one is on disk and re-raises its error;
    ``close()`` waits and stops the thread. Every write is atomic (``write_bytes``), so a process killed while
    one is in flight leaves the previous file whole. What ``fn`` writes must be the caller's own copy: the
    trainer copies its device state to host memory before it submits."""

    def __init__(self):
        self._pool = None
        self._pending = None

    def submit(self, fn) -> None:
        self.wait()
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="medoe-writes")
        self._pending = self._pool.submit(fn)

    def wait(self) -> None:
        pending, self._pending = self._pending, None
        if pending is not None:
            pending.result()

    def close(self) -> None:
        try:
            self.wait()
        finally:
            if self._pool is not None:
                self._pool.shutdown(wait=True)
                self._pool = None
