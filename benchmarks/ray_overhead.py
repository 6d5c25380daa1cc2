"""What the Ray executor costs on one machine: the Chainball quick study (`medoe reproduce chainball --budget
quick`) with the local executor and with a Ray started on this machine, each into a fresh folder, and whether
their results agree.

    python benchmarks/ray_overhead.py [--out /tmp/ray-overhead] [--budget quick]

Prints the wall time of each (the whole command: plan, every curriculum, the report), the difference, and
the largest difference between the two studies' per-run final returns (0 expected: the executor never
changes results). Ray's own start (~5 s) is included, as a user pays it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path


def run(kind: str, out: Path, budget: str) -> float:
    if out.exists():
        shutil.rmtree(out)
    cmd = [sys.executable, "-m", "medoe.cli", "reproduce", "chainball", "--budget", budget, "--out", str(out),
           "--progress", "off", "--no-estimate", "--executor", kind]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def finals(out: Path) -> dict:
    values = {}
    for summary in sorted((out / "runs").rglob("summary.json")):
        if "shards" in summary.parts:
            continue
        body = json.loads(summary.read_text())
        metric = body["final"]["metric"]
        for r in body["per_run"]:
            values[f"{summary.parent.relative_to(out)}/{r['name']}"] = r.get(metric)
    return values


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="/tmp/ray-overhead")
    p.add_argument("--budget", default="quick")
    args = p.parse_args()
    root = Path(args.out)
    walls = {kind: run(kind, root / kind, args.budget) for kind in ("local", "ray")}
    a, b = finals(root / "local"), finals(root / "ray")
    diff = max((abs(a[k] - b[k]) for k in a if k in b), default=float("nan"))
    print(f"chainball --budget {args.budget}: local {walls['local']:.0f} s, ray {walls['ray']:.0f} s "
          f"({walls['ray'] - walls['local']:+.0f} s, x{walls['ray'] / walls['local']:.2f})")
    print(f"runs compared: {len(set(a) & set(b))} of {len(a)}; largest difference of final returns: {diff:g}")


if __name__ == "__main__":
    main()
