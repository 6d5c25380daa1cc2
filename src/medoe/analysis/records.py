"""The analysis layer's records, typed: a run's evaluation (``EvalRow``: one row of ``results.csv``, which
the CSV, the per-arm summary, the ledger, the figures and the per-table claims all read), an arm's runs as
curves (``ArmRuns``), an arm's summary (``ArmSummary``: what a claim's verdict reads), and a claim's entry in
the ledger (``LedgerEntry``)."""

from __future__ import annotations

import dataclasses
import math


@dataclasses.dataclass
class EvalRow:
    """One evaluation of one run: ``results.csv``'s row (``COLUMNS``, in that order on disk)."""
    study: str                       # the curriculum's name
    env: str                         # the paper's environment (``core.paper.env_family``)
    arm: str
    kind: str                        # "curriculum" | "from scratch"
    team: str                        # a fine-tuning run's target team; "" for a baseline
    seed: int | str                  # the run's seed; "" when not recorded
    run: str                         # the run's folder, relative to the results folder where it is inside it
    subtask_steps: int               # steps before the run's first update (N_tot = step + subtask_steps)
    step: int
    n_tot: int
    team_return: float
    normalised_return: float         # NaN for an env without return bounds
    table_seed: int | str = ""       # Chainball's target table; "" for other envs or when not recorded

    @property
    def has_table_seed(self) -> bool:
        return self.table_seed not in ("", None)

    def value(self, metric: str) -> float:
        """``normalised_return`` or ``team_return``."""
        return self.normalised_return if metric == "normalised_return" else self.team_return

    @property
    def normalised(self) -> bool:
        return not math.isnan(self.normalised_return)


#: results.csv's columns, in their order on disk
COLUMNS = [f.name for f in dataclasses.fields(EvalRow)]


@dataclasses.dataclass
class ArmRuns:
    """An arm's runs of one env as curves: run key -> [(N_tot, return), ...] sorted by N_tot."""
    kind: str
    subtask_steps: int
    runs: dict[str, list[tuple[int, float]]]


@dataclasses.dataclass
class ArmSummary:
    """One (env, arm): runs, the final return's mean ± 95% CI and the finals, each run's first evaluation (its
    start), AUC, steps to the level, wall time; ``unfinished``: why its runs are no test of a claim (exploration
    not finished), when they are not."""
    env: str
    arm: str
    kind: str
    runs: int
    metric: str                      # "normalised_return" | "team_return"
    final: float
    final_ci95: float
    finals: list[float]
    auc: float
    auc_ci95: float
    level: float | None
    steps_to_level: int | None
    subtask_steps: int
    wall_s: float | None
    unfinished: str | None = None
    steps: int | None = None          # env steps per run (the last evaluation's step)
    starts: list[float] = dataclasses.field(default_factory=list)   # each run's first evaluation, in finals' order

    @property
    def start(self) -> float | None:
        """The mean of the runs' first evaluations (None when none was recorded)."""
        return float(sum(self.starts) / len(self.starts)) if self.starts else None

    def to_json(self) -> dict:
        """As ``report.json`` writes it: every field but the finals and starts (their mean as ``start``),
        ``unfinished`` only when set."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("finals", "starts")}
        out["start"] = self.start
        if out["unfinished"] is None:
            del out["unfinished"]
        return out


@dataclasses.dataclass
class ForgettingCurve:
    """An arm's source-task normalised return during fine-tuning: the mean per snapshot (averaged over the
    source tasks and runs) and, per run, at the first and last snapshot (None in a forgetting.json written
    before they were recorded)."""
    mean: list[float]
    first: list[float] | None = None
    last: list[float] | None = None


@dataclasses.dataclass
class LedgerEntry:
    """A claim of ``paper.yaml`` with its verdict on our runs."""
    id: str
    env: str
    claim: str
    section: str
    paper: str                       # the paper's value, or "direction only"
    verdict: str                     # one of ``verdicts.VERDICTS``
    ours: str
    effect: str
    runs_needed: int | None
    why: str


__all__ = ["ArmRuns", "ArmSummary", "COLUMNS", "EvalRow", "ForgettingCurve", "LedgerEntry"]
