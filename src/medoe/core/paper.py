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


def env_family(env_id: str) -> str:
    """The paper's environment an env id belongs to (``chainball-11-att`` -> ``chainball``); a user's env id is
    its own family."""
    return env_id.split("-")[0]


def paper_level(env_id: str) -> float | None:
    """The return level of the paper's learning-curve claims for ``env_id``'s environment (None: it gives none)."""
    return paper_data()["levels"].get(env_family(env_id))


def table1() -> dict:
    """Paper Table 1 (Naive STC, 48 runs): per state 1..11, the % of runs whose most likely joint action is
    sub-optimal, and of those the % that are Pareto-dominated (eps-)Nash equilibria (None: no sub-optimal run)."""
    rows = paper_data()["table1"]
    return {k: rows[k] for k in TABLE1_ROWS}
