"""Overcooked split-room salad kitchen (Fosong et al., AAMAS 2024, appendix "Overcooked"): target, Left, Right.

A functional JAX re-implementation of the gym-cooking level family the paper ran (``split_room_*``, see
``shared/reference/environments-spec.md`` part A). The grid is 9 wide and 5 high, x to the right, y down::

       x=0 1 2 3 4 5 6 7 8
    y=0  #  #  #  #  #  D  D  D  #     D: delivery ("star") tile, one of (5..7, 0)
    y=1  C  .  .  .  M  .  .  .  T     C: chopping board, one of (0, 1..3)
    y=2  C  .  0  .  M  .  1  .  T     M: pass counters (4, 1..3) between the rooms
    y=3  C  .  .  .  M  .  .  .  T     T: target task's tomato, one of (8, 1..3)
    y=4  #  P  P  P  #  #  #  #  #     P: plate, one of (1..3, 4)

Two 3x3 rooms (x 1..3 and 5..7) are split by the counter column x = 4; items change rooms only over it.
Every non-floor cell is a counter (capacity one item); the chopping board takes only a fresh tomato; the
delivery tile is a counter. There is one tomato and one plate.

Tasks (``task``), with the spawn of spec §A.2 drawn from the run's key at every reset (the original drew
from OS entropy):

* ``target``: fresh tomato on (8, U{1,2,3}), plate on (U{1,2,3}, 4); agent 0 (``alice``) left at (2, 2),
  agent 1 (``bob``) right at (6, 2). Recipe chop -> plate -> deliver; rewards 0.2667 / 0.2667 / 0.4667.
* ``left``: fresh tomato on the pass counter (4, U{1,2,3}), plate as the target's. Recipe chop -> plate;
  rewards 0.5 / 0.5; plating ends the episode.
* ``right``: chopped tomato on the plate on (4, 2). Recipe deliver; reward 1.0.

In every task the chopping board is on (0, U{1,2,3}) and the delivery tile on (U{5,6,7}, 0). The source
tasks are 2-agent tasks (as in the original): with ``spawn: random-side`` agent 0 starts at (2, 2) or (6, 2)
with probability 1/2 and agent 1 in the other room; ``spawn: fixed`` (alias ``deterministic``, the original's
level-name word) puts agent 0 left and agent 1 right (the target, and the ``-det`` source variants that the
forgetting study evaluates in; objects are still drawn at random). In the original
curriculum only ``alice`` of a Left team and ``bob`` of a Right team go into the target team.

Actions (``action_scheme``): ``full`` is the authors' code's Discrete(8): 0 no-op, 1 left, 2 right, 3 down,
4 up, 5 interact (pick up / put down / plate / scoop), 6 take the last item off the plate in front, 7 chop.
``paper`` is the paper's Discrete(7): the same without action 6 (6 is chop). A walk always turns the agent
to face its direction and moves it only onto floor (walking into a counter turns it to face the counter);
interactions act on the faced cell. Per step: orientations of walks, the collision check (an agent whose
move would end on the cell another agent ends on does not move, and nor does that agent act), then the
agents act in index order, so agent 1 sees what agent 0 did in the same step (it can pick up an item that
agent 0 put on the pass counter that very step).

Interact (5) with empty hands picks up the item on the faced counter (the plate with its contents); holding
the chopped tomato it goes onto a plate there; holding the plate it scoops a chopped tomato lying there
(chopping board included) onto the held plate; otherwise the held item is put down if the cell accepts it
(an empty counter or delivery tile; the empty chopping board for a fresh tomato). Chop (7) chops a fresh
tomato on the faced chopping board. Take-off (6) with empty hands pops the tomato off the faced plate into
the hand -- undoing the plating, which costs the plating reward (putting it back pays it again).

Reward (spec §A.5): the recipe's nodes (a chopped tomato exists; a plate shares a cell with it; the
delivery tile shares a cell with that plate) are recomputed from the world every step and every agent gets
``(1 - f) * (nodes achieved now - nodes achieved before) / |nodes| + f * [recipe complete]``, with ``f =
completion_reward_frac`` (target 0.2 on the 3-node salad, Left 0.0 on the 2-node plated salad, Right 1.0
on the salad). The reward is **shared**: each agent gets the same team reward (the original gave every
agent its own copy of the same recipe; EPyMARL's logs divided the summed return by 2). The team return
(sum over agents) is therefore ``n_agents`` times the recipe progress, and ``return_bounds()`` is
``(0, 2)`` for every preset, so the normalised return is the recipe-progress fraction reached (1 = dish
delivered; for Left, plated). In general the bounds are ``n_agents`` times ``[-(1-f) U0 / |nodes|,
(1-f)(|nodes| - A0) / |nodes| + f]`` with A0 nodes achieved at reset, of which U0 can be undone (only Right
with f < 1 has A0 > 0). The episode terminates when the recipe is complete and is truncated after
``max_steps`` (100) steps.

Observation (``feature_vector_nc``, ego first, 21 floats in [-1, 1], the same layout in every task)::

    0-1   ego x / 9, y / 5 (absolute)            12-13 chopping board (dx / 9, dy / 5) from the ego agent
    2-5   ego orientation one-hot [L, R, D, U]  14-15 delivery tile, relative
    6-7   other agent (dx / 9, dy / 5)           16-17 plate, relative (a held item is at its holder)
    8-11  other agent orientation one-hot       18-19 tomato, relative
                                                20    tomato chopped (0/1)

Global state (``state``): ``full`` (26) = agent 0 x/9, y/5, orientation one-hot; agent 1 the same; board,
delivery tile, plate, tomato absolute (x/9, y/5); chopped; tomato on the plate; agent 0 holds the tomato,
agent 0 holds the plate, agent 1 holds the tomato, agent 1 holds the plate. ``agent0-obs`` (21) is agent 0's
observation, the authors' MAPPO critic input.

State: three int32 scalars per environment -- a packed world word (each agent's cell and orientation, the
tomato's and the plate's location codes, the chopped flag), the episode's layout word (board and delivery
cells) and t. Cells are coded ``x + 16 y`` (so x = c & 15, y = c >> 4); an item's location is a cell,
``80 + i`` when agent i holds it, or (tomato only) ``82`` when it is on the plate. ``make_state`` and
``unpack_state`` convert from and to readable parts. The step is branch-free integer arithmetic on the packed
words, computed once per step into one buffer (``materialize``); the reset draw is 32 bits hashed from the key
(``key_bits``) decoded by multiply-shift into the spec's uniform choices. ``step`` is overridden only to skip
the base class's key split: the dynamics are deterministic, so the key feeds the reset draw alone.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..core.config import ConfigError, param
from .base import JaxEnv, StepInfo
from .spec import EnvConfig, register

W, H = 9, 5
#: item location codes besides cells (cells are x + 16 y < 80)
HELD, ON_PLATE = 80, 82
#: orientations (the original's LEFT=1, RIGHT=2, DOWN=3, UP=4, minus one)
LEFT, RIGHT, DOWN, UP = 0, 1, 2, 3
_DXY = {LEFT: (-1, 0), RIGHT: (1, 0), DOWN: (0, 1), UP: (0, -1)}
#: floor cells: x in {1,2,3,5,6,7} and y in {1,2,3}, as bit masks
_FLOOR_COLS, _FLOOR_ROWS = 0b11101110, 0b1110
ACTIONS_FULL = ("noop", "left", "right", "down", "up", "interact", "take_off_plate", "chop")
ACTIONS_PAPER = ("noop", "left", "right", "down", "up", "interact", "chop")
_INTERACT, _TAKE_OFF, _CHOP = 5, 6, 7

_LEFT_SPAWN, _RIGHT_SPAWN = (2, 2), (6, 2)
_TASK_DEFAULTS = {"target": ("salad", 0.2), "left": ("plated", 0.0), "right": ("salad", 1.0)}


def cell(x: int, y: int) -> int:
    return x + 16 * y


def cell_xy(c: int) -> tuple[int, int]:
    return c & 15, c >> 4


def is_floor(x: int, y: int) -> bool:
    return 0 <= x < W and 0 <= y < H and bool((_FLOOR_COLS >> x) & 1) and bool((_FLOOR_ROWS >> y) & 1)


@dataclasses.dataclass
class OvercookedConfig(EnvConfig):
    id: str = "overcooked"
    task: Literal["target", "left", "right"] = param(
        "target", doc="target: tomato on the right wall; left: fresh tomato on the pass counter, chop and plate; "
                      "right: plated chopped tomato on the pass counter, deliver")
    spawn: Literal["fixed", "deterministic", "random-side"] = param(
        "fixed", doc="fixed (or deterministic, the original's level-name word): agent 0 left, agent 1 right; "
                     "random-side: agent 0 in either room with p 1/2")
    action_scheme: Literal["full", "paper"] = param(
        "full", doc="full: the authors' code's 8 actions; paper: the paper's 7 (no take-off-plate)")
    agents: list[str] = param(["alice", "bob"], doc="agent names (agent 0, agent 1)")
    max_steps: int = param(100, ge=1, doc="episode length limit")
    recipe: Literal["salad", "plated"] | None = param(
        None, doc="salad: chop, plate, deliver (3 nodes); plated: chop, plate (2 nodes); null = the task's")
    completion_reward_frac: float | None = param(
        None, ge=0, le=1, doc="f: the completion bonus's share of the reward (null = the task's: target 0.2, "
                              "left 0, right 1)")
    state: Literal["full", "agent0-obs"] = param(
        "full", doc="global state: full (26 features, absolute) or agent 0's observation (authors' MAPPO)")

    @property
    def resolved_recipe(self) -> str:
        return self.recipe or _TASK_DEFAULTS[self.task][0]

    @property
    def resolved_frac(self) -> float:
        f = self.completion_reward_frac
        return float(_TASK_DEFAULTS[self.task][1] if f is None else f)

    def validate(self, path: str) -> None:
        p = f"{path}." if path else ""
        if len(self.agents) != 2 or len(set(self.agents)) != 2:
            raise ConfigError(f"{p}agents: got {self.agents!r}; expected 2 distinct names (the kitchen has 2 "
                              f"agents in every task)")
        if self.task == "right" and self.resolved_recipe == "plated":
            raise ConfigError(f"{p}recipe: got 'plated' with task 'right', whose dish starts plated (the episode "
                              f"would be over at reset); expected 'salad' or null")


class OvercookedState(NamedTuple):
    """Three int32 scalars per environment (see ``make_state`` / ``unpack_state``)."""
    world: jax.Array      # agent 0 cell | ori 0 << 6 | agent 1 cell << 8 | ori 1 << 14 | tomato << 16
    #                       | plate << 23 | chopped << 30  (an agent's cell, on the floor, fits in 6 bits)
    layout: jax.Array     # chopping-board cell | delivery cell << 8 (fixed for the episode)
    t: jax.Array          # steps taken in this episode


def pack_world(pos, ori, tomato, plate, chopped):
    return pos[0] | ori[0] << 6 | pos[1] << 8 | ori[1] << 14 | tomato << 16 | plate << 23 | chopped << 30


def make_state(pos=(cell(*_LEFT_SPAWN), cell(*_RIGHT_SPAWN)), ori=(LEFT, LEFT), tomato=cell(8, 2),
               plate=cell(2, 4), chopped=False, cutboard=cell(0, 2), deliver=cell(6, 0), t=0) -> OvercookedState:
    """A state from its parts (cells are ``cell(x, y)``; items may be ``HELD + i`` or, for the tomato,
    ``ON_PLATE``)."""
    if not all(is_floor(*cell_xy(p)) for p in pos):
        raise ValueError(f"agents must stand on floor cells; got {[cell_xy(p) for p in pos]}")
    i32 = lambda v: jnp.asarray(v, jnp.int32)
    return OvercookedState(i32(pack_world(pos, ori, tomato, plate, int(chopped))), i32(cutboard | deliver << 8),
                           i32(t))


def unpack_state(s: OvercookedState) -> dict:
    """The parts of one environment's state as Python ints (host side)."""
    w, layout = int(s.world), int(s.layout)
    return {"pos": [w & 63, (w >> 8) & 63], "ori": [(w >> 6) & 3, (w >> 14) & 3], "tomato": (w >> 16) & 127,
            "plate": (w >> 23) & 127, "chopped": bool((w >> 30) & 1), "cutboard": layout & 255,
            "deliver": layout >> 8, "t": int(s.t)}


def materialize(x: jax.Array) -> jax.Array:
    """``x``, computed once into a buffer. XLA on CPU would otherwise fuse (recompute) a large elementwise
    producer into each of its consumers -- here the whole transition into every output. A reduction is a
    fusion root that consumers do not absorb (``optimization_barrier`` is stripped before fusion on CPU)."""
    return jnp.sum(jnp.stack([x, jnp.zeros_like(x)]), axis=0)


def spawn_factors(cfg: OvercookedConfig) -> tuple[int, int, list[tuple[int, int, int]]]:
    """The reset draw of ``cfg``'s task as arithmetic on the packed words: the base (world, layout) words and
    the independent uniform choices, each (number of options, world-word step, layout-word step). Every
    choice moves one packed field along a row or column of cells (spec §A.2), so a layout is the base plus
    each choice's index times its step."""
    left, right = cell(*_LEFT_SPAWN), cell(*_RIGHT_SPAWN)
    if cfg.task == "right":
        tomato, plate, chopped = ON_PLATE, cell(4, 2), 1
    else:
        tomato, plate, chopped = cell(8, 1) if cfg.task == "target" else cell(4, 1), cell(1, 4), 0
    world = pack_world((left, right), (LEFT, LEFT), tomato, plate, chopped)
    layout = cell(0, 1) | cell(5, 0) << 8
    d = right - left
    factors = [(2 if cfg.spawn == "random-side" else 1, d - (d << 8), 0),   # swap the agents' rooms
               (3, 0, cell(0, 1) - cell(0, 0)),                             # board (0, 1..3)
               (3, 0, 1 << 8),                                              # delivery tile (5..7, 0)
               (1 if cfg.task == "right" else 3, 1 << 23, 0),               # plate (1..3, 4)
               (1 if cfg.task == "right" else 3, 16 << 16, 0)]              # tomato (8 or 4, 1..3)
    return world, layout, [f for f in factors if f[0] > 1]


def key_bits(key) -> jax.Array:
    """32 random bits from a key's data by a murmur3-style mix (no threefry: the caller's keys already come
    from ``jax.random.split``, and the mix spreads even structured keys such as ``PRNGKey(i)``)."""
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.key_data(key)
    words = key.astype(jnp.uint32)
    h = jnp.uint32(0x811C9DC5)
    for k in range(words.shape[-1]):
        h = h ^ words[..., k]
        h = h ^ (h >> 16)
        h = h * jnp.uint32(0x85EBCA6B)
        h = h ^ (h >> 13)
        h = h * jnp.uint32(0xC2B2AE35)
        h = h ^ (h >> 16)
    return h


class Overcooked(JaxEnv):
    obs_low, obs_high = -1.0, 1.0
    random_reset = True

    def __init__(self, cfg: OvercookedConfig):
        self.cfg = cfg
        self.name = cfg.id
        self.agents = tuple(cfg.agents)
        self.action_names = ACTIONS_FULL if cfg.action_scheme == "full" else ACTIONS_PAPER
        self.n_actions = len(self.action_names)
        self.obs_dim = 21
        self.state_dim = 26 if cfg.state == "full" else 21
        self.max_steps = cfg.max_steps
        self.recipe = cfg.resolved_recipe
        self.frac = cfg.resolved_frac
        self.n_nodes = 3 if self.recipe == "salad" else 2
        self._world0, self._layout0, self._factors = spawn_factors(cfg)
        self.n_layouts = int(np.prod([f[0] for f in self._factors]))
        start = unpack_state(OvercookedState(np.int32(self._world0), np.int32(self._layout0), np.int32(0)))
        # nodes achieved at reset (the same in every layout) and how many of them can be undone
        start_plated = start["chopped"] and start["tomato"] == ON_PLATE
        self.start_nodes = int(start["chopped"]) + int(start_plated)
        self.undoable_start_nodes = int(start_plated and cfg.action_scheme == "full")

    # ---- helpers ------------------------------------------------------------------------------------------
    @staticmethod
    def _floor(c):
        return (((_FLOOR_COLS >> (c & 15)) & 1) & ((_FLOOR_ROWS >> (c >> 4)) & 1)).astype(bool)

    @staticmethod
    def _front(c, d):
        return c + jnp.where(d < 2, 2 * d - 1, 80 - 32 * d)

    def _progress(self, world, deliver):
        """(nodes achieved, recipe complete) of a packed world word"""
        chopped = world >= (1 << 30)
        plated = chopped & (((world >> 16) & 127) == ON_PLATE)
        if self.recipe == "salad":
            delivered = plated & (((world >> 23) & 127) == deliver)
            return chopped.astype(jnp.int32) + plated + delivered, delivered
        return chopped.astype(jnp.int32) + plated, plated

    # ---- the contract -------------------------------------------------------------------------------------
    def _reset_state(self, key) -> OvercookedState:
        # 24 random bits as a fraction r in [0, 1); each choice's index is floor(r * n), r <- frac(r * n): the
        # digits of floor(r * n_layouts) in mixed radix, so every layout has probability 1/n_layouts to 1e-5.
        r = materialize(key_bits(key) >> 8)
        world, layout = jnp.int32(self._world0), jnp.int32(self._layout0)
        for n, dw, dl in self._factors:
            v = r * jnp.uint32(n)
            i, r = (v >> 24).astype(jnp.int32), v & jnp.uint32(0xFFFFFF)
            world = world + i * dw
            if dl:
                layout = layout + i * dl
        return OvercookedState(world, layout, jnp.int32(0))

    def reset(self, key):
        state = self._reset_state(key)
        return self._obs(state), state

    def _interact(self, a, c, o, h, tomato, plate, chopped, cutboard):
        """One agent's interaction: action a at cell c facing o, holder code h."""
        front = self._front(c, o)
        counter = ~self._floor(front)
        at_board = front == cutboard
        hold_t, hold_p = tomato == h, plate == h
        empty = ~hold_t & ~hold_p
        plate_here, tomato_here = plate == front, tomato == front
        free = ~plate_here & ~tomato_here
        interact = a == _INTERACT
        pick_plate = interact & empty & plate_here
        pick_tomato = interact & empty & tomato_here
        onto_plate = interact & chopped & ((hold_t & plate_here) | (hold_p & tomato_here))
        put_tomato = interact & hold_t & free & counter & ~(at_board & chopped)
        put_plate = interact & hold_p & free & counter & ~at_board
        take_off = (a == _TAKE_OFF) & empty & plate_here & (tomato == ON_PLATE)
        chop = (a == _CHOP) & at_board & tomato_here
        tomato = jnp.where(pick_tomato | take_off, h,
                           jnp.where(onto_plate, ON_PLATE, jnp.where(put_tomato, front, tomato)))
        plate = jnp.where(pick_plate, h, jnp.where(put_plate, front, plate))
        return tomato, plate, chopped | chop

    def _world_step(self, world, layout, actions):
        """The packed world word after one step (not yet materialised)."""
        # The actions are materialised first: a producer fused in here (e.g. jax.random.randint's integer
        # remainders) would keep the whole transition loop from vectorising.
        a = materialize(actions.astype(jnp.int32))
        if self.cfg.action_scheme == "paper":
            a = jnp.where(a == 6, _CHOP, a)
        a0, a1 = a[0], a[1]
        c0, o0, c1, o1 = world & 63, (world >> 6) & 3, (world >> 8) & 63, (world >> 14) & 3
        # walks turn the agent, then move it onto floor unless it would end where the other agent ends
        walk0, walk1 = (a0 >= 1) & (a0 <= 4), (a1 >= 1) & (a1 <= 4)
        o0, o1 = jnp.where(walk0, a0 - 1, o0), jnp.where(walk1, a1 - 1, o1)
        g0, g1 = self._front(c0, o0), self._front(c1, o1)
        f0, f1 = self._floor(g0), self._floor(g1)
        end0, end1 = jnp.where(walk0 & f0, g0, c0), jnp.where(walk1 & f1, g1, c1)
        same = end0 == end1
        stop0, stop1 = same & (~walk0 | f0), same & (~walk1 | f1)   # a non-walk "targets" its own floor cell
        c0, c1 = jnp.where(walk0 & f0 & ~stop0, g0, c0), jnp.where(walk1 & f1 & ~stop1, g1, c1)
        a0, a1 = jnp.where(stop0, 0, a0), jnp.where(stop1, 0, a1)
        # Interactions, agent 0 first. A faced floor cell never holds an item and the faced cell of an item is
        # a counter, which no agent can stand on, so the original's "an agent stands there" check never bites.
        cutboard = layout & 255
        tomato, plate, chopped = (world >> 16) & 127, (world >> 23) & 127, world >= (1 << 30)
        tomato, plate, chopped = self._interact(a0, c0, o0, HELD, tomato, plate, chopped, cutboard)
        tomato, plate, chopped = self._interact(a1, c1, o1, HELD + 1, tomato, plate, chopped, cutboard)
        return pack_world((c0, c1), (o0, o1), tomato, plate, chopped.astype(jnp.int32))

    def _transition(self, state: OvercookedState, actions):
        world = materialize(self._world_step(state.world, state.layout, actions))
        deliver = state.layout >> 8
        n_before, _ = self._progress(state.world, deliver)
        n_after, complete = self._progress(world, deliver)
        reward = ((1.0 - self.frac) / self.n_nodes) * (n_after - n_before).astype(jnp.float32) \
            + self.frac * complete.astype(jnp.float32)
        t = state.t + 1
        truncated = (t >= self.max_steps) & ~complete
        return OvercookedState(world, state.layout, t), jnp.stack([reward, reward]), complete, truncated

    def step_env(self, key, state, actions):
        new, reward, terminated, truncated = self._transition(state, actions)
        return self._obs(new), new, reward, terminated, truncated

    def step(self, key, state, actions):
        new, reward, terminated, truncated = self._transition(state, actions)
        done = terminated | truncated
        fresh = self._reset_state(key)
        nxt = jax.tree_util.tree_map(lambda r, s: jnp.where(done, r, s), fresh, new)
        info = StepInfo(terminated, truncated, self._obs(new), self.global_state(new))
        return self._obs(nxt), nxt, reward, done, info

    # ---- observations -------------------------------------------------------------------------------------
    def _entities(self, s: OvercookedState):
        """Integer x and y of agent 0, agent 1, board, delivery tile, plate, tomato (held items at their
        holder); orientations; chopped (float); the tomato's and the plate's location codes."""
        w = s.world
        p0, p1 = w & 63, (w >> 8) & 63
        tomato, plate = (w >> 16) & 127, (w >> 23) & 127
        holder = lambda code: jnp.where(code == HELD, p0, jnp.where(code == HELD + 1, p1, code))
        plate_at = holder(plate)
        tomato_at = jnp.where(tomato == ON_PLATE, plate_at, holder(tomato))
        cells = [p0, p1, s.layout & 255, s.layout >> 8, plate_at, tomato_at]
        return ([c & 15 for c in cells], [c >> 4 for c in cells], ((w >> 6) & 3, (w >> 14) & 3),
                (w >> 30).astype(jnp.float32), tomato, plate)

    def _obs(self, s: OvercookedState):
        # Offsets are taken in integers, then scaled, so that a held item is exactly at (0, 0). One scalar
        # expression per feature: XLA evaluates these far faster than the same arithmetic on stacked arrays.
        xs, ys, oris, chopped, _, _ = self._entities(s)
        fx = lambda v: v.astype(jnp.float32) * (1.0 / W)
        fy = lambda v: v.astype(jnp.float32) * (1.0 / H)
        rows = []
        for i, j in ((0, 1), (1, 0)):
            f = [fx(xs[i]), fy(ys[i])] + [(oris[i] == k).astype(jnp.float32) for k in range(4)]
            f += [fx(xs[j] - xs[i]), fy(ys[j] - ys[i])] + [(oris[j] == k).astype(jnp.float32) for k in range(4)]
            for e in range(2, 6):
                f += [fx(xs[e] - xs[i]), fy(ys[e] - ys[i])]
            rows.append(jnp.stack(f + [chopped]))
        return jnp.stack(rows)

    def global_state(self, s: OvercookedState):
        if self.cfg.state == "agent0-obs":
            return self._obs(s)[0]
        xs, ys, oris, chopped, tomato, plate = self._entities(s)
        f = []
        for i in range(2):
            f += [xs[i] * (1.0 / W), ys[i] * (1.0 / H)] + [(oris[i] == k).astype(jnp.float32) for k in range(4)]
        for e in range(2, 6):
            f += [xs[e] * (1.0 / W), ys[e] * (1.0 / H)]
        f += [chopped] + [v.astype(jnp.float32) for v in (tomato == ON_PLATE, tomato == HELD, plate == HELD,
                                                          tomato == HELD + 1, plate == HELD + 1)]
        return jnp.stack(f)

    def return_bounds(self) -> tuple[float, float]:
        f, n = self.frac, self.n_nodes
        hi = (1 - f) * (n - self.start_nodes) / n + f
        lo = -(1 - f) * self.undoable_start_nodes / n
        return round(lo * self.n_agents, 12) + 0.0, round(hi * self.n_agents, 12)

    def step_rewards(self) -> list[float]:
        """Per-agent reward of each recipe step still open at reset, in order (the last includes the bonus)."""
        f, n = self.frac, self.n_nodes
        steps = [(1 - f) / n] * (n - self.start_nodes)
        steps[-1] += f
        return steps

    def describe(self) -> dict:
        cfg = self.cfg
        names = ["chop", "plate", "deliver"][self.start_nodes:self.n_nodes]
        lo, hi = self.return_bounds()
        return {
            "task": cfg.task,
            "recipe": f"{self.recipe} ({self.n_nodes} nodes), completion_reward_frac {self.frac:g}",
            "rewards per agent (shared)": ", ".join(f"{k} {r:.4f}" for k, r in zip(names, self.step_rewards())),
            "return bounds (team sum)": f"[{lo:g}, {hi:g}]: normalised return = recipe progress reached",
            "spawn": f"{cfg.spawn}: {self.n_layouts} equally likely layouts, drawn from the run's key",
            "actions": ", ".join(f"{k} {n}" for k, n in enumerate(self.action_names)),
            "observation": ["0-1 ego x/9, y/5", "2-5 ego orientation [L, R, D, U]", "6-7 other agent dx/9, dy/5",
                            "8-11 other orientation", "12-13 board dx, dy", "14-15 delivery dx, dy",
                            "16-17 plate dx, dy", "18-19 tomato dx, dy", "20 tomato chopped"],
            "global state": cfg.state,
        }

    # ---- rendering ----------------------------------------------------------------------------------------
    def render_text(self, s: OvercookedState) -> str:
        """Two characters per cell: the fixture (# counter, / board, * delivery, . floor) and what is on it
        (t fresh / T chopped tomato, p plate, P plate with the tomato; an agent's index, then an arrow)."""
        h = unpack_state(s)
        tom = "T" if h["chopped"] else "t"
        rows = []
        for y in range(H):
            row = []
            for x in range(W):
                c = cell(x, y)
                base = "/" if c == h["cutboard"] else "*" if c == h["deliver"] else "." if is_floor(x, y) else "#"
                item = " "
                if h["plate"] == c:
                    item = "P" if h["tomato"] == ON_PLATE else "p"
                elif h["tomato"] == c:
                    item = tom
                for i in range(2):
                    if h["pos"][i] == c:
                        base, item = str(i), "<>v^"[h["ori"][i]]
                row.append(base + item)
            rows.append(" ".join(row))
        held = []
        for i, name in enumerate(self.agents):
            if h["plate"] == HELD + i:
                held.append(f"{name} holds the plate" + (f" with the {'chopped' if h['chopped'] else 'fresh'} "
                                                         f"tomato" if h["tomato"] == ON_PLATE else ""))
            elif h["tomato"] == HELD + i:
                held.append(f"{name} holds the {'chopped' if h['chopped'] else 'fresh'} tomato")
        return "\n".join(rows) + f"\nt={h['t']}" + ("; " + "; ".join(held) if held else "")

    def drawn_state(self, s: OvercookedState) -> dict:
        """What ``render_rgb`` draws of ``s``: ``unpack_state(s)``."""
        return unpack_state(s)

    def render_rgb(self, s: OvercookedState, cell_px: int = 32) -> np.ndarray:
        """An ``[5 * cell_px, 9 * cell_px, 3]`` uint8 picture of the kitchen."""
        h = unpack_state(s)
        k = cell_px
        img = np.zeros((H * k, W * k, 3), np.uint8)
        yy, xx = np.mgrid[0:k, 0:k]
        disc = lambda r: (yy - k / 2 + 0.5) ** 2 + (xx - k / 2 + 0.5) ** 2 <= (r * k) ** 2

        def paint(c, colour, mask=None):
            x, y = cell_xy(c)
            block = img[y * k:(y + 1) * k, x * k:(x + 1) * k]
            if mask is None:
                block[...] = colour
            else:
                block[mask] = colour

        for y in range(H):
            for x in range(W):
                paint(cell(x, y), (225, 215, 190) if is_floor(x, y) else (130, 100, 70))
        paint(h["cutboard"], (200, 170, 110))
        paint(h["deliver"], (90, 160, 90))
        star = np.abs(xx - k // 2) + np.abs(yy - k // 2) <= k // 4
        paint(h["deliver"], (240, 220, 60), star)
        for i, colour in enumerate([(60, 90, 200), (200, 60, 160)]):
            c = h["pos"][i]
            paint(c, colour, disc(0.38))
            dx, dy = _DXY[h["ori"][i]]
            nose = ((xx - k / 2 - dx * k * 0.3) ** 2 + (yy - k / 2 - dy * k * 0.3) ** 2) <= (0.1 * k) ** 2
            paint(c, (20, 20, 20), nose)
        loc = lambda code: h["pos"][code - HELD] if code in (HELD, HELD + 1) else code
        plate = loc(h["plate"])
        paint(plate, (250, 250, 250), disc(0.3))
        tomato = plate if h["tomato"] == ON_PLATE else loc(h["tomato"])
        paint(tomato, (150, 20, 20) if h["chopped"] else (230, 40, 30), disc(0.15 if h["chopped"] else 0.22))
        return img


register("overcooked", OvercookedConfig, Overcooked, {},
         "Overcooked split-room salad, target: pass, chop, plate, pass back, deliver (alice left, bob right)")
register("overcooked-left", OvercookedConfig, Overcooked, {"task": "left", "spawn": "random-side"},
         "Overcooked Left source: fetch the tomato from the pass counter, chop, plate (random sides)")
register("overcooked-right", OvercookedConfig, Overcooked, {"task": "right", "spawn": "random-side"},
         "Overcooked Right source: fetch the plated salad from the pass counter, deliver (random sides)")
register("overcooked-left-det", OvercookedConfig, Overcooked, {"task": "left", "spawn": "fixed"},
         "Overcooked Left source, agent 0 always left (forgetting-study evaluation)")
register("overcooked-right-det", OvercookedConfig, Overcooked, {"task": "right", "spawn": "fixed"},
         "Overcooked Right source, agent 0 always left (forgetting-study evaluation)")
