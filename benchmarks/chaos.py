"""Kill a whole reproduction with SIGKILL at moments drawn from a seeded generator, rerun the same command after
each kill, and compare the final folder with an uninterrupted run's (benchmarks/compare_outputs.py: 0
differences expected).

    python benchmarks/chaos.py OUT [--kills 12] [--seed 0] [--env chainball] [--budget quick]
    python benchmarks/chaos.py OUT --ray --kills 4 [--seed 0] [--budget quick]      # Ray workers killed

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
        code, last, _, _ = run_until(command(target, env, budget), gap, out / "chaos.log")
        what = ("finished before the kill" if code is not None else
                f"killed inside: {last[:150]}" if last else "killed before its first line")
        log(f"kill {i:2d} at {moment:6.1f} s of the study ({gap:5.1f} s into run {i}): {what}")
    code, _, took, _ = run_until(command(target, env, budget), None, out / "chaos.log")
    log(f"final run: exit {code}, {took:.0f} s")
    compare = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "compare_outputs.py"), "diff", str(ref),
                              str(target)], capture_output=True, text=True)
    log(compare.stdout.strip())
    return compare.returncode if code == 0 else 1


def ray_command(out: Path, budget: str, kills: int) -> list[str]:
    """The Chainball curriculum on the Ray executor (Ray started on this machine), with enough retries for the
    kills (a task whose worker dies is run again by Ray and resumes from its population's last checkpoint)."""
    return [sys.executable, "-m", "medoe.cli", "curriculum", "run", str(ROOT / "configs" / "chainball" /
            "curriculum.yaml"), f"budget={budget}", "executor.kind=ray", f"executor.max_retries={kills + 1}",
            "--zoo", str(out / "zoo"), "--out-dir", str(out / "runs"), "--progress", "lines"]


def _live_worker(results: Path, killed: set[int]) -> tuple[int, str] | None:
    """(pid, task) of the newest task a Ray worker has started (its ``task.json``) that is still alive."""
    import json
    newest = None
    for path in results.rglob("task.json"):
        try:
            info = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        pid = info.get("pid")
        if pid in killed or not pid:
            continue
        try:
            os.kill(pid, 0)
        except OSError:
            continue
        if newest is None or info.get("started", 0) > newest[2]:
            newest = (pid, info.get("task", "?"), info.get("started", 0))
    return None if newest is None else newest[:2]


def ray_chaos(out: Path, kills: int, seed: int, budget: str, log=print) -> int:
    """The curriculum on Ray, once uninterrupted (W), then once more with a Ray worker killed (SIGKILL) at each
    of ``kills`` moments drawn over W (seeded, sorted): at each, the newest task still running. The driver is
    never killed; Ray runs each killed task again. The two folders are compared."""
    out.mkdir(parents=True, exist_ok=True)
    code, _, wall, _ = run_until(ray_command(out / "reference", budget, kills), None, out / "reference.log")
    if code != 0:
        raise SystemExit(f"the uninterrupted Ray run failed (exit {code}); see {out / 'reference.log'}")
    log(f"uninterrupted on Ray: {wall:.0f} s")
    moments = list(np.sort(np.random.default_rng(seed).uniform(0, wall, kills)))
    target = out / "chaos"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    killed: set[int] = set()
    with open(out / "chaos.log", "ab") as sink:
        proc = subprocess.Popen(ray_command(target, budget, kills), stdout=sink, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True)
        t = time.perf_counter()
        while proc.poll() is None:
            now = time.perf_counter() - t
            if moments and now >= moments[0]:
                worker = _live_worker(target / "runs", killed)
                if worker is not None:                  # else: between tasks; the next poll tries again
                    moment = moments.pop(0)
                    os.kill(worker[0], signal.SIGKILL)
                    killed.add(worker[0])
                    log(f"kill {kills - len(moments):2d} at {moment:6.1f} s ({now:5.1f} s in): worker {worker[0]} "
                        f"running {worker[1]}")
            time.sleep(0.05)
    log(f"Ray run: exit {proc.returncode}, {time.perf_counter() - t:.0f} s; {len(killed)} workers killed"
        + (f", {len(moments)} moments after its end" if moments else ""))
    compare = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "compare_outputs.py"), "diff",
                              str(out / "reference"), str(target)], capture_output=True, text=True)
    log(compare.stdout.strip())
    return compare.returncode if proc.returncode == 0 else 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--kills", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env", default="chainball")
    parser.add_argument("--budget", default="quick")
    parser.add_argument("--ray", action="store_true", help="kill Ray workers of the Chainball curriculum instead "
                        "(the driver runs on; --kills moments, default 12)")
    args = parser.parse_args()
    say = lambda s: print(s, flush=True)  # noqa: E731
    if args.ray:
        sys.exit(ray_chaos(args.out, args.kills, args.seed, args.budget, log=say))
    sys.exit(chaos(args.out, args.kills, args.seed, args.env, args.budget, log=say))


if __name__ == "__main__":
    main()
