"""A verdict for each of the paper's claims, from the per-arm summary of our runs (``report.summarise``).

Every claim of ``data/paper.yaml`` gets one of:

* **reproduced** -- the 95% CI of the difference the claim is about excludes 0 in the claimed direction
  (for a level, "near 1.0" or "short of 1.0": the CI of the arm's mean lies on the claimed side of it);
* **contradicted** -- it excludes 0 in the other direction (the CI lies on the other side of the level);
* **inconclusive** -- neither: the CI holds 0. Given with the runs per arm that the observed effect and
  spread would need for the CI to exclude 0 (``runs_needed``);
* **not run** -- an arm, or the study (forgetting), the claim needs is absent from the results;
* **nothing learned at this budget** -- every run of every arm a claim that one arm is above another names
  ends below ``NOTHING_LEARNED`` (or, for "faster", no arm reaches the level): comparing arms none of which
  learned says nothing about the claim;
* **not decided at this budget** -- a claim that a from-scratch baseline beats an arm, where every run of that
  baseline ended below ``NOTHING_LEARNED`` having run under ``BUDGET_SHARE`` (a tenth) of the paper's
  from-scratch steps: a baseline stopped long before the paper's budget that never learned is no evidence
  against the paper's claim that it would; and a claim of no difference between two arms that did not both
  learn (below).

A claim of no difference (``not_above``: "a does not improve on b") is an equivalence claim with a margin
``delta`` declared in ``paper.yaml`` before the data. It is decided only between two arms that learned
(``not_learned``): each arm's mean final return is above the nothing-learned level ``NOTHING_LEARNED`` (a
normalised return; an env without return bounds has no such level, and only the next condition is asked) and
above the mean of its own start (each run's first evaluation) by more than ``delta``. Otherwise it is **not
decided at this budget**, saying which arm did not learn, with its numbers: two arms that both failed are
"equivalent" whatever the method. Between two arms that learned it is reproduced when the CI of the
difference lies below ``+delta``, contradicted when it lies above 0, inconclusive otherwise (with the runs
per arm that would bring the CI's top under ``+delta`` if the observed difference and spread held).

An arm whose runs stopped before their exploration schedule ended (``unfinished`` in its summary: QMIX with
epsilon still above its floor) is no test of a claim about the algorithm: a comparison with it is inconclusive,
saying so, and in "above every baseline" it is left out, saying so.

CIs of a difference are Welch's (unequal variances, Student t at Welch's degrees of freedom); of one arm
against a level, Student t over its runs. The paper states numbers for few claims: where it does (``paper`` in
``paper.yaml``: "near 1.0", "short of 1.0", "no run learns") the value is shown beside ours, and elsewhere the
paper column says "direction only"; our effect is always shown (difference ± CI, and Cohen's d), so that a
claim that holds in direction at a small effect is visible as such.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..core.config import ConfigError
from ..core.paper import Check, Claim, paper_data
from ..core.stats import t_quantile_975
from ..core.style import arm_label
from .records import ArmSummary, ForgettingCurve

VERDICTS = ("reproduced", "contradicted", "inconclusive", "not run", "nothing learned at this budget",
            "not decided at this budget")

#: a comparison of arms whose every run ends below this normalised return is not evidence either way; the
#: level an arm's mean final return must pass to count as learned in an equivalence claim (``not_learned``)
NOTHING_LEARNED = 0.1

#: the share of the paper's from-scratch budget below which a from-scratch arm that learned nothing decides no
#: claim that it beats an arm
BUDGET_SHARE = 0.1

#: ``runs_needed`` looks no further than this many runs per arm
MAX_RUNS = 100_000


@dataclasses.dataclass
class Verdict:
    verdict: str                     # one of VERDICTS
    ours: str                        # our numbers, in a line
    effect: str = ""                 # our effect size: difference ± CI (Cohen's d), or mean against the level
    runs_needed: int | None = None   # inconclusive: runs per arm for the 95% CI to exclude 0 (None: never)
    why: str = ""                    # inconclusive / not run: why, in a few words

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict: got {self.verdict!r}; expected one of {', '.join(VERDICTS)}")


# ---- statistics ------------------------------------------------------------------------------------------
def welch(a, b) -> tuple[float, float, float]:
    """(mean(a) - mean(b), the Welch 95% CI half-width, Welch's degrees of freedom)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    va = a.var(ddof=1) / a.size if a.size > 1 else 0.0
    vb = b.var(ddof=1) / b.size if b.size > 1 else 0.0
    diff, se = float(a.mean() - b.mean()), math.sqrt(va + vb)
    if se == 0:
        return diff, 0.0, float("inf")
    den = (va ** 2 / (a.size - 1) if a.size > 1 else 0.0) + (vb ** 2 / (b.size - 1) if b.size > 1 else 0.0)
    dof = (va + vb) ** 2 / den if den > 0 else float("inf")
    return diff, t_quantile_975(dof) * se, dof


def cohens_d(a, b) -> float | None:
    """The difference of means over the pooled standard deviation (None when it is 0 or undefined)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size < 2 or b.size < 2:
        return None
    pooled = math.sqrt(((a.size - 1) * a.var(ddof=1) + (b.size - 1) * b.var(ddof=1)) / (a.size + b.size - 2))
    return float((a.mean() - b.mean()) / pooled) if pooled > 0 else None


def runs_needed(a, b=None, level: float | None = None) -> int | None:
    """Runs per arm for the 95% CI to exclude 0 if the observed effect and spread held.

    Two arms: the least n with ``t(df_n) * sqrt((s_a^2 + s_b^2) / n) < |mean(a) - mean(b)|``, s the arms'
    sample standard deviations and df_n Welch's degrees of freedom with n runs in each. One arm against
    ``level``: the least n with ``t(n - 1) * s / sqrt(n) < |mean(a) - level|``. None when the observed effect
    is 0 (or no spread was seen with under 2 runs) or more than ``MAX_RUNS`` would be needed."""
    a = np.asarray(a, float)
    if b is not None:
        b = np.asarray(b, float)
        d = abs(float(a.mean() - b.mean()))
        va = a.var(ddof=1) if a.size > 1 else 0.0
        vb = b.var(ddof=1) if b.size > 1 else 0.0
        if d == 0 or va + vb == 0:
            return None

        def half(n):
            den = (va ** 2 + vb ** 2) / (n ** 2 * (n - 1))
            dof = ((va + vb) / n) ** 2 / den if den > 0 else float("inf")
            return t_quantile_975(dof) * math.sqrt((va + vb) / n)
    else:
        d = abs(float(a.mean()) - level)
        v = a.var(ddof=1) if a.size > 1 else 0.0
        if d == 0 or v == 0:
            return None

        def half(n):
            return t_quantile_975(n - 1) * math.sqrt(v / n)
    lo, hi = 2, 2
    while half(hi) >= d:                      # the half-width falls with n: double, then bisect
        if hi >= MAX_RUNS:
            return None
        lo, hi = hi, min(2 * hi, MAX_RUNS)
    while lo < hi:
        mid = (lo + hi) // 2
        if half(mid) < d:
            hi = mid
        else:
            lo = mid + 1
    return hi


# ---- the claims --------------------------------------------------------------------------------------------
@dataclasses.dataclass
class Sample:
    """What a comparison reads of an arm (an ``ArmSummary`` has it all): its name, final mean ± CI, finals, runs."""
    arm: str
    final: float
    final_ci95: float
    finals: list[float]
    runs: int

    @classmethod
    def of(cls, arm: str, values) -> "Sample":
        return cls(arm, float(np.mean(values)), 0.0, values, len(values))


def _arm_text(s) -> str:
    return f"{arm_label(s.arm)} {s.final:.3f} ± {s.final_ci95:.3f} ({s.runs})"


def _compare(a, b, claimed: str, margin: float | None = None) -> Verdict:
    """``claimed``: "above" (a's finals above b's) or "not_above" (no better, within ``margin``)."""
    d, h, _ = welch(a.finals, b.finals)
    cd = cohens_d(a.finals, b.finals)
    effect = f"{d:+.3f} ± {h:.3f}" + (f" (d = {cd:+.2f})" if cd is not None else "")
    ours = f"{_arm_text(a)} vs {_arm_text(b)}"
    if min(a.runs, b.runs) < 2:
        return Verdict("inconclusive", ours, effect, None, "fewer than 2 runs: no confidence interval")
    above, below = d - h > 0, d + h < 0
    if claimed == "above":
        verdict = "reproduced" if above else "contradicted" if below else "inconclusive"
        need = runs_needed(a.finals, b.finals) if verdict == "inconclusive" else None
        return Verdict(verdict, ours, effect, need, "the CI holds 0" if verdict == "inconclusive" else "")
    # "a does not improve on b", within the declared margin: the CI's top below +margin
    effect += f", margin {margin:g}"
    verdict = "reproduced" if d + h < margin else "contradicted" if above else "inconclusive"
    need = None
    if verdict == "inconclusive" and d < margin:        # the n at which the CI's top would fall below the margin
        need = runs_needed(np.asarray(a.finals, float) - margin, b.finals)
    why = (f"the CI reaches past the margin {margin:g} (and holds 0)" if verdict == "inconclusive" else "")
    return Verdict(verdict, ours, effect, need, why)


def not_learned(s: ArmSummary, margin: float) -> str | None:
    """Why an arm did not learn, as an equivalence claim of margin ``margin`` asks of both its arms, or None
    when it did: its mean final return is above ``NOTHING_LEARNED`` (for a normalised return) and above the mean
    of its runs' first evaluations (its start) by more than ``margin``."""
    name, start = arm_label(s.arm), s.start
    if start is None:
        return f"{name}: no first evaluation recorded, so no start to have learned from"
    short = []
    if s.metric == "normalised_return" and not s.final > NOTHING_LEARNED:
        short.append(f"final {s.final:.3f}, not above the nothing-learned level {NOTHING_LEARNED:g}")
    if not s.final - start > margin:
        short.append(f"{s.final - start:+.3f} from its start {start:.3f}, not more than the margin {margin:g}")
    return f"{name} did not learn ({'; '.join(short)})" if short else None


def budget_bound(s: ArmSummary, env: str) -> str | None:
    """Why a from-scratch arm's runs decide no claim that it beats another arm (it ran under a tenth of the
    paper's from-scratch steps and never learned), or None when they do."""
    if s.kind != "from scratch" or s.steps is None or max(s.finals) >= NOTHING_LEARNED:
        return None
    paper = (paper_data().get("budgets", {}).get(env) or {}).get("from_scratch")
    if not isinstance(paper, (int, float)) or s.steps >= BUDGET_SHARE * paper:
        return None
    return (f"{arm_label(s.arm)} ran {s.steps / paper:.0%} of the paper's {paper / 1e6:g}M steps "
            f"({s.steps / 1e6:.2g}M) and never learned (every run below {NOTHING_LEARNED})")


def _against_level(a: ArmSummary, level: float, claimed: str) -> Verdict:
    """``claimed``: "at_least" (the arm's mean reaches the level) or "below" (falls short of it)."""
    m, h = a.final, a.final_ci95
    effect = f"{m - level:+.3f} ± {h:.3f} from {level:g}"
    ours = f"{_arm_text(a)} (level {level:g})"
    if a.runs < 2:
        return Verdict("inconclusive", ours, effect, None, "fewer than 2 runs: no confidence interval")
    if claimed == "at_least":
        verdict = "reproduced" if m - h >= level else "contradicted" if m + h < level else "inconclusive"
    else:
        verdict = "reproduced" if m + h < level else "contradicted" if m - h >= level else "inconclusive"
    need = runs_needed(a.finals, level=level) if verdict == "inconclusive" else None
    return Verdict(verdict, ours, effect, need, "the CI holds the level" if verdict == "inconclusive" else "")


def _worst(verdicts: list[Verdict]) -> str:
    if any(v.verdict == "contradicted" for v in verdicts):
        return "contradicted"
    if all(v.verdict == "reproduced" for v in verdicts):
        return "reproduced"
    return "inconclusive"


def verdict(claim, summary: dict[tuple[str, str], ArmSummary],
            forgetting: dict[str, ForgettingCurve] | None = None) -> Verdict:
    """The verdict of one claim (a ``core.paper.Claim``, or its ``paper.yaml`` entry) on ``summary`` ((env, arm)
    -> ``ArmSummary``) and, for the forgetting claims, ``forgetting`` (arm -> its forgetting curve)."""
    claim = Claim.of(claim)
    c, env = claim.check, claim.env
    kind = c.kind
    get = lambda arm: summary.get((env, arm))  # noqa: E731
    named = c.named
    if kind in ("forgets", "forgets_less"):
        return _forgetting(c, forgetting)
    missing = [a for a in named if get(a) is None]
    present = [get(a) for a in named if get(a) is not None]
    required = [a for a in named if a not in c.others] if kind in ("above_all", "faster") else named
    if any(a in missing for a in required) or not present or (kind in ("above_all", "faster")
                                                               and len(present) < 2):
        return Verdict("not run", "", why=f"missing: {', '.join(missing)}")
    if kind == "not_above":                 # an equivalence: decided only between two arms that learned
        unlearned = [why for why in (not_learned(get(c.arm), c.margin), not_learned(get(c.other), c.margin)) if why]
        if unlearned:
            v = _compare(get(c.arm), get(c.other), kind, c.margin)
            return Verdict("not decided at this budget", v.ours, v.effect,
                           why="; ".join(unlearned) + ": no equivalence is shown between arms that did not both learn")
    if kind in ("above", "above_all") and all(max(s.finals) < NOTHING_LEARNED for s in present):
        return Verdict("nothing learned at this budget", "",
                       why=f"every run of {', '.join(a for a in named if get(a) is not None)} ends below "
                           f"{NOTHING_LEARNED}")
    note = f" (not run: {', '.join(arm_label(a) for a in missing)})" if missing else ""
    unfinished = [get(a).unfinished for a in named if get(a) is not None and get(a).unfinished]
    if kind == "above" and (bound := budget_bound(get(c.arm), env)):
        return Verdict("not decided at this budget", f"{_arm_text(get(c.arm))} vs {_arm_text(get(c.other))}",
                       why=bound)
    if kind in ("above", "not_above"):
        v = _compare(get(c.arm), get(c.other), kind, c.margin)
        return dataclasses.replace(v, verdict="inconclusive", runs_needed=None, why=unfinished[0]) if unfinished else v
    if kind == "above_all":
        early = [o for o in c.others if get(o) is not None and get(o).unfinished]
        if get(c.arm).unfinished or len(early) == len([o for o in c.others if get(o) is not None]):
            return Verdict("inconclusive", _arm_text(get(c.arm)), why="; ".join(unfinished))
        if early:                         # left out as if not run, and said so
            note += "".join(f" (left out: {get(o).unfinished})" for o in early)
        parts = [(o, _compare(get(c.arm), get(o), "above")) for o in c.others
                 if get(o) is not None and o not in early]
        worst = _worst([v for _, v in parts])
        need = [v.runs_needed for _, v in parts if v.verdict == "inconclusive"]
        return Verdict(worst, f"{_arm_text(get(c.arm))}; vs " + ", ".join(_arm_text(get(o)) for o, _ in parts)
                       + note, "; ".join(f"{arm_label(o)} {v.effect}" for o, v in parts),
                       (None if None in need else max(need)) if need else None,
                       "a CI holds 0" if worst == "inconclusive" else "")
    if kind in ("below", "at_least"):
        return _against_level(get(c.arm), c.level, kind)
    if kind == "never":
        best = {o: max(get(o).finals) for o in c.arms}
        ok = all(v <= c.level for v in best.values())
        return Verdict("reproduced" if ok else "contradicted",
                       ", ".join(f"{arm_label(o)}: best run {v:.3f} of {get(o).runs}" for o, v in best.items()),
                       f"level {c.level:g}")
    if kind == "faster":
        return _faster(c, get, [o for o in c.others if get(o) is not None], note)
    raise ConfigError(f"claims: check kind {kind!r} unknown; expected above, not_above, above_all, below, "
                      f"at_least, never, faster, forgets, forgets_less")


def _faster(c: Check, get, others: list[str], note: str) -> Verdict:
    """Steps for each arm's mean curve to reach the level (never = infinitely late). The steps have no CI
    here: reaching first is reproduced, another arm reaching first (or alone) contradicted, no arm reaching
    the level "nothing learned at this budget"."""
    a = get(c.arm)
    inf = float("inf")
    steps = {o: get(o).steps_to_level for o in [c.arm, *others]}
    show = lambda v: f"{v:,}" if v is not None else "never"  # noqa: E731
    ours = ", ".join(f"{arm_label(o)} {show(v)}" for o, v in steps.items()) + f" (level {a.level}){note}"
    if all(v is None for v in steps.values()):
        return Verdict("nothing learned at this budget", ours, why=f"no arm reaches {a.level}")
    mine = steps[c.arm] if steps[c.arm] is not None else inf
    rivals = [v if v is not None else inf for o, v in steps.items() if o != c.arm]
    return Verdict("reproduced" if all(mine < r for r in rivals) else "contradicted", ours,
                   "steps to the level of the mean curve (no CI)")


def _forgetting(c: Check, forgetting: dict[str, ForgettingCurve] | None) -> Verdict:
    """``forgets``: the arm's source-task return falls from the first snapshot to the last; ``forgets_less``:
    its last is above the other arm's. With per-run values the differences get Welch CIs; with mean curves
    only (older forgetting.json) the direction alone decides, marked as such."""
    if not forgetting:
        return Verdict("not run", "", why="no forgetting study (medoe forgetting)")
    arm = forgetting.get(c.arm)
    other = forgetting.get(c.other) if c.kind == "forgets_less" else None
    if arm is None or (c.kind == "forgets_less" and other is None):
        return Verdict("not run", "", why="arm missing from the forgetting study")
    if arm.first is None or (other is not None and other.last is None):
        curve = arm.mean
        return Verdict("inconclusive", f"{c.arm}: {curve[0]:.3f} -> {curve[-1]:.3f} (mean curves)",
                       why="forgetting.json has mean curves only (written by an older medoe): rerun medoe "
                           "forgetting for per-run values")
    if c.kind == "forgets":
        a, b = arm.first, arm.last
        ours = f"{c.arm}: {np.mean(a):.3f} -> {np.mean(b):.3f}"
        v = _compare(Sample.of("first", a), Sample.of("last", b), "above")
    else:
        a, b = arm.last, other.last
        ours = f"last snapshot {c.arm} {np.mean(a):.3f} vs {c.other} {np.mean(b):.3f}"
        v = _compare(Sample.of(c.arm, a), Sample.of(c.other, b), "above")
    return dataclasses.replace(v, ours=ours)


__all__ = ["VERDICTS", "NOTHING_LEARNED", "Verdict", "verdict", "welch", "cohens_d", "runs_needed", "not_learned"]
