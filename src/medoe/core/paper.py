"""The paper's numbers, in one place: ``medoe/data/paper.yaml`` (Table 1, the levels of the learning-curve
claims, and the claims the report's ledger checks). The analyses (``equilibrium``, ``report``) and the
curriculum's plots read them from here."""

from __future__ import annotations

from pathlib import Path

import yaml

#: Table 1's rows, in the paper's order
TABLE1_ROWS = ("suboptimal", "pd_ne", "pd_eps_ne")


def paper_data() -> dict:
    """``paper.yaml`` as data (read afresh at every call: callers may change what they get)."""
    return yaml.safe_load((Path(__file__).resolve().parents[1] / "data" / "paper.yaml").read_text())


def table1() -> dict:
    """Paper Table 1 (Naive STC, 48 runs): per state 1..11, the % of runs whose most likely joint action is
    sub-optimal, and of those the % that are Pareto-dominated (eps-)Nash equilibria (None: no sub-optimal run)."""
    rows = paper_data()["table1"]
    return {k: rows[k] for k in TABLE1_ROWS}
