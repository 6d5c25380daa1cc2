"""An odd population on two cores: our IPPO at JaxMARL's Overcooked settings (``configs/parity/ippo-overcooked.yaml``)
at 2, 3 and 4 runs, with the runs rotated between the cores (this checkout) and without (an older checkout, given
by ``--before``), beside JaxMARL's own script at the same number of seeds, back to back.

    python benchmarks/odd_population.py --before /tmp/before-wt --peer-repo /tmp/jaxmarl-peer --steps 245760

``--before`` is a checkout (``git worktree add /tmp/before-wt COMMIT``) whose ``src`` is put first on the path
of its runs; ``--peer-repo`` holds JaxMARL's ``baselines/IPPO`` (``benchmarks/jaxmarl_peer.py``). Each
measurement is a fresh process; the rate is the population's training env-steps/s (``summary.json``'s
``timing.env_steps_per_s``: compile excluded, every run's steps), the peer's the same (its ``--json``).
Nothing else should run meanwhile.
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


def ours(src: Path, runs: int, steps: int, out: Path) -> float:
    env = {**os.environ, "PYTHONPATH": str(src)}
    cmd = [sys.executable, "-m", "medoe", "train", str(ROOT / "configs" / "parity" / "ippo-overcooked.yaml"),
           f"seeds={runs}", f"total_steps={steps}", "eval.period=0", "eval.at_start=false", "eval.episodes=1",
           "checkpoint.period=0", "log.tensorboard=false", "--out", str(out), "--progress", "off"]
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    return json.loads((out / "summary.json").read_text())["timing"]["env_steps_per_s"]


def peer(repo: Path, seeds: int, steps: int, out: Path, tries: int = 4, limit_s: float = 240) -> tuple[float, int]:
    """The peer's rate, and how many of its tries hung: on this CPU its program now and then never finishes (it
    waits with the cores idle; seen at 65,536, 131,072 and 245,760 steps per seed), so a try that passes
    ``limit_s`` is stopped and the script run again."""
    cmd = [sys.executable, str(ROOT / "benchmarks" / "jaxmarl_peer.py"), "--repo", str(repo), "--task", "overcooked",
           "--steps", str(steps), "--seeds", str(seeds), "--episodes", "1", "--json", str(out)]
    for hung in range(tries):
        try:
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, timeout=limit_s)
            return json.loads(out.read_text())["env_steps_per_s"], hung
        except subprocess.TimeoutExpired:
            continue
    raise SystemExit(f"JaxMARL's script hung {tries} times at {seeds} seeds")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--before", type=Path, required=True, help="a checkout without the rotation")
    p.add_argument("--peer-repo", type=Path, required=True, help="a checkout holding JaxMARL's baselines/IPPO")
    p.add_argument("--steps", type=int, default=245_760, help="env steps per run")
    p.add_argument("--runs", default="2,3,4")
    args = p.parse_args()
    work = Path(tempfile.mkdtemp(prefix="medoe-odd-"))
    import platform
    cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor())
    print(f"{cpu}, {os.cpu_count()} cores; {args.steps:,} env steps per run; training env-steps/s of the population")
    print(f"{'runs':>4} {'before':>9} {'rotated':>9} {'JaxMARL':>9} {'rotated/before':>15} {'rotated/JaxMARL':>16}")
    rows = []
    for n in [int(x) for x in args.runs.split(",")]:
        before = ours(args.before / "src", n, args.steps, work / f"before-{n}")
        after = ours(ROOT / "src", n, args.steps, work / f"after-{n}")
        theirs, hung = peer(args.peer_repo, n, args.steps, work / f"peer-{n}.json")
        rows.append({"runs": n, "before": before, "rotated": after, "jaxmarl": theirs, "jaxmarl_hung": hung})
        print(f"{n:>4} {before:>9,.0f} {after:>9,.0f} {theirs:>9,.0f} {after / before:>15.2f} {after / theirs:>16.2f}"
              + (f"   (JaxMARL's script hung {hung} time(s) first, rerun)" if hung else ""), flush=True)
    (work / "odd_population.json").write_text(json.dumps(rows, indent=1))
    print(f"(runs in {work})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
