"""The chaos test (benchmarks/chaos.py): a whole reproduction killed with SIGKILL at seeded moments and rerun
each time ends equal to an uninterrupted one under benchmarks/compare_outputs.py. `slow`: the Chainball quick
reproduction takes about 2 minutes here, uninterrupted, before any kill."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_a_reproduction_killed_three_times_ends_as_an_uninterrupted_one(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    import chaos
    lines = []
    assert chaos.chaos(tmp_path, kills=3, seed=1, env="chainball", budget="quick", log=lines.append) == 0, lines
    assert sum("killed" in line for line in lines) >= 1 and lines[-1].split()[3] == "0", lines
