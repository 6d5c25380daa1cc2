"""The Ray executor against a real Ray started by the test (``ray.init(num_cpus=1)``, on this machine: one task at
a time in one reused worker, as the suite's other worker holds the second core; nothing here depends on how many
run side by side, the shards' merge is ordered): a tiny
Chainball curriculum, split into shards, gives the local executor's zoo and results; a worker killed in the
middle of a fine-tuning task (by its pid) is replaced, the task resumes from its checkpoint, and the results
are still the same."""

import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from medoe import zoo as zoo_lib  # noqa: E402
from medoe.curriculum import Curriculum, load_curriculum  # noqa: E402
from test_curriculum import CB, write_curriculum as write_tiny  # noqa: E402

def write_curriculum(folder: Path, finetune_steps: int = 16000) -> Path:
    """test_curriculum's tiny curriculum: 2 pairings, Naive STC and MEDoE, 3 IPPO runs."""
    return write_tiny(folder, combine=[[0, 0], [1, 1]], classifier={"max_epochs": 2, "batch_size": 256},
                      finetune={"task": str(CB / "finetune.yaml"), "arms": ["naive", "medoe"], "seeds": 1,
                                "overrides": [f"total_steps={finetune_steps}", "eval.period=4000", "eval.episodes=10",
                                              "checkpoint.period=4000", "log.tensorboard=false"]},
                      baselines=[{"name": "ippo", "task": str(CB / "ippo.yaml"), "seeds": 3,
                                  "overrides": ["total_steps=4000", "eval.period=2000", "eval.episodes=10"]}])


def run(path: Path, *overrides: str) -> dict:
    cfg, base = load_curriculum(path, list(overrides))
    return Curriculum(cfg, base, progress="off", log=lambda *_: None).run()


@pytest.fixture(scope="module")
def local_cluster():
    ray.init(num_cpus=1, include_dashboard=False, configure_logging=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("local")
    return folder, run(write_curriculum(folder))


DOE_MEANS: dict[str, list[float]] = {}


def metrics(path: Path, key: str) -> list[dict]:
    """A run's metrics.jsonl without the logged batch mean of D (``train/doe_mean``, a diagnostic), which goes
    to ``DOE_MEANS[key]``: XLA sums a batch in another order when the population is split, which moves its
    last bits (nothing learned or evaluated depends on it)."""
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    DOE_MEANS[key] = [row.pop("train/doe_mean") for row in rows if "train/doe_mean" in row]
    return rows


def outcome(folder: Path, record) -> dict:
    """What must not depend on the executor: every run's metrics, every zoo team's weights and buffers, and
    the classifiers."""
    out = {"per_run": [part.summary.per_run for part in [record.finetune, *record.baselines]]}
    for part in [record.finetune, *record.baselines]:
        for r in part.summary.per_run:
            key = f"{Path(part.dir).name}/{r.name}"
            out[key] = metrics(Path(part.dir) / r.name / "metrics.jsonl", f"{folder}:{key}")
    for entry in sorted((folder / "zoo").rglob("*.safetensors")) + sorted((folder / "zoo").rglob("*.npz")):
        out[str(entry.relative_to(folder))] = entry.read_bytes()
    return out


def test_ray_executor_with_shards_gives_the_local_results(local_cluster, reference, tmp_path):
    ref_folder, ref_record = reference
    record = run(write_curriculum(tmp_path), "executor.kind=ray", "executor.max_runs_per_task=2")
    assert outcome(tmp_path, record) == outcome(ref_folder, ref_record)
    ours = {k.split(":", 1)[1]: v for k, v in DOE_MEANS.items() if k.startswith(f"{tmp_path}:")}
    theirs = {k.split(":", 1)[1]: v for k, v in DOE_MEANS.items() if k.startswith(f"{ref_folder}:")}
    assert ours.keys() == theirs.keys() and sum(len(v) for v in ours.values()) > 0
    for key in ours:
        assert np.allclose(ours[key], theirs[key], rtol=1e-6, atol=0)
    ft = Path(record.finetune.dir)
    assert sorted(p.name for p in (ft / "shards").iterdir()) == ["runs-000-002", "runs-002-004"]
    info = json.loads((ft / "population.json").read_text())
    assert [r["name"] for r in info["runs"]] == ["run-000", "run-001", "run-002", "run-003"]
    assert json.loads((ft / "shards" / "runs-000-002" / "task.json").read_text())["task"].startswith("finetune:")
    assert not zoo_lib.verify(next((tmp_path / "zoo").glob("*/combined/*")))
    # a rerun finds everything done
    again = run(write_curriculum(tmp_path), "executor.kind=ray", "executor.max_runs_per_task=2")
    assert again.finetune.summary.per_run == record.finetune.summary.per_run


@pytest.mark.slow     # ~45 s; a killed local run and curriculum resume: test_runner.py, test_curriculum.py
def test_a_killed_worker_is_replaced_and_its_task_resumes(local_cluster, tmp_path):
    path = write_curriculum(tmp_path, finetune_steps=400000)
    reference_dir = tmp_path / "local"
    reference_dir.mkdir()
    expected = run(write_curriculum(reference_dir, finetune_steps=400000), "finetune.arms=[naive]")

    box = {}
    thread = threading.Thread(target=lambda: box.update(record=run(path, "executor.kind=ray", "finetune.arms=[naive]")))
    thread.start()
    deadline, killed = time.time() + 300, None
    while time.time() < deadline and thread.is_alive():
        ft = list((tmp_path / "runs" / "tiny").glob("tiny-finetune-*"))
        if ft and list((ft[0] / "checkpoints").glob("*.npz")) and (ft[0] / "task.json").exists():
            killed = json.loads((ft[0] / "task.json").read_text())["pid"]
            os.kill(killed, signal.SIGKILL)
            break
        time.sleep(0.01)
    thread.join(timeout=300)
    assert killed is not None, "the fine-tuning task finished before the kill"
    record = box["record"]
    ft = Path(record.finetune.dir)
    assert json.loads((ft / "task.json").read_text())["pid"] != killed          # a second attempt ran it
    assert record.finetune.summary.per_run == expected.finetune.summary.per_run
    for r in record.finetune.summary.per_run:
        theirs = Path(expected.finetune.dir) / r.name / "metrics.jsonl"
        assert (ft / r.name / "metrics.jsonl").read_text() == theirs.read_text()
