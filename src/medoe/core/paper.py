"""The paper's numbers, in one place: ``medoe/data/paper.yaml`` (Table 1, the levels of the learning-curve
claims, and the claims the report's ledger checks). The analyses (``equilibrium``, ``report``) and the
curriculum's plots read them from here."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import yaml

from .config import ConfigError

#: Table 1's rows, in the paper's order
TABLE1_ROWS = ("suboptimal", "pd_ne", "pd_eps_ne")


def paper_data() -> dict:
    """``paper.yaml`` as data (read afresh at every call: callers may change what they get)."""
    return yaml.safe_load((Path(__file__).resolve().parents[1] / "data" / "paper.yaml").read_text())


@dataclasses.dataclass(frozen=True)
class Check:
    """How a claim is checked: its ``kind`` (above, not_above, above_all, below, at_least, never, faster,
    forgets, forgets_less), the arm it concerns, the arm or arms it is compared with, the level; for a claim of
    no difference (``not_above``) the equivalence margin and why it is that."""
    kind: str
    arm: str | None = None
    other: str | None = None
    others: tuple[str, ...] = ()
    arms: tuple[str, ...] = ()
    level: float | None = None
    margin: float | None = None
    margin_reason: str | None = None

    @property
    def named(self) -> list[str]:
        """Every arm the check names: its arm, the other, the others, the arms."""
        return [a for a in (self.arm, self.other) if a is not None] + list(self.others) + list(self.arms)


@dataclasses.dataclass(frozen=True)
class Claim:
    """A claim of the paper that the report's ledger checks (``paper.yaml``'s ``claims``)."""
    id: str
    env: str
    section: str
    claim: str
    check: Check
    paper: str = "direction only"        # the value the paper states, or "direction only"

    @classmethod
    def of(cls, entry) -> "Claim":
        """A claim from its ``paper.yaml`` entry (a dict), or the claim itself."""
        if isinstance(entry, cls):
            return entry
        check = dict(entry["check"])
        check = Check(**{**check, **{k: tuple(check[k]) for k in ("others", "arms") if k in check}})
        if check.kind == "not_above" and (check.margin is None or not check.margin > 0 or not check.margin_reason):
            raise ConfigError(f"paper.yaml: claim {entry.get('id')!r} is a claim of no difference (not_above) "
                              f"without an equivalence margin: give check.margin (> 0, in the claim's metric) "
                              f"and check.margin_reason, fixed before the study runs")
        return cls(**{**entry, "check": check})


def claims(data: dict | None = None) -> list[Claim]:
    """The claims of ``paper.yaml`` (or of ``data``, its contents), typed."""
    return [Claim.of(c) for c in (data or paper_data())["claims"]]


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
