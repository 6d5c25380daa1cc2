"""``medoe bench parity``: our learners on two tasks the field knows, at the settings JaxMARL publishes for its
feed-forward IPPO baselines, with returns at equal env steps and env-steps/s.

* Tasks: MPE simple spread v3 (3 agents, JaxMARL's, 26-step episodes as its own loop gives) and JaxMARL's
  Overcooked on cramped_room (400-step episodes, the env's shaped reward annealed 1 -> 0 over 2.5M steps
  during training). Both are reached by import path, as a user would (``configs/parity/``).
* Budgets: IPPO at the budget the peer was measured at (Overcooked 1M, MPE 2M: its learning rate anneals to 0
  over the run, so a return "at 1M steps" of a 5M run is another setting) and at 5M; MAPPO at 2M; QMIX at
  its config's 1M. ``total_steps=N`` on the command line sets one budget for all.
* Learners, settings fixed before any run (``configs/parity/*.yaml``):
  - **IPPO**: ``ippo_ff_mpe`` / ``ippo_ff_overcooked``'s published values (one tanh actor-critic shared by
    the agents, lr 2.5e-4 annealed linearly, 16 envs x 128 steps, 4 epochs x 4 minibatches, clip 0.2 on ratio
    and value, vf_coef 0.5, entropy 0.01, grad norm 0.5, lambda-return targets, advantages normalised per
    minibatch);
  - **MAPPO**: the same settings with a centralised critic on the env's state (JaxMARL's MAPPO baselines are
    recurrent, so the feed-forward peer's settings are the nearest published ones);
  - **QMIX**: medoe's QMIX defaults (EPyMARL's: agent MLP [256, 256], lr 5e-4, soft targets tau 0.01,
    double Q, rewards standardised, epsilon 1 -> 0.05 over 10% of the budget), 8 envs, a 1,000-episode ring
    of float16 observations (Overcooked's 400-step episodes of 520 features do not fit EPyMARL's 5,000), and the
    same shaping on Overcooked.
* Scores: every run's evaluation at the config's period (32 episodes, sampling from the policy, QMIX greedy),
  the team return (the sum over agents, the task's reward alone, never the shaped one), mean +- sd over seeds
  at each reported step; env-steps/s of the whole population from the run's own timing (compile excluded).

Beside ours, JaxMARL's IPPO at the same budget: issue 27's measurement of its own scripts on this machine
(``PEER``), and, where ``benchmarks/jaxmarl_peer.py --json OUT/peer-<task>-<budget>M.json`` has been run into
the same folder, that run's team return (our evaluator's definition, on its final policies) and env-steps/s.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
from pathlib import Path

import numpy as np

from ..core.curves import eval_curve
from ..core.io import write_text
from ..core.records import read_summary
from ..core.runtime import setup_jax
from ..train.config import load_config
from .rates import _config_path

#: task -> (title, IPPO config, QMIX config)
TASKS = {"mpe": ("MPE simple spread v3 (3 agents)", "parity/ippo-mpe.yaml", "parity/qmix-mpe.yaml"),
         "overcooked": ("Overcooked cramped_room", "parity/ippo-overcooked.yaml", "parity/qmix-overcooked.yaml")}
LEARNERS = ("ippo", "mappo", "qmix")
#: issue 27's side-by-side measurement of JaxMARL's own IPPO scripts here: budget -> (mean, sd, seeds), the
#: return after a run of that many steps (the learning rate annealed to 0 over it)
PEER = {"mpe": {2_000_000: (-65.0, 3.7, 4)}, "overcooked": {1_000_000: (212.7, 45.9, 3)}}
REPORT_AT = (1_000_000, 2_000_000, 5_000_000)
#: (learner, task) -> the budgets it runs at: IPPO at the peer's measured one (annealing over the same steps)
#: and 5M; MAPPO at 2M; QMIX at its config's (1M)
BUDGETS = {("ippo", "mpe"): (2_000_000, 5_000_000), ("ippo", "overcooked"): (1_000_000, 5_000_000),
           ("mappo", "mpe"): (2_000_000,), ("mappo", "overcooked"): (2_000_000,)}


def _config(task: str, learner: str, overrides: list[str]):
    _, ippo, qmix = TASKS[task]
    path = _config_path(qmix if learner == "qmix" else ippo)
    extra = ["algo.name=mappo"] if learner == "mappo" else []
    return load_config(path, [*extra, *overrides, f"name=parity-{learner}-{task}", "log.progress=off"])


def at_steps(run_dirs: list[Path], steps: int) -> tuple[int, np.ndarray] | None:
    """(the evaluation step, each run's team return there): the first evaluation at or after ``steps``."""
    values, where = [], None
    for run in run_dirs:
        xs, ys = eval_curve(run, "eval/team_return")
        hit = [i for i, x in enumerate(xs) if x >= steps]
        if not hit:
            return None
        where = xs[hit[0]]
        values.append(ys[hit[0]])
    return where, np.asarray(values, float)


@dataclasses.dataclass
class AtSteps:
    """The runs' team return at the first evaluation at or after a reported step."""
    step: int
    mean: float
    sd: float
    runs: list[float]


@dataclasses.dataclass
class ParityRow:
    """One learner on one task at one budget: a row of the table (and of ``parity.json``)."""
    task: str
    learner: str
    seeds: int
    total_steps: int
    env_steps_per_s: float
    compile_s: float = 0.0
    machine: dict = dataclasses.field(default_factory=dict)
    at: dict[str, AtSteps] = dataclasses.field(default_factory=dict)      # str(reported step) -> its returns


@dataclasses.dataclass
class PeerRun:
    """``benchmarks/jaxmarl_peer.py --json``'s result: JaxMARL's IPPO run here (the fields the table reads)."""
    team_mean: float
    team_sd: float
    seeds: int
    env_steps_per_s: float


def run_one(task: str, learner: str, root: Path, overrides: list[str]) -> ParityRow:
    from ..train.trainers import make_trainer
    cfg = _config(task, learner, overrides)
    out = root / f"{learner}-{task}-{cfg.total_steps / 1e6:g}M"
    make_trainer(cfg, out, resume=True, progress="off").run()
    record = read_summary(out)
    runs = sorted(p for p in out.glob("run-*") if p.is_dir())
    row = ParityRow(task, learner, cfg.seeds, cfg.total_steps, float(record.env_steps_per_s),
                    float(record.compile_s), record.machine)
    for steps in REPORT_AT:
        got = at_steps(runs, steps) if steps <= cfg.total_steps else None
        if got is not None:
            step, values = got
            row.at[str(steps)] = AtSteps(int(step), float(values.mean()),
                                         float(values.std(ddof=1)) if len(values) > 1 else 0.0, values.tolist())
    return row


def peer_runs(root: Path) -> dict[tuple[str, int], PeerRun]:
    """``benchmarks/jaxmarl_peer.py --json`` results kept beside the runs (``peer-<task>-<budget>M.json``):
    (task, budget) -> its row."""
    found = {}
    for path in sorted(Path(root).glob("peer-*.json")):
        row = json.loads(path.read_text())
        found[(row.pop("task"), int(row.pop("steps")))] = PeerRun(
            **{f.name: row[f.name] for f in dataclasses.fields(PeerRun)})
    return found


def markdown(rows: list[ParityRow], measured: dict[tuple[str, int], PeerRun] | None = None) -> str:
    """The parity table; ``measured``: ``peer_runs``, JaxMARL's script run here at the same budget."""
    measured = measured or {}
    lines = ["| task | learner | budget | seeds | " + " | ".join(f"at {s / 1e6:g}M steps" for s in REPORT_AT)
             + " | JaxMARL IPPO, same budget: issue 27 | measured here | env-steps/s (JaxMARL's) |",
             "|---|---|---:|---:|" + "---:|" * len(REPORT_AT) + "---|---|---:|"]
    for r in rows:
        cells = []
        for s in REPORT_AT:
            a = r.at.get(str(s))
            cells.append("" if a is None else f"{a.mean:.1f} ± {a.sd:.1f}")
        ippo = r.learner == "ippo"
        peer = PEER.get(r.task, {}).get(r.total_steps) if ippo else None
        peer = "" if peer is None else f"{peer[0]:.1f} ± {peer[1]:.1f} ({peer[2]} seeds)"
        here = measured.get((r.task, r.total_steps)) if ippo else None
        rate = f"{r.env_steps_per_s:,.0f}"
        if here is not None:
            rate += f" ({here.env_steps_per_s:,.0f})"
            here = f"{here.team_mean:.1f} ± {here.team_sd:.1f} ({here.seeds} seeds)"
        lines.append(f"| {TASKS[r.task][0]} | {r.learner.upper()} | {r.total_steps / 1e6:g}M | {r.seeds} | "
                     + " | ".join(cells) + f" | {peer} | {here or ''} | {rate} |")
    return "\n".join(lines) + "\n"


def parity(tasks=("mpe", "overcooked"), learners=LEARNERS, out: str | None = None, overrides=()) -> list[ParityRow]:
    """Train each learner on each task (resumable: a finished population is read back, not rerun) and print
    the parity table; writes ``parity.json`` and ``parity.md`` under ``out``."""
    setup_jax()
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-parity-"))
    rows = []
    print("Team return (sum over agents, task reward only) at equal env steps: mean ± sd over seeds; "
          "env-steps/s of the population (compile excluded)", flush=True)
    for task in tasks:
        for learner in learners:
            given = any(o.startswith("total_steps=") for o in overrides)
            budgets = (None,) if given else BUDGETS.get((learner, task), (None,))
            for budget in budgets:
                extra = [] if budget is None else [f"total_steps={budget}"]
                row = run_one(task, learner, root, [*extra, *overrides])
                rows.append(row)
                at = ", ".join(f"{int(k) / 1e6:g}M: {v.mean:.1f} ± {v.sd:.1f}" for k, v in row.at.items())
                print(f"{TASKS[task][0]:<34} {learner.upper():<6} {row.total_steps / 1e6:g}M budget, "
                      f"{row.seeds} seeds  {at}  {row.env_steps_per_s:,.0f} env-steps/s", flush=True)
    text = markdown(rows, peer_runs(root))
    write_text(root / "parity.json", json.dumps([dataclasses.asdict(r) for r in rows], indent=2))
    write_text(root / "parity.md", text)
    print(text + f"(runs written to {root})")
    return rows
