"""The memory guard's estimate (``medoe.train.memory``) beside the measured peak resident memory of eight
populations, each trained briefly in its own process (``medoe train``, whose summary.json records both):

    python benchmarks/memory_estimate.py [--out DIR]

Every population compiles afresh (``MEDOE_CACHE_DIR=off``: a first run's peak, the compiler's included).
Prints, per population, the estimate, the measured peak (ru_maxrss) and their ratio; the guard is meant to be
at or above the measurement and within a factor 2 of it (tests/test_memory.py checks it, marked slow).
The last column names the guard's pieces (MB): the process when it ran, the compiler and runtime, the state's
copies, the update's temporaries.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (label, config, overrides): every env with each algorithm it trains with, at the sizes that stress the guard:
#: tabular Chainball at many runs, the paper's MLPs on Overcooked and football, and QMIX's replay ring (football's
#: at 1,000 episodes of the paper's 5,000: 0.74 GB a run, so that the ring dominates as it did when the kernel
#: killed the football study). Every run ends with a checkpoint (the state's host copy is part of the peak).
SHAPES = [
    ("chainball IPPO tabular, 512 runs", "configs/chainball/ippo.yaml", ["seeds=512", "total_steps=3200"]),
    ("chainball MAPPO tabular, 64 runs", "configs/chainball/mappo.yaml", ["seeds=64", "total_steps=3200"]),
    ("chainball QMIX, 16 runs", "configs/chainball/qmix.yaml", ["seeds=16", "total_steps=6400"]),
    ("overcooked IPPO MLP [256, 128], 16 runs", "configs/overcooked/ippo.yaml", ["seeds=16", "total_steps=1024"]),
    ("overcooked QMIX, 4 runs", "configs/overcooked/qmix.yaml", ["seeds=4", "total_steps=1"]),
    ("football IPPO [256, 256, 128], 2 runs", "configs/football/attack.yaml", ["seeds=2", "total_steps=16384"]),
    ("football MAPPO 4v4 paper nets, 2 runs", "configs/football/mappo.yaml", ["seeds=2", "total_steps=1"]),
    ("football QMIX [256, 256], ring 1,000 ep, 2 runs", "configs/football/qmix.yaml",
     ["seeds=2", "total_steps=1", "algo.buffer_episodes=1000"]),
]


def measure(config: str, overrides: list[str], out: Path) -> dict:
    done = subprocess.run([sys.executable, "-m", "medoe.cli", "train", str(ROOT / config), *overrides,
                           "eval.period=0", "eval.episodes=4", "checkpoint.period=1", "log.progress=off",
                           "log.tensorboard=false", "--out", str(out)], capture_output=True, text=True,
                          env={**os.environ, "MEDOE_CACHE_DIR": "off"})     # the compiler's peak as a first run's
    if done.returncode != 0:
        raise SystemExit(f"{config}: medoe train failed:\n{done.stderr[-2000:]}")
    machine = json.loads((out / "summary.json").read_text())["machine"]
    return {"estimate": machine["memory_estimate_bytes"], "peak_rss": machine["peak_rss_bytes"],
            "pieces": machine.get("memory_estimate_pieces", {})}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    root = Path(args.out or tempfile.mkdtemp(prefix="medoe-memory-"))
    from medoe.train.memory import STATE_COPIES, TEMPORARY_FACTOR
    print(f"{'population':<48} {'estimate':>10} {'peak RSS':>10} {'ratio':>6}   pieces (MB)")
    ratios = []
    for i, (label, config, overrides) in enumerate(SHAPES):
        m = measure(config, overrides, root / f"shape-{i}")
        p, mb = m["pieces"], 2 ** 20
        pieces = (f"process {p['process'] / mb:.0f} + runtime {p['compile'] / mb:.0f} + state "
                  f"{STATE_COPIES * p['state_per_run'] * p['runs'] / mb:.0f} + temporaries "
                  f"{TEMPORARY_FACTOR * p['temporaries_per_run'] * p['concurrent'] / mb:.0f}") if p else ""
        ratios.append(m["estimate"] / m["peak_rss"])
        print(f"{label:<48} {m['estimate'] / mb:>8.0f}MB {m['peak_rss'] / mb:>8.0f}MB {ratios[-1]:>6.2f}   {pieces}",
              flush=True)
    print(f"estimate / peak: {min(ratios):.2f} to {max(ratios):.2f} (the guard's aim: 1.0 to 2.0)")
    return 0 if all(1.0 <= r <= 2.0 for r in ratios) else 1


if __name__ == "__main__":
    sys.exit(main())
