"""Experiment trackers against the real packages (no mocks of their APIs): MLflow read back with
``MlflowClient``, W&B's offline run files read back with W&B's own reader (``wandb leet inspect --json``)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from medoe.core.config import ConfigError
from medoe.core.io import read_jsonl

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("mlflow", reason="pip install 'medoe[mlflow]'")
pytest.importorskip("wandb", reason="pip install 'medoe[wandb]'")

RUNS = ["run-000", "run-001", "run-002", "run-003"]


def _env(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("WANDB_", "MLFLOW_"))}
    env.update(HOME=str(tmp_path / "home"), WANDB_SILENT="true", PYTHONUNBUFFERED="1")
    return env


def _train(out, uri, *extra):
    return [sys.executable, "-m", "medoe.cli", "train", *extra, "--out", str(out), "--progress", "off",
            "--mlflow", uri, "--wandb", "medoe-test"]


def _wandb_records(folder: Path) -> list[dict]:
    """Every record of one offline W&B run folder, through W&B's own reader."""
    wandb_cli = Path(sys.executable).with_name("wandb")
    text = subprocess.run([str(wandb_cli), "leet", "inspect", "--json", str(folder)], capture_output=True,
                          text=True, timeout=120, check=True).stdout
    return [json.loads(line) for line in text.splitlines() if line.strip()]


# slow (about 3 min idle, 6 at load 2: the longest test of the suite). In the default suite the trackers are
# guarded by test_curriculum's trackers test (every stage's members logged, a finished curriculum's stages
# reused) and by the ones below; a kill and resume by test_runner's SIGKILL and SIGTERM tests
@pytest.mark.slow
def test_mlflow_and_wandb_hold_every_member_and_step_once_across_a_kill_and_resume(tmp_path, monkeypatch):
    """4 members -> 4 MLflow child runs under one parent and 4 W&B runs in one group, each holding its
    metrics.jsonl rows at their steps with their names, after a kill -9 mid-run and a resume: MLflow with no
    gap and no duplicate step; W&B with no gap, a step sent twice only with the same values."""
    from mlflow.tracking import MlflowClient
    out, uri = tmp_path / "run", f"file:{tmp_path / 'mlruns'}"
    config = [str(ROOT / "configs/chainball/ippo.yaml"), "seeds=4", "total_steps=400000", "eval.period=5000",
              "checkpoint.period=20000", "eval.episodes=20"]
    proc = subprocess.Popen(_train(out, uri, *config), env=_env(tmp_path), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    deadline, sent, trained = time.time() + 300, 0, 0
    while time.time() < deadline and proc.poll() is None:
        try:        # kill once MLflow holds steps past a checkpoint (or, its thread being the lowest priority,
            sent = json.loads((out / "trackers.json").read_text())["mlflow"]["runs"]["run-000"].get("step", 0)
        except (OSError, ValueError, KeyError):   # once training is well past one)
            pass
        try:
            trained = len((out / "run-000" / "metrics.jsonl").read_text().splitlines()) * 5000
        except OSError:
            pass
        if sent >= 45000 or trained >= 200000:
            break
        time.sleep(0.01)
    assert proc.poll() is None, f"the run ended before it could be killed:\n{proc.stdout.read()}"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert not (out / "summary.json").exists()
    done = subprocess.run(_train(out, uri, "--resume", str(out)), env=_env(tmp_path), capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "warning" not in done.stderr.lower(), done.stderr

    rows = {r: read_jsonl(out / r / "metrics.jsonl") for r in RUNS}
    keys = {k for rs in rows.values() for row in rs for k in row} - {"step"}
    expected = {r: {k: [row["step"] for row in rs if k in row] for k in keys} for r, rs in rows.items()}

    # MLflow: one experiment, one parent, 4 children; each key's history exactly metrics.jsonl's steps
    monkeypatch.setenv("MLFLOW_ALLOW_FILE_STORE", "true")        # MLflow 3 reads a file store only on request
    client = MlflowClient(tracking_uri=uri)
    ledger = json.loads((out / "trackers.json").read_text())
    experiment = client.get_experiment_by_name(ledger["mlflow"]["experiment"])
    runs = client.search_runs([experiment.experiment_id])
    parents = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    children = {r.info.run_name: r for r in runs if "mlflow.parentRunId" in r.data.tags}
    assert len(parents) == 1 and sorted(children) == RUNS
    assert {r.data.tags["mlflow.parentRunId"] for r in children.values()} == {parents[0].info.run_id}
    assert parents[0].data.params["config.algo.lr_actor"] == "0.02"        # the resolved config, once
    for name, run in children.items():
        assert run.info.status == "FINISHED"
        assert run.data.params["seed"] == str(RUNS.index(name)) and len(run.data.params["config_hash"]) == 16
        assert run.data.params["medoe_version"] and run.data.params["git_dirty"] in ("True", "False", "")
        for key in sorted(keys):
            history = client.get_metric_history(run.info.run_id, key)
            assert sorted(m.step for m in history) == expected[name][key], (name, key)
        got = {m.step: m.value for m in client.get_metric_history(run.info.run_id, "eval/normalised_return")}
        assert got == pytest.approx({row["step"]: row["eval/normalised_return"] for row in rows[name]
                                     if "eval/normalised_return" in row})
        assert {a.path for a in client.list_artifacts(run.info.run_id)} >= {"summary.json", "curves.png"}

    # W&B: 4 runs in one group, each resumed once under the same id
    folders = sorted((out / "wandb").glob("offline-run-*"))
    by_id = {}
    for folder in folders:
        by_id.setdefault(folder.name.rsplit("-", 1)[1], []).append(folder)
    assert sorted(by_id) == sorted(ledger["wandb"]["runs"][r]["id"] for r in RUNS)
    groups = set()
    for run_id, parts in by_id.items():
        assert 1 <= len(parts) <= 2, parts    # the first attempt (unless killed before it began) and the resume
        name = next(r for r in RUNS if ledger["wandb"]["runs"][r]["id"] == run_id)
        history: dict[int, dict] = {}
        artifacts = []
        for part in parts:
            for record in _wandb_records(part):
                if record["type"] == "run":
                    groups.add(record["run"]["run_group"])
                    config = record["run"]["config"]["update"]
                    assert config["seed"] == RUNS.index(name) and config["config"]["algo"]["name"] == "ippo"
                elif record["type"] == "history":
                    step = int(record["history"]["step"]["num"])
                    item = {k: v for k, v in record["history"]["item"].items() if not k.startswith("_")}
                    assert history.get(step, item) == item, (name, step)     # sent again: the same values
                    history[step] = item
                elif record["type"] == "artifact":
                    artifacts += [c["path"] for c in record["artifact"]["manifest"]["contents"]]
        for key in sorted(keys):
            assert sorted(s for s, item in history.items() if key in item) == expected[name][key], (name, key)
        assert {"summary.json", "curves.png"} <= set(artifacts)
    assert len(groups) == 1


def test_a_tracker_that_fails_warns_once_and_the_run_goes_on(tmp_path, capsys, monkeypatch):
    from medoe.train.config import load_config
    from medoe.train.trainers import make_trainer
    cfg = load_config(ROOT / "configs/chainball/ippo.yaml",
                      ["seeds=2", "total_steps=8000", "eval.period=2000", "eval.episodes=10",
                       "log.trackers=[tensorboard, mlflow]", "log.mlflow.tracking_uri=http://127.0.0.1:9"])
    monkeypatch.setenv("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "0")
    summary = make_trainer(cfg, tmp_path / "run", progress="off").run()
    err = capsys.readouterr().err
    assert err.count("medoe: warning: mlflow:") == 1 and "the run goes on" in err
    assert 0.0 <= summary.final.mean <= 1.0 and summary.runs == 2 and (tmp_path / "run" / "summary.json").is_file()


def test_a_missing_tracker_package_is_refused_before_any_work(monkeypatch):
    import importlib.util
    from medoe.train.config import load_config
    from medoe.train.trackers import require_packages
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "wandb" else real(name, *a))
    cfg = load_config(ROOT / "configs/chainball/ippo.yaml", ["log.trackers=[wandb]"])
    with pytest.raises(ConfigError, match=r"log.trackers: 'wandb' .*pip install 'medoe\[wandb\]'"):
        require_packages(cfg.log)


@pytest.mark.parametrize("argv, items, overrides", [
    (["train", "c.yaml", "--wandb", "proj", "seeds=4"], ["c.yaml", "seeds=4"],
     ["log.trackers=[tensorboard,wandb]", "log.wandb.project=proj"]),
    (["train", "c.yaml", "--mlflow", "seeds=4"], ["c.yaml", "seeds=4"], ["log.trackers=[tensorboard,mlflow]"]),
    (["train", "--mlflow", "c.yaml", "seeds=4"], ["c.yaml", "seeds=4"], ["log.trackers=[tensorboard,mlflow]"]),
    (["train", "c.yaml", "--mlflow", "file:./mlruns", "--wandb", "p"], ["c.yaml"],
     ["log.trackers=[tensorboard,wandb,mlflow]", "log.wandb.project=p", "log.mlflow.tracking_uri=file:./mlruns"]),
    (["train", "c.yaml"], ["c.yaml"], []),
])
def test_the_tracker_flags_stand_for_log_overrides_in_any_order(argv, items, overrides):
    from medoe.cli import build_parser
    from medoe.cli_parse import parse, log_overrides
    args = parse(build_parser(), argv)
    assert log_overrides(args, args.items) == overrides and args.items == items


def test_the_wandb_offline_notice_comes_before_compiling(tmp_path, monkeypatch, capsys):
    from medoe.train import loop, trackers
    from medoe.train.config import load_config
    from medoe.train.trainers import make_trainer
    monkeypatch.setattr(trackers, "_wandb_key", lambda: False)
    monkeypatch.setattr(trackers, "_said_offline", [])
    seen = []

    def set_up(self, *args, **kwargs):              # where the trainer builds and compiles: stop there
        seen.append(capsys.readouterr().err)
        raise RuntimeError("stopped before compiling")
    monkeypatch.setattr(loop.PopulationTrainer, "_set_up", set_up)
    cfg = load_config(ROOT / "configs/chainball/ippo.yaml", ["log.trackers=[tensorboard, wandb]"])
    with pytest.raises(RuntimeError, match="stopped before compiling"):
        make_trainer(cfg, tmp_path / "run", progress="off")
    assert "medoe: wandb: no API key" in seen[0] and "runs offline" in seen[0]
