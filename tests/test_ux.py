"""What a new user runs into: empty configs, the zoo command's flags and unfinished entries, Ctrl-C."""

import os
import signal
from pathlib import Path

import pytest

from medoe.cli import main
from medoe.core.config import ConfigError
from medoe.train.trainers import Trainer
from medoe.train.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def test_an_empty_config_file_is_refused(tmp_path):
    (tmp_path / "empty.yaml").write_text("# nothing yet\n")
    with pytest.raises(ConfigError, match=r"empty.yaml: empty; expected a config with at least env and algo"):
        load_config(tmp_path / "empty.yaml")


def test_zoo_flag_after_the_subcommand_and_unfinished_entries(tmp_path, capsys):
    zoo = tmp_path / "zoo"
    assert main(["zoo", "ls", "--zoo", str(zoo)]) == 0
    assert f"no zoo teams in {zoo}/" in capsys.readouterr().out
    half = zoo / "chainball-11-att" / "team-s0"
    half.mkdir(parents=True)
    (half / "actor-carol.safetensors").write_bytes(b"partial")
    assert main(["zoo", "verify", "--zoo", str(zoo)]) == 1
    text = capsys.readouterr().out
    assert "chainball-11-att/team-s0: INCOMPLETE" in text and "1 incomplete" in text


def test_ctrl_c_saves_a_checkpoint_and_resume_ends_where_an_uninterrupted_run_does(tmp_path):
    overrides = ["seeds=2", "total_steps=3200", "eval.period=1600", "eval.episodes=10", "checkpoint.period=0",
                 "log.max_chunk_updates=10", "log.tensorboard=false"]
    cfg = load_config(ROOT / "configs/chainball/quickstart.yaml", overrides)
    whole = Trainer(cfg, tmp_path / "whole", progress="off").run()

    trainer = Trainer(cfg, tmp_path / "cut", progress="off")
    advance, calls = trainer.stepper.advance, []

    def advance_then_interrupt(*args):
        for item in advance(*args):
            yield item
            calls.append(item[2] is not None)                  # a chunk's last piece (the first chunk has two)
            if sum(calls) == 3 and calls[-1]:
                os.kill(os.getpid(), signal.SIGINT)          # as Ctrl-C in a terminal
    trainer.stepper.advance = advance_then_interrupt
    with pytest.raises(KeyboardInterrupt):
        trainer.run()
    saved = sorted((tmp_path / "cut" / "checkpoints").glob("update-*.npz"))
    assert [p.name for p in saved] == ["update-000000030.npz"]       # 3 chunks of 10 updates
    resumed = Trainer(cfg, tmp_path / "cut", resume=True, progress="off").run()
    assert resumed.values("eval/normalised_return") == whole.values("eval/normalised_return")


@pytest.mark.parametrize("umask", [0o022, 0o027], ids=["umask-022", "umask-027"])
def test_written_files_honour_the_umask(tmp_path, umask):
    # a zoo or results folder on a shared file system is readable as the user's umask says (not 0600)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from medoe import zoo as zoo_lib
    from medoe.core.io import save_figure, save_pytree, write_json, write_text
    previous = os.umask(umask)
    try:
        write_text(tmp_path / "config.yaml", "name: x\n")
        write_json(tmp_path / "summary.json", {"runs": 1})
        save_pytree(tmp_path / "checkpoints" / "update-000000001.npz", {"w": np.zeros(3)})
        fig, _ = plt.subplots()
        save_figure(fig, tmp_path / "curves.png")
        entry = zoo_lib.save_entry(tmp_path / "zoo", "task", "team", {"alice.safetensors": b"weights"},
                                   {"kind": "team"})
    finally:
        os.umask(previous)
    files = [tmp_path / "config.yaml", tmp_path / "summary.json", tmp_path / "checkpoints" / "update-000000001.npz",
             tmp_path / "curves.png", entry / "alice.safetensors", entry / "team.json"]
    assert {f.name: oct(f.stat().st_mode & 0o777) for f in files} == {f.name: oct(0o666 & ~umask) for f in files}
    assert oct(entry.stat().st_mode & 0o777) == oct(0o777 & ~umask)
    assert not [p for p in tmp_path.rglob("*.tmp")]            # no temporary file left behind


@pytest.mark.parametrize("command,sig", [("tune", signal.SIGTERM), ("curriculum", signal.SIGTERM),
                                         ("curriculum", signal.SIGINT)], ids=["tune", "curriculum", "ctrl-c"])
def test_sigterm_between_trainings_stops_tune_and_curricula_as_ctrl_c_does(monkeypatch, capsys, command, sig):
    # inside a training StopRequest checkpoints first (test_runner's SIGTERM test); elsewhere it unwinds
    import time
    import medoe.curriculum
    import medoe.studies.tune

    def terminated(*args, **kwargs):
        os.kill(os.getpid(), sig)
        time.sleep(10)
        raise AssertionError("SIGTERM did not stop the command")
    before = signal.getsignal(signal.SIGTERM)
    if command == "tune":
        monkeypatch.setattr(medoe.studies.tune, "tune", terminated)
        argv = ["tune", str(ROOT / "configs/chainball/tune-att.yaml")]
    else:
        monkeypatch.setattr(medoe.curriculum.Curriculum, "run", terminated)
        argv = ["curriculum", "run", str(ROOT / "configs/chainball/curriculum.yaml")]
    assert main(argv) == 128 + sig                         # 143 for SIGTERM, 130 for Ctrl-C (the shell's codes)
    assert (f"medoe: stopped by {signal.Signals(sig).name}; finished work is kept: run the same command again"
            in capsys.readouterr().err)
    assert signal.getsignal(signal.SIGTERM) == before                 # the handler is main()'s only
