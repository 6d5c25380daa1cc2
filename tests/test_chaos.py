"""The chaos test (benchmarks/chaos.py): a whole reproduction killed with SIGKILL at seeded moments and rerun
each time ends equal to an uninterrupted one under benchmarks/compare_outputs.py. Both are `slow`: even the
smoke budget (every stage: zoo, classifiers, three arms, baselines, ablation, report; 8k steps each) took 218 s
with 3 kills here, because every rerun starts JAX and compiles every population again; the default suite has
the single-point kills instead (test_runner, test_curriculum, test_ray_executor). The 12 kills of issue 38 run
on the quick budget (about 2 minutes uninterrupted, before any kill)."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _chaos(tmp_path, monkeypatch, kills, budget, seed):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    import chaos
    lines = []
    assert chaos.chaos(tmp_path, kills=kills, seed=seed, env="chainball", budget=budget, log=lines.append) == 0, lines
    assert sum("killed" in line for line in lines) >= 1 and lines[-1].split()[3] == "0", lines


@pytest.mark.slow
def test_a_smoke_reproduction_killed_three_times_ends_as_an_uninterrupted_one(tmp_path, monkeypatch):
    _chaos(tmp_path, monkeypatch, 3, "smoke", 1)


@pytest.mark.slow
def test_a_reproduction_killed_twelve_times_ends_as_an_uninterrupted_one(tmp_path, monkeypatch):
    _chaos(tmp_path, monkeypatch, 12, "quick", 0)
