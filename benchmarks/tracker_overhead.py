"""What W&B and MLflow cost a population: the same run without trackers and with both, back to back.

    python benchmarks/tracker_overhead.py [--repeats 2] [--chainball-steps 200000] [--overcooked-steps 40000]
                                          [--cases chainball,overcooked]

Two populations, as issue 37 asks: Chainball tabular IPPO, P = 48 (configs/chainball/ippo.yaml) and Overcooked
MLP IPPO, P = 16 (configs/overcooked/ippo.yaml), each at its eval period of 10 rows per run. Each repeat
trains ``off`` (metrics.jsonl and TensorBoard, today's default) then ``on`` (the same plus W&B offline and
MLflow in a local sqlite store), in fresh folders, one process each so that neither inherits the other's
compiled programs or tracker threads. Reported: the training wall time (``summary.json`` ``timing.train_s``:
the loop from the first chunk to the last checkpoint, what a tracker could slow), its ratio on / off, and
the process's whole wall time (imports, compile, tracker start-up, the final upload). Time it alone.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CASES = {
    "chainball P=48": ("configs/chainball/ippo.yaml", "seeds=48", "chainball_steps"),
    "overcooked P=16": ("configs/overcooked/ippo.yaml", "seeds=16", "overcooked_steps"),
}


def run(config: str, seeds: str, steps: int, out: Path, trackers: bool) -> dict:
    command = [sys.executable, "-m", "medoe.cli", "train", str(ROOT / config), seeds, f"total_steps={steps}",
               f"eval.period={steps // 10}", f"checkpoint.period={steps // 2}", "--out", str(out),
               "--progress", "off"]
    if trackers:
        command += ["--wandb", "medoe-overhead", "--mlflow"]
    env = {k: v for k, v in os.environ.items() if not k.startswith(("WANDB_", "MLFLOW_"))}
    env["WANDB_SILENT"] = "true"
    t = time.perf_counter()
    subprocess.run(command, check=True, env=env, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    summary = json.loads((out / "summary.json").read_text())
    return {"train_s": summary["timing"]["train_s"], "wall_s": wall, "cpu": summary["machine"].get("cpu")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--chainball-steps", type=int, default=200_000)
    parser.add_argument("--overcooked-steps", type=int, default=40_000)
    parser.add_argument("--cases", default="chainball,overcooked", help="which populations (comma-separated)")
    args = parser.parse_args()
    chosen = args.cases.split(",")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for case, (config, seeds, steps_arg) in CASES.items():
            if case.split()[0] not in chosen:
                continue
            steps = getattr(args, steps_arg)
            times = {"off": [], "on": []}
            for r in range(args.repeats):
                for mode in ("off", "on"):
                    result = run(config, seeds, steps, Path(tmp) / f"{case.split()[0]}-{mode}-{r}", mode == "on")
                    times[mode].append(result)
                    print(f"{case} {mode} #{r + 1}: train {result['train_s']:.1f} s, process {result['wall_s']:.1f} s",
                          flush=True)
            rows.append((case, steps, times, result["cpu"]))
    print(f"\n| population | steps per run | train s off | train s on | on / off | process s off | process s on |")
    print("|---|---|---|---|---|---|---|")
    for case, steps, times, cpu in rows:
        off = [t["train_s"] for t in times["off"]]
        on = [t["train_s"] for t in times["on"]]
        ratio = sum(on) / sum(off)

        def fmt(values):
            return " / ".join(f"{x:.1f}" for x in values)
        print(f"| {case} | {steps:,} | {fmt(off)} | {fmt(on)} | {ratio:.3f} | "
              f"{fmt(t['wall_s'] for t in times['off'])} | {fmt(t['wall_s'] for t in times['on'])} |")
    print(f"\nCPU: {rows[0][3]}")


if __name__ == "__main__":
    main()
