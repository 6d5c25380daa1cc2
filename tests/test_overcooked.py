"""Overcooked split-room kitchen: scripted completion, every action's corner cases, rewards, spawns,
termination, observations, the PettingZoo adapter, rendering and the CLI."""

import collections
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from medoe.cli import main
from medoe.core.config import ConfigError
from medoe.envs import env_config, make_env
from medoe.envs.overcooked import (DOWN, HELD, LEFT, ON_PLATE, RIGHT, UP, OvercookedState, cell, make_state,
                                   spawn_factors, unpack_state)
from medoe.envs.pettingzoo import PettingZooEnv

sys.path.insert(0, str(Path(__file__).parent))
from overcooked_script import scripted_action  # noqa: E402

NOOP, WL, WR, WD, WU, INTERACT, TAKE_OFF, CHOP = range(8)


def spawn_table(cfg) -> list[dict]:
    """Every equally likely initial layout of ``cfg``'s task, as ``unpack_state`` dicts, in draw order."""
    world0, layout0, factors = spawn_factors(cfg)
    rows = []
    for idx in range(int(np.prod([f[0] for f in factors]))):
        w, lay = world0, layout0
        for n, dw, dl in factors:
            w, lay, idx = w + (idx % n) * dw, lay + (idx % n) * dl, idx // n
        rows.append(unpack_state(OvercookedState(np.int32(w), np.int32(lay), np.int32(0))))
    return rows
A0, A1 = HELD, HELD + 1
PLATE_R, CHOP_R, DELIVER_R = 0.8 / 3, 0.8 / 3, 0.8 / 3 + 0.2
IDS = ["overcooked", "overcooked-left", "overcooked-right", "overcooked-left-det", "overcooked-right-det"]
B = 162          # one batch size for every batched program (the most layouts of any task), so each compiles once


class Kit:
    """An env with its jitted programs, each compiled on first use, once per module. Most tests step the
    transition without observations (their programs compile several times faster); the observation has tests
    of its own."""

    def __init__(self, env_id, **overrides):
        self.env = make_env(env_config(env_id, overrides))
        self.transition = jax.jit(self.env._transition)
        self.batch_transition = jax.jit(jax.vmap(self.env._transition))
        self.batch_reset_state = jax.jit(jax.vmap(self.env._reset_state))
        self.step = jax.jit(self.env.step)
        self.batch_obs = jax.jit(jax.vmap(self.env._obs))

    def act(self, state, a0, a1):
        s, r, term, trunc = self.transition(state, jnp.array([a0, a1], jnp.int32))
        return s, unpack_state(s), float(r[0]), bool(term), bool(trunc)

    def obs(self, state):
        """One state's observation, through the batched program."""
        batch = jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (B,)), state)
        return np.asarray(self.batch_obs(batch)[0])


@pytest.fixture(scope="module")
def kits():
    return {}


def kit(kits, env_id, **overrides):
    key = (env_id, tuple(sorted(overrides.items())))
    if key not in kits:
        kits[key] = Kit(env_id, **overrides)
    return kits[key]


@pytest.fixture(scope="module")
def target(kits):
    return kit(kits, "overcooked")


def stack_states(rows):
    states = [make_state(**r) for r in rows]
    return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *states)


def host_rows(batch):
    w, lay, t = (np.asarray(v) for v in batch)
    return [unpack_state(OvercookedState(w[k], lay[k], t[k])) for k in range(len(w))]


def scripted_episodes(k: Kit, rows):
    """Play the scripted team from every layout in ``rows`` side by side; per layout the per-agent return,
    the episode length and the nonzero rewards in order."""
    n = len(rows)
    batch = stack_states([rows[j % n] for j in range(B)])
    n = B
    ret, steps, done = np.zeros((n, 2)), np.zeros(n, int), np.zeros(n, bool)
    events = [[] for _ in range(n)]
    for _ in range(k.env.max_steps):
        hs = host_rows(batch)
        acts = [[NOOP, NOOP] if done[j] else [scripted_action(h, 0), scripted_action(h, 1)] for j, h in
                enumerate(hs)]
        batch, r, term, trunc = k.batch_transition(batch, jnp.asarray(acts, jnp.int32))
        r, term = np.asarray(r), np.asarray(term)
        for j in np.flatnonzero(~done):
            ret[j] += r[j]
            steps[j] += 1
            if r[j, 0]:
                events[j].append(round(float(r[j, 0]), 4))
        done |= term
        if done.all():
            break
    assert done.all()
    m = len(rows)
    return ret[:m], steps[:m], events[:m]


# ---- scripted completion and rewards --------------------------------------------------------------------
def test_scripted_team_completes_the_target_from_every_layout(target):
    rows = spawn_table(target.env.cfg)
    assert len(rows) == 81
    ret, steps, events = scripted_episodes(target, rows)
    np.testing.assert_allclose(ret, 1.0, atol=1e-5)                    # both agents get the whole recipe
    assert all(e == [0.2667, 0.2667, 0.4667] for e in events)
    assert steps.max() <= 34 and 21 <= steps.min()
    # the layout worked through by hand: tomato (8,1), plate (1,4), board (0,1), delivery (5,0): 25 steps
    first = [j for j, r in enumerate(rows) if (r["tomato"], r["plate"], r["cutboard"], r["deliver"]) ==
             (cell(8, 1), cell(1, 4), cell(0, 1), cell(5, 0))]
    assert steps[first[0]] == 25


@pytest.mark.parametrize("env_id,expected", [("overcooked-left", [0.5, 0.5]), ("overcooked-right", [1.0])])
def test_each_source_task_pays_one_per_agent_over_a_completed_episode(kits, env_id, expected):
    k = kit(kits, env_id)
    rows = spawn_table(k.env.cfg)
    ret, steps, events = scripted_episodes(k, rows)
    np.testing.assert_allclose(ret, 1.0, atol=1e-6)
    assert all(e == expected for e in events)
    assert k.env.return_bounds() == (0.0, 2.0)


@pytest.mark.parametrize("env_id", IDS)
def test_return_bounds_make_the_normalised_return_the_recipe_progress(kits, env_id):
    env = make_env(env_config(env_id))
    assert env.return_bounds() == (0.0, 2.0)
    assert sum(env.step_rewards()) == pytest.approx(1.0)
    # Right with a partial completion bonus: the plating it starts with can be undone
    right = make_env(env_config("overcooked-right", {"completion_reward_frac": 0.2}))
    lo, hi = right.return_bounds()
    assert lo == pytest.approx(-2 * 0.8 / 3) and hi == pytest.approx(2 * (0.8 / 3 + 0.2))
    assert make_env(env_config("overcooked-right", {"completion_reward_frac": 0.2,
                                                    "action_scheme": "paper"})).return_bounds()[0] == 0.0


# ---- movement -------------------------------------------------------------------------------------------
def test_walking_moves_on_floor_and_only_turns_into_counters(target):
    s = make_state(pos=(cell(1, 2), cell(7, 2)))
    s, h, *_ = target.act(s, WL, WR)                     # both into a wall counter: turn only
    assert h["pos"] == [cell(1, 2), cell(7, 2)] and h["ori"] == [LEFT, RIGHT]
    s, h, *_ = target.act(s, WU, WD)
    assert h["pos"] == [cell(1, 1), cell(7, 3)] and h["ori"] == [UP, DOWN]
    s, h, *_ = target.act(s, WU, WD)                     # top and bottom counters
    assert h["pos"] == [cell(1, 1), cell(7, 3)] and h["ori"] == [UP, DOWN]
    s = make_state(pos=(cell(3, 2), cell(5, 2)))
    s, h, *_ = target.act(s, WR, WL)                     # the pass counter column
    assert h["pos"] == [cell(3, 2), cell(5, 2)] and h["ori"] == [RIGHT, LEFT]
    s, h, *_ = target.act(s, NOOP, INTERACT)             # non-walks keep the orientation
    assert h["ori"] == [RIGHT, LEFT]


def test_collision_blocks_moves_onto_the_cell_another_agent_ends_on(target):
    # agents never share a room in these tasks, but the rule is the original's
    s = make_state(pos=(cell(2, 2), cell(3, 2)), ori=(LEFT, LEFT))
    s, h, *_ = target.act(s, WR, NOOP)                   # into a standing agent: turned, not moved
    assert h["pos"] == [cell(2, 2), cell(3, 2)] and h["ori"][0] == RIGHT
    s, h, *_ = target.act(s, WR, WR)                     # the other only turns (counter ahead): still blocked
    assert h["pos"] == [cell(2, 2), cell(3, 2)] and h["ori"] == [RIGHT, RIGHT]
    s = make_state(pos=(cell(2, 1), cell(3, 2)), ori=(LEFT, UP))
    s, h, *_ = target.act(s, WD, WL)                     # both would end on (2, 2): neither moves
    assert h["pos"] == [cell(2, 1), cell(3, 2)] and h["ori"] == [DOWN, LEFT]
    # an agent whose cell another walks into does not act either (the original turns both into no-ops)
    s = make_state(pos=(cell(2, 2), cell(3, 2)), ori=(LEFT, RIGHT), tomato=cell(4, 2))
    _, h, *_ = target.act(s, WR, INTERACT)
    assert h["pos"] == [cell(2, 2), cell(3, 2)] and h["tomato"] == cell(4, 2)
    _, h, *_ = target.act(s, NOOP, INTERACT)
    assert h["tomato"] == A1


# ---- interactions ---------------------------------------------------------------------------------------
def test_pick_up_and_put_down(target):
    s = make_state(pos=(cell(2, 3), cell(7, 2)), ori=(DOWN, RIGHT), tomato=cell(8, 2), plate=cell(2, 4))
    s, h, r, *_ = target.act(s, INTERACT, INTERACT)      # alice takes the plate, bob the tomato
    assert h["plate"] == A0 and h["tomato"] == A1 and r == 0.0
    s, h, *_ = target.act(s, INTERACT, INTERACT)         # and put them back where they were
    assert h["plate"] == cell(2, 4) and h["tomato"] == cell(8, 2)
    s, h, *_ = target.act(s, WU, NOOP)
    s, h, *_ = target.act(s, INTERACT, NOOP)             # facing floor: nothing to pick up
    assert h["plate"] == cell(2, 4)
    # holding an item, facing floor: it cannot be put down there
    s = make_state(pos=(cell(2, 2), cell(6, 2)), ori=(RIGHT, LEFT), tomato=A0)
    s, h, *_ = target.act(s, INTERACT, INTERACT)
    assert h["tomato"] == A0


def test_occupied_counters_take_nothing_more(target):
    # fresh tomato onto a counter holding the plate: refused (the plate takes only chopped food)
    s = make_state(pos=(cell(2, 3), cell(6, 2)), ori=(DOWN, LEFT), tomato=A0, plate=cell(2, 4))
    _, h, *_ = target.act(s, INTERACT, NOOP)
    assert h["tomato"] == A0 and h["plate"] == cell(2, 4)
    # the plate onto a counter holding a fresh tomato: refused, and no scoop of fresh food
    s = make_state(pos=(cell(2, 3), cell(6, 2)), ori=(DOWN, LEFT), tomato=cell(2, 4), plate=A0)
    _, h, *_ = target.act(s, INTERACT, NOOP)
    assert h["tomato"] == cell(2, 4) and h["plate"] == A0
    # holding the plate, a chopped tomato there: scooped onto the held plate rather than refused
    s = make_state(pos=(cell(3, 2), cell(5, 2)), ori=(RIGHT, LEFT), tomato=cell(4, 2), plate=A1, chopped=True)
    _, h, r, *_ = target.act(s, NOOP, INTERACT)          # bob scoops the chopped tomato instead
    assert h["tomato"] == ON_PLATE and h["plate"] == A1 and r == pytest.approx(PLATE_R)


def test_chopping_board_takes_only_a_fresh_tomato_and_chops_only_fresh(target):
    board = cell(0, 2)
    s = make_state(pos=(cell(1, 2), cell(6, 2)), ori=(LEFT, LEFT), tomato=A0, cutboard=board)
    s, h, r, *_ = target.act(s, CHOP, NOOP)              # nothing on the board: chop does nothing
    assert h["tomato"] == A0 and not h["chopped"] and r == 0.0
    s, h, *_ = target.act(s, INTERACT, NOOP)             # fresh tomato onto the board
    assert h["tomato"] == board
    s, h, r, *_ = target.act(s, CHOP, NOOP)
    assert h["chopped"] and r == pytest.approx(CHOP_R)
    s, h, r, *_ = target.act(s, CHOP, NOOP)              # already chopped: no change, no reward
    assert h["chopped"] and h["tomato"] == board and r == 0.0
    s, h, *_ = target.act(s, INTERACT, NOOP)             # pick the chopped tomato up ...
    assert h["tomato"] == A0
    s, h, *_ = target.act(s, INTERACT, NOOP)             # ... it cannot go back on the board
    assert h["tomato"] == A0
    # the plate never goes on the board; chop needs the board in front, not empty hands
    s = make_state(pos=(cell(1, 2), cell(6, 2)), ori=(LEFT, LEFT), tomato=board, plate=A0, cutboard=board)
    s, h, *_ = target.act(s, INTERACT, NOOP)             # holding the plate, fresh tomato there: no scoop
    assert h["plate"] == A0 and h["tomato"] == board
    s, h, r, *_ = target.act(s, CHOP, NOOP)
    assert h["chopped"] and r == pytest.approx(CHOP_R)
    s, h, r, *_ = target.act(s, INTERACT, NOOP)          # now it scoops off the board
    assert h["tomato"] == ON_PLATE and h["plate"] == A0 and r == pytest.approx(PLATE_R)
    s, h, *_ = target.act(s, INTERACT, NOOP)             # and the board refuses the plate
    assert h["plate"] == A0
    # chop facing a plain counter with a fresh tomato: nothing
    s = make_state(pos=(cell(3, 2), cell(6, 2)), ori=(RIGHT, LEFT), tomato=cell(4, 2), cutboard=board)
    _, h, r, *_ = target.act(s, CHOP, NOOP)
    assert not h["chopped"] and r == 0.0


def test_plating_take_off_and_delivery(target):
    s = make_state(pos=(cell(2, 3), cell(5, 1)), ori=(DOWN, UP), tomato=A0, plate=cell(2, 4), chopped=True,
                   deliver=cell(5, 0))
    s, h, r, *_ = target.act(s, INTERACT, NOOP)          # chopped tomato onto the plate on the counter
    assert h["tomato"] == ON_PLATE and h["plate"] == cell(2, 4) and r == pytest.approx(PLATE_R)
    s, h, r, *_ = target.act(s, TAKE_OFF, NOOP)          # take it back off: costs what plating gave
    assert h["tomato"] == A0 and h["plate"] == cell(2, 4) and r == pytest.approx(-PLATE_R)
    s, h, r, *_ = target.act(s, TAKE_OFF, NOOP)          # holding something: take-off does nothing
    assert h["tomato"] == A0 and r == 0.0
    s, h, r, *_ = target.act(s, INTERACT, NOOP)          # putting it back pays again
    assert h["tomato"] == ON_PLATE and r == pytest.approx(PLATE_R)
    s, h, *_ = target.act(s, INTERACT, NOOP)             # empty hands pick the plate up with its contents
    assert h["plate"] == A0 and h["tomato"] == ON_PLATE
    # bob at the delivery tile with the dish: delivering completes the recipe
    s = make_state(pos=(cell(2, 2), cell(5, 1)), ori=(LEFT, UP), tomato=ON_PLATE, plate=A1, chopped=True,
                   deliver=cell(5, 0))
    s2, h, r, term, trunc = target.act(s, NOOP, INTERACT)
    assert h["plate"] == cell(5, 0) and r == pytest.approx(DELIVER_R) and term and not trunc
    # an empty plate on the delivery tile is no delivery; a chopped tomato put onto it is
    s = make_state(pos=(cell(2, 2), cell(5, 1)), ori=(LEFT, UP), tomato=A1, plate=cell(5, 0), chopped=True,
                   deliver=cell(5, 0))
    _, h, r, term, *_ = target.act(s, NOOP, INTERACT)
    assert h["tomato"] == ON_PLATE and term and r == pytest.approx(PLATE_R + DELIVER_R)
    s = make_state(pos=(cell(2, 2), cell(5, 1)), ori=(LEFT, UP), tomato=cell(8, 1), plate=A1, deliver=cell(5, 0))
    _, h, r, term, *_ = target.act(s, NOOP, INTERACT)
    assert h["plate"] == cell(5, 0) and not term and r == 0.0
    # take-off on an empty plate: nothing
    s = make_state(pos=(cell(2, 3), cell(6, 2)), ori=(DOWN, LEFT), tomato=cell(8, 1), plate=cell(2, 4))
    _, h, *_ = target.act(s, TAKE_OFF, NOOP)
    assert h["plate"] == cell(2, 4) and h["tomato"] == cell(8, 1)


def test_agents_act_in_index_order(target):
    # alice (agent 0) puts the tomato on the pass counter; bob picks it up in the same step
    s = make_state(pos=(cell(3, 2), cell(5, 2)), ori=(RIGHT, LEFT), tomato=A0)
    _, h, *_ = target.act(s, INTERACT, INTERACT)
    assert h["tomato"] == A1
    # bob puts it there while alice tries to pick it up: she acted first, so it stays on the counter
    s = make_state(pos=(cell(3, 2), cell(5, 2)), ori=(RIGHT, LEFT), tomato=A1)
    _, h, *_ = target.act(s, INTERACT, INTERACT)
    assert h["tomato"] == cell(4, 2)
    # both put something on the same free pass counter: alice's goes down, bob keeps his
    s = make_state(pos=(cell(3, 2), cell(5, 2)), ori=(RIGHT, LEFT), tomato=A1, plate=A0)
    _, h, *_ = target.act(s, INTERACT, INTERACT)
    assert h["plate"] == cell(4, 2) and h["tomato"] == A1


def test_paper_action_scheme_has_seven_actions_and_no_take_off(kits):
    k = kit(kits, "overcooked", action_scheme="paper")
    assert k.env.n_actions == 7
    s = make_state(pos=(cell(1, 2), cell(6, 2)), ori=(LEFT, LEFT), tomato=cell(0, 2), cutboard=cell(0, 2))
    _, h, r, *_ = k.act(s, 6, NOOP)                      # 6 chops
    assert h["chopped"] and r == pytest.approx(CHOP_R)
    s = make_state(pos=(cell(2, 3), cell(6, 2)), ori=(DOWN, LEFT), tomato=ON_PLATE, plate=cell(2, 4), chopped=True)
    _, h, *_ = k.act(s, 6, NOOP)                         # no take-off: the dish stays
    assert h["tomato"] == ON_PLATE


# ---- termination, auto-reset, spawns --------------------------------------------------------------------
def test_episode_is_truncated_after_100_steps_and_auto_resets(target):
    s = target.env._reset_state(jax.random.PRNGKey(0))
    noop = jnp.zeros(2, jnp.int32)
    for t in range(100):
        s, r, term, trunc = target.transition(s, noop)
        assert not bool(term) and float(r[0]) == 0.0
        assert bool(trunc) == (t == 99)
    assert int(s.t) == 100
    s = s._replace(t=jnp.int32(99))
    obs, s2, r, done, info = target.step(jax.random.PRNGKey(5), s, noop)
    assert bool(done) and bool(info.truncated) and not bool(info.terminated) and int(s2.t) == 0
    assert info.final_obs.shape == (2, 21) and info.final_global_state.shape == (26,)
    assert unpack_state(s2) == unpack_state(target.env._reset_state(jax.random.PRNGKey(5)))   # the key feeds it
    np.testing.assert_allclose(obs, target.obs(s2))
    np.testing.assert_allclose(info.final_obs, target.obs(s._replace(t=jnp.int32(100))))
    # completion terminates (not truncates) even on the last step
    s = make_state(pos=(cell(2, 2), cell(5, 1)), ori=(LEFT, UP), tomato=ON_PLATE, plate=A1, chopped=True,
                   deliver=cell(5, 0), t=99)
    _, _, r, term, trunc = target.act(s, NOOP, INTERACT)
    assert term and not trunc and r == pytest.approx(DELIVER_R)


def _draws(k, n=6000, seed=0):
    keys = jax.random.split(jax.random.PRNGKey(seed), (n // B + 1) * B).reshape(-1, B, 2)
    return [r for ks in keys for r in host_rows(k.batch_reset_state(ks))][:n]


def _chi2(counts, n_cells):
    counts = np.asarray(list(counts.values()) + [0] * (n_cells - len(counts)))
    expected = counts.sum() / n_cells
    return float(((counts - expected) ** 2 / expected).sum())


@pytest.mark.parametrize("env_id", IDS)
def test_spawn_frequencies_follow_the_spec(kits, env_id):
    k = kit(kits, env_id)
    rows = _draws(k)
    table = spawn_table(k.env.cfg)
    key = lambda r: (tuple(r["pos"]), r["tomato"], r["plate"], r["chopped"], r["cutboard"], r["deliver"])
    assert {key(r) for r in rows} == {key(r) for r in table}       # exactly the spec's layouts, all of them
    n = len(table)
    chi2 = _chi2(collections.Counter(key(r) for r in rows), n)
    assert chi2 < (n - 1) + 5 * np.sqrt(2 * (n - 1))               # about 5 sigma
    xy = lambda c: (c & 15, c >> 4)
    assert {xy(r["cutboard"]) for r in table} == {(0, 1), (0, 2), (0, 3)}
    assert {xy(r["deliver"]) for r in table} == {(5, 0), (6, 0), (7, 0)}
    assert all(r["ori"] == [LEFT, LEFT] and r["t"] == 0 for r in rows)
    left_first = np.mean([r["pos"] == [cell(2, 2), cell(6, 2)] for r in rows])
    if env_id.endswith("-det") or env_id == "overcooked":
        assert left_first == 1.0
    else:
        assert abs(left_first - 0.5) < 5 * np.sqrt(0.25 / len(rows))
        assert all(sorted(r["pos"]) == [cell(2, 2), cell(6, 2)] for r in rows)
    if "right" in env_id:
        assert all(r["tomato"] == ON_PLATE and r["plate"] == cell(4, 2) and r["chopped"] for r in table)
    else:
        wall = 8 if env_id == "overcooked" else 4
        assert {xy(r["tomato"]) for r in table} == {(wall, 1), (wall, 2), (wall, 3)}
        assert {xy(r["plate"]) for r in table} == {(1, 4), (2, 4), (3, 4)}
        assert not any(r["chopped"] for r in table)


def test_spawns_follow_the_key(target):
    a, b = (target.batch_reset_state(jax.random.split(jax.random.PRNGKey(7), B)) for _ in range(2))
    assert host_rows(a) == host_rows(b)
    keys = jax.random.split(jax.random.PRNGKey(1), B)
    layouts = {(r["tomato"], r["plate"], r["cutboard"], r["deliver"]) for r in host_rows(target.batch_reset_state(keys))}
    assert len(layouts) > 60
    # typed keys work too
    s = target.env._reset_state(jax.random.key(3))
    assert unpack_state(s) in spawn_table(target.env.cfg)


# ---- observations and state -----------------------------------------------------------------------------
def test_observation_layout(target):
    s = make_state(pos=(cell(2, 2), cell(6, 2)), ori=(LEFT, UP), tomato=cell(8, 1), plate=cell(3, 4),
                   cutboard=cell(0, 3), deliver=cell(7, 0))
    obs = target.obs(s)
    assert obs.shape == (2, 21) and obs.dtype == np.float32
    expect0 = [2 / 9, 2 / 5, 1, 0, 0, 0, 4 / 9, 0, 0, 0, 0, 1, -2 / 9, 1 / 5, 5 / 9, -2 / 5, 1 / 9, 2 / 5,
               6 / 9, -1 / 5, 0]
    expect1 = [6 / 9, 2 / 5, 0, 0, 0, 1, -4 / 9, 0, 1, 0, 0, 0, -6 / 9, 1 / 5, 1 / 9, -2 / 5, -3 / 9, 2 / 5,
               2 / 9, -1 / 5, 0]
    np.testing.assert_allclose(obs[0], expect0, atol=1e-6)
    np.testing.assert_allclose(obs[1], expect1, atol=1e-6)
    # held items sit at the holder; the plated tomato at the plate; the chopped flag
    s = make_state(pos=(cell(2, 2), cell(6, 2)), tomato=ON_PLATE, plate=A1, chopped=True)
    obs = target.obs(s)
    np.testing.assert_allclose(obs[1, 16:20], 0.0)
    np.testing.assert_allclose(obs[0, 16:18], obs[0, 6:8])
    np.testing.assert_allclose(obs[0, 18:20], obs[0, 16:18])
    assert obs[0, 20] == obs[1, 20] == 1.0


@pytest.mark.parametrize("env_id", IDS[:3])
def test_every_task_observes_the_same_21_features_within_bounds(kits, target, env_id):
    k = kit(kits, env_id)
    assert k.env.obs_dim == 21 and type(k.env)._obs is type(target.env)._obs   # one observation for all tasks
    s = k.batch_reset_state(jax.random.split(jax.random.PRNGKey(0), B))
    key = jax.random.PRNGKey(1)
    for t in range(30):
        key, ka = jax.random.split(key)
        acts = jax.random.randint(ka, (B, 2), 0, k.env.n_actions)
        s, *_ = k.batch_transition(s, acts)
        o = np.asarray(target.batch_obs(s))
        assert k.env.obs_dim == 21 and o.shape == (B, 2, 21)
        assert o.min() >= -1 and o.max() <= 1
        np.testing.assert_allclose(o[:, :, 2:6].sum(-1), 1.0)
        np.testing.assert_allclose(o[:, 0, 6:8], -o[:, 1, 6:8], atol=1e-6)   # each other's offset
        np.testing.assert_allclose(o[:, 0, 2:6], o[:, 1, 8:12])
        np.testing.assert_allclose(o[:, 0, 0:2] + o[:, 0, 12:14], o[:, 1, 0:2] + o[:, 1, 12:14], atol=1e-6)


def test_global_state(target, kits):
    s = make_state(pos=(cell(2, 2), cell(6, 2)), ori=(LEFT, UP), tomato=A0, plate=cell(3, 4), chopped=True)
    g = np.asarray(jax.jit(target.env.global_state)(s))
    assert g.shape == (26,) == (target.env.state_dim,)
    np.testing.assert_allclose(g[:12], [2 / 9, 2 / 5, 1, 0, 0, 0, 6 / 9, 2 / 5, 0, 0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(g[16:20], [3 / 9, 4 / 5, 2 / 9, 2 / 5], atol=1e-6)   # plate, tomato (held)
    np.testing.assert_array_equal(g[20:], [1, 0, 1, 0, 0, 0])
    k = kit(kits, "overcooked", state="agent0-obs")
    assert k.env.state_dim == 21
    np.testing.assert_allclose(k.env.global_state(s), target.obs(s)[0])


def test_vmaps_over_runs_and_envs(target):
    env = target.env

    def run(keys):
        obs, s = jax.vmap(jax.vmap(env.reset))(keys)
        acts = jnp.full(keys.shape[:2] + (2,), INTERACT, jnp.int32)
        obs, s, r, done, info = jax.vmap(jax.vmap(env.step))(keys, s, acts)
        return obs, r, done, jax.vmap(jax.vmap(env.global_state))(s)
    obs, r, done, g = jax.jit(run)(jax.random.split(jax.random.PRNGKey(0), 12).reshape(3, 4, 2))
    assert obs.shape == (3, 4, 2, 21) and r.shape == (3, 4, 2) and done.shape == (3, 4) and g.shape == (3, 4, 26)


# ---- config, adapter, rendering, CLI --------------------------------------------------------------------
def test_bad_config_names_the_field():
    with pytest.raises(ConfigError, match=r"env.task: got 'middle'; expected one of 'target', 'left', 'right'"):
        env_config("overcooked", {"task": "middle"})
    with pytest.raises(ConfigError, match=r"env.spawn: got 'random'"):
        env_config("overcooked", {"spawn": "random"})
    with pytest.raises(ConfigError, match=r"env.action_scheme"):
        env_config("overcooked", {"action_scheme": "simplified"})
    with pytest.raises(ConfigError, match=r"env.agents: got \['a'\]; expected 2 distinct names"):
        env_config("overcooked", {"agents": ["a"]})
    with pytest.raises(ConfigError, match=r"env.completion_reward_frac"):
        env_config("overcooked", {"completion_reward_frac": 1.5})
    with pytest.raises(ConfigError, match=r"env.recipe: got 'plated' with task 'right'"):
        env_config("overcooked-right", {"recipe": "plated"})
    cfg = env_config("overcooked", {"task": "left"})
    assert (cfg.resolved_recipe, cfg.resolved_frac) == ("plated", 0.0)


def test_pettingzoo_parallel_api():
    env = PettingZooEnv(make_env(env_config("overcooked-left")), render_mode="ansi")
    parallel_api_test(env, num_cycles=100)
    obs, _ = env.reset(seed=3)
    assert set(obs) == {"alice", "bob"} and obs["alice"].shape == (21,)
    assert env.state().shape == (26,)
    assert "t=0" in env.render()


def test_render_text_and_rgb(target):
    s = make_state(pos=(cell(2, 2), cell(6, 2)), ori=(RIGHT, UP), tomato=ON_PLATE, plate=A1, chopped=True,
                   cutboard=cell(0, 1), deliver=cell(5, 0), t=7)
    text = target.env.render_text(s)
    lines = text.splitlines()
    assert len(lines) == 6 and lines[2].split()[2] == "0>" and lines[2].split()[6] == "1^"
    assert lines[1].startswith("/") and lines[0].split()[5] == "*"
    assert "t=7" in lines[5] and "bob holds the plate with the chopped tomato" in lines[5]
    img = target.env.render_rgb(s)
    assert img.shape == (160, 288, 3) and img.dtype == np.uint8
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 5


def test_cli_lists_and_describes_the_presets(capsys):
    assert main(["env", "list"]) == 0
    out = capsys.readouterr().out
    for env_id in IDS:
        assert env_id in out
    assert main(["env", "describe", "overcooked-left", "action_scheme=paper"]) == 0
    out = capsys.readouterr().out
    assert "agents:        alice, bob" in out and "Discrete(7)" in out and "(21,)" in out
    assert "chop 0.5000, plate 0.5000" in out and "random-side: 162 equally likely layouts" in out
