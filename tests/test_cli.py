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


@pytest.mark.parametrize("argv", [["train", "configs/chainball/ippo.yaml"], ["tune", "configs/chainball/tune-att.yaml"],
                                  ["reproduce", "chainball"], ["bench", "chainball"], ["forgetting", "RUN_DIR"],
                                  ["curriculum", "run", "configs/chainball/curriculum.yaml", "--out-dir"]])
def test_out_naming_an_existing_file_is_refused_at_once(tmp_path, capsys, argv):
    file = tmp_path / "results.txt"
    file.write_text("keep me\n")
    flag = argv[-1] if argv[-1].startswith("--") else "--out"
    argv = [str(ROOT / a) if a.endswith(".yaml") else a for a in argv if not a.startswith("--")]
    assert main([*argv, flag, str(file)]) == 2
    assert capsys.readouterr().err == (f"medoe: error: {flag} {file}: an existing file, not a folder; expected a "
                                       f"folder (a new one, or one medoe wrote)\n")
    assert main([*argv, flag, str(file / "sub")]) == 2
    assert f"{flag} {file / 'sub'}: {file} is a file, not a folder" in capsys.readouterr().err
    assert file.read_text() == "keep me\n"


def test_out_naming_a_file_fails_fast_from_the_shell(tmp_path):
    # fast: refused before JAX is imported (so before any compile). No clock decides: a `jax` first on the path
    # ends the process at once (exit 97, beyond the reach of any except clause) if anything imports it
    import os
    file = tmp_path / "results.txt"
    file.write_text("keep me\n")
    (tmp_path / "no-jax" / "jax").mkdir(parents=True)
    (tmp_path / "no-jax" / "jax" / "__init__.py").write_text(
        "import os, sys\nsys.stderr.write('jax was imported\\n')\nsys.stderr.flush()\nos._exit(97)\n")
    path = [str(tmp_path / "no-jax"), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    done = subprocess.run([Path(sys.executable).parent / "medoe", "train", str(ROOT / "configs/chainball/ippo.yaml"),
                           "--out", str(file)], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(path)})
    assert done.returncode == 2, done                                      # no JAX start, no compile
    assert done.stderr.splitlines() == [f"medoe: error: --out {file}: an existing file, not a folder; expected a "
                                        f"folder (a new one, or one medoe wrote)"]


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


# ---- overrides anywhere, budgets from the curriculum files, the plan (issue 23, the first hour's warts) ----------

@pytest.mark.parametrize("argv, field, expected", [
    (["train", "c.yaml", "--out", "X", "seeds=1"], "items", ["c.yaml", "seeds=1"]),
    (["train", "--out", "X", "c.yaml", "--progress", "off", "seeds=1", "a.b=2"], "items", ["c.yaml", "seeds=1", "a.b=2"]),
    (["train", "--resume", "R", "--progress", "off", "seeds=2"], "items", ["seeds=2"]),
    (["tune", "t.yaml", "--samples", "3", "x=1", "--top", "2", "y=2"], "items", ["t.yaml", "x=1", "y=2"]),
    (["config", "show", "c.yaml", "seeds=4"], "items", ["c.yaml", "seeds=4"]),
    (["curriculum", "run", "f.yaml", "--zoo", "z", "budget=quick", "--plan", "finetune.seeds=1"], "overrides",
     ["budget=quick", "finetune.seeds=1"]),
    (["env", "describe", "chainball-11", "--export-table", "t.npy", "spawn=8"], "overrides", ["spawn=8"]),
    (["bench", "chainball-identify", "--quick", "pairs=1"], "overrides", ["pairs=1"]),
    (["forgetting", "a", "--episodes", "3", "b"], "run_dirs", ["a", "b"]),
])
def test_overrides_are_accepted_before_and_after_options(argv, field, expected):
    from medoe.cli import build_parser
    from medoe.cli_parse import parse
    assert getattr(parse(build_parser(), argv), field) == expected


@pytest.mark.parametrize("argv, message", [
    (["train", "configs/chainball/ippo.yaml", "--out", "X", "--bogus", "seeds=1"],
     "train: unknown option '--bogus'; its options: --force, --mlflow, --out, --progress, --resume, --stop-grace, "
     "--wandb, --zoo"),
    (["curriculum", "run", "configs/chainball/curriculum.yaml", "--budget=quick"],
     "curriculum run: unknown option '--budget'; its options: --address, --executor, --mlflow, --no-estimate, "
     "--out-dir, --plan"),
    (["reproduce", "chainball", "budget=quick"],
     "reproduce: takes no KEY=VALUE overrides (got 'budget=quick') (did you mean --budget quick?); its options: "
     "--address, --budget"),
    (["train", "configs/chainball/ippo.yaml", "--out", "X", "other.yaml"],
     "train: unexpected argument 'other.yaml'; expected KEY=VALUE overrides (e.g. seeds=4)"),
    (["reproduce", "chainball", "--budget", "nonsense", "--plan"],
     "reproduce --budget: got 'nonsense'; allowed for chainball: paper, smoke, quick"),
    (["curriculum", "run", "configs/chainball/curriculum.yaml", "budget=fast", "--plan"],
     "budget: got 'fast'; expected paper or one of this file's budgets: smoke, quick"),
    (["curriculum", "run", "configs/chainball/curriculum.yaml", "finetune.task=qmix.yaml", "--plan"],
     "finetune.task: qmix.yaml trains algo.name 'qmix', which cannot start from zoo teams (fine-tuning); "
     "expected one that can: ippo, mappo"),
    (["bench", "football", "--no-training", "--envs", "0"],
     "--envs: got '0'; expected positive whole numbers separated by commas, e.g. 1024,4096"),
    (["bench", "football", "--no-training", "--envs=-5"], "--envs: got '-5'; expected positive whole numbers"),
    (["bench", "overcooked", "--envs", "1024,many"], "--envs: got '1024,many'; expected positive whole numbers"),
])
def test_refusals_are_one_line_before_any_work(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    argv = [str(ROOT / a) if a.endswith(".yaml") and a.startswith("configs/") else a for a in argv]
    assert main(argv) == 2
    captured = capsys.readouterr()
    (line,) = captured.err.splitlines()                     # one line (option lists may grow)
    assert line.startswith(f"medoe: error: {message}")
    assert captured.out == "" and not list(tmp_path.iterdir())          # no calibration, nothing written


def test_curriculum_run_budget_quick_plans_what_reproduce_plans(tmp_path, capsys):
    # the quick preset lives in the curriculum file: `curriculum run FILE budget=quick` and `reproduce --budget
    # quick` resolve to the same stages (same hashes); --plan prints the work and trains nothing
    from medoe.studies.bench import _config_path
    from medoe.curriculum import load_curriculum
    from medoe.curriculum.plan import Planner
    from medoe.studies.reproduce import plan
    path = _config_path("chainball/curriculum.yaml")
    ours, base = load_curriculum(path, ["budget=quick"])
    theirs, _ = load_curriculum(path, plan("chainball", "quick")[0][1])
    assert [t.key for t in Planner(ours, base).plan().tasks] == [t.key for t in Planner(theirs, base).plan().tasks]
    assert plan("chainball", "quick")[0][1] == ["budget=quick"]
    assert main(["curriculum", "run", str(path), "budget=quick", "--plan", "--no-estimate", "--zoo",
                 str(tmp_path / "zoo"), "--out-dir", str(tmp_path / "runs")]) == 0
    out = capsys.readouterr().out
    assert "chainball: 28 runs, 5,200,000 env steps" in out
    assert "fine-tuning: 4 target teams x 3 arms x 1 seed(s) = 12 runs x 200,000 steps" in out
    assert not list(tmp_path.iterdir())


def test_a_curriculum_refuses_shared_parameters_in_drills_and_fine_tuning():
    from medoe.core.config import ConfigError
    from medoe.studies.bench import _config_path
    from medoe.curriculum import load_curriculum
    from medoe.curriculum.plan import Planner
    cfg, base = load_curriculum(_config_path("chainball/curriculum.yaml"),
                                ["budget=quick", "task_overrides=[algo.share_parameters=true]"])
    with pytest.raises(ConfigError, match=r"sets algo.share_parameters: true; in a curriculum every agent"):
        Planner(cfg, base).plan()


def test_the_plan_skips_what_is_done_and_estimates_only_the_rest(tmp_path, monkeypatch):
    # a rerun: a population whose results are on disk is listed as done and left out of the estimate; the
    # calibration is capped (here 0 s: cached timings only) and the plan says what it could not estimate
    import json
    from medoe.studies.bench import _config_path
    from medoe.curriculum import load_curriculum
    from medoe.curriculum.plan import Planner
    from medoe.studies.reproduce import print_plan
    monkeypatch.setenv("MEDOE_CALIBRATION_S", "0")
    monkeypatch.setattr("medoe.studies.estimate._cache_file", lambda: tmp_path / "calibration.json")
    cfg, base = load_curriculum(_config_path("chainball/curriculum.yaml"),
                                ["budget=quick", f"zoo={tmp_path / 'zoo'}", f"out_dir={tmp_path / 'runs'}"])
    ippo = next(t for t in Planner(cfg, base).plan().tasks if t.key.startswith("baseline:ippo"))
    Path(ippo.out).mkdir(parents=True)
    (Path(ippo.out) / "summary.json").write_text(json.dumps({"runs": 4}))
    lines = []
    assert print_plan([("chainball", cfg, base, False)], estimate=True, log=lines.append) == {}     # none timed
    text = "\n".join(lines)
    assert "from scratch ippo: 4 runs x 200,000 steps  (done: skipped)" in text
    assert "1 of 6 populations done (skipped), 4,400,000 env steps to run" in text
    assert "from scratch mappo: 4 runs x 200,000 steps  (not estimated)" in text
    assert "no estimate (5 population(s) to run, none timed)" in text
    assert "5 left out (MEDOE_CALIBRATION_S=0: cached timings only)" in text


def test_on_a_gpu_extrapolation_follows_the_growth_measured_between_two_sizes(tmp_path, monkeypatch):
    # a GPU trains a population's runs side by side: the update time of 4 and 16 runs gives the exponent that
    # a 64-run population is extrapolated with; with one size timed, in proportion (an upper bound)
    from medoe.studies import estimate as est
    from medoe.train.config import load_config
    clock = [0.0]

    def fake_calibrate(cfg, runs):
        clock[0] += 1.0
        return est.Timing(compile=5.0, update=0.002 * runs ** 0.5, eval=0.01, steps_per_update=512)
    monkeypatch.setattr(est, "calibrate_within", lambda cfg, runs, limit: fake_calibrate(cfg, runs))
    monkeypatch.setattr(est.time, "perf_counter", lambda: clock[0])
    monkeypatch.setattr(est, "_cache_file", lambda: tmp_path / "calibration.json")
    gpu = load_config(ROOT / "configs/overcooked/ippo.yaml", ["device=gpu", "total_steps=512000", "eval.period=0",
                                                              "eval.at_start=false"])
    one = est.Estimator(budget_s=1.5).estimate_all([(gpu, 64), (gpu, 16)])       # only the heavier is timed
    assert one[1].how == "extrapolated" and "in proportion to the runs" in one[1].note
    assert one[1].seconds == pytest.approx(5 + 1000 * 0.016 / 4 + 0.01 / 4)
    (tmp_path / "calibration.json").unlink()
    two = est.Estimator(budget_s=2.5).estimate_all([(gpu, 64), (gpu, 16), (gpu, 4)])
    assert [e.how for e in two] == ["measured", "measured", "extrapolated"]
    assert "runs^0.50 (fitted to 64 and 16 runs)" in two[2].note
    assert two[2].seconds == pytest.approx(5 + 1000 * 0.008 / 2 + 0.01 / 2)


def test_a_plan_prices_no_population_from_another_environments_learners_or_networks(tmp_path, monkeypatch):
    # an estimate extrapolates only from a timing of the same environment, learner and network shapes: with a
    # cache of Chainball timings alone, the Overcooked study's plan prices none of its populations and says how
    # many env steps it leaves out; a timed Overcooked IPPO prices its other sizes, not another network shape
    from medoe.studies import estimate as est
    from medoe.curriculum import load_curriculum
    from medoe.studies.bench import _config_path
    from medoe.studies.reproduce import print_plan
    from medoe.train.config import load_config
    clock = [0.0]

    def fake_calibrate(cfg, runs):
        clock[0] += 1.0
        return est.Timing(compile=1.0, update=0.001 * runs, eval=0.01, steps_per_update=32)
    monkeypatch.setattr(est, "calibrate_within", lambda cfg, runs, limit: fake_calibrate(cfg, runs))
    monkeypatch.setattr(est.time, "perf_counter", lambda: clock[0])
    monkeypatch.setattr(est, "_cache_file", lambda: tmp_path / "calibration.json")
    chainball = [load_config(ROOT / f"configs/chainball/{n}.yaml") for n in ("ippo", "mappo", "qmix", "att")]
    est.Estimator(budget_s=100).estimate_all([(c, 4) for c in chainball])            # the cache: Chainball only
    monkeypatch.setenv("MEDOE_CALIBRATION_S", "0")
    cfg, base = load_curriculum(_config_path("overcooked/curriculum.yaml"),
                                ["budget=cpu", f"zoo={tmp_path / 'zoo'}", f"out_dir={tmp_path / 'runs'}"])
    lines = []
    assert print_plan([("overcooked", cfg, base, False)], estimate=True, log=lines.append) == {}
    text = "\n".join(lines)
    assert "fine-tuning: 16 target teams x 3 arms x 1 seed(s) = 48 runs x 400,000 steps  (not estimated)" in text
    assert "extrapolated" not in text and "~" not in text
    assert "no estimate (6 population(s) to run, none timed)" in text
    ippo = load_config(ROOT / "configs/overcooked/ippo.yaml", ["total_steps=3200", "eval.period=1600"])
    small = load_config(ROOT / "configs/overcooked/ippo.yaml", ["total_steps=3200", "eval.period=1600",
                                                                 "algo.actor.hidden=[64, 64]"])
    est.Estimator(budget_s=100).estimate_all([(ippo, 4)])
    got = est.Estimator(budget_s=0).estimate_all([(ippo, 16), (small, 16)])
    assert got[0].how == "extrapolated" and got[0].note == "extrapolated from 4 runs"
    assert got[1].how == "none" and "no timing of overcooked with this ippo learner and networks" in got[1].note
    lines = []                          # the plan again: IPPO from scratch priced (its own timing), the rest not
    print_plan([("overcooked", cfg, base, False)], estimate=True, log=lines.append)
    text = "\n".join(lines)
    assert "from scratch ippo: 4 runs x 1,800,000 steps  (~" in text
    assert "48 runs x 400,000 steps  (~" in text and "extrapolated from 4 runs)" in text   # same env and networks
    assert "from scratch mappo: 4 runs x 1,800,000 steps  (not estimated)" in text
    assert "leaving out 4 population(s) not estimated (15,200,000 of the 41,600,000 env steps to run)" in text


def test_calibration_is_capped_and_the_rest_extrapolated(tmp_path, monkeypatch):
    # one population per (environment, algorithm), the heaviest first, while the budget lasts; the others
    # are extrapolated from a timing of the same algorithm (scaled by the runs) or left unestimated
    from medoe.studies import estimate as est
    from medoe.train.config import load_config
    clock, timed = [0.0], []

    def fake_calibrate(cfg, runs):
        clock[0] += 20.0                                   # every calibration "takes" 20 s
        timed.append((cfg.algo.name, runs))
        return est.Timing(compile=10.0, update=0.01 * runs, eval=0.1 * runs, steps_per_update=32)
    monkeypatch.setattr(est, "calibrate_within", lambda cfg, runs, limit: fake_calibrate(cfg, runs))
    monkeypatch.setattr(est.time, "perf_counter", lambda: clock[0])
    monkeypatch.setattr(est, "_cache_file", lambda: tmp_path / "calibration.json")
    monkeypatch.setattr(est.os, "cpu_count", lambda: 2)     # runs beyond one per CPU scale the times
    ippo = load_config(ROOT / "configs/chainball/ippo.yaml", ["total_steps=3200", "eval.period=1600"])
    mappo = load_config(ROOT / "configs/chainball/mappo.yaml", ["total_steps=3200", "eval.period=1600"])
    estimator = est.Estimator(budget_s=30)
    got = estimator.estimate_all([(ippo, 4), (ippo, 32), (mappo, 4)])
    assert timed == [("ippo", 32)] and estimator.spent == 20.0          # a second 20 s one would not fit in 30 s
    assert got[1].how == "measured" and got[1].seconds == pytest.approx(10 + 100 * 0.32 + 3 * 3.2)
    assert got[0].how == "extrapolated" and got[0].note == "extrapolated from 32 runs"
    # tables are computed in blocks of 8: 4 runs are one block on one core, 32 runs two blocks per core
    assert got[0].seconds == pytest.approx(10 + (100 * 0.32 + 3 * 3.2) * 1 / 2)
    assert got[2].how == "none" and got[2].seconds is None
    again = est.Estimator(budget_s=30).estimate_all([(ippo, 32), (mappo, 4)])       # a rerun: cached, then more
    assert [e.how for e in again] == ["cached", "measured"] and timed[-1] == ("mappo", 4)


def test_a_calibration_that_outlasts_the_budget_is_stopped_and_nothing_more_is_timed(tmp_path, monkeypatch):
    # most of a calibration is a compile, which cannot be stopped inside a process: each one runs in a child
    # given what is left of the budget, and one that outlasts it ends the calibration (the plan never
    # overshoots its budget by more than a child's start and stop)
    from medoe.studies import estimate as est
    from medoe.train.config import load_config
    monkeypatch.setattr(est, "_cache_file", lambda: tmp_path / "calibration.json")
    ippo = load_config(ROOT / "configs/chainball/ippo.yaml", ["total_steps=3200", "eval.period=1600"])
    assert est.calibrate_within(ippo, 2, 0.05) is None                # the child ended at its limit
    limits = []

    def child(cfg, runs, limit):
        limits.append(limit)
        return None                                                   # as a child stopped at its limit
    monkeypatch.setattr(est, "calibrate_within", child)
    mappo = load_config(ROOT / "configs/chainball/mappo.yaml", ["total_steps=3200", "eval.period=1600"])
    lines = []
    estimator = est.Estimator(budget_s=30, log=lines.append)
    got = estimator.estimate_all([(ippo, 32), (mappo, 4)])
    assert limits == [30] and estimator.spent == 30                   # the first given it all; no second started
    assert [e.how for e in got] == ["none", "none"]
    assert any("not timed within the budget" in line for line in lines), lines


def test_the_cpu_budget_declares_its_ablation_groups():
    # the entropy/KL claim's two cells over all 16 teams, the other six over 2: one ablation curriculum each
    from medoe.studies.reproduce import plan
    got = plan("overcooked", "cpu")
    assert [name for name, _ in got] == ["overcooked", "overcooked-ablation", "overcooked-ablation-2"]
    assert "finetune.arms=[medoe-Tak,medoe-T--]" in got[1][1] and not any(o.startswith("combine") for o in got[1][1])
    assert "combine=[[0, 0], [1, 1]]" in got[2][1] and "finetune.arms=[medoe-Ta-,medoe-T-k,medoe--ak,medoe--a-," \
                                                       "medoe---k,medoe----]" in got[2][1]
    quick = plan("overcooked", "quick")           # a budget without groups: the 8 cells over every pairing
    assert [name for name, _ in quick] == ["overcooked", "overcooked-ablation"] and len(quick[1][1]) == 6
