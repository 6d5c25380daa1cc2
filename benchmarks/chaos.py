"""Kill a whole reproduction with SIGKILL at moments drawn from a seeded generator, rerun the same command after
each kill, and compare the final folder with an uninterrupted run's (benchmarks/compare_outputs.py: 0
differences expected).

    python benchmarks/chaos.py OUT [--kills 12] [--seed 0] [--env chainball] [--budget quick]

The job is ``medoe reproduce ENV --budget BUDGET --no-estimate`` (zoo, classifiers, three arms, baselines,
ablation, report). It runs once uninterrupted into OUT/reference, timing it (W). Then, into OUT/chaos: for each
of ``--kills`` moments, drawn uniformly over (0, W) by ``numpy.random.default_rng(seed)``, the same command
starts and is killed (its whole process group, SIGKILL) that many seconds after its start; the last line it
printed names the moment (what it was doing). A rerun skips what is done, so the moments cover the whole study.
Finally the command runs to its end, and the two folders are compared.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def command(out: Path, env: str, budget: str) -> list[str]:
    return [sys.executable, "-m", "medoe.cli", "reproduce", env, "--budget", budget, "--no-estimate", "--out",
            str(out), "--progress", "lines"]


def run_until(cmd: list[str], seconds: float | None, log: Path) -> tuple[int | None, str, float]:
    """Run ``cmd`` (killed with its process group after ``seconds``; None: to its end): (exit code, or None
    when killed; its last line; its wall time)."""
    t = time.perf_counter()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    with open(log, "ab") as sink:
        proc = subprocess.Popen(cmd, stdout=sink, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        try:
            code = proc.wait(timeout=seconds)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            code = None
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    return code, (lines[-1] if lines else ""), time.perf_counter() - t


def chaos(out: Path, kills: int, seed: int, env: str, budget: str, log=print) -> int:
    out.mkdir(parents=True, exist_ok=True)
    ref = out / "reference"
    code, _, wall = run_until(command(ref, env, budget), None, out / "reference.log")
    if code != 0:
        raise SystemExit(f"the uninterrupted run failed (exit {code}); see {out / 'reference.log'}")
    log(f"uninterrupted: {wall:.0f} s")
    moments = np.random.default_rng(seed).uniform(0, wall, kills)
    target = out / "chaos"
    for i, moment in enumerate(moments, 1):
        code, last, took = run_until(command(target, env, budget), float(moment), out / "chaos.log")
        what = "finished before the kill" if code is not None else f"killed inside: {last[:150]}"
        log(f"kill {i:2d} at {moment:6.1f} s: {what}")
    code, _, took = run_until(command(target, env, budget), None, out / "chaos.log")
    log(f"final run: exit {code}, {took:.0f} s")
    compare = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "compare_outputs.py"), "diff", str(ref),
                              str(target)], capture_output=True, text=True)
    log(compare.stdout.strip())
    return compare.returncode if code == 0 else 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--kills", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env", default="chainball")
    parser.add_argument("--budget", default="quick")
    args = parser.parse_args()
    sys.exit(chaos(args.out, args.kills, args.seed, args.env, args.budget, log=lambda s: print(s, flush=True)))


if __name__ == "__main__":
    main()
