"""Chainball-N (Fosong et al., AAMAS 2024, appendix C): the target task and its Att / Def drills.

Locations ``0..N+1``: ``0`` is our goal (conceded), ``1..N`` the chain states s1..sN, ``N+1`` the
opponents' goal (scored). Every agent picks one of ``n_actions`` actions; the joint action ``a`` moves the
ball forward from state ``s`` with probability ``F[s, a]``, otherwise backwards to ``r < s`` with probability
proportional to ``back_coef**r`` -- location 0 included, so a goal can be conceded from any state. Reaching
``N+1`` pays every agent ``score_reward``, reaching ``0`` pays ``concede_reward``; the goal location is then
observed for one "dead" kick-off step whose actions are ignored, after which play restarts at ``spawn``.
The target runs a fixed ``max_steps`` (90) steps. Observations are the one-hot location, shared by all
agents.

The forward table is generated from ``table_seed`` by the paper's procedure: U(0, noise_max) noise and one
``optimal_prob`` (0.8) joint action per state. The target's optimal joint actions are drawn first; a
source task (``roles`` set: which target agents its agents are) copies the target's optimal actions of
its roles on ``overlap_states``; on every other state ``outside_overlap`` says what its optimum is (the
paper's appendix C is ambiguous here): ``differ`` draws actions different from the target's,
``independent`` draws them without regard to the target's, ``share`` copies the target's there too. In the
target, the states in ``simplified_states`` depend only on the named pair of agents:

* ``simplification: paper`` -- the whole table of that state depends only on the pair;
* ``simplification: reference`` -- only the optimal entries are wildcarded (the authors' code);
* ``simplification: none``.

``chainball_dp`` solves any config exactly (finite-horizon dynamic programming over location and time);
``policy_values`` evaluates stationary policies exactly the same way, and ``product_forward`` gives the
forward probability of each state under independent (product) policies.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..core.config import ConfigError, param
from .base import JaxEnv
from .spec import EnvConfig, register

# Independent random streams derived from table_seed.
_OPTIMAL_STREAM, _DIFFER_STREAM, _NOISE_STREAM = 11, 12, 13
#: Above this many table entries the forward table would not fit comfortably in memory.
_MAX_TABLE_ENTRIES = 1 << 24


@dataclasses.dataclass
class ChainballConfig(EnvConfig):
    id: str = "chainball-11"
    agents: list[str] = param(["alice", "bob", "carol", "dave"], doc="agent names, in table-axis order")
    n_actions: int = param(4, ge=2, doc="actions per agent")
    chain_length: int = param(11, ge=2, doc="N, the number of chain states")
    spawn: int = param(6, ge=1, doc="kick-off location (1..N)")
    max_steps: int = param(90, ge=1, doc="episode length limit")
    goal_ends_episode: bool = param(False, doc="a goal (scored or conceded) ends the episode")
    terminal_states: list[int] = param([], doc="locations (0..N+1) that end the episode with 0 reward")
    dead_step: bool = param(True, doc="after a goal, observe the goal for one step whose actions are ignored")
    back_coef: float = param(1.5, gt=0, doc="backward move to r < s has probability proportional to back_coef**r")
    noise_max: float = param(0.5, ge=0, le=1, doc="table noise is U(0, noise_max)")
    optimal_prob: float = param(0.8, ge=0, le=1, doc="forward probability of the optimal joint action")
    score_reward: float = param(1.0, doc="reward to every agent for scoring")
    concede_reward: float = param(-1.0, doc="reward to every agent for conceding")
    table_seed: int = param(1, ge=0, doc="seed of the forward table (shared by a target and its sources)")
    roles: list[int] | None = param(None, doc="source task: the target agent index of each agent; null = target")
    target_agents: int | None = param(None, ge=1, doc="source task: agents in the target team (null = n_agents)")
    overlap_states: list[int] = param([], doc="source task: states whose optimum equals the target's")
    outside_overlap: Literal["differ", "independent", "share"] = param(
        "share", doc="source task, states not in overlap_states: its optimum differs from the target's, is "
                      "drawn independently of it, or equals it")
    simplified_states: dict[int, list[int]] = param({5: [0, 2], 7: [1, 3]},
                                                    doc="target states that depend only on a pair of agents")
    simplification: Literal["paper", "reference", "none"] = param(
        "paper", doc="paper: the state's table depends only on the pair; reference: only its optimum does")
    optimal_actions: list[list[int]] | None = param(
        None, doc="explicit optimal joint action per location 0..N+1 (-1 = any action); overrides generation")

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    def validate(self, path: str) -> None:
        p = f"{path}." if path else ""
        n, big_n, locs = len(self.agents), self.chain_length, self.chain_length + 2
        if n < 1 or len(set(self.agents)) != n:
            raise ConfigError(f"{p}agents: got {self.agents!r}; expected at least one name, all distinct")
        if self.n_actions ** n * locs > _MAX_TABLE_ENTRIES:
            raise ConfigError(f"{p}n_actions: {self.n_actions}**{n} joint actions x {locs} locations is too "
                              f"large a table; expected at most {_MAX_TABLE_ENTRIES} entries")
        if not 1 <= self.spawn <= big_n:
            raise ConfigError(f"{p}spawn: got {self.spawn}; expected a chain state 1..{big_n}")
        for s in self.terminal_states:
            if not 0 <= s <= big_n + 1:
                raise ConfigError(f"{p}terminal_states: got {s}; expected locations 0..{big_n + 1}")
        if self.spawn in self.terminal_states:
            raise ConfigError(f"{p}spawn: {self.spawn} is listed in terminal_states; expected a live state")
        target_n = self.target_agents or n
        if self.roles is not None:
            if len(self.roles) != n or len(set(self.roles)) != n or not all(0 <= r < target_n for r in self.roles):
                raise ConfigError(f"{p}roles: got {self.roles!r}; expected {n} distinct target-agent indices "
                                  f"in 0..{target_n - 1}")
        elif self.target_agents not in (None, n):
            raise ConfigError(f"{p}target_agents: got {self.target_agents}; a target task (roles: null) has "
                              f"target_agents null or {n}")
        for s in self.overlap_states:
            if not 1 <= s <= big_n:
                raise ConfigError(f"{p}overlap_states: got {s}; expected chain states 1..{big_n}")
        for s, pair in self.simplified_states.items():
            if not 1 <= s <= big_n:
                raise ConfigError(f"{p}simplified_states: got state {s}; expected chain states 1..{big_n}")
            if not pair or len(set(pair)) != len(pair) or not all(0 <= a < target_n for a in pair):
                raise ConfigError(f"{p}simplified_states.{s}: got {pair!r}; expected distinct agent indices "
                                  f"in 0..{target_n - 1}")
        if self.optimal_actions is not None:
            ok = len(self.optimal_actions) == locs and all(
                len(row) == n and all(-1 <= a < self.n_actions for a in row) for row in self.optimal_actions)
            if not ok:
                raise ConfigError(f"{p}optimal_actions: expected {locs} rows (locations 0..{big_n + 1}) of {n} "
                                  f"actions in -1..{self.n_actions - 1} (-1 = any)")


def chainball_tables(cfg: ChainballConfig) -> tuple[np.ndarray, np.ndarray]:
    """(F, optimal): F is float64 ``[N+2, A, ..., A]``; optimal is int ``[N+2, n_agents]`` (-1 = any)."""
    n, A, locs = cfg.n_agents, cfg.n_actions, cfg.chain_length + 2
    is_target = cfg.roles is None
    roles = list(range(n)) if is_target else list(cfg.roles)
    target_n = cfg.target_agents or n

    # 1. The target's optimal joint actions: shared by the target and its sources through table_seed.
    target_opt = np.random.default_rng([cfg.table_seed, _OPTIMAL_STREAM]).integers(0, A, size=(locs, target_n))
    if cfg.simplification != "none":
        for s, pair in cfg.simplified_states.items():
            free = [a for a in range(target_n) if a not in pair]
            target_opt[s, free] = -1

    # 2. This task's optimal joint actions.
    if cfg.optimal_actions is not None:
        optimal = np.asarray(cfg.optimal_actions, dtype=np.int64)
    elif is_target:
        optimal = target_opt.copy()
    else:
        rng = np.random.default_rng([cfg.table_seed, _DIFFER_STREAM, *roles])
        overlap = set(cfg.overlap_states)
        optimal = np.empty((locs, n), dtype=np.int64)
        for s in range(locs):
            for k, role in enumerate(roles):
                want = int(target_opt[s, role])
                draw = int(rng.integers(0, A))          # one draw per entry keeps the streams aligned
                if want < 0 or (s not in overlap and cfg.outside_overlap == "independent"):
                    optimal[s, k] = draw                # the target lets this agent do anything here
                elif s in overlap or cfg.outside_overlap == "share":
                    optimal[s, k] = want
                else:                                   # must learn something new in the target
                    optimal[s, k] = [a for a in range(A) if a != want][draw % (A - 1)]

    # 3. Noise, the paper's simplification, and the optimal entries.
    noise_rng = np.random.default_rng([cfg.table_seed, _NOISE_STREAM, *roles])
    table = noise_rng.uniform(0.0, cfg.noise_max, size=(locs,) + (A,) * n)
    if is_target and cfg.simplification == "paper":
        for s, pair in cfg.simplified_states.items():
            index = tuple(slice(None) if ax in pair else slice(0, 1) for ax in range(n))
            table[s] = np.broadcast_to(table[s][index], (A,) * n)
    for s in range(locs):
        index = tuple(slice(None) if a < 0 else int(a) for a in optimal[s])
        table[(s,) + index] = cfg.optimal_prob
    return table, optimal


def back_probabilities(chain_length: int, back_coef: float) -> np.ndarray:
    """``P[s, r]``: probability of moving back from state s to location r < s (rows 0 and N+1 unused)."""
    locs = chain_length + 2
    probs = np.zeros((locs, locs))
    for s in range(1, chain_length + 1):
        w = back_coef ** np.arange(s, dtype=np.float64)
        probs[s, :s] = w / w.sum()
    return probs


class DPResult(NamedTuple):
    best: float      # optimal expected return of one agent (each agent gets the common reward)
    worst: float     # worst expected return of one agent
    n_agents: int

    @property
    def best_team(self) -> float:
        return self.best * self.n_agents

    @property
    def worst_team(self) -> float:
        return self.worst * self.n_agents


def _backward_induction(cfg: ChainballConfig, q_of) -> np.ndarray:
    """Value-to-go at the kick-off after ``max_steps`` steps of backward induction, ``[...]``.

    ``q_of(forward, backward)`` gives the value of each chain state 1..N (``[..., N]``) from the values of
    landing forward (on s + 1) and of moving backward (the mean over r < s), both ``[..., N]``.
    """
    big_n, locs = cfg.chain_length, cfg.chain_length + 2
    back = back_probabilities(big_n, cfg.back_coef)
    terminal = np.zeros(locs, dtype=bool)
    terminal[list(cfg.terminal_states)] = True
    goal = np.zeros(locs, dtype=bool)
    goal[[0, big_n + 1]] = True
    reward = np.zeros(locs)
    reward[big_n + 1], reward[0] = cfg.score_reward, cfg.concede_reward
    reward[terminal] = 0.0
    ends = terminal | (goal & cfg.goal_ends_episode)
    chain = np.arange(1, big_n + 1)
    value = np.zeros(locs)      # value-to-go of being at each location with the remaining steps
    for _ in range(cfg.max_steps):
        # value of landing on x: its reward plus what follows (nothing if the episode ends there)
        follow = value.copy()
        if not cfg.dead_step:
            follow[..., goal] = value[..., cfg.spawn:cfg.spawn + 1]
        landing = reward + np.where(ends, 0.0, follow)
        q = q_of(landing[..., chain + 1], landing @ back[chain].T)
        new = np.zeros(q.shape[:-1] + (locs,))
        new[..., chain] = q
        new[..., goal] = value[..., cfg.spawn:cfg.spawn + 1]      # the dead kick-off step
        value = new
    return value[..., cfg.spawn]


def chainball_dp(cfg: ChainballConfig, table: np.ndarray | None = None) -> DPResult:
    """Exact optimal and worst expected return from the spawn state (backward induction over time)."""
    if table is None:
        table, _ = chainball_tables(cfg)
    chain = np.arange(1, cfg.chain_length + 1)
    flat = table.reshape(cfg.chain_length + 2, -1)
    f_hi, f_lo = flat.max(axis=1)[chain], flat.min(axis=1)[chain]

    def q(pick):
        return lambda fw, bw: pick(f_hi * fw + (1 - f_hi) * bw, f_lo * fw + (1 - f_lo) * bw)
    return DPResult(float(_backward_induction(cfg, q(np.maximum))), float(_backward_induction(cfg, q(np.minimum))),
                    cfg.n_agents)


def policy_values(cfg: ChainballConfig, forward: np.ndarray) -> np.ndarray:
    """Exact expected return of one agent (every agent gets the common reward) of stationary policies whose
    probability of moving forward from each location is ``forward`` ``[..., N+2]`` (entries of goal
    locations unused): finite-horizon policy evaluation, no sampling. Returns ``[...]``."""
    f = np.asarray(forward, np.float64)[..., 1:cfg.chain_length + 1]
    return _backward_induction(cfg, lambda fw, bw: f * fw + (1 - f) * bw)


def product_forward(table: np.ndarray, probs: np.ndarray) -> np.ndarray:
    """Forward probability of every location under independent policies: ``probs`` ``[..., n, A, L]`` (agent
    i's probability of each action at each location) against the table ``[L, A, ..., A]`` -> ``[..., L]``."""
    n = table.ndim - 1
    letters = "abcdefghij"[:n]
    spec = ",".join(f"...{a}z" for a in letters) + f",z{letters}->...z"
    return np.einsum(spec, *[probs[..., i, :, :] for i in range(n)], table, optimize=True)


def joint_action_forward(table: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Forward probability of one joint action per location: ``actions`` ``[..., n, L]`` -> ``[..., L]``."""
    locs = np.arange(table.shape[0])
    index = (np.broadcast_to(locs, actions.shape[:-2] + (table.shape[0],)),) + tuple(
        actions[..., i, :] for i in range(table.ndim - 1))
    return table[index]


class ChainballState(NamedTuple):
    loc: jax.Array   # int32 location 0..N+1
    t: jax.Array     # int32 steps taken in this episode


class Chainball(JaxEnv):
    one_hot_obs = one_hot_state = obs_is_state = True
    random_reset = False
    obs_low, obs_high = 0.0, 1.0

    def __init__(self, cfg: ChainballConfig):
        self.cfg = cfg
        self.name = cfg.id
        self.agents = tuple(cfg.agents)
        self.n_actions = cfg.n_actions
        self.n_locations = cfg.chain_length + 2
        self.obs_dim = self.state_dim = self.n_locations
        self.max_steps = cfg.max_steps
        self.table, self.optimal_actions = chainball_tables(cfg)
        self.dp = chainball_dp(cfg, self.table)
        n = len(self.agents)
        self._forward = jnp.asarray(self.table.reshape(self.n_locations, -1), jnp.float32)
        self._strides = jnp.asarray(cfg.n_actions ** np.arange(n - 1, -1, -1), jnp.int32)
        cdf = np.cumsum(back_probabilities(cfg.chain_length, cfg.back_coef), axis=1)
        cdf[:, :] = np.where(np.arange(self.n_locations)[None, :] < np.arange(self.n_locations)[:, None], cdf, 2.0)
        self._back_cdf = jnp.asarray(cdf, jnp.float32)
        terminal = np.zeros(self.n_locations, dtype=bool)
        terminal[list(cfg.terminal_states)] = True
        self._terminal = jnp.asarray(terminal)

    def _obs(self, loc: jax.Array) -> jax.Array:
        one_hot = jax.nn.one_hot(loc, self.n_locations, dtype=jnp.float32)
        return jnp.broadcast_to(one_hot, (self.n_agents, self.n_locations))

    def global_state(self, state: ChainballState) -> jax.Array:
        return jax.nn.one_hot(state.loc, self.n_locations, dtype=jnp.float32)

    def reset(self, key: jax.Array):
        state = ChainballState(jnp.int32(self.cfg.spawn), jnp.int32(0))
        return self._obs(state.loc), state

    def step_env(self, key: jax.Array, state: ChainballState, actions: jax.Array):
        cfg, goal_loc = self.cfg, self.cfg.chain_length + 1
        u = jax.random.uniform(key, (2,))
        s = state.loc
        forward_prob = self._forward[s, jnp.sum(actions.astype(jnp.int32) * self._strides)]
        back_to = jnp.sum(u[1] >= self._back_cdf[s]).astype(jnp.int32)
        moved = jnp.where(u[0] < forward_prob, s + 1, back_to)
        at_goal = (s == 0) | (s == goal_loc)          # the dead kick-off step: actions are ignored
        scored = ~at_goal & (moved == goal_loc)
        conceded = ~at_goal & (moved == 0)
        entered_terminal = ~at_goal & self._terminal[moved]
        reward = jnp.where(entered_terminal, 0.0,
                           jnp.where(scored, cfg.score_reward, jnp.where(conceded, cfg.concede_reward, 0.0)))
        terminated = entered_terminal | (cfg.goal_ends_episode & (scored | conceded))
        loc = jnp.where(at_goal, cfg.spawn, moved)
        if not cfg.dead_step:
            loc = jnp.where((scored | conceded) & ~terminated, cfg.spawn, loc)
        t = state.t + 1
        truncated = (t >= cfg.max_steps) & ~terminated
        new_state = ChainballState(loc.astype(jnp.int32), t)
        rewards = jnp.full((self.n_agents,), reward, jnp.float32)
        return self._obs(new_state.loc), new_state, rewards, terminated, truncated

    def render_text(self, state: ChainballState) -> str:
        loc = int(state.loc)
        cells = ["-1"] + [str(s) for s in range(1, self.cfg.chain_length + 1)] + ["+1"]
        cells[loc] = f"[{cells[loc]}]"
        return " ".join(cells) + f"   t={int(state.t)}"

    def return_bounds(self) -> tuple[float, float]:
        return self.dp.worst_team, self.dp.best_team

    def describe(self) -> dict:
        cfg = self.cfg
        rows = []
        for s in range(1, cfg.chain_length + 1):
            joint = ", ".join("*" if a < 0 else str(int(a)) for a in self.optimal_actions[s])
            tag = " (terminal)" if s in cfg.terminal_states else ""
            rows.append(f"s{s}: ({joint}){tag}")
        return {
            "optimal return (per agent)": round(self.dp.best, 4),
            "optimal return (team sum)": round(self.dp.best_team, 4),
            "worst return (per agent)": round(self.dp.worst, 4),
            "worst return (team sum)": round(self.dp.worst_team, 4),
            "spawn": cfg.spawn,
            "terminal states": list(cfg.terminal_states) or "none",
            "a goal ends the episode": cfg.goal_ends_episode,
            "roles in the target": list(cfg.roles) if cfg.roles is not None else "this is the target",
            "optimal joint action per state (0-based actions, * = any)": rows,
        }


# The drills as identified from the paper's own numbers (docs/chainball.md, `medoe bench chainball-identify`):
# the target's optimum on every live drill state, the appendix's terminal states (s_att = s_def = 6), Att
# kick-off 9, Def kick-off 4, a goal ends the episode. The zoo teams train as the authors' code trained them
# (configs/chainball/att.yaml, def.yaml). The previous reading (optimum different from the target's on the
# live states outside the stated overlap, Def kick-off 3) stays as chainball-11-att-differ / -def-differ.
_ATT = dict(agents=["alice", "bob"], spawn=9, goal_ends_episode=True, terminal_states=[0, 1, 2, 3, 4, 5],
            roles=[2, 3], target_agents=4, overlap_states=[8, 9, 10, 11], outside_overlap="share")
_DEF = dict(agents=["alice", "bob"], spawn=4, goal_ends_episode=True, terminal_states=[7, 8, 9, 10, 11, 12],
            roles=[0, 1], target_agents=4, overlap_states=[1, 2, 3, 4], outside_overlap="share")

register("chainball-11", ChainballConfig, Chainball, {},
         "Chainball-11 target: 4 agents, 90 fixed steps, spawn 6")
register("chainball-11-att", ChainballConfig, Chainball, _ATT,
         "Chainball-11-Att drill: target agents 3,4; spawn 9; states < 6 terminal; a goal ends the episode; "
         "the target's optimum on every live state (identified)")
register("chainball-11-def", ChainballConfig, Chainball, _DEF,
         "Chainball-11-Def drill: target agents 1,2; spawn 4; states > 6 terminal; a goal ends the episode; "
         "the target's optimum on every live state (identified)")
register("chainball-11-att-differ", ChainballConfig, Chainball, {**_ATT, "outside_overlap": "differ"},
         "Chainball-11-Att, the previous reading: optimum different from the target's on states 6, 7")
register("chainball-11-def-differ", ChainballConfig, Chainball, {**_DEF, "outside_overlap": "differ", "spawn": 3},
         "Chainball-11-Def, the previous reading: spawn 3; optimum different from the target's on states 5, 6")
