"""The environment contract shared by every JAX-native environment.

An environment is a Python object holding its (constant) tables; its methods are pure JAX functions of
one environment instance, so callers ``vmap`` them over environments and over runs:

* ``reset(key) -> (obs, state)``
* ``step_env(key, state, actions) -> (obs, state, reward, terminated, truncated)`` -- one transition,
  no reset; an environment that reports a shaped reward beside the task's (``env.shaping``: JaxMARL's
  Overcooked) returns it as a sixth element, ``[n_agents]``;
* ``step(key, state, actions) -> (obs, state, reward, done, info)`` -- the same with auto-reset: when the
  episode ends, ``obs``/``state`` are those of a fresh episode and ``info`` keeps the final observation
  (``final_obs``, ``final_global_state``), why it ended (``terminated``, ``truncated``) and the shaped
  reward (``shaped``, or None).

Shapes for one environment: ``obs`` is ``[n_agents, obs_dim]`` float32, ``actions`` ``[n_agents]`` int32,
``reward`` ``[n_agents]`` float32; ``global_state(state)`` is ``[state_dim]`` (the centralised critic's
input). ``return_bounds()`` gives the (worst, best) expected *team* return (sum over agents) when the
environment can compute it, so that returns can be normalised to [0, 1].

Batches: callers step many environments at once through ``batch_reset``, ``batch_step`` and
``batch_global_state`` below, which ``vmap`` the methods above unless the environment has batched methods
of its own (``reset_batch(keys)``, ``step_batch(keys, state, actions)``, ``global_state_batch(state)``: the
same results over a leading axis of environments, as ``vmap`` would give them; VMAS football's step is
written over a batch that way, its environments on the innermost axis). Either way an environment's numbers
depend only on its own inputs.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


class StepInfo(NamedTuple):
    terminated: jax.Array
    truncated: jax.Array
    final_obs: jax.Array
    final_global_state: jax.Array
    shaped: Any = None        # [n] the env's shaped reward of this step (env.shaping), else None


class JaxEnv:
    """Base class: subclasses set the attributes below and implement reset, step_env, global_state."""

    name: str
    agents: tuple[str, ...]
    n_actions: int
    obs_dim: int
    state_dim: int
    max_steps: int
    #: observations are one-hot vectors (so tabular actors and critics apply)
    one_hot_obs: bool = False
    #: the global state is a one-hot vector (so a tabular centralised critic applies)
    one_hot_state: bool = False
    #: every agent observes exactly the global state (one-hot: the same index), e.g. Chainball
    obs_is_state: bool = False
    #: reset draws random numbers (if not, auto-reset needs no key of its own)
    random_reset: bool = True
    obs_low: float = -jnp.inf
    obs_high: float = jnp.inf
    #: reward shaping from the env's info (``env.shaping``: a ``ShapingConfig``), or None
    shaping: Any = None

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    def reset(self, key: jax.Array) -> tuple[jax.Array, Any]:
        raise NotImplementedError

    def step_env(self, key: jax.Array, state: Any, actions: jax.Array):
        raise NotImplementedError

    def global_state(self, state: Any) -> jax.Array:
        raise NotImplementedError

    def return_bounds(self) -> tuple[float, float] | None:
        return None

    def describe(self) -> dict:
        """Human-readable facts for ``medoe env describe``."""
        return {}

    def step(self, key: jax.Array, state: Any, actions: jax.Array):
        key_step, key_reset = jax.random.split(key) if self.random_reset else (key, key)
        obs, state, reward, terminated, truncated, *shaped = self.step_env(key_step, state, actions)
        done = terminated | truncated
        info = StepInfo(terminated, truncated, obs, self.global_state(state), *shaped)
        reset_obs, reset_state = self.reset(key_reset)
        obs = jnp.where(done, reset_obs, obs)
        state = jax.tree_util.tree_map(lambda r, s: jnp.where(done, r, s), reset_state, state)
        return obs, state, reward, done, info


def batch_reset(env, keys: jax.Array):
    """``vmap(env.reset)(keys)``, or the environment's own ``reset_batch``."""
    own = getattr(env, "reset_batch", None)
    return own(keys) if own is not None else jax.vmap(env.reset)(keys)


def batch_step(env, keys: jax.Array, state: Any, actions: jax.Array):
    """``vmap(env.step)(keys, state, actions)``, or the environment's own ``step_batch``."""
    own = getattr(env, "step_batch", None)
    return own(keys, state, actions) if own is not None else jax.vmap(env.step)(keys, state, actions)


def batch_global_state(env, state: Any) -> jax.Array:
    """``vmap(env.global_state)(state)``, or the environment's own ``global_state_batch``."""
    own = getattr(env, "global_state_batch", None)
    return own(state) if own is not None else jax.vmap(env.global_state)(state)


class PaddedObs(JaxEnv):
    """``env`` with every observation zero-padded at the end to ``obs_dim`` features: how a sub-task whose
    observation is smaller than the target's declares that its agents are to fill target roles
    (``obs_pad_to`` in its task config). One-hot observations stay one-hot."""

    def __init__(self, env: JaxEnv, obs_dim: int):
        if obs_dim < env.obs_dim:
            raise ValueError(f"obs_pad_to: got {obs_dim}; {env.name}'s observation has {env.obs_dim} features "
                             f"already; expected at least that")
        self.inner, self.pad = env, obs_dim - env.obs_dim
        for attr in ("name", "agents", "n_actions", "state_dim", "max_steps", "one_hot_obs", "one_hot_state",
                     "random_reset", "obs_low", "obs_high", "shaping"):
            setattr(self, attr, getattr(env, attr))
        self.obs_dim = obs_dim
        self.padded_from = env.obs_dim

    def _pad(self, obs):
        return jnp.pad(obs, [(0, 0)] * (obs.ndim - 1) + [(0, self.pad)])

    def reset(self, key):
        obs, state = self.inner.reset(key)
        return self._pad(obs), state

    def step_env(self, key, state, actions):
        obs, state, *rest = self.inner.step_env(key, state, actions)
        return (self._pad(obs), state, *rest)

    def global_state(self, state):
        return self.inner.global_state(state)

    def reset_batch(self, keys):
        obs, state = batch_reset(self.inner, keys)
        return self._pad(obs), state

    def step_batch(self, keys, state, actions):
        obs, state, reward, done, info = batch_step(self.inner, keys, state, actions)
        return self._pad(obs), state, reward, done, info._replace(final_obs=self._pad(info.final_obs))

    def global_state_batch(self, state):
        return batch_global_state(self.inner, state)

    def return_bounds(self):
        return self.inner.return_bounds()

    def describe(self):
        return {**self.inner.describe(), "observation padding": f"{self.padded_from} -> {self.obs_dim} (zeros)"}


def episode_returns(env: JaxEnv, key: jax.Array, n_episodes: int, policy) -> jax.Array:
    """Returns [n_episodes, n_agents] of ``n_episodes`` episodes of ``env`` run side by side, each counted
    until it first ends; ``policy(obs [n_episodes, n, obs_dim], key) -> actions [n_episodes, n]``."""
    k_reset, k_run = jax.random.split(key)
    obs, env_state = batch_reset(env, jax.random.split(k_reset, n_episodes))

    def one_step(carry, step_key):
        env_state, obs, alive, returns = carry
        keys = jax.random.split(step_key, 1 + n_episodes)
        action = policy(obs, keys[0])
        obs, env_state, reward, done, _ = batch_step(env, keys[1:], env_state, action)
        returns = returns + reward * alive[:, None]
        return (env_state, obs, alive & ~done, returns), None

    init = (env_state, obs, jnp.ones((n_episodes,), bool), jnp.zeros((n_episodes, env.n_agents)))
    (_, _, _, returns), _ = jax.lax.scan(one_step, init, jax.random.split(k_run, env.max_steps))
    return returns
