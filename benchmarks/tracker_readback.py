"""Read a run folder's tracker runs back with the trackers' own readers and compare them with metrics.jsonl.

    python benchmarks/tracker_readback.py RUN_DIR [--metric eval/normalised_return]

MLflow through ``MlflowClient`` (the URI that ``RUN_DIR/trackers.json`` names), W&B's offline files through
W&B's own reader (``wandb leet inspect --json``). Prints the parent and child runs, each member's logged steps of
``--metric`` against its ``metrics.jsonl``, the params and the artefacts.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path


def jsonl_steps(run_dir: Path, member: str, metric: str) -> list[int]:
    rows = [json.loads(line) for line in (run_dir / member / "metrics.jsonl").read_text().splitlines() if line]
    return [r["step"] for r in rows if metric in r]


def mlflow_readback(run_dir: Path, ledger: dict, metric: str) -> None:
    from mlflow.tracking import MlflowClient
    if ledger["uri"].startswith("file:"):
        os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
    client = MlflowClient(tracking_uri=ledger["uri"])
    experiment = client.get_experiment_by_name(ledger["experiment"])
    runs = client.search_runs([experiment.experiment_id],
                              filter_string=f"tags.mlflow.parentRunId = '{ledger['parent']}'")
    parent = client.get_run(ledger["parent"])
    print(f"MLflow {ledger['uri']}: experiment {experiment.name!r}, parent {parent.info.run_name!r} "
          f"({parent.info.status}), {len(runs)} child runs")
    for run in sorted(runs, key=lambda r: r.info.run_name):
        steps = sorted(m.step for m in client.get_metric_history(run.info.run_id, metric))
        same = steps == jsonl_steps(run_dir, run.info.run_name, metric)
        params = run.data.params
        print(f"  {run.info.run_name} {run.info.status}: {len(steps)} steps of {metric} "
              f"{'==' if same else '!='} metrics.jsonl; seed {params.get('seed')}, config_hash "
              f"{params.get('config_hash')}, {len(params)} params, {len(run.data.metrics)} metrics; artefacts "
              f"{sorted(a.path for a in client.list_artifacts(run.info.run_id))}")


def wandb_readback(run_dir: Path, ledger: dict, metric: str) -> None:
    reader = Path(sys.executable).with_name("wandb")
    ids = {info["id"]: name for name, info in ledger["runs"].items()}
    print(f"W&B offline files in {run_dir / 'wandb'} (read with: wandb leet inspect --json)")
    for folder in sorted((run_dir / "wandb").glob("offline-run-*")):
        name = ids.get(folder.name.rsplit("-", 1)[1], "?")
        text = subprocess.run([str(reader), "leet", "inspect", "--json", str(folder)], capture_output=True,
                              text=True, check=True).stdout
        records = [json.loads(line) for line in text.splitlines() if line.strip()]
        run = next(r["run"] for r in records if r["type"] == "run")
        steps = sorted(int(r["history"]["step"]["num"]) for r in records
                       if r["type"] == "history" and metric in r["history"]["item"])
        artefacts = [c["path"] for r in records if r["type"] == "artifact" for c in r["artifact"]["manifest"]["contents"]]
        config = run["config"]["update"]
        print(f"  {folder.name} ({name}): project {run['project']!r}, group {run['run_group']!r}, job_type "
              f"{run['job_type']!r}; {len(steps)} steps of {metric} "
              f"{'==' if steps == jsonl_steps(run_dir, name, metric) else '!='} metrics.jsonl; seed "
              f"{config.get('seed')}, config_hash {config.get('config_hash')}; artefacts {sorted(artefacts)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--metric", default="eval/normalised_return")
    args = parser.parse_args()
    ledger = json.loads((args.run_dir / "trackers.json").read_text())
    if "mlflow" in ledger:
        mlflow_readback(args.run_dir, ledger["mlflow"], args.metric)
    if "wandb" in ledger:
        wandb_readback(args.run_dir, ledger["wandb"], args.metric)


if __name__ == "__main__":
    main()
