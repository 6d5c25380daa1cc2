"""The memory guard (train.memory): a population too large for the memory available is refused before
anything is built, naming the estimate, what is available and the largest seeds that fits; --force runs it."""

import importlib
import sys
from pathlib import Path

import pytest

from medoe.cli import main
from medoe.train import memory

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def test_a_population_too_large_is_refused_in_one_line_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "huge"
    assert main(["train", str(ROOT / "configs/chainball/ippo.yaml"), "seeds=100000000", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("medoe: error: seeds=100000000: needs about ")
    assert "is available; the largest seeds that fits is " in err and "--force" in err
    assert not out.exists()
    # --force runs what exceeds the memory available, but not what exceeds the machine's memory and swap
    assert main(["train", str(ROOT / "configs/chainball/ippo.yaml"), "seeds=100000000", "--force",
                 "--out", str(out)]) == 2
    assert "refused even with --force" in capsys.readouterr().err and not out.exists()


def test_the_largest_seeds_named_fits_and_force_runs_anyway(tmp_path, monkeypatch, capsys):
    cfg = ["total_steps=320", "eval.period=0", "eval.episodes=4", "checkpoint.period=0", "log.progress=off"]
    est = lambda runs: memory.Estimate(process=100, compile=100, state_per_run=10, temporaries_per_run=0,  # noqa
                                       runs=runs, concurrent=1)
    available = est(40).total                       # room for exactly 40 runs
    assert est(40).largest_runs(available) == 40 and est(41).total > available
    monkeypatch.setattr(memory, "available_bytes", lambda platform="cpu": 1)
    config = str(ROOT / "configs/chainball/ippo.yaml")
    assert main(["train", config, "seeds=2", *cfg, "--out", str(tmp_path / "refused")]) == 2
    assert "not even one seed fits" in capsys.readouterr().err
    assert main(["train", config, "seeds=2", *cfg, "--force", "--out", str(tmp_path / "forced")]) == 0
    assert (tmp_path / "forced" / "summary.json").is_file()


@pytest.mark.slow
def test_the_estimate_is_at_or_above_the_measured_peak_and_within_twice_it(tmp_path):
    bench = importlib.import_module("memory_estimate")
    for i, (label, config, overrides) in enumerate(bench.SHAPES):
        m = bench.measure(config, overrides, tmp_path / f"shape-{i}")
        assert 1.0 <= m["estimate"] / m["peak_rss"] <= 2.0, (label, m)
