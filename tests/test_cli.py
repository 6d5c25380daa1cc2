import json
"""The command line: help at every level, errors before any work, env describe and table export."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from medoe.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("argv", [[], ["train"], ["env"], ["env", "describe"], ["env", "list"], ["config"],
                                  ["config", "show"], ["bench"]])
def test_help_at_every_level(argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--help"])
    assert exit_.value.code == 0
    assert "usage: medoe" in capsys.readouterr().out


def test_console_script_is_installed():
    out = subprocess.run([Path(sys.executable).parent / "medoe", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "train" in out.stdout


def test_bad_config_fails_before_any_work(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["train", str(ROOT / "configs/chainball/ippo.yaml"), "algo.lr_actor=abc", "--out", str(out)])
    assert code == 2
    assert "algo.lr_actor: got 'abc'; expected a number > 0" in capsys.readouterr().err
    assert not out.exists()


def test_out_dir_holding_a_run_is_not_overwritten(tmp_path, capsys):
    out = tmp_path / "run"
    (out / "checkpoints").mkdir(parents=True)
    (out / "checkpoints" / "update-000000001.npz").write_bytes(b"x")
    code = main(["train", str(ROOT / "configs/chainball/ippo.yaml"), "--out", str(out)])
    assert code == 2 and "--resume" in capsys.readouterr().err
    assert (out / "checkpoints" / "update-000000001.npz").read_bytes() == b"x"


def test_env_describe_prints_the_optimum_and_exports_the_table(tmp_path, capsys):
    path = tmp_path / "table.npy"
    assert main(["env", "describe", "chainball-11", "--export-table", str(path)]) == 0
    text = capsys.readouterr().out
    assert "alice, bob, carol, dave" in text and "Discrete(4)" in text and "90 steps" in text
    assert "optimal return (team sum): 16.4136" in text and "worst return (team sum): -83.9" in text
    assert "s5: (" in text and "*" in text
    table = np.load(path)
    assert table.shape == (13, 4, 4, 4, 4) and table.dtype == np.float64
    assert np.sum(table[1] == 0.8) == 1


def test_env_describe_accepts_overrides_and_lists_envs(capsys):
    assert main(["env", "describe", "chainball-11-att", "spawn=8"]) == 0
    text = capsys.readouterr().out
    assert "spawn: 8" in text and "roles in the target: [2, 3]" in text
    assert main(["env", "list"]) == 0
    assert "chainball-11-def" in capsys.readouterr().out
    assert main(["env", "describe", "chainball-11", "spawn=40"]) == 2


def test_config_show_prints_the_resolved_config(capsys):
    assert main(["config", "show", str(ROOT / "configs/chainball/mappo.yaml"), "seeds=3"]) == 0
    text = capsys.readouterr().out
    assert "seeds: 3" in text and "name: mappo" in text and "table_seed: 1" in text


def test_train_and_resume_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", str(ROOT / "configs/chainball/quickstart.yaml"), "seeds=2", "total_steps=3200",
            "eval.period=1600", "eval.episodes=10", "--out", str(out), "--progress", "off"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "final normalised return" in text and str(out) in text
    assert (out / "curves.png").stat().st_size > 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["return_bounds"].keys() == {"worst", "best"}
    assert main(["train", "--resume", str(out), "--progress", "off"]) == 0
    assert main(["train", "--resume", str(tmp_path / "nothing")]) == 2
