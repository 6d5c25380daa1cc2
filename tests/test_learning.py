"""Learning runs (slow; not part of the default suite): select with `python -m pytest -m slow`."""

from pathlib import Path

import numpy as np
import pytest

from medoe.studies.bench import last_evaluations
from medoe.train.trainers import Trainer
from medoe.train.config import load_config

ROOT = Path(__file__).resolve().parents[1]


def last_evals(out, runs):
    return last_evaluations(out, [f"run-{i:03d}" for i in range(runs)])


@pytest.mark.slow
@pytest.mark.parametrize("drill", ["att", "def"])
def test_ippo_learns_the_drills(tmp_path, drill):
    cfg = load_config(ROOT / f"configs/chainball/{drill}.yaml", ["log.progress=off"])
    Trainer(cfg, tmp_path / drill).run()
    assert np.mean(last_evals(tmp_path / drill, cfg.seeds)) >= 0.9


@pytest.mark.slow
def test_from_scratch_baselines_stay_short_of_the_optimum(tmp_path):
    for algo in ("ippo", "mappo"):
        cfg = load_config(ROOT / f"configs/chainball/{algo}.yaml", ["log.progress=off", "seeds=8"])
        Trainer(cfg, tmp_path / algo).run()
        mean = np.mean(last_evals(tmp_path / algo, cfg.seeds))
        assert 0.3 < mean < 0.9
