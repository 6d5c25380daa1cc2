"""A full disk: a write that fails leaves the previous files whole, ends the run with one line naming the file
and the error, and the same command resumes once there is space. ENOSPC is injected at the atomic writer
(``core.io``'s rename into place) for the files named; every file medoe writes goes through that writer."""

import errno
import os
import types
from pathlib import Path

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
