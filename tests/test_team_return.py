"""The team return (the sum over agents of each agent's episode return: the authors' unit) recorded and printed
beside the normalised return by every evaluation: metrics.jsonl, summary.json, the progress line, the last line
of ``medoe train`` and the zoo entry."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from medoe.cli import main
from medoe.core.io import read_jsonl
from medoe.core.records import Final, read_summary
from medoe.core.stats import mean_ci95

ROOT = Path(__file__).resolve().parents[1]
TINY = ["seeds=2", "total_steps=3200", "eval.period=1600", "eval.episodes=10", "checkpoint.period=1600"]


def test_every_evaluation_records_and_prints_the_team_return_beside_the_normalised_return(tmp_path, capsys):
    out, zoo = tmp_path / "run", tmp_path / "zoo"
    assert main(["train", str(ROOT / "configs/chainball/quickstart.yaml"), *TINY, "--out", str(out),
                 "--progress", "lines", "--zoo", str(zoo)]) == 0
    captured = capsys.readouterr()
    summary = read_summary(out)
    worst, best = summary.return_bounds["worst"], summary.return_bounds["best"]
    runs = [read_jsonl(out / r.name / "metrics.jsonl") for r in summary.per_run]
    evals = [[row for row in rows if "eval/normalised_return" in row] for rows in runs]
    assert [len(e) for e in evals] == [3, 3]                        # steps 0, 1600, 3200
    for rows in evals:                                               # each row: both, one from the other
        for row in rows:
            assert row["eval/normalised_return"] == pytest.approx(
                (row["eval/team_return"] - worst) / (best - worst))
    # summary.json: "final" as before (the normalised return), the team return's beside it
    raw = json.loads((out / "summary.json").read_text())
    finals = [e[-1]["eval/normalised_return"] for e in evals]
    teams = [e[-1]["eval/team_return"] for e in evals]
    m, ci = mean_ci95(finals)
    assert raw["final"] == {"metric": "eval/normalised_return", "mean": pytest.approx(float(m)),
                            "ci95": pytest.approx(float(ci))}
    tm, tci = mean_ci95(teams)
    assert raw["final_team_return"] == {"metric": "eval/team_return", "mean": pytest.approx(float(tm)),
                                        "ci95": pytest.approx(float(tci))}
    assert list(raw)[list(raw).index("final") + 1] == "final_team_return"
    assert summary.team_return == summary.final_team_return and summary.team_return.mean != summary.final.mean
    # the progress line of every evaluation: both, over the runs at that step
    lines = [ln for ln in captured.err.splitlines() if "normalised return" in ln]
    assert len(lines) == 3 and lines[0].startswith("[step 0] ")
    for line, k in zip(lines, range(3)):
        got = re.search(r"normalised return (-?\d+\.\d{3}) ± (\d+\.\d{3}); team return (-?\d+\.\d{3}) ± "
                        r"(\d+\.\d{3})$", line)
        assert got, line
        n, nci = mean_ci95([e[k]["eval/normalised_return"] for e in evals])
        t, tci = mean_ci95([e[k]["eval/team_return"] for e in evals])
        assert [float(g) for g in got.groups()] == pytest.approx([n, nci, t, tci], abs=6e-4)
    # medoe train's last line, and the zoo entries' evaluation and listing
    assert f"final team return (the sum of the agents' returns) {tm:.3f} ± {tci:.3f}" in captured.out
    manifests = sorted(zoo.glob("*/*/team.json"))
    assert len(manifests) == 2
    for path, team in zip(manifests, teams):
        assert json.loads(path.read_text())["evaluation"]["eval/team_return"] == team
    assert main(["zoo", "ls", "--zoo", str(zoo)]) == 0
    listing = capsys.readouterr().out
    assert all(f"(team return {t:.3f})" in listing for t in teams), listing


def test_a_summary_written_before_the_team_return_was_recorded_reads_it_from_its_runs():
    per_run = [{"name": f"run-{i}", "seed": i, "eval/normalised_return": n, "eval/team_return": t}
               for i, (n, t) in enumerate(((0.5, 1.0), (0.7, 1.4), (0.6, 1.2)))]
    old = {"name": "x", "env": "football-attack", "algo": "ippo", "steps_per_run": 10, "runs": 3,
           "final": {"metric": "eval/normalised_return", "mean": 0.6, "ci95": 0.1}, "per_run": per_run}
    summary = read_summary(old)
    assert summary.final_team_return is None and "final_team_return" not in summary.to_json()   # as written
    m, ci = mean_ci95([1.0, 1.4, 1.2])
    assert summary.team_return == Final(metric="eval/team_return", mean=float(m), ci95=float(ci))
    assert np.isclose(summary.team_return.mean, 1.2)
