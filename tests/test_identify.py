"""The drill identification: candidates from factors, Welch's t, the ranking; a reduced study end to end (slow)."""

import json
from pathlib import Path

import numpy as np
import pytest

from medoe.core.config import ConfigError
from medoe.analysis.equilibrium import PAPER_TABLE1, ArmEquilibrium, Equilibrium, Table1Rows
from medoe.studies.identify import (ArmResult, Candidate, CandidateRun, Drill, Scratch, candidate_curriculum, candidates,
                                    load_spec, rank, welch)

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "configs" / "chainball" / "identify.yaml"


def test_candidates_cross_every_factor_and_target_the_drill_stages():
    spec, base = load_spec(SPEC)
    cands = candidates(spec)
    assert len(cands) == np.prod([len(v) for v in spec.factors.values()]) == 36
    names = [c.name for c in cands]
    assert len(set(names)) == len(names) and "share-main-10-3-code" in names
    c = next(c for c in cands if c.name == "share-main-10-3-code")
    assert "env.outside_overlap=share" in c.overrides["att"] and "env.outside_overlap=share" in c.overrides["def"]
    assert "env.spawn=10" in c.overrides["att"] and "env.spawn=3" in c.overrides["def"]
    assert "env.terminal_states=[0, 1, 2, 3, 4, 5, 6]" in c.overrides["att"]
    data = candidate_curriculum(spec, base, c)
    assert data["finetune"]["arms"] == ["naive", "bp"] and data["baselines"] == []
    assert len(data["combine"]) == spec.pairs ** 2 and all(s["seeds"] == spec.source_seeds for s in data["sources"])
    assert all(Path(s["task"]).is_absolute() for s in data["sources"])


def test_spec_refuses_medoe_and_bad_factors():
    with pytest.raises(ConfigError, match="must not look at MEDoE"):
        load_spec(SPEC, ["finetune_arms=[naive, medoe]"])
    with pytest.raises(ConfigError, match="factors.spawns.9-3"):
        load_spec(SPEC, ["factors.spawns={9-3: {attack: [env.spawn=9]}}"])
    with pytest.raises(ConfigError, match="pairs: got 20"):
        load_spec(SPEC, ["pairs=20"])


def test_welch_matches_a_hand_computation():
    w = welch([1.0, 2.0, 3.0, 4.0], [2.0, 2.0, 3.0, 3.0])
    va, vb = np.var([1, 2, 3, 4], ddof=1) / 4, np.var([2, 2, 3, 3], ddof=1) / 4
    assert w.t == pytest.approx(0.0)
    assert w.df == pytest.approx((va + vb) ** 2 / (va ** 2 / 3 + vb ** 2 / 3))
    far = welch([5.0, 5.1, 4.9, 5.0], [1.0, 1.2, 0.9, 1.1])
    assert far.t > 20 and not far.consistent


def _row(cand, profile, seed, att, dfn, sub_naive, sub_bp, final_naive, final_bp):
    def arm(sub, final):
        n = 16
        table1 = Table1Rows(sub, [0.0 if v else None for v in sub], [0.0 if v else None for v in sub],
                            [round(v * n / 100) for v in sub])
        return ArmResult(table1, [final] * n)
    arms = {"naive": arm(sub_naive, final_naive), "bp": arm(sub_bp, final_bp)}
    analysis = Equilibrium("", "chainball", seed, 0.05, 0, 0, list(range(1, 12)), None,
                           {k: ArmEquilibrium(16, v.table1, [], None, None, None) for k, v in arms.items()}, [])
    return CandidateRun(cand, profile, seed, {"att": Drill("", list(att), 1.54), "def": Drill("", list(dfn), -0.44)},
                        "", arms, analysis)


def test_ranking_puts_consistent_candidates_first_then_the_closest_table():
    spec, _ = load_spec(SPEC, ["profiles=[paper]", "table_seeds=[1]"])
    paper = PAPER_TABLE1["suboptimal"]
    good_att, good_def = [1.4, 1.5, 1.45, 1.55, 1.5], [-0.45, -0.4, -0.5, -0.42, -0.44]
    rows = [
        _row("close", "paper", 1, good_att, good_def, [min(100, v + 5) for v in paper], [50] * 11, 0.7, 0.6),
        _row("closer-but-bad-zoo", "paper", 1, [0.5, 0.6, 0.55, 0.5, 0.52], good_def, paper, [50] * 11, 0.7, 0.6),
        _row("far", "paper", 1, good_att, good_def, [100] * 11, [90] * 11, 0.7, 0.6),
        _row("below-scratch", "paper", 1, good_att, good_def, paper, [50] * 11, 0.4, 0.4),
    ]
    scratch = {("paper", 1): {"ippo": Scratch("", [0.55] * 16), "mappo": Scratch("", [0.4] * 16)}}
    cands = [Candidate(r.candidate, {}, {"att": [], "def": []}) for r in rows]
    result = rank(spec, cands, rows, scratch)
    ranked = result.ranking["paper"].candidates
    assert [e.candidate for e in ranked] == ["close", "far", "below-scratch", "closer-but-bad-zoo"]
    top = ranked[0]
    pooled = [round(min(100, v + 5) * 16 / 100) * 100 / 16 for v in paper]      # counts of 16 runs
    assert top.fit_arm == "naive" and top.b_distance == pytest.approx(np.mean(np.abs(np.subtract(pooled, paper))))
    assert top.c.best_scratch == "ippo" and top.c.consistent
    assert not next(e for e in ranked if e.candidate == "below-scratch").c.above_scratch
    assert next(e for e in ranked if e.candidate == "far").fit_arm == "bp"       # its bp row is the closer one
    assert result.ranking["paper"].fit_arm_votes == {"naive": 3, "bp": 1}
    written = result.to_json()["ranking"]["paper"]["candidates"][0]
    assert list(written) == ["candidate", "choice", "a", "a_score", "a_consistent", "b", "fit_arm", "b_distance", "c",
                             "table_seeds", "rank"] and written["c"]["consistent"] and "rows" in written["b"]["naive"]


@pytest.mark.slow
def test_a_reduced_identification_runs_end_to_end(tmp_path):
    from medoe.studies.bench import chainball_identify
    result = chainball_identify(str(tmp_path), quick=True)
    entries = result.ranking["paper"].candidates
    assert sorted(e.candidate for e in entries) == ["differ-appendix-9-3-code", "share-appendix-9-3-code"]
    for e in entries:
        assert e.a["att"].n == 3 and e.b["naive"].rows.runs == 4
    lines = (tmp_path / "identify.md").read_text().splitlines()
    assert sum(line.startswith("| 1 | ") for line in lines) == 1 and sum(line.startswith("| 2 | ") for line in lines) == 1
    saved = json.loads((tmp_path / "identify.json").read_text())
    assert saved["ranking"]["paper"]["candidates"][0]["rank"] == 1
    # rerunning skips every stage and gives the same ranking
    again = chainball_identify(str(tmp_path), quick=True)
    assert [e.b_distance for e in again.ranking["paper"].candidates] == [e.b_distance for e in entries]
