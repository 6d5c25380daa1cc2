"""The claims ledger's verdicts: a table of synthetic results that must give each verdict, and the runs a
comparison would need."""

import numpy as np
import pytest
from scipy import stats

from medoe.analysis.records import ArmSummary, ForgettingCurve as Curve
from medoe.analysis.verdicts import runs_needed, verdict, welch
from medoe.core.stats import mean_ci95


def _summary(env, arms, steps=None, starts=None):
    """(env, arm) -> its ArmSummary, from {arm: (finals, steps to the level)}; every run starts at 0 unless
    ``starts`` ({arm: each run's first evaluation}) says otherwise."""
    starts = starts or {}
    return {(env, arm): ArmSummary(env=env, arm=arm, kind="from scratch" if arm in ("ippo", "mappo", "qmix") else
                                   "curriculum", runs=len(v), metric="normalised_return",
                                   final=float(np.mean(v)), final_ci95=float(mean_ci95(v)[1]), finals=list(v),
                                   auc=0.0, auc_ci95=0.0, level=0.9, steps_to_level=reach, subtask_steps=0,
                                   wall_s=None, steps=steps, starts=list(starts.get(arm, [0.0] * len(v))))
            for arm, (v, reach) in arms.items()}


def claim(kind, **check):
    if kind == "not_above":
        check = {"margin": 0.05, "margin_reason": "declared for the test", **check}
    return {"id": kind, "env": "chainball", "claim": kind, "section": "s", "check": {"kind": kind, **check}}


HIGH, MID, LOW = [0.97, 0.98, 0.99, 0.96], [0.80, 0.82, 0.79, 0.81], [0.50, 0.55, 0.52, 0.50]
NOISY = [0.6, 0.9, 0.7, 0.95]                 # mean 0.79, wide: its CI against MID holds 0
FLAT = [0.01, 0.05, 0.0]

CASES = [  # (claim, arms: {arm: (finals, steps to the level)}, expected verdict)
    (claim("above", arm="medoe", other="bp"), {"medoe": (HIGH, None), "bp": (MID, None)}, "reproduced"),
    (claim("above", arm="medoe", other="bp"), {"medoe": (LOW, None), "bp": (MID, None)}, "contradicted"),
    (claim("above", arm="medoe", other="bp"), {"medoe": (NOISY, None), "bp": (MID, None)}, "inconclusive"),
    (claim("above", arm="medoe", other="bp"), {"medoe": (HIGH, None)}, "not run"),
    (claim("above", arm="medoe", other="bp"), {"medoe": (FLAT, None), "bp": (FLAT, None)},
     "nothing learned at this budget"),
    (claim("above", arm="medoe", other="bp"), {"medoe": ([0.99], None), "bp": (MID, None)}, "inconclusive"),
    (claim("not_above", arm="medoe", other="naive"), {"medoe": (LOW, None), "naive": (MID, None)}, "reproduced"),
    (claim("not_above", arm="medoe", other="naive"), {"medoe": (HIGH, None), "naive": (MID, None)}, "contradicted"),
    (claim("not_above", arm="medoe", other="naive"), {"medoe": (NOISY, None), "naive": (MID, None)},
     "inconclusive"),
    (claim("above_all", arm="naive", others=["ippo", "qmix"]), {"naive": (MID, None), "ippo": (LOW, None)},
     "reproduced"),
    (claim("above_all", arm="naive", others=["ippo", "qmix"]), {"naive": (MID, None), "ippo": (LOW, None),
                                                                "qmix": (HIGH, None)}, "contradicted"),
    (claim("above_all", arm="naive", others=["ippo"]), {"naive": (NOISY, None), "ippo": (MID, None)},
     "inconclusive"),
    (claim("above_all", arm="naive", others=["ippo"]), {"ippo": (LOW, None)}, "not run"),
    (claim("at_least", arm="medoe", level=0.95), {"medoe": (HIGH, None)}, "reproduced"),
    (claim("at_least", arm="medoe", level=0.95), {"medoe": (MID, None)}, "contradicted"),
    (claim("at_least", arm="medoe", level=0.95), {"medoe": ([0.9, 1.0, 0.93, 0.99], None)}, "inconclusive"),
    (claim("below", arm="naive", level=0.95), {"naive": (MID, None)}, "reproduced"),
    (claim("below", arm="naive", level=0.95), {"naive": (HIGH, None)}, "contradicted"),
    (claim("below", arm="naive", level=0.95), {"naive": ([0.9, 1.0, 0.93, 0.99], None)}, "inconclusive"),
    (claim("never", arms=["ippo"], level=0.05), {"ippo": ([0.0, 0.01], None)}, "reproduced"),
    (claim("never", arms=["ippo"], level=0.05), {"ippo": ([0.0, 0.0, 0.3], None)}, "contradicted"),
    (claim("faster", arm="naive", others=["ippo"]), {"naive": (MID, 300_000), "ippo": (LOW, None)}, "reproduced"),
    (claim("faster", arm="naive", others=["ippo"]), {"naive": (MID, None), "ippo": (LOW, 500_000)}, "contradicted"),
    (claim("faster", arm="naive", others=["ippo"]), {"naive": (MID, None), "ippo": (LOW, None)},
     "nothing learned at this budget"),
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_each_verdict_comes_out_of_its_table(case):
    c, arms, expected = CASES[case]
    assert verdict(c, _summary("chainball", arms)).verdict == expected


def test_the_forgetting_claims():
    forgets = claim("forgets", arm="naive")
    less = claim("forgets_less", arm="medoe", other="bp")
    assert verdict(forgets, {}, None).verdict == "not run"
    drop = {"naive": Curve([0.9, 0.5], [0.9, 0.92, 0.88], [0.5, 0.45, 0.55])}
    assert verdict(forgets, {}, drop).verdict == "reproduced"
    assert verdict(forgets, {}, {"naive": Curve([0.9, 0.5])}).verdict == "inconclusive"   # no per-run values
    both = {"medoe": Curve([0.9, 0.8], [0.9] * 3, [0.8, 0.79, 0.81]),
            "bp": Curve([0.9, 0.5], [0.9] * 3, [0.5, 0.45, 0.55])}
    assert verdict(less, {}, both).verdict == "reproduced"


def test_an_inconclusive_comparison_says_how_many_runs_would_decide_it():
    v = verdict(CASES[2][0], _summary("chainball", CASES[2][1]))
    assert v.verdict == "inconclusive" and v.runs_needed is not None
    n = v.runs_needed
    a, b = np.array(NOISY), np.array(MID)
    sa, sb = a.std(ddof=1), b.std(ddof=1)

    def half(k):          # the Welch 95% half-width with k runs each at these standard deviations
        se2 = (sa ** 2 + sb ** 2) / k
        dof = se2 ** 2 / ((sa ** 2 / k) ** 2 / (k - 1) + (sb ** 2 / k) ** 2 / (k - 1))
        return stats.t.ppf(0.975, dof) * np.sqrt(se2)
    d = abs(a.mean() - b.mean())
    assert half(n) < d <= half(n - 1)
    assert runs_needed([0.5, 0.6], [0.5, 0.6]) is None                    # no effect: no n decides it
    assert runs_needed([0.9, 1.0, 0.93, 0.99], level=0.95) > 4


def test_a_claim_of_no_difference_is_decided_against_its_margin():
    rng = np.random.default_rng(1)
    same = list(0.6 + rng.normal(0, 0.02, 16))
    also = list(0.6 + rng.normal(0, 0.02, 16))
    no_better = claim("not_above", arm="medoe", other="naive")
    # two equal arms: reproduced once the CI lies within the margin, inconclusive with few, noisy runs
    v = verdict(no_better, _summary("chainball", {"medoe": (same, None), "naive": (also, None)}))
    assert v.verdict == "reproduced" and "margin 0.05" in v.effect
    v = verdict(no_better, _summary("chainball", {"medoe": ([0.5, 0.7, 0.6], None), "naive": ([0.55, 0.65, 0.6], None)}))
    assert v.verdict == "inconclusive" and v.runs_needed is not None and v.runs_needed > 3
    # better by less than the margin is still "no better"; better with the CI clear of 0 is not
    v = verdict(no_better, _summary("chainball", {"medoe": ([x + 0.02 for x in same], None), "naive": (also, None)}))
    assert v.verdict == "reproduced"
    assert verdict(no_better, _summary("chainball", {"medoe": ([x + 0.1 for x in same], None),
                                                     "naive": (also, None)})).verdict == "contradicted"


def test_an_equivalence_between_arms_that_did_not_learn_is_not_decided():
    # the shipped football study's two arms: means below 0.1 though some runs pass it (so not "nothing learned"),
    # each within the margin of its start
    no_better = {**claim("not_above", arm="medoe", other="naive"), "env": "football"}
    medoe, naive = [0.0, 0.02, 0.04, 0.12, 0.01, 0.03], [0.02, 0.14, 0.0, 0.11, 0.05, 0.04]
    flat = _summary("football", {"medoe": (medoe, None), "naive": (naive, None)},
                    starts={"medoe": [0.02] * 6, "naive": [0.018] * 6})
    assert abs(np.mean(medoe) - np.mean(naive)) < 0.05            # a CI-only rule would call them equivalent
    v = verdict(no_better, flat)
    assert v.verdict == "not decided at this budget" and v.runs_needed is None
    assert ("MEDoE did not learn (final 0.037, not above the nothing-learned level 0.1; +0.017 from its start "
            "0.020, not more than the margin 0.05)") in v.why
    assert "Naive STC did not learn (final 0.060, not above the nothing-learned level 0.1" in v.why
    assert "MEDoE 0.037" in v.ours and "margin 0.05" in v.effect           # our numbers still shown
    # above the level, but no higher than it started (a team the sub-tasks made, fine-tuning that added nothing)
    stuck = _summary("football", {"medoe": (MID, None), "naive": (MID, None)},
                     starts={"medoe": [0.79] * 4, "naive": [0.3] * 4})
    v = verdict(no_better, stuck)
    assert v.verdict == "not decided at this budget"
    assert "MEDoE did not learn (+0.015 from its start 0.790, not more than the margin 0.05)" in v.why
    assert "Naive STC" not in v.why                                      # the arm that learned is not named
    # one arm learned well above the other, which did not: still no verdict on the equivalence
    v = verdict(no_better, _summary("football", {"medoe": (HIGH, None), "naive": (medoe, None)},
                                    starts={"naive": [0.02] * 6}))
    assert v.verdict == "not decided at this budget" and v.why.startswith("Naive STC did not learn")
    # no first evaluation: no start to have learned from
    none = _summary("football", {"medoe": (MID, None), "naive": (MID, None)})
    none[("football", "naive")].starts = []
    assert "Naive STC: no first evaluation recorded" in verdict(no_better, none).why


def test_an_equivalence_between_arms_that_learned_within_the_margin_is_reproduced():
    rng = np.random.default_rng(2)
    medoe, naive = list(0.62 + rng.normal(0, 0.02, 16)), list(0.61 + rng.normal(0, 0.02, 16))
    no_better = {**claim("not_above", arm="medoe", other="naive"), "env": "football"}
    learned = _summary("football", {"medoe": (medoe, None), "naive": (naive, None)},
                       starts={"medoe": [0.02] * 16, "naive": [0.03] * 16})
    v = verdict(no_better, learned)
    assert v.verdict == "reproduced" and v.why == ""
    # the same arms, one of them started where it ended: not decided, so the start is what decided it
    started_high = _summary("football", {"medoe": (medoe, None), "naive": (naive, None)},
                            starts={"medoe": [0.02] * 16, "naive": [0.6] * 16})
    assert verdict(no_better, started_high).verdict == "not decided at this budget"
    # the gain must pass the margin, not merely be positive; the level is passed strictly
    edge = _summary("football", {"medoe": ([0.6] * 4, None), "naive": ([0.6] * 4, None)},
                    starts={"medoe": [0.5] * 4, "naive": [0.56] * 4})
    assert verdict(no_better, edge).verdict == "not decided at this budget"
    at_level = _summary("football", {"medoe": ([0.1] * 4, None), "naive": ([0.1] * 4, None)})
    assert "not above the nothing-learned level 0.1" in verdict(no_better, at_level).why
    # and between two arms that learned, a clear improvement still contradicts it
    better = _summary("football", {"medoe": ([x + 0.1 for x in medoe], None), "naive": (naive, None)})
    assert verdict(no_better, better).verdict == "contradicted"


def test_a_claim_of_no_difference_without_a_margin_is_refused_naming_it():
    from medoe.core.config import ConfigError
    from medoe.core.paper import Claim, claims
    bare = {"id": "fb-x", "env": "football", "claim": "x", "section": "s",
            "check": {"kind": "not_above", "arm": "medoe", "other": "naive"}}
    with pytest.raises(ConfigError, match="claim 'fb-x' is a claim of no difference .* without an equivalence margin"):
        Claim.of(bare)
    assert all(c.check.margin for c in claims() if c.check.kind == "not_above")      # the shipped ones have one


def test_a_baseline_that_never_learned_at_a_tenth_of_its_budget_decides_nothing():
    # Overcooked's QMIX: 1.2M of the paper's 30M from-scratch steps, every run below 0.1
    qmix_beats_naive = {**claim("above", arm="qmix", other="naive"), "env": "overcooked"}
    early = _summary("overcooked", {"qmix": (FLAT, None), "naive": (MID, None)}, steps=1_200_000)
    v = verdict(qmix_beats_naive, early)
    assert v.verdict == "not decided at this budget"
    assert "QMIX ran 4% of the paper's 30M steps" in v.why and "never learned" in v.why
    # the same finals at the paper's budget are evidence: contradicted
    full = _summary("overcooked", {"qmix": (FLAT, None), "naive": (MID, None)}, steps=30_000_000)
    assert verdict(qmix_beats_naive, full).verdict == "contradicted"
    # and a baseline that learned something is compared as ever, whatever its budget
    learned = _summary("overcooked", {"qmix": (LOW, None), "naive": (MID, None)}, steps=1_200_000)
    assert verdict(qmix_beats_naive, learned).verdict == "contradicted"


def test_welch_matches_scipy():
    rng = np.random.default_rng(0)
    x, y = rng.normal(0.6, 0.1, 17), rng.normal(0.5, 0.3, 9)
    d, h, _ = welch(x, y)
    ci = stats.ttest_ind(x, y, equal_var=False).confidence_interval(0.95)
    assert np.isclose(d - h, ci.low) and np.isclose(d + h, ci.high)


def test_a_qmix_stopped_before_its_epsilon_floor_is_no_test_of_a_claim():
    # "QMIX beats Naive STC" on QMIX runs still exploring would be a guess: inconclusive, saying why; in "above
    # every baseline" such a QMIX is left out, saying so, and the rest decide
    arms = _summary("chainball", {"naive": (MID, None), "qmix": (LOW, None), "ippo": (LOW, None)})
    why = "QMIX stops at 500,000 steps, before its epsilon schedule reaches its floor at 1,000,000"
    assert verdict(claim("above", arm="qmix", other="naive"), arms).verdict == "contradicted"
    arms[("chainball", "qmix")].unfinished = why
    v = verdict(claim("above", arm="qmix", other="naive"), arms)
    assert v.verdict == "inconclusive" and v.why == why and v.runs_needed is None
    v = verdict(claim("above_all", arm="naive", others=["ippo", "qmix"]), arms)
    assert v.verdict == "reproduced" and f"(left out: {why})" in v.ours
    v = verdict(claim("above_all", arm="naive", others=["qmix"]), arms)
    assert v.verdict == "inconclusive" and v.why == why
