"""The memory guard's estimate (``medoe.train.memory``) beside the measured peak resident memory of three
populations, each trained briefly in its own process (``medoe train``, whose summary.json records both):

    python benchmarks/memory_estimate.py [--out DIR]

Prints, per population, the estimate, the measured peak (ru_maxrss) and their ratio; the guard is meant to be
within a factor 2 of the measurement (tests/test_memory.py checks it, marked slow).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (label, config, overrides): tabular Chainball at many runs, Overcooked's paper MLP, football's paper MLP
SHAPES = [
    ("chainball tabular, 512 runs", "configs/chainball/ippo.yaml", ["seeds=512", "total_steps=3200"]),
    ("overcooked MLP [256, 128], 16 runs", "configs/overcooked/ippo.yaml", ["seeds=16", "total_steps=1024"]),
    ("football MLP [256, 256, 128], 2 runs", "configs/football/attack.yaml", ["seeds=2", "total_steps=16384"]),
]


def measure(config: str, overrides: list[str], out: Path) -> dict:
    done = subprocess.run([sys.executable, "-m", "medoe.cli", "train", str(ROOT / config), *overrides,
                           "eval.period=0", "eval.episodes=4", "checkpoint.period=0", "log.progress=off",
                           "log.tensorboard=false", "--out", str(out)], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{config}: medoe train failed:\n{done.stderr[-2000:]}")
    machine = json.loads((out / "summary.json").read_text())["machine"]
    return {"estimate": machine["memory_estimate_bytes"], "peak_rss": machine["peak_rss_bytes"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    root = Path(args.out or tempfile.mkdtemp(prefix="medoe-memory-"))
    print(f"{'population':<40} {'estimate':>10} {'peak RSS':>10} {'ratio':>6}")
    for i, (label, config, overrides) in enumerate(SHAPES):
        m = measure(config, overrides, root / f"shape-{i}")
        print(f"{label:<40} {m['estimate'] / 2**20:>8.0f}MB {m['peak_rss'] / 2**20:>8.0f}MB "
              f"{m['estimate'] / m['peak_rss']:>6.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
