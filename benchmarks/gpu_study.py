"""A reproduction in one bounded call: ``medoe reproduce ENV`` step by step, in the order the claims ledger needs
its results, each step started only when its calibrated estimate fits the time left, then the report.

Run by ``benchmarks/gpu_study.sh`` (which makes the interpreter able to run medoe offline first)::

    python benchmarks/gpu_study.py ENV [--device gpu|cpu|auto] [--budget paper|quick|cpu] [--limit-s S]
                                       [--out DIR] [--work DIR] [--steps a,b,...]

The steps, in order (each a curriculum of the reproduction, or part of one; stages are hashed, so a step reuses
what an earlier one trained):

1. ``finetune``: the main curriculum's sources, DoE classifiers and fine-tuning arms (no baselines): the
   curriculum claims (MEDoE against STC + BP, Naive STC and MEDoE against levels);
2. ``forgetting`` (Overcooked): the forgetting study on that fine-tuning stage: the two forgetting claims;
3. ``baseline:NAME``: the from-scratch baselines, one step each, cheapest first (the "above every baseline" and
   "do not learn" claims; QMIX, the slowest, last);
4. ``ablation``, ``ablation-2``, ...: the ablation curricula (the cells the ablation claims compare first).

Before each step its populations are estimated (``medoe reproduce``'s plan: a calibration of each kind of
population, kept for the later steps); a step whose estimate does not fit the time left before ``--limit-s``
(less a reserve for the report) is not started, and neither is any after it, so the study stops cleanly and the
plan names every step it did not reach (``--steps`` runs just those in a second call). A step still running at
the limit is stopped as Ctrl-C stops a run (it checkpoints) and counted as not reached. A step longer than a whole
call (the paper's football fine-tuning) is started when it is the first the call reaches, and so runs in
resumable pieces: each call of the same command with the same ``--work`` skips what is done and resumes the rest
from its checkpoints.

Writes to ``--out`` (at most 8 files): ``report.md``, ``figure3.png``, ``figure4.png``, ``figure5-ENV.png``,
``results.csv.gz``, ``plan.txt`` (the plan, each step's estimate and wall time, what was not reached),
``log.txt`` (by the shell script) and ``environment.json`` (the versions, by ``gpu_env.py``). The training
folders stay in ``--work``.
"""

from __future__ import annotations

import argparse
import gzip
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

REPORT_RESERVE_S = 45.0          # left for the report and copying the files back
FILES = ("report.md", "figure3.png", "figure4.png")


def _curricula(env: str, budget: str, device: str | None, root: Path) -> list[tuple[str, object, Path]]:
    from medoe.curriculum import load_curriculum
    from medoe.studies.rates import _config_path
    from medoe.studies.reproduce import plan
    out = []
    for name, overrides in plan(env, budget):
        cfg, base = load_curriculum(_config_path(f"{env}/curriculum.yaml"), overrides)
        cfg.zoo, cfg.out_dir = str(root / "zoo"), str(root / "runs")
        if device:
            cfg.task_overrides = [*cfg.task_overrides, f"device={device}"]
        out.append((name, cfg, base))
    return out


def steps(env: str, budget: str, device: str | None, root: Path) -> list[tuple[str, list]]:
    """(step name, the curricula it runs as (name, cfg, base, sources reused)) in the ledger's order, the baselines cheapest first by their estimate
    (from the calibrations already cached: call after the whole plan was printed)."""
    import copy

    (main_name, main, base), *ablations = _curricula(env, budget, device, root)
    first = copy.deepcopy(main)
    first.baselines = []
    out: list[tuple[str, list]] = [("finetune", [(main_name, first, base, False)])]
    if env == "overcooked":
        out.append(("forgetting", []))
    costs = []
    for b in main.baselines:
        alone = copy.deepcopy(main)
        alone.baselines = [b]
        costs.append((_estimate([(main_name, alone, base, False)]), b))
    chosen = []
    for _, b in sorted(costs, key=lambda c: float("inf") if c[0] is None else c[0]):   # unestimated last
        chosen = [*chosen, b]
        growing = copy.deepcopy(main)
        growing.baselines = list(chosen)           # the record grows to the whole curriculum's
        out.append((f"baseline:{b.name}", [(main_name, growing, base, False)]))
    for name, cfg, b in ablations:
        out.append((name.replace(f"{env}-", "", 1), [(name, cfg, b, True)]))
    return out


def _estimate(curricula: list) -> float | None:
    """Estimated seconds of what is left of ``curricula``, from cached calibrations only (nothing is timed
    here); None when a population still to run has no estimate."""
    from medoe.studies.reproduce import print_plan
    if not curricula:
        return 0.0
    before, lines = os.environ.get("MEDOE_CALIBRATION_S"), []
    os.environ["MEDOE_CALIBRATION_S"] = "0"
    try:
        eta = print_plan(curricula, estimate=True, log=lines.append)
    finally:
        if before is None:
            del os.environ["MEDOE_CALIBRATION_S"]
        else:
            os.environ["MEDOE_CALIBRATION_S"] = before
    if any("not estimated)" in line for line in lines):
        return None
    return sum(eta.values())


class Deadline:
    """Sends this process SIGINT at ``at``, as Ctrl-C: a training loop takes it as a request to checkpoint and
    stop at its next chunk boundary; elsewhere it is a KeyboardInterrupt. A KeyboardInterrupt can be lost where
    Python ignores exceptions (a garbage-collection callback, a ``__del__``), so while no training loop's handler
    has taken the request, SIGINT is sent again every 2 s until the step ends (``cancel``); once a handler other
    than Python's default has received it, it is never sent twice (a second Ctrl-C stops a run at once)."""

    def __init__(self, at: float):
        self.at, self.fired, self.cancelled = at, False, threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        if self.cancelled.wait(max(0.0, self.at - time.monotonic())):
            return
        while not self.cancelled.is_set():
            taken = signal.getsignal(signal.SIGINT) is not signal.default_int_handler
            self.fired = True
            signal.raise_signal(signal.SIGINT)
            if taken or self.cancelled.wait(2.0):
                return

    def cancel(self):
        self.cancelled.set()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("env", choices=("chainball", "overcooked", "football"))
    parser.add_argument("--device", default="gpu", choices=("gpu", "cpu", "auto"))
    parser.add_argument("--budget", default="paper")
    parser.add_argument("--limit-s", type=float, default=570.0, help="seconds for the whole call (default 570)")
    parser.add_argument("--out", type=Path, default=Path("gpu-study-out"))
    parser.add_argument("--work", type=Path, default=None, help="training folders (default OUT/../gpu-study-work)")
    parser.add_argument("--steps", default="", help="run only these steps (names from plan.txt), comma-separated")
    args = parser.parse_args(argv)
    t0 = time.monotonic()
    if not args.limit_s > REPORT_RESERVE_S:
        raise SystemExit(f"gpu study: --limit-s got {args.limit_s:g}; expected more than {REPORT_RESERVE_S:g} s "
                         f"(the report's reserve)")
    from medoe.core.io import write_text
    from medoe.studies.estimate import fmt_duration
    from medoe.studies.reproduce import check_budget, print_plan
    check_budget(args.env, args.budget)
    root = args.work or args.out.parent / "gpu-study-work"
    args.out.mkdir(parents=True, exist_ok=True)
    plan_lines: list[str] = []

    def note(line: str) -> None:
        print(line, flush=True)
        plan_lines.append(line)

    note(f"gpu study: {args.env} --budget {args.budget} --device {args.device}, limit {args.limit_s:.0f} s, "
         f"training in {root}")
    whole = [(n, c, b, i > 0) for i, (n, c, b) in enumerate(_curricula(args.env, args.budget, args.device, root))]
    print_plan(whole, estimate=True, log=note)          # calibrates (MEDOE_CALIBRATION_S), kept for the steps
    todo = steps(args.env, args.budget, args.device, root)
    wanted = [s for s in args.steps.split(",") if s]
    unknown = [s for s in wanted if s not in {name for name, _ in todo}]
    if unknown:
        raise SystemExit(f"gpu study: --steps: unknown {', '.join(unknown)}; the steps are "
                         f"{', '.join(name for name, _ in todo)}")
    if wanted:
        todo = [s for s in todo if s[0] in wanted]
    note("steps, in the order the claims ledger needs them: " + ", ".join(name for name, _ in todo))
    deadline = t0 + args.limit_s - REPORT_RESERVE_S
    reached, not_reached, ft_dir, started = [], [], None, False
    for name, curricula in todo:
        if not_reached:
            not_reached.append(name)
            continue
        left = deadline - time.monotonic()
        if left <= 0:
            note(f"step {name}: no time left before the limit: not started")
            not_reached.append(name)
            continue
        need = _estimate(curricula)
        need = None if need is None else need + (30.0 if name == "forgetting" else 0.0)
        longer = need is not None and need > args.limit_s - REPORT_RESERVE_S and not started
        if need is not None and need > left and not longer:
            note(f"step {name}: estimated {fmt_duration(need)}, {fmt_duration(max(left, 0))} left: not started")
            not_reached.append(name)
            continue
        note(f"step {name}: " + ("not estimated" if need is None else f"estimated {fmt_duration(need)}")
             + f", {fmt_duration(left)} left: started" + (" (the limit stops it)" if need is None else "")
             + (" (longer than one call: the limit stops it, checkpointed, and the same command with the same "
                "--work resumes it)" if longer else ""))
        started = True
        t, timer = time.monotonic(), None
        try:
            timer = Deadline(deadline)
            ft_dir = _run_step(name, curricula, root, ft_dir)
            timer.cancel()
        except KeyboardInterrupt:
            if timer is not None:
                timer.cancel()
            note(f"step {name}: stopped at the limit after {fmt_duration(time.monotonic() - t)} (checkpointed)")
            not_reached.append(name)
            continue
        reached.append(name)
        note(f"step {name}: done in {fmt_duration(time.monotonic() - t)}")
    note("reached: " + (", ".join(reached) or "none"))
    note("not reached: " + (", ".join(not_reached) or "none")
         + (f" (a second call: --steps {','.join(not_reached)})" if not_reached else ""))
    _report(args.env, root, args.out, note)
    note(f"gpu study: {fmt_duration(time.monotonic() - t0)} in all")
    write_text(args.out / "plan.txt", "\n".join(plan_lines) + "\n")
    return 0


def _run_step(name: str, curricula: list, root: Path, ft_dir):
    from medoe.curriculum import Curriculum
    if name == "forgetting":
        from medoe.analysis.forgetting import forgetting
        if ft_dir is None:
            raise SystemExit("gpu study: the forgetting step needs the finetune step in the same call")
        forgetting([ft_dir], zoo=root / "zoo")
        return ft_dir
    for _, cfg, base, _reused in curricula:
        record = Curriculum(cfg, base, progress="lines").run()
        if name == "finetune":
            ft_dir = record.finetune.dir
    return ft_dir


def _report(env: str, root: Path, out: Path, note) -> None:
    """``medoe report`` on what finished (no episode GIFs), its files copied to ``out``."""
    from medoe.analysis.report import report
    runs = root / "runs"
    for stale in [*FILES, f"figure5-{env}.png", "results.csv.gz"]:
        (out / stale).unlink(missing_ok=True)
    if not list(runs.rglob("curriculum.json")):
        note("report: no curriculum finished within the limit, so there is nothing to report")
        return
    report(runs, render_episodes=False)
    for name in [*FILES, f"figure5-{env}.png"]:
        if (runs / name).is_file():
            shutil.copyfile(runs / name, out / name)
    with open(runs / "results.csv", "rb") as src, gzip.open(out / "results.csv.gz.tmp", "wb") as dst:
        shutil.copyfileobj(src, dst)
    (out / "results.csv.gz.tmp").replace(out / "results.csv.gz")
    note(f"report: {out / 'report.md'}")


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # every file is written (atomically) by now; skip the interpreter's teardown, where XLA can crash after a
    # compile that a step's stop interrupted (seen: a segmentation fault at exit, after all was written)
    os._exit(code)
