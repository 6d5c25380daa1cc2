"""The Chainball equilibrium analysis (paper Table 1) on hand-made stage games and a tiny population."""

import numpy as np
import pytest

from medoe.analysis.equilibrium import (PAPER_TABLE1, most_likely_actions, noise_floor, row_distance, stage_game,
                                        table1_rows)


def _table():
    """Two agents, two actions, locations 0..3 (chain states 1, 2): a stag hunt at state 1, a
    coordination game with one dominant joint action at state 2."""
    t = np.full((4, 2, 2), 0.1)
    t[1] = [[0.8, 0.0], [0.3, 0.3]]       # (0,0) optimal; (1,1) a Pareto-dominated NE
    t[2] = [[0.2, 0.24], [0.5, 0.8]]      # (1,1) optimal; (0,0) not an NE (0.24 and 0.5 beat 0.2)
    return t


def test_stage_game_classifies_optimal_nash_and_eps_nash():
    t = _table()
    joint = np.array([[[0, 0, 0, 0], [0, 0, 0, 0]],       # run 0: (0,0) everywhere
                      [[0, 1, 1, 0], [0, 1, 1, 0]],       # run 1: (1,1) everywhere
                      [[0, 0, 0, 0], [0, 1, 0, 0]]])      # run 2: (0,1) at state 1, (0,0) at state 2
    g = stage_game(t, joint, eps=0.05)
    assert g["suboptimal"][:, 1].tolist() == [False, True, True]
    assert g["nash"][:, 1].tolist() == [True, True, False]          # (1,1) is a stag-hunt hare equilibrium
    assert g["suboptimal"][:, 2].tolist() == [True, False, True]
    np.testing.assert_allclose(g["gain"][0, 2], 0.3)                # (0,0) -> (1,0) gains 0.3
    assert not g["eps_nash"][0, 2]
    # (0,0) at state 2 with eps 0.35 becomes an eps-NE
    assert stage_game(t, joint, eps=0.35)["eps_nash"][0, 2]
    rows = table1_rows(g, np.ones(3, bool), range(1, 3))
    assert rows.suboptimal == pytest.approx([200 / 3, 200 / 3])
    assert rows.pd_ne[0] == pytest.approx(50.0)                  # of the 2 sub-optimal runs, 1 is an NE


def test_ties_read_as_the_first_action_and_distances():
    logits = np.zeros((1, 2, 3, 5))
    logits[0, 1, 2, 4] = 1.0
    assert most_likely_actions(logits)[0].tolist() == [[0] * 5, [0, 0, 0, 0, 2]]
    assert row_distance([10, None, 30], [20, 5, None]) == 10
    assert row_distance(PAPER_TABLE1["suboptimal"], PAPER_TABLE1["suboptimal"]) == 0
    floor = noise_floor(PAPER_TABLE1["suboptimal"], 48)
    assert 3 < floor < 10                  # two 48-run samples of the same policy differ by a few points
