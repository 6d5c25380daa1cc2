"""The claims ledger (each claim of ``data/paper.yaml`` with its verdict) and the claims table by table."""

from __future__ import annotations

import dataclasses

from ...core.paper import Claim, claims as paper_claims
from ..records import ArmSummary, EvalRow, LedgerEntry
from ..verdicts import VERDICTS, verdict
from .provenance import ranges
from .rows import summarise


# ---- the claims ledger -------------------------------------------------------------------------------------
def ledger(summary: dict[tuple[str, str], ArmSummary], claims: list | None = None,
           forgetting: dict | None = None) -> list[LedgerEntry]:
    """Per claim of ``paper.yaml`` (or ``claims``: ``Claim`` or their entries): its verdict on ``summary``
    (``verdicts.verdict``), our numbers and effect, the paper's value ("direction only" where it states none),
    and for an inconclusive comparison the runs per arm it would need."""
    claims = [Claim.of(c) for c in claims] if claims is not None else paper_claims()
    out = []
    for claim in claims:
        v = verdict(claim, summary, (forgetting or {}).get(claim.env))
        out.append(LedgerEntry(claim.id, claim.env, claim.claim, claim.section, claim.paper, v.verdict,
                               v.ours or v.why, v.effect, v.runs_needed, v.why))
    return out


def ledger_markdown(entries: list[LedgerEntry]) -> list[str]:
    lines = ["| claim | section | paper | ours | our effect | verdict | runs per arm to decide |",
             "|---|---|---|---|---|---|---:|"]
    for e in entries:
        need = (f"{e.runs_needed:,}" if e.runs_needed is not None else
                "never (no effect seen)" if e.verdict == "inconclusive" else "")
        ours = e.ours + (f" ({e.why})" if e.why and e.why not in e.ours else "")
        lines.append(f"| {e.claim} | {e.section} | {e.paper} | {ours} | {e.effect} | **{e.verdict}** | {need} |")
    counts = {v: sum(e.verdict == v for e in entries) for v in VERDICTS}
    return lines + ["", ", ".join(f"{n} {v}" for v, n in counts.items() if n) + "."]


LEDGER_NOTE = ("Verdicts: **reproduced** when the 95% CI of the difference the claim is about excludes 0 in the "
               "claimed direction (for a level: the CI of the arm's mean lies on the claimed side of it), "
               "**contradicted** when it excludes 0 the other way, **inconclusive** when it holds 0, **not run** "
               "when an arm or study the claim needs is absent, **nothing learned at this budget** when every "
               "run of the arms compared ends below 0.1 (a claim that one arm is above another), or no arm "
               "reaches the level of a \"fewer steps\" claim, **not decided at this budget** when the claim is "
               "that a from-scratch baseline beats an arm and every run of that baseline ended below 0.1 having "
               "run under a tenth of the paper's from-scratch steps (a baseline stopped that early which never "
               "learned is no evidence against the paper). A claim of no difference is an equivalence claim with "
               "the margin δ given beside its effect (declared in paper.yaml before the study), decided only "
               "between two arms that learned: each arm's mean final return is above the nothing-learned level "
               "(0.1 normalised return) and above the mean of its own start (its runs' first evaluation) by "
               "more than δ; otherwise it is **not decided at this budget**, naming the arm that did not learn, "
               "with its numbers. Between "
               "two arms that learned it is **reproduced** when the CI of the difference lies below +δ, "
               "**contradicted** when it lies above 0, **inconclusive** otherwise. Differences: Welch's CI "
               "(unequal variances); our "
               "effect: the difference ± its CI and Cohen's d. *Runs per arm to decide*: the least n per arm at "
               "which a Welch 95% CI would exclude 0 if the observed difference and per-arm standard deviations "
               "held (t at Welch's degrees of freedom for n runs each; against a level, Student t at n - 1). "
               "The paper column gives the value the paper states, or *direction only* where it states none.")

# ---- many tables ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class PerTable:
    """Chainball's claims table by table: the table seeds, the claims, per seed each claim's ledger entry (by
    id) and the per-arm summary the entries read."""
    seeds: list[int]
    claims: list[Claim]
    verdicts: dict[int, dict[str, LedgerEntry]]
    summaries: dict[int, dict[tuple[str, str], ArmSummary]]


def per_table(rows: list[EvalRow], levels: dict, claims: list) -> PerTable | None:
    """Chainball over several table seeds: per claim, its verdict on each table; None with one table or none."""
    seeds = sorted({r.table_seed for r in rows if r.env == "chainball" and r.has_table_seed})
    if len(seeds) < 2:
        return None
    chainball = [c for c in map(Claim.of, claims) if c.env == "chainball"]
    verdicts, summaries = {}, {}
    for ts in seeds:
        summaries[ts] = summarise([r for r in rows if r.env == "chainball" and r.table_seed == ts], None, levels)
        verdicts[ts] = {e.id: e for e in ledger(summaries[ts], chainball)}
    return PerTable(seeds, chainball, verdicts, summaries)


def per_table_markdown(tables: PerTable, best: list[int]) -> list[str]:
    """The claims table by table; ``best``: the best-fitting tables (``tables.table_fit``), marked."""
    seeds = tables.seeds
    lines = [f"Each Chainball claim's verdict on each of the {len(seeds)} target tables (table seeds "
             f"{ranges(seeds)}), and on the best-fitting tables by the declared rule (below).", "",
             "| claim | reproduced | contradicted | inconclusive | other | on the best-fitting tables |",
             "|---|---:|---:|---:|---:|---|"]
    for c in tables.claims:
        got = [tables.verdicts[ts][c.id].verdict for ts in seeds]
        count = {v: got.count(v) for v in VERDICTS}
        other = len(got) - count["reproduced"] - count["contradicted"] - count["inconclusive"]
        on_best = ", ".join(f"{ts}: {tables.verdicts[ts][c.id].verdict}" for ts in best) or "–"
        lines.append(f"| {c.claim} | {count['reproduced']} of {len(seeds)} | {count['contradicted']} | "
                     f"{count['inconclusive']} | {other} | {on_best} |")
    return lines
