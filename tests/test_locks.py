"""Folder locks on flock: one writer among processes that race for a folder, freed at once by kill -9."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

RACER = r"""
import os, sys, time
from pathlib import Path

import pytest
from medoe.core.io import FolderBusy, folder_lock
folder, signals, index, n = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3], int(sys.argv[4])
(signals / f"ready-{index}").touch()
deadline = time.monotonic() + 240
while not (signals / "go").exists():
    if time.monotonic() > deadline:
        sys.exit("racer: no go signal within 240 s")
    time.sleep(0.0005)
try:
    with folder_lock(folder, "run folder"):
        (folder / f"written-by-{os.getpid()}").write_text("once")
        deadline = time.time() + 30
        while len(list(signals.glob("tried-*"))) < n - 1 and time.time() < deadline:
            time.sleep(0.005)      # hold it until every other racer has tried
    print("trained")
except FolderBusy as err:
    print(f"medoe: error: {err}")
    (signals / f"tried-{index}").touch()
    sys.exit(2)
"""


def _wait_for(ready, what: str, procs: list[subprocess.Popen], timeout: float = 240) -> None:
    """Poll ``ready()`` until it holds; fails the test at once, naming ``what`` and the processes' output, if
    one of ``procs`` ends first or ``timeout`` seconds pass (a deadline for a hang, never a measurement)."""
    deadline = time.monotonic() + timeout
    while not ready():
        ended = [p for p in procs if p.poll() is not None]
        if ended or time.monotonic() > deadline:
            for p in procs:
                if p.poll() is None:
                    p.kill()
            outputs = [p.communicate() if p.stdout or p.stderr else (None, None) for p in procs]
            why = (f"pid {ended[0].pid} exited with {ended[0].returncode} first" if ended
                   else f"not within {timeout:g} s")
            pytest.fail(f"{what}: {why}; outputs (stdout, stderr): {outputs}")
        time.sleep(0.005)


def _race(tmp_path: Path, n: int = 8) -> tuple[Path, list[subprocess.Popen]]:
    folder, signals = tmp_path / "run", tmp_path / "signals"
    signals.mkdir()
    procs = [subprocess.Popen([sys.executable, "-c", RACER, str(folder), str(signals), str(i), str(n)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(n)]
    _wait_for(lambda: len(list(signals.glob("ready-*"))) == n, f"all {n} racers ready", procs)
    (signals / "go").touch()                    # every racer imported and waiting: all start at once
    return folder, procs


def test_eight_processes_racing_for_a_folder_leave_exactly_one_writer(tmp_path):
    folder, procs = _race(tmp_path)
    results = [(p.wait(timeout=120), p.stdout.read(), p.stderr.read(), p.pid) for p in procs]
    winners = [r for r in results if r[0] == 0]
    losers = [r for r in results if r[0] != 0]
    assert len(winners) == 1 and winners[0][1].strip() == "trained", results
    holder = winners[0][3]
    line = (f"medoe: error: run folder {folder} is in use by another medoe process (host {socket.gethostname()}, "
            f"pid {holder}, since ")
    assert len(losers) == 7 and all(code == 2 and out.count("\n") == 1 and out.startswith(line) and not err
                                    for code, out, err, _ in losers), losers
    assert sorted(p.name for p in folder.iterdir()) == [f"written-by-{holder}"]     # written once; lock gone


def test_a_holder_killed_with_kill_9_frees_the_lock_at_once(tmp_path):
    from medoe.core.io import folder_lock
    folder, flag = tmp_path / "run", tmp_path / "held"
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom pathlib import Path\n"
                               "from medoe.core.io import folder_lock\n"
                               "with folder_lock(sys.argv[1]):\n    Path(sys.argv[2]).touch()\n    time.sleep(300)\n",
                               str(folder), str(flag)])
    _wait_for(flag.exists, "the holder holding the lock", [holder])
    assert json.loads((folder / ".lock").read_text())["pid"] == holder.pid
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    def no_waiting(seconds):
        raise AssertionError(f"the lock waited ({seconds} s)")
    import medoe.core.io as io_module
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(io_module.time, "sleep", no_waiting)   # no waiting, no pid heuristics: the kernel released it
        with folder_lock(folder) as lock:
            assert lock.held and json.loads((folder / ".lock").read_text())["pid"] == os.getpid()
    assert not (folder / ".lock").exists()


FENCED = r"""
import sys, time
from pathlib import Path

import pytest
from medoe.core.io import FolderLost, atomic_write, folder_lock, set_lock_owner
folder, me, signals = Path(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
set_lock_owner("ray-task:job-1")             # both attempts work for the same job
lock = folder_lock(folder, "run folder").acquire()
(signals / f"holding-{me}").touch()
try:
    for i in range(400):
        lock.check()                         # before every write, as the trainer checks before a checkpoint
        atomic_write(folder / "result.txt", f"{me} {i}".encode())
        with open(signals / f"writes-{me}", "a") as f:
            f.write(f"{time.time()}\n")
        if me == "second" and i == 20:
            break
        time.sleep(0.02)
except FolderLost as err:
    print(f"medoe: error: {err}")
    sys.exit(3)
lock.release()
"""


def test_a_same_job_takeover_leaves_exactly_one_writer(tmp_path):
    """A retry of the same job takes a live holder's folder over: the first attempt stops at its next write,
    in one line, and every write after the takeover is the second's."""
    folder, signals = tmp_path / "run", tmp_path / "signals"
    signals.mkdir()
    first = subprocess.Popen([sys.executable, "-c", FENCED, str(folder), "first", str(signals)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for((signals / "writes-first").exists, "the first attempt's first write", [first])
    second = subprocess.run([sys.executable, "-c", FENCED, str(folder), "second", str(signals)],
                            capture_output=True, text=True, timeout=120)
    assert second.returncode == 0 and "taking over the lock left by pid" in second.stderr, second
    out = first.communicate(timeout=120)[0]
    assert first.returncode == 3 and out.count("\n") == 1, out
    assert out.startswith(f"medoe: error: run folder {folder}: taken over by pid ")
    assert "this process stops without writing more" in out
    assert (folder / "result.txt").read_text() == "second 20"            # the last write is the second's
    firsts = [float(t) for t in (signals / "writes-first").read_text().split()]
    seconds = [float(t) for t in (signals / "writes-second").read_text().split()]
    assert sum(t > seconds[0] for t in firsts) <= 1      # at most the one write already past its check


def test_without_flock_the_lock_file_fallback_refuses_a_second_writer_and_takes_a_dead_ones(tmp_path, monkeypatch,
                                                                                            capsys):
    import errno
    import fcntl
    from medoe.core.io import FolderBusy, folder_lock

    def no_flock(fd, op):
        raise OSError(errno.ENOLCK, "No locks available")
    monkeypatch.setattr(fcntl, "flock", no_flock)
    folder = tmp_path / "run"
    first = folder_lock(folder, "run folder").acquire()
    assert "no flock on this file system" in capsys.readouterr().err
    with pytest.raises(FolderBusy, match=f"in use by another medoe process \\(host {socket.gethostname()}, "
                                         f"pid {os.getpid()}"):
        folder_lock(folder, "run folder").acquire()
    first.release()
    assert not (folder / ".lock").exists() and not (folder / ".lock.held").exists()
    (folder / ".lock.held").write_text(json.dumps({"host": socket.gethostname(), "pid": 2**22 + 7, "started": 0}))
    taken = folder_lock(folder, "run folder").acquire()                 # a dead pid's lock: taken over
    assert "that process is gone" in capsys.readouterr().err and taken.held
    taken.release()
