"""A full disk: a write that fails leaves the previous files whole, ends the run with one line naming the file
and the error, and the same command resumes once there is space. ENOSPC is injected at the atomic writer
(``core.io``'s rename into place) for the files named; every file medoe writes goes through that writer.
TensorBoard's event files, which tensorboardX writes, are on a disk of a few bytes (``_SmallDisk``): TensorBoard
warns once and stops, as a tracker does, the run goes on, and a resume sends TensorBoard what it lost."""

import errno
import io
import os
import re
import struct
import types
from pathlib import Path

import pytest
import tensorboardX.record_writer as record_writer
from tensorboardX.proto import event_pb2

import medoe.core.io as io_mod
from medoe.cli import main
from medoe.core.io import read_jsonl
from medoe.train.checkpoints import load_checkpoint

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["seeds=2", "total_steps=16000", "eval.period=4000", "eval.episodes=10", "checkpoint.period=4000",
         "log.tensorboard=false", "--progress", "off"]


def _disk_full_for(monkeypatch, match):
    """Every atomic write whose target's name satisfies ``match`` fails as a full disk does."""
    real = os

    def replace(src, dst):
        if match(Path(dst)):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real.replace(src, dst)
    names = {k: getattr(real, k) for k in dir(real) if not k.startswith("__")}
    monkeypatch.setattr(io_mod, "os", types.SimpleNamespace(**{**names, "replace": replace}))


def test_a_full_disk_ends_the_run_in_one_line_keeps_what_was_written_and_resumes(tmp_path, monkeypatch, capsys):
    config = str(ROOT / "configs/chainball/ippo.yaml")
    ref = tmp_path / "ref"
    assert main(["train", config, *SMALL, "--out", str(ref)]) == 0
    out = tmp_path / "run"
    with monkeypatch.context() as m:               # the disk fills up at the third checkpoint
        _disk_full_for(m, lambda p: p.name == "update-000000375.npz")
        assert main(["train", config, *SMALL, "--out", str(out)]) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("medoe:")]
    assert len(err) == 1 and err[0].startswith(f"medoe: error: cannot write {out}/checkpoints/update-000000375.npz: "
                                               f"No space left on device;"), err
    assert load_checkpoint(out)[0] == 250 and not list(out.rglob(".*.tmp"))       # the one before it, whole
    with monkeypatch.context() as m:               # ... and then at the summary record, on resume
        _disk_full_for(m, lambda p: p.name == "summary.json")
        assert main(["train", "--resume", str(out), "--progress", "off"]) == 1
    assert "cannot write" in capsys.readouterr().err and not (out / "summary.json").exists()
    assert main(["train", "--resume", str(out), "--progress", "off"]) == 0     # space is back
    for run in ("run-000", "run-001"):
        assert read_jsonl(out / run / "metrics.jsonl") == read_jsonl(ref / run / "metrics.jsonl")
    assert (out / "summary.json").is_file()


class _SmallDisk:
    """The disk TensorBoard's event files are on (``record_writer.open_file``): ``free`` bytes, then every write
    fails as a full disk's does (a short write first); ``fsync`` too, once ``full`` (a network file system)."""

    def __init__(self, free: int):
        self.free, self.full = free, False

    def open(self, path):
        disk = self

        class File(io.FileIO):
            def write(self, data):
                if disk.free <= 0:
                    disk.full = True
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                data = memoryview(data)[:disk.free]
                disk.free -= len(data)
                return super().write(data)
        return io.BufferedWriter(File(path, "w"))

    def fsync(self, fd):
        if self.full:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        os.fsync(fd)


def _on_small_disk(monkeypatch, disk: _SmallDisk) -> None:
    monkeypatch.setattr(record_writer, "open_file", disk.open)
    names = {k: getattr(os, k) for k in dir(os) if not k.startswith("__")}
    monkeypatch.setattr(record_writer, "os", types.SimpleNamespace(**{**names, "fsync": disk.fsync}))


def _tensorboard_steps(folder: Path) -> list[int]:
    """The env steps a run's TensorBoard folder shows, as TensorBoard reads it: its files in order, each record
    whole (a torn one ends its file), a session's purge record at step S dropping the steps from S on."""
    steps = []
    for path in sorted(folder.glob("events.out.tfevents.*")):
        data, at = path.read_bytes(), 0
        while at + 12 <= len(data) and at + 16 + struct.unpack_from("<Q", data, at)[0] <= len(data):
            length = struct.unpack_from("<Q", data, at)[0]
            event = event_pb2.Event.FromString(data[at + 12:at + 12 + length])
            at += 16 + length
            if event.HasField("session_log") and event.session_log.status == event_pb2.SessionLog.START:
                steps = [s for s in steps if s < event.step]
            elif event.HasField("summary"):
                steps.append(event.step)
    return steps


def test_tensorboard_on_a_full_disk_warns_once_the_run_goes_on_and_a_resume_loses_nothing(tmp_path, monkeypatch,
                                                                                            capsys):
    config = str(ROOT / "configs/chainball/ippo.yaml")
    board = [a for a in SMALL if a != "log.tensorboard=false"]          # TensorBoard on, the default
    out = tmp_path / "run"
    with monkeypatch.context() as m:     # 1,000 bytes for the event files (a row of both runs is about 900),
        _on_small_disk(m, _SmallDisk(1000))                 # then the checkpoint at 12,000 steps fails too
        _disk_full_for(m, lambda p: p.name == "update-000000375.npz")
        assert main(["train", config, *board, "--out", str(out)]) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("medoe:")]
    assert len(err) == 2, err
    assert err[0] == (f"medoe: warning: tensorboard ({out}/tensorboard): OSError: [Errno 28] No space left on "
                      f"device; tracking to tensorboard stops, the run goes on (its files are unharmed)")
    assert err[1].startswith(f"medoe: error: cannot write {out}/checkpoints/update-000000375.npz: No space left")
    every = [0, 4000, 8000, 12000, 16000]
    for run in ("run-000", "run-001"):           # training went on past TensorBoard's end, to the checkpoint
        assert [row["step"] for row in read_jsonl(out / run / "metrics.jsonl")] == every[:4]
        assert _tensorboard_steps(out / "tensorboard" / run) == every[:1]
    assert load_checkpoint(out)[0] == 250
    assert main(["train", "--resume", str(out), "--progress", "off"]) == 0     # space is back
    assert not [line for line in capsys.readouterr().err.splitlines() if line.startswith("medoe:")]
    for run in ("run-000", "run-001"):           # every row once, in metrics.jsonl and in TensorBoard
        assert [row["step"] for row in read_jsonl(out / run / "metrics.jsonl")] == every
        assert _tensorboard_steps(out / "tensorboard" / run) == every


def test_tensorboard_that_cannot_make_or_close_its_files_warns_once_and_the_logs_go_on(tmp_path, capsys):
    """Where the writer fails outside a row's flush: its folder cannot be made, or its files cannot be closed
    (a network file system's fsync on a full disk). No training: the run's logs by themselves."""
    from medoe.train.config import LogConfig
    from medoe.train.logs import RunLogs
    runs = [types.SimpleNamespace(name=f"run-00{i}") for i in range(2)]
    blocked = tmp_path / "blocked"
    blocked.mkdir()
    (blocked / "tensorboard").write_text("a file where TensorBoard's folder goes")
    logs = RunLogs(blocked, runs, LogConfig(), None)
    for step in (0, 100):
        logs.emit(step, step // 10, [{"eval/team_return": 1.0}] * 2, None)
    logs.close()
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and re.match(rf"medoe: warning: tensorboard \({re.escape(str(blocked))}/tensorboard\): "
                                      r"(FileExistsError|NotADirectoryError): ", err[0])     # (by where it fails)
    assert err[0].endswith("the run goes on (its files are unharmed)")
    assert [row["step"] for row in read_jsonl(blocked / "run-001" / "metrics.jsonl")] == [0, 100]
    disk = _SmallDisk(10 ** 6)
    with pytest.MonkeyPatch.context() as m:
        _on_small_disk(m, disk)
        logs = RunLogs(tmp_path / "closing", runs, LogConfig(), None)
        logs.emit(0, 0, [{"eval/team_return": 1.0}] * 2, None)
        disk.full = True
        logs.close()
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"medoe: warning: tensorboard ({tmp_path}/closing/tensorboard): "
                                               f"OSError: [Errno 28] No space left on device;")
    assert _tensorboard_steps(tmp_path / "closing" / "tensorboard" / "run-000") == [0]
