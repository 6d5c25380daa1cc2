"""Kill a whole reproduction with SIGKILL at moments drawn from a seeded generator, rerun the same command after
each kill, and compare the final folder with an uninterrupted run's (benchmarks/compare_outputs.py: 0
differences expected).

    python benchmarks/chaos.py OUT [--kills 12] [--seed 0] [--env chainball] [--budget quick]

The job is ``medoe reproduce ENV --budget BUDGET --no-estimate`` (zoo, classifiers, three arms, baselines,
ablation, report). It runs once uninterrupted into OUT/reference, timing it (W). Then, into OUT/chaos: for each
of ``--kills`` moments, drawn uniformly over W by ``numpy.random.default_rng(seed)`` and sorted, the same command
starts and is killed (its whole process group, SIGKILL) once it has worked the gap to the moment before; the
last line it printed names the moment (what it was doing). A rerun skips what is done and resumes what was cut,
so the moments fall across the whole study. Finally the command runs to its end, and the two folders are
compared.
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


def run_until(cmd: list[str], seconds: float | None, log: Path) -> tuple[int | None, str, float, float | None]:
    """Run ``cmd`` (its process group killed with SIGKILL ``seconds`` after its start; None: to its end):
    (exit code, None when killed; the last line it printed, or "" when none yet; its wall time; when it
    printed its first line)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    start = log.stat().st_size if log.exists() else 0
    t = time.perf_counter()
    first = None
    with open(log, "ab") as sink:
        proc = subprocess.Popen(cmd, stdout=sink, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        while proc.poll() is None:
            now = time.perf_counter() - t
            if first is None and log.stat().st_size > start:
                first = now
            if seconds is not None and now >= seconds:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                break
            time.sleep(0.02)
    code = None if proc.returncode == -signal.SIGKILL else proc.returncode
    with open(log, "rb") as f:
        f.seek(start)
        lines = [ln for ln in f.read().decode(errors="replace").splitlines() if ln.strip()]
    return code, (lines[-1] if lines else ""), time.perf_counter() - t, first


def chaos(out: Path, kills: int, seed: int, env: str, budget: str, log=print) -> int:
    """The moments are drawn over the uninterrupted run's wall time W and sorted; run i is killed the gap to
    the moment before it after its first line (its start-up, which redoes nothing, not counted), so that
    the kills fall across the whole study as a rerun picks up where the last one was cut."""
    out.mkdir(parents=True, exist_ok=True)
    ref = out / "reference"
    code, _, wall, startup = run_until(command(ref, env, budget), None, out / "reference.log")
    if code != 0:
        raise SystemExit(f"the uninterrupted run failed (exit {code}); see {out / 'reference.log'}")
    startup = startup or 0.0
    log(f"uninterrupted: {wall:.0f} s (its first line after {startup:.1f} s)")
    moments = np.sort(np.random.default_rng(seed).uniform(0, wall - startup, kills))
    target, before = out / "chaos", 0.0
    for i, moment in enumerate(moments, 1):
        gap = float(moment - before) + startup
        before = float(moment)
        code, last, took, _ = run_until(command(target, env, budget), gap, out / "chaos.log")
        what = ("finished before the kill" if code is not None else
                f"killed inside: {last[:150]}" if last else "killed before its first line")
        log(f"kill {i:2d} at {moment:6.1f} s of the study ({gap:5.1f} s into run {i}): {what}")
    code, _, took, _ = run_until(command(target, env, budget), None, out / "chaos.log")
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
