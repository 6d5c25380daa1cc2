"""A cooperative matrix game: ``n_agents`` agents pick actions once (or for ``episode_limit`` steps) and the
team is paid ``payoff[a_1][a_2]...``; a sanity check with a known optimum for value-based and policy-gradient
learners alike.

Each agent's reward is the payoff divided by the number of agents, so the team return (the sum) is the payoff
per step. There is one state: observations and the global state are the one-hot vector ``[1]``. The episode
terminates after ``episode_limit`` steps (a terminal state, not a time limit).
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..core.config import ConfigError, param
from .base import JaxEnv
from .spec import EnvConfig, register

#: A 2-agent, 3-action game whose optimum (2, 2) is off the diagonal of the "safe" average: with uniform
#: exploration a monotonic value factorisation still finds it.
_DEFAULT_PAYOFF = [[0.0, 0.0, 1.0], [0.0, 2.0, 0.0], [1.0, 0.0, 8.0]]


@dataclasses.dataclass
class MatrixGameConfig(EnvConfig):
    id: str = "matrix-game"
    payoff: list[list[float]] = param(default_factory=lambda: [list(r) for r in _DEFAULT_PAYOFF],
                                      doc="team payoff per joint action of 2 agents: payoff[a_1][a_2]")
    episode_limit: int = param(1, ge=1, doc="steps per episode")

    def validate(self, path: str) -> None:
        rows = len(self.payoff)
        if rows < 2 or any(len(r) != rows for r in self.payoff):
            raise ConfigError(f"{path}.payoff: got {self.payoff!r}; expected a square matrix of at least 2 x 2")


class MatrixGame(JaxEnv):
    one_hot_obs = True
    one_hot_state = True
    random_reset = False
    obs_low, obs_high = 0.0, 1.0

    def __init__(self, cfg: MatrixGameConfig):
        self.cfg = cfg
        self.name = cfg.id
        self.payoff = np.asarray(cfg.payoff, np.float32)
        self.agents = ("row", "column")
        self.n_actions = self.payoff.shape[0]
        self.obs_dim = self.state_dim = 1
        self.max_steps = cfg.episode_limit

    def reset(self, key):
        return jnp.ones((2, 1), jnp.float32), jnp.int32(0)

    def step_env(self, key, state, actions):
        team = jnp.asarray(self.payoff)[actions[0], actions[1]]
        t = state + 1
        terminated = t >= self.max_steps
        return (jnp.ones((2, 1), jnp.float32), t, jnp.full((2,), team / 2), terminated, jnp.bool_(False))

    def global_state(self, state):
        return jnp.ones((1,), jnp.float32)

    def return_bounds(self):
        return float(self.payoff.min()) * self.max_steps, float(self.payoff.max()) * self.max_steps

    def optimal_joint_action(self) -> tuple[int, int]:
        i, j = np.unravel_index(int(np.argmax(self.payoff)), self.payoff.shape)
        return int(i), int(j)

    def describe(self):
        return {"payoff (team, row agent x column agent)": self.payoff.tolist(),
                "optimal joint action": self.optimal_joint_action()}


register("matrix-game", MatrixGameConfig, MatrixGame, {}, "2-agent cooperative matrix game (one step)")
