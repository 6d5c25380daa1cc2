"""Chainball policy analysis: the paper's equilibrium table (Table 1) and exact returns of tabular policies.

``medoe analyse equilibrium RUN_DIR [--eps 0.05]``. A Chainball state is a stage game whose common payoff is
the forward probability ``F[s, a1..an]`` (reference spec §8.2). For each run of a population and each chain
state, the run's *most likely joint action* takes every agent's most likely action (the first on a tie, as
``argmax`` does: a state an agent never saw keeps equal logits and so reads as action 0). It is

* **sub-optimal** when its forward probability is below the state's maximum;
* a **Nash equilibrium** when no agent can raise the forward probability by changing its own action alone,
  and an **epsilon-Nash equilibrium** when none can raise it by more than ``eps`` (in forward probability).

A sub-optimal equilibrium of a common-payoff game is Pareto-dominated by the optimal joint action (itself an
equilibrium), so these are the paper's "PD NE" and "PD eps-NE" rows: the percentages of the *sub-optimal*
runs whose joint action is an (eps-)equilibrium ("-" where no run is sub-optimal).

Beside it, every run's **exact** expected return: the finite-horizon policy evaluation of its final policy on
the table (``chainball.policy_values``), no sampling, at its own evaluation temperature, at one common
temperature for every arm (T = 1 on the logits, the authors' evaluation), and greedily; normalised by the
task's exact optimum and worst case. Where the run directory holds snapshots (``checkpoint.snapshots``), the
same exact returns over training, and the steps at which each arm's mean reaches 0.9.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ..core.config import ConfigError
from ..core.curves import mean_curve, steps_to_level
from ..core.io import read_tree, write_json, write_text
from ..core.records import read_curriculum, read_population
from ..core.stats import mean_ci95
from ..core.paper import table1

#: Paper Table 1 (Naive STC, 48 runs), from ``data/paper.yaml`` (``core.paper.table1``)
PAPER_TABLE1 = table1()
ROW_TITLES = {"suboptimal": "Sub-optimal", "pd_ne": "PD NE", "pd_eps_ne": "PD eps-NE"}
LEVEL = 0.9


def softmax_probs(logits: np.ndarray, temperature) -> np.ndarray:
    """Action probabilities of tabular logits ``[..., A, L]`` at ``temperature`` (scalar or ``[...]``)."""
    t = np.asarray(temperature, np.float64)
    z = np.asarray(logits, np.float64) / t.reshape(t.shape + (1, 1))
    z = z - z.max(axis=-2, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-2, keepdims=True)


def most_likely_actions(logits: np.ndarray) -> np.ndarray:
    """Each agent's most likely action per location, ``[..., n, A, L]`` -> ``[..., n, L]`` (first on ties)."""
    return np.argmax(logits, axis=-2)


def stage_game(table: np.ndarray, joint: np.ndarray, eps: float, tol: float = 1e-9) -> dict:
    """Per run and location (``joint`` ``[R, n, L]``): sub-optimal, Nash, eps-Nash (bool ``[R, L]``) and the
    best unilateral gain in forward probability (``[R, L]``)."""
    from ..envs.chainball import joint_action_forward
    n = joint.shape[-2]
    value = joint_action_forward(table, joint)                          # [R, L]
    best = table.reshape(table.shape[0], -1).max(axis=1)                 # [L]
    gain = np.zeros_like(value)
    for i in range(n):
        for a in range(table.shape[1]):
            other = joint.copy()
            other[..., i, :] = a
            gain = np.maximum(gain, joint_action_forward(table, other) - value)
    return {"suboptimal": value < best - tol, "nash": gain <= tol, "eps_nash": gain <= eps + tol, "gain": gain,
            "forward": value}


@dataclasses.dataclass
class Table1Rows:
    """Table 1's rows for some runs, one value per chain state: % sub-optimal, and of those % PD NE and % PD
    eps-NE (None: no sub-optimal run); ``n_suboptimal``: the count behind the first row (one population's);
    ``runs``: how many runs (rows pooled over populations)."""
    suboptimal: list[float]
    pd_ne: list[float | None]
    pd_eps_ne: list[float | None]
    n_suboptimal: list[int] | None = None
    runs: int | None = None

    def row(self, key: str) -> list:
        """A row by its key in ``ROW_TITLES`` (suboptimal, pd_ne, pd_eps_ne)."""
        return getattr(self, key)

    def to_json(self) -> dict:
        """A population's rows (with ``n_suboptimal``) or pooled ones (``runs`` first), as written."""
        rows = {"suboptimal": self.suboptimal, "pd_ne": self.pd_ne, "pd_eps_ne": self.pd_eps_ne}
        if self.runs is not None:
            return {"runs": self.runs, **rows}
        return {**rows, "n_suboptimal": self.n_suboptimal}


@dataclasses.dataclass
class ExactReturns:
    """Exact expected normalised returns at each run's own evaluation temperature, at T = 1 and greedily (per
    run, or their mean ± CI)."""
    own: object
    t1: object
    greedy: object

    def items(self):
        return (("own", self.own), ("t1", self.t1), ("greedy", self.greedy))


@dataclasses.dataclass
class ArmEquilibrium:
    """One arm of a population: its runs, Table 1 rows, evaluation temperatures, exact returns (mean ± CI and
    per run), distance of its rows to the paper's, and the exact curves from snapshots (None: no snapshots)."""
    runs: int
    table1: Table1Rows
    eval_temperature: list
    exact: ExactReturns              # of {"mean", "ci95"}
    exact_per_run: ExactReturns      # of [per run]
    distance_to_paper: dict | None
    exact_curve: dict | None = None  # {"steps", "own", "steps_to_<level>_own", "t1", ..., "greedy", ...}

    def to_json(self) -> dict:
        out = {"runs": self.runs, "table1": self.table1.to_json(), "eval_temperature": self.eval_temperature,
               "exact": dict(self.exact.items()), "exact_per_run": dict(self.exact_per_run.items()),
               "distance_to_paper": self.distance_to_paper}
        if self.exact_curve is not None:
            out["exact_curve"] = self.exact_curve
        return out


@dataclasses.dataclass
class Equilibrium:
    """``equilibrium.json``: a Chainball population's Table 1 and exact returns, per arm, and per run."""
    run_dir: str
    env: str
    table_seed: int | None
    eps: float
    update: int
    step: int
    states: list[int]
    paper: dict | None
    arms: dict[str, ArmEquilibrium]
    per_run: list[dict]

    def to_json(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["run_dir"] = Path(self.run_dir).name      # the folder the record is in: no path, so it moves with it
        out["arms"] = {arm: e.to_json() for arm, e in self.arms.items()}
        return out


def table1_rows(game: dict, runs: np.ndarray, states: range) -> Table1Rows:
    """The three Table 1 rows (percentages per state) over the runs selected by the boolean mask ``runs``."""
    sub = game["suboptimal"][runs]
    rows = Table1Rows([], [], [], [])
    for s in states:
        k = int(sub[:, s].sum())
        rows.n_suboptimal.append(k)
        rows.suboptimal.append(100.0 * k / max(int(runs.sum()), 1))
        for row, flag in ((rows.pd_ne, "nash"), (rows.pd_eps_ne, "eps_nash")):
            row.append(None if k == 0 else 100.0 * int((sub[:, s] & game[flag][runs][:, s]).sum()) / k)
    return rows


def pool_table1(analyses: list[Equilibrium], arm: str) -> Table1Rows:
    """Table 1 rows of ``arm`` pooled over several populations' analyses (counts re-weighted by runs)."""
    n = sum(a.arms[arm].runs for a in analyses)
    pooled = Table1Rows([], [], [], runs=n)
    for s in range(len(analyses[0].states)):
        sub = [a.arms[arm].table1.n_suboptimal[s] for a in analyses]
        pooled.suboptimal.append(100.0 * sum(sub) / n)
        for key in ("pd_ne", "pd_eps_ne"):
            k = sum(sub)
            hits = sum(a.arms[arm].table1.row(key)[s] * c / 100.0 for a, c in zip(analyses, sub) if c)
            pooled.row(key).append(None if k == 0 else 100.0 * hits / k)
    return pooled


def row_distance(ours: list, paper: list) -> float | None:
    """Mean absolute difference in percentage points over the states where both rows have a value."""
    pairs = [(a, b) for a, b in zip(ours, paper) if a is not None and b is not None]
    return float(np.mean([abs(a - b) for a, b in pairs])) if pairs else None


def noise_floor(percent: list, n_runs: int, n_paper: int = 48, draws: int = 4000, seed: int = 0) -> float:
    """Expected ``row_distance`` between two independent samples of ``n_runs`` and ``n_paper`` runs drawn from
    the same per-state probabilities ``percent``: the distance a perfect reconstruction would still show."""
    rng = np.random.default_rng(seed)
    p = np.clip(np.asarray(percent, np.float64) / 100.0, 0.0, 1.0)
    a = rng.binomial(n_runs, p, size=(draws, p.size)) / n_runs
    b = rng.binomial(n_paper, p, size=(draws, p.size)) / n_paper
    return float(100.0 * np.abs(a - b).mean())


def distance_spread(percent: list, n_runs: int, paper: list, draws: int = 4000, seed: int = 0) -> float:
    """Standard deviation of ``row_distance`` to ``paper`` over resamples of ``n_runs`` runs from our per-state
    percentages (a parametric bootstrap): how much of a difference between two candidates' distances is noise."""
    rng = np.random.default_rng(seed)
    p = np.clip(np.asarray(percent, np.float64) / 100.0, 0.0, 1.0)
    sample = 100.0 * rng.binomial(n_runs, p, size=(draws, p.size)) / n_runs
    return float(np.abs(sample - np.asarray(paper, np.float64)).mean(axis=1).std())


# ---- a population on disk --------------------------------------------------------------------------------------
class TabularPopulation:
    """A Chainball population's runs read back from its run directory: its config, environment, labels and
    evaluation temperatures, and its actor logits at the final checkpoint or at any snapshot."""

    def __init__(self, run_dir: str | Path):
        from ..envs.chainball import Chainball
        from ..envs.build import build_env
        from ..train.config import load_config
        self.dir = Path(run_dir)
        if not (self.dir / "population.json").is_file():
            raise ConfigError(f"{self.dir}: no population.json; expected a run directory written by 'medoe train' "
                              f"or a curriculum stage")
        self.cfg = load_config(self.dir / "config.yaml")
        self.env = build_env(self.cfg)
        if not isinstance(self.env, Chainball):
            raise ConfigError(f"{self.dir}: env {self.cfg.env.id!r} is not a Chainball task; the equilibrium "
                              f"analysis needs Chainball's forward table")
        if getattr(self.cfg.algo, "actor", None) is None or self.cfg.algo.actor.kind != "tabular":
            raise ConfigError(f"{self.dir}: algo {self.cfg.algo.name!r} has no tabular actor; the analysis reads "
                              f"actor tables")
        info = read_population(self.dir)
        self.population = info.runs
        self.runs = [r.to_json() for r in info.runs]          # as equilibrium.json writes them
        self.steps_per_update = info.steps_per_update
        self.labels = [r.arm or self.cfg.name for r in info.runs]
        self.update, state = self._final_state()
        self.modulated = "doe" in state.get("frozen", {})
        self.final_logits = state["params"]["actor"]["w"][:len(self.runs)]
        self.eval_temperature = self._eval_temperatures()
        lo, hi = self.env.return_bounds()
        self.bounds = (lo, hi)

    def _final_state(self):
        from ..train.checkpoints import load_checkpoint
        update, tree = load_checkpoint(self.dir)
        return update, tree["state"]

    def _eval_temperatures(self) -> np.ndarray:
        """Each run's evaluation temperature, as the runner evaluates it (nan: greedy)."""
        from ..algos import FineTunePieces, make_algo, run_eval_temperatures
        if self.cfg.eval.greedy:
            return np.full(len(self.runs), np.nan)
        algo = make_algo(self.cfg.algo, self.env, pieces=FineTunePieces(doe="table") if self.modulated else None)
        return run_eval_temperatures(algo, self.cfg.eval.temperature, [r.hyper for r in self.population]).astype(float)

    def snapshots(self) -> list[tuple[int, np.ndarray]]:
        """(step, actor logits ``[R, n, A, L]``) of every snapshot, in step order."""
        out = []
        for path in sorted((self.dir / "snapshots").glob("update-*.npz")):
            tree, meta = read_tree(path)
            out.append((int(meta["step"]), tree["actor"]["w"][:len(self.runs)]))
        return out

    def normalise(self, team_return):
        lo, hi = self.bounds
        return (np.asarray(team_return) - lo) / (hi - lo)

    def exact_returns(self, logits: np.ndarray) -> ExactReturns:
        """Normalised exact expected returns ``[R]`` of the runs' policies with these logits: at each run's
        evaluation temperature (``own``), at T = 1 (``t1``), and greedily (``greedy``)."""
        from ..envs.chainball import joint_action_forward, policy_values, product_forward
        env, n = self.env, self.env.n_agents
        team = lambda forward: n * policy_values(env.cfg, forward)
        greedy = self.normalise(team(joint_action_forward(env.table, most_likely_actions(logits))))
        t1 = self.normalise(team(product_forward(env.table, softmax_probs(logits, 1.0))))
        own_t = np.where(np.isnan(self.eval_temperature), 1.0, self.eval_temperature)
        own = self.normalise(team(product_forward(env.table, softmax_probs(logits, own_t[:, None]))))
        own = np.where(np.isnan(self.eval_temperature), greedy, own)
        return ExactReturns(own, t1, greedy)


def _summarise(values: np.ndarray) -> dict:
    m, ci = mean_ci95(values)
    return {"mean": float(m), "ci95": float(ci)}


def _over(exact: ExactReturns, fn) -> ExactReturns:
    return ExactReturns(*(fn(v) for _, v in exact.items()))


def analyse(run_dir: str | Path, eps: float = 0.05) -> Equilibrium:
    """The equilibrium table and exact returns, per arm, of one Chainball population; writes
    ``equilibrium.json`` and ``equilibrium.md`` into the run directory and returns the JSON's content."""
    pop = TabularPopulation(run_dir)
    chain = pop.env.cfg.chain_length
    states = range(1, chain + 1)
    game = stage_game(pop.env.table, most_likely_actions(pop.final_logits), eps)
    exact = pop.exact_returns(pop.final_logits)
    labels = np.array(pop.labels)
    # the paper's rows are of the 4-agent Chainball-11 target
    paper = PAPER_TABLE1 if pop.env.cfg.roles is None and chain == len(PAPER_TABLE1["suboptimal"]) else None
    snaps = pop.snapshots()
    curves = [(step, pop.exact_returns(logits)) for step, logits in snaps]
    arms = {}
    for arm in dict.fromkeys(pop.labels):
        mask = labels == arm
        rows = table1_rows(game, mask, states)
        entry = ArmEquilibrium(
            runs=int(mask.sum()), table1=rows,
            eval_temperature=sorted({("greedy" if math.isnan(t) else float(t)) for t in pop.eval_temperature[mask]},
                                    key=str),
            exact=_over(exact, lambda v: _summarise(v[mask])),
            exact_per_run=_over(exact, lambda v: [float(x) for x in v[mask]]),
            distance_to_paper=({k: row_distance(rows.row(k), paper[k]) for k in paper} if paper else None))
        if curves:
            steps = [s for s, _ in curves]
            entry.exact_curve = {"steps": steps}
            for k, _ in exact.items():
                mean = [float(m) for m in mean_curve(np.stack([dict(c.items())[k][mask] for _, c in curves],
                                                              axis=1))[0]]
                entry.exact_curve[k] = mean
                entry.exact_curve[f"steps_to_{LEVEL}_{k}"] = steps_to_level(steps, mean, LEVEL)
        arms[arm] = entry
    result = Equilibrium(
        run_dir=str(pop.dir), env=pop.cfg.env.id, table_seed=getattr(pop.env.cfg, "table_seed", None), eps=eps,
        update=pop.update, step=pop.update * pop.steps_per_update, states=list(states), paper=paper, arms=arms,
        per_run=[{"name": r["name"], "arm": a, "most_likely": most_likely_actions(pop.final_logits)[i].T[
            1:chain + 1].tolist(), **{f"exact_{k}": float(v[i]) for k, v in exact.items()}}
                 for i, (r, a) in enumerate(zip(pop.runs, pop.labels))])
    write_json(pop.dir / "equilibrium.json", result.to_json())
    write_text(pop.dir / "equilibrium.md", markdown(result))
    return result


def _cell(v) -> str:
    return "-" if v is None else f"{v:.0f}"


def markdown(result: Equilibrium) -> str:
    """The analysis as Markdown: per arm the three Table 1 rows beside the paper's, and the exact returns."""
    states, paper = result.states, result.paper
    head = ("| row | " + " | ".join(str(s) for s in states) + (" | distance |" if paper else " |") + "\n|---|"
            + "---:|" * (len(states) + bool(paper)))
    lines = [f"# Chainball equilibrium analysis: {result.env} (table seed {result.table_seed})", "",
             f"{Path(result.run_dir).name}, final policies at step {result.step:,}; eps = {result.eps} (forward "
             f"probability). Percent of runs whose most likely joint action is sub-optimal, and of those the percent "
             f"that are Pareto-dominated Nash / eps-Nash equilibria."
             + (" Distance: mean absolute difference to the paper's row (Naive STC, 48 runs) in percentage points."
                if paper else ""), ""]
    for arm, e in result.arms.items():
        lines += [f"## {arm} ({e.runs} runs; evaluated at T = "
                  f"{', '.join(str(t) for t in e.eval_temperature)})", "", head]
        for key, title in ROW_TITLES.items():
            ours = " | ".join(_cell(v) for v in e.table1.row(key))
            if not paper:
                lines.append(f"| {title} | {ours} |")
                continue
            lines.append(f"| {title} (ours) | {ours} | {_cell(e.distance_to_paper[key])} |")
            lines.append(f"| {title} (paper) | " + " | ".join(_cell(v) for v in paper[key]) + " | |")
        text = {k: f"{v['mean']:.3f} ± {v['ci95']:.3f}" for k, v in e.exact.items()}
        lines += ["", "Exact expected normalised return of the final policies (mean ± 95% CI over runs): "
                  f"at the arm's evaluation temperature {text['own']}; at T = 1 {text['t1']}; "
                  f"greedy {text['greedy']}."]
        if e.exact_curve is not None:
            c = e.exact_curve
            reach = lambda k: f"{c[f'steps_to_{LEVEL}_{k}']:,}" if c[f"steps_to_{LEVEL}_{k}"] is not None else "never"
            lines.append(f"Steps at which the exact mean first reaches {LEVEL} (fine-tuning steps, from snapshots): "
                         f"own temperature {reach('own')}, T = 1 {reach('t1')}, greedy {reach('greedy')}.")
        lines.append("")
    return "\n".join(lines)


def analyse_any(path: str | Path, eps: float = 0.05) -> list[Equilibrium]:
    """``analyse`` a population directory, or every tabular Chainball population of a curriculum's results
    directory (the one holding ``curriculum.json``)."""
    path = Path(path)
    if (path / "population.json").is_file():
        return [analyse(path, eps)]
    record = path / "curriculum.json"
    if not record.is_file():
        raise ConfigError(f"{path}: neither a run directory (population.json) nor a curriculum's results "
                          f"(curriculum.json)")
    rec = read_curriculum(record)
    dirs = [rec.finetune.dir] + [b.dir for b in rec.baselines]
    out = []
    for d in dirs:
        try:
            out.append(analyse(d, eps))
        except ConfigError as err:      # e.g. QMIX baselines: no actor tables
            print(f"skipped {d}: {err}")
    return out
