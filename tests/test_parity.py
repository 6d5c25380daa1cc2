"""medoe bench parity's reading of runs: returns at equal steps, and its table (no training here)."""

import dataclasses
import json

from medoe.studies import parity


def _run(folder, returns):
    folder.mkdir(parents=True)
    rows = [{"step": s, "eval/team_return": r} for s, r in returns]
    (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return folder


def test_returns_are_read_at_the_first_evaluation_at_or_after_each_step(tmp_path):
    runs = [_run(tmp_path / "run-000", [(0, 0.0), (501_760, 10.0), (1_003_520, 20.0)]),
            _run(tmp_path / "run-001", [(0, 0.0), (501_760, 30.0), (1_003_520, 40.0)])]
    step, values = parity.at_steps(runs, 1_000_000)
    assert step == 1_003_520 and values.tolist() == [20.0, 40.0]
    assert parity.at_steps(runs, 2_000_000) is None


def test_the_table_puts_the_peer_beside_the_ippo_row_of_its_budget():
    row = parity.ParityRow("overcooked", "ippo", 3, 1_000_000, 20_000.0,
                           at={"1000000": parity.AtSteps(1_003_520, 205.0, 12.0, [1, 2, 3])})
    here = {("overcooked", 1_000_000): parity.PeerRun(team_mean=190.0, team_sd=30.0, seeds=3, env_steps_per_s=18_000.0)}
    text = parity.markdown([row, dataclasses.replace(row, learner="mappo"),
                            dataclasses.replace(row, total_steps=5_000_000)], here)
    lines = text.splitlines()
    assert "205.0 ± 12.0" in lines[2] and "212.7 ± 45.9 (3 seeds)" in lines[2] and "20,000 (18,000)" in lines[2]
    assert "190.0 ± 30.0 (3 seeds)" in lines[2]
    assert "212.7" not in lines[3] and "212.7" not in lines[4]        # MAPPO, and IPPO at another budget
