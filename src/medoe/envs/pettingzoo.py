"""A PettingZoo ``ParallelEnv`` around any of our JAX environments: one environment, numpy in and out.

    from medoe.envs import env_config, make_env
    from medoe.envs.pettingzoo import PettingZooEnv
    env = PettingZooEnv(make_env(env_config("chainball-11")))
    obs, infos = env.reset(seed=0)
    obs, rewards, terminations, truncations, infos = env.step({a: 0 for a in env.agents})

Steps are jit-compiled once per wrapper. When an episode ends every agent is done at once and
``env.agents`` becomes empty until the next ``reset``; ``state()`` is the global state.
"""

from __future__ import annotations

import functools

import jax
import numpy as np
from gymnasium import spaces
from pettingzoo.utils.env import ParallelEnv


class PettingZooEnv(ParallelEnv):
    def __init__(self, env, render_mode: str | None = None):
        self.env = env
        self.possible_agents = list(env.agents)
        self.agents: list[str] = []
        self.render_mode = render_mode
        self.metadata = {"name": env.name, "render_modes": ["ansi"] if hasattr(env, "render_text") else []}
        self._reset = jax.jit(env.reset)
        self._step = jax.jit(env.step_env)
        self._global_state = jax.jit(env.global_state)
        self._obs_space = spaces.Box(np.float32(env.obs_low), np.float32(env.obs_high), (env.obs_dim,), np.float32)
        self._key = None
        self._state = None
        self.state_space = spaces.Box(np.float32(env.obs_low), np.float32(env.obs_high), (env.state_dim,),
                                      np.float32)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.Discrete(self.env.n_actions)

    def _next_key(self):
        self._key, key = jax.random.split(self._key)
        return key

    def _obs_dict(self, obs) -> dict:
        obs = np.asarray(obs)
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None or self._key is None:
            seed = seed if seed is not None else int(np.random.SeedSequence().entropy % (2 ** 31))
            self._key = jax.random.PRNGKey(seed)
            for agent in self.possible_agents:
                self.action_space(agent).seed(seed)
        obs, self._state = self._reset(self._next_key())
        self.agents = list(self.possible_agents)
        return self._obs_dict(obs), {a: {} for a in self.agents}

    def step(self, actions: dict):
        joint = np.array(joint_action(self, actions), np.int32)
        obs, self._state, reward, terminated, truncated = self._step(self._next_key(), self._state, joint)
        reward = np.asarray(reward)
        return finish_step(self, self._obs_dict(obs), {a: float(reward[i]) for i, a in enumerate(self.possible_agents)},
                           bool(terminated), bool(truncated))

    def state(self) -> np.ndarray:
        return np.asarray(self._global_state(self._state))

    def render(self):
        if self.render_mode == "ansi" and hasattr(self.env, "render_text"):
            return self.env.render_text(self._state)
        return None

    def close(self):
        pass


def joint_action(env: ParallelEnv, actions: dict) -> list[int]:
    """The actions of a step in ``possible_agents`` order; refuses a finished episode or a missing action."""
    if not env.agents:
        raise RuntimeError("step() called on a finished episode; call reset() first")
    missing = [a for a in env.agents if a not in actions]
    if missing:
        raise ValueError(f"step(): no action for {missing}; every live agent acts every step")
    return [int(actions[a]) for a in env.possible_agents]


def finish_step(env: ParallelEnv, obs: dict, rewards: dict, term: bool, trunc: bool):
    """A step's (observations, rewards, terminations, truncations, infos); every agent is done when the
    episode ends, and ``env.agents`` becomes empty."""
    agents = env.agents
    out = (obs, rewards, {a: term for a in agents}, {a: trunc for a in agents}, {a: {} for a in agents})
    if term or trunc:
        env.agents = []
    return out
