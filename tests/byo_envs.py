"""Environments a user might write, for tests/test_imported_envs.py (importable as ``byo_envs``)."""

from medoe.envs import env_config, make_env


def chainball(spawn: int = 5, n_locations: int = 11):
    """Our contract: a JaxEnv (here one of ours, made by the user's own factory)."""
    return make_env(env_config("chainball-11", {"spawn": spawn}))


class Duck:
    """Our contract without subclassing JaxEnv."""

    def __init__(self):
        inner = make_env(env_config("matrix-game"))
        self._inner = inner
        for a in ("agents", "n_actions", "obs_dim", "state_dim", "max_steps"):
            setattr(self, a, getattr(inner, a))

    def reset(self, key):
        return self._inner.reset(key)

    def step_env(self, key, state, actions):
        return self._inner.step_env(key, state, actions)

    def global_state(self, state):
        return self._inner.global_state(state)


def not_an_env():
    return object()


def countdown(length: int = 6):
    """A PettingZoo ParallelEnv that ends its episodes by truncation after ``length`` steps but keeps that
    length under a name medoe does not read (so ``env.episode_limit`` must give it). Two agents; each sees
    the steps left and its last action; the team is rewarded when the two actions agree."""
    import numpy as np
    from gymnasium import spaces
    from pettingzoo import ParallelEnv

    class Countdown(ParallelEnv):
        metadata = {"name": "countdown_v0"}

        def __init__(self):
            self.length = length
            self.possible_agents = ["a", "b"]
            self.agents = []
            self._rng = np.random.default_rng(0)

        def observation_space(self, agent):
            return spaces.Box(-1.0, float(length), (2,), np.float32)

        def action_space(self, agent):
            return spaces.Discrete(2)

        def _obs(self, last):
            left = float(self.length - self.t)
            return {a: np.array([left, last.get(a, -1)], np.float32) for a in self.agents}

        def reset(self, seed=None, options=None):
            if seed is not None:
                self._rng = np.random.default_rng(seed)
            self.agents, self.t = list(self.possible_agents), 0
            return self._obs({}), {a: {} for a in self.agents}

        def step(self, actions):
            self.t += 1
            agree = float(len(set(actions.values())) == 1) + 0.01 * self._rng.random()
            obs = self._obs(actions)
            over = self.t >= self.length
            rewards = {a: agree for a in self.agents}
            terms = {a: False for a in self.agents}
            truncs = {a: over for a in self.agents}
            infos = {a: {} for a in self.agents}
            if over:
                self.agents = []
            return obs, rewards, terms, truncs, infos

    return Countdown()


def relay(max_steps: int = 8):
    """A JaxMARL-style ``MultiAgentEnv`` (dict observations, ``step_env`` with info), small enough to compile
    at once: two agents, each sees the step count and the other's last action; both are rewarded when their
    actions agree, and the info's ``shaped_reward`` pays each agent 0.5 for choosing action 1."""
    import jax.numpy as jnp
    from gymnasium import spaces

    class Relay:
        agents = ["agent_0", "agent_1"]

        def __init__(self):
            self.max_steps = max_steps

        def observation_space(self, agent):
            return spaces.Box(-1.0, float(max_steps), (2,))

        def action_space(self, agent):
            return spaces.Discrete(2)

        def _obs(self, t, last):
            return {"agent_0": jnp.stack([t, last[1]]).astype(jnp.float32),
                    "agent_1": jnp.stack([t, last[0]]).astype(jnp.float32)}

        def reset(self, key):
            state = (jnp.float32(0), jnp.array([-1.0, -1.0]))
            return self._obs(*state), state

        def step_env(self, key, state, actions):
            t, _ = state
            acts = jnp.stack([actions["agent_0"], actions["agent_1"]]).astype(jnp.float32)
            agree = (acts[0] == acts[1]).astype(jnp.float32)
            new = (t + 1, acts)
            done = t + 1 >= max_steps
            return (self._obs(*new), new, {a: agree for a in self.agents},
                    {"agent_0": done, "agent_1": done, "__all__": done},
                    {"shaped_reward": {a: 0.5 * acts[i] for i, a in enumerate(self.agents)}})

    return Relay()


def broken_factory(size: int = 3):
    """A factory that fails as users' factories do (a bad argument deep in their own code)."""
    raise ValueError(f"no map of size {size}")


class SlowChainball(Duck):
    """Chainball whose every step takes ``seconds`` of wall time (a host callback that sleeps): a learner as
    slow per update as a big network on a CPU, for the stop-within-the-grace test."""

    def __init__(self, seconds: float, episode_limit: int):
        self._inner = make_env(env_config("chainball-11", {"max_steps": episode_limit}))
        for a in ("agents", "n_actions", "obs_dim", "state_dim", "max_steps"):
            setattr(self, a, getattr(self._inner, a))
        self.seconds = seconds

    def step_env(self, key, state, actions):
        import time
        import numpy as np
        import jax
        import jax.numpy as jnp

        def sleep(t):
            time.sleep(self.seconds)
            return np.zeros(t.shape, np.float32)

        # (its input is the step's own state, so XLA can neither hoist nor merge it: one sleep per step)
        waited = jax.pure_callback(sleep, jax.ShapeDtypeStruct((), jnp.float32), state.t,
                                   vmap_method="broadcast_all")
        out = self._inner.step_env(key, state, actions)
        return (out[0], out[1], out[2] + waited, *out[3:])


def slow_chainball(seconds: float = 0.01, episode_limit: int = 90):
    return SlowChainball(seconds, episode_limit)
