"""A new user's mistakes, each refused before any work in one line that names the file or field (exit 2)."""

import pytest

from medoe.cli import main


def _cases(tmp_path):
    folder = tmp_path / "a-folder"
    folder.mkdir()
    return [
        (["train", "configs/chainball/quickstart.yaml", "--out", "/proc/medoe-no-such/out"],
         "--out /proc/medoe-no-such/out: cannot write in /proc"),
        (["render", str(tmp_path / "run"), "--episodes", "0"], "render --episodes: got 0; expected a whole number >= 1"),
        (["render", str(tmp_path / "run"), "--out", str(folder)], f"render --out {folder}: an existing folder"),
        (["render", str(tmp_path / "run"), "--out", str(tmp_path / "x.txt")], "expected a .gif path"),
        (["render", str(tmp_path / "run"), "--out", "/proc/medoe-no-such.gif"], "cannot write in /proc"),
        (["tune", "configs/chainball/tune-att.yaml", "--samples", "0"], "tune --samples: got 0; expected a whole "
                                                                         "number >= 1"),
        (["train", "configs/chainball/quickstart.yaml", "--stop-grace", "0"],
         "--stop-grace: got '0'; expected a number of seconds > 0"),
        (["train", "configs/chainball/quickstart.yaml", "--stop-grace=-5"],
         "--stop-grace: got '-5'; expected a number of seconds > 0"),
        (["curriculum", "run", "configs/chainball/curriculum.yaml", "--stop-grace", "soon"],
         "--stop-grace: got 'soon'; expected a number of seconds > 0"),
    ]


@pytest.mark.parametrize("case", range(9))
def test_each_mistake_is_one_line_before_any_work(case, tmp_path, capsys, monkeypatch):
    from pathlib import Path
    monkeypatch.chdir(Path(__file__).resolve().parents[1])
    argv, expected = _cases(tmp_path)[case]
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], captured.err
    assert captured.out == ""
    assert not (tmp_path / "run").exists() and not (tmp_path / "x.txt").exists()
