"""Sampled sweeps (``medoe.train.search``) and ``medoe tune``: ranges, ties, errors, a tiny search end to end."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import stats

from medoe.core.config import ConfigError
from medoe.train.config import load_config, population
from medoe.studies.tune import run_metric, tune

ROOT = Path(__file__).resolve().parents[1]
ATT = ROOT / "configs" / "chainball" / "att.yaml"


def _points(sweep: dict, samples=None, extra=()):
    cfg = load_config(ATT, [f"sweep={json.dumps(sweep)}", "seeds=1",
                            *([f"samples={samples}"] if samples else []), *extra])
    return [r.hyper for r in population(cfg)]


def test_sampled_dimensions_follow_their_distributions_and_ties_hold():
    pts = _points({"algo.lr_actor": "loguniform(1e-4, 1)", "algo.lr_critic": "2 * algo.lr_actor",
                   "algo.ent_coef": "uniform(0.001, 0.01)", "algo.gamma": "choice([0.9, 0.99, 0.999])"}, 3000)
    lr = np.array([p["lr_actor"] for p in pts])
    assert lr.min() >= 1e-4 and lr.max() <= 1
    assert stats.kstest((np.log10(lr) + 4) / 4, "uniform").pvalue > 0.01       # log-uniform
    ent = np.array([p["ent_coef"] for p in pts])
    assert ent.min() >= 0.001 and ent.max() <= 0.01
    assert stats.kstest((ent - 0.001) / 0.009, "uniform").pvalue > 0.01
    counts = [sum(p["gamma"] == g for p in pts) for g in (0.9, 0.99, 0.999)]
    assert stats.chisquare(counts).pvalue > 0.01
    assert all(math.isclose(p["lr_critic"], 2 * p["lr_actor"], rel_tol=1e-12) for p in pts)
    # the same sweep and sample seed give the same points; another seed others
    again = _points({"algo.lr_actor": "loguniform(1e-4, 1)", "algo.lr_critic": "2 * algo.lr_actor",
                     "algo.ent_coef": "uniform(0.001, 0.01)", "algo.gamma": "choice([0.9, 0.99, 0.999])"}, 3000)
    assert again == pts
    other = _points({"algo.lr_actor": "loguniform(1e-4, 1)"}, 5, ["sample_seed=1"])
    assert [p["lr_actor"] for p in other] != [p["lr_actor"] for p in _points({"algo.lr_actor": "loguniform(1e-4, 1)"}, 5)]


def test_drawn_values_take_their_fields_type_and_choices_read_yaml_numbers():
    cfg = load_config(ROOT / "configs" / "chainball" / "qmix.yaml",
                      ['sweep={algo.epsilon_anneal_steps: "loguniform(1e4, 1e6)", algo.lr: "choice([1e-3, 3e-4])"}',
                       "samples=20", "seeds=1"])
    from medoe.train.config import sweep_points
    pts = sweep_points(cfg)
    assert all(isinstance(p["algo.epsilon_anneal_steps"], int) for p in pts)
    assert {p["algo.lr"] for p in pts} == {1e-3, 3e-4}
    with pytest.raises(ConfigError, match=r"sweep.algo.gamma: the tie '1 / \(algo.lr_actor - algo.lr_actor\)'"):
        _points({"algo.gamma": "1 / (algo.lr_actor - algo.lr_actor)"})


def test_a_tie_reads_the_config_value_of_a_field_the_sweep_does_not_set():
    pts = _points({"algo.ent_coef": [0.001, 0.002], "algo.lr_critic": "3 * algo.lr_actor"})
    assert [p["ent_coef"] for p in pts] == [0.001, 0.002]
    assert all(math.isclose(p["lr_critic"], 3 * 0.02) for p in pts)      # att.yaml's lr_actor


@pytest.mark.parametrize("sweep, samples, message", [
    ({"algo.ent_coef": "loguniform(0, 1)"}, 4, "sweep.algo.ent_coef: got 'loguniform(0, 1)'; loguniform needs"),
    ({"algo.ent_coef": "uniform(0.1, 0.01)"}, 4, "expected lo < hi"),
    ({"algo.ent_coef": "normal(0, 1)"}, 4, "expected a list (grid), 'loguniform(lo, hi)'"),
    ({"algo.ent_coef": "choice([])"}, 4, "sweep.algo.ent_coef: got 'choice([])'"),
    ({"algo.nonsense": "uniform(0, 1)"}, 4, "sweep.algo.nonsense: unknown field; allowed: the per-run"),
    ({"algo.lr_critic": "2 * algo.nonsense"}, None, "reads algo.nonsense, not an algo.<field>"),
    ({"algo.ent_coef": "uniform(0, 1)", "algo.gamma": [0.9, 0.99]}, 4, "sweep.algo.gamma: a grid list in a sampled"),
    ({"algo.ent_coef": "uniform(0, 1)"}, None, "samples: the sweep has sampled dimensions"),
    ({"algo.gamma": "choice([0.9, 1.5])"}, 4, "sweep.algo.gamma choice 1: got 1.5"),
    ({"algo.n_epochs": "choice([1, 2])"}, 4, "sweep.algo.n_epochs: changes the compiled program"),
])
def test_bad_sweeps_are_refused_naming_the_key(sweep, samples, message):
    with pytest.raises(ConfigError, match=None) as err:
        _points(sweep, samples)
    assert message in str(err.value)


def test_a_tiny_search_runs_end_to_end_and_its_winner_is_the_best_reevaluated(tmp_path):
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump({
        "name": "tiny", "env": {"id": "chainball-11-att"},
        "algo": {"name": "ippo", "actor": {"kind": "tabular"}, "critic": {"kind": "tabular"}, "n_envs": 4,
                 "n_steps": 4},
        "sweep": {"algo.lr_actor": "loguniform(1e-3, 1)", "algo.lr_critic": "2 * algo.lr_actor",
                  "algo.n_epochs": "choice([1, 2])"},
        "samples": 5, "total_steps": 1600, "eval": {"period": 400, "episodes": 8}, "checkpoint": {"period": 0},
        "log": {"tensorboard": False}}))
    out = tmp_path / "out"
    result = tune(tmp_path / "tiny.yaml", out=out, metric="auc", seeds=2, top=2, progress="off")
    scores = [p.score for p in result.points]
    assert len(scores) == 5 and {p.values["algo.n_epochs"] for p in result.points} <= {1, 2}
    # the re-evaluated points are the search's best two, the winner the better of their means
    chosen = {r.point for r in result.reeval}
    assert len(chosen) == 2
    assert min(scores[i] for i in chosen) >= max(s for i, s in enumerate(scores) if i not in chosen)
    assert result.winner == max(result.reeval, key=lambda r: r.mean).values
    assert all(len(r.per_seed) == 2 for r in result.reeval)
    # the scores are the runs' own evaluation records
    one = result.points[0].values
    group = out / "search" / f"n_epochs-{one['algo.n_epochs']}"
    population_json = json.loads((group / "population.json").read_text())
    run = next(r for r in population_json["runs"] if math.isclose(r["hyper"]["lr_actor"], one["algo.lr_actor"]))
    assert math.isclose(run_metric(group / run["name"], "auc"), result.points[0].score)
    best = yaml.safe_load((out / "best.yaml").read_text())
    assert best["algo"]["n_epochs"] == result.winner["algo.n_epochs"]
    assert (out / "tune-lr_actor.png").stat().st_size > 0 and (out / "tune-n_epochs.png").exists()
    assert not (out / "tune-lr_critic.png").exists()          # ties are not plotted
    # a rerun reuses every finished population and gives the same result
    again = tune(tmp_path / "tiny.yaml", out=out, metric="auc", seeds=2, top=2, progress="off")
    assert again.points == result.points and again.winner == result.winner


@pytest.mark.parametrize("name, points", [("chainball/tune-att.yaml", 256), ("chainball/tune-mappo.yaml", 256),
                                          ("chainball/tune-qmix.yaml", 256), ("overcooked/tune-left.yaml", 64),
                                          ("overcooked/tune-mappo.yaml", 64), ("overcooked/tune-qmix.yaml", 64),
                                          ("football/tune-attack.yaml", 32), ("football/tune-mappo.yaml", 32)])
def test_the_papers_searches_are_shipped_with_their_sample_counts(name, points):
    from medoe.train.config import sweep_points
    assert len(sweep_points(load_config(ROOT / "configs" / name))) == points


def test_a_tune_folder_in_use_is_refused(tmp_path):
    import os
    import socket
    from medoe.core.io import FolderBusy, folder_lock
    out = tmp_path / "tune"
    with folder_lock(out, "tune folder"):                          # another search writes it
        with pytest.raises(FolderBusy, match=f"tune folder {out} is in use by another medoe process \\(host "
                                             f"{socket.gethostname()}, pid {os.getpid()}, since "):
            tune(ATT, ["sweep={algo.lr_actor: [0.1, 0.2]}", "total_steps=400"], out=out, progress="off")
    assert [p.name for p in out.iterdir()] == []                   # nothing written; the lock released
