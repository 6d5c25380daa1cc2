"""Any PettingZoo ``ParallelEnv`` in the host-stepped loop: ``env: {id: "mypkg:make_parallel_env", ...}``.

The import path names a factory (``envs/imported.py``); ``PettingZooVecEnv`` calls it once per environment
copy and steps the copies one after another in Python, stacking numpy arrays ``[B, n, obs_dim]``. This is
our own small vectoriser rather than gymnasium's vector envs (they batch single-agent ``gymnasium.Env``s)
or SuperSuit's (it turns every agent into an entry of a single-agent vector env: parameter sharing, which
medoe's per-agent actors and zoo roles do not assume). It is slow — one Python call per environment per
step — but it takes any ParallelEnv; an environment written in JAX trains ~100x faster inside the compiled
loop (our contract, or a JaxMARL ``MultiAgentEnv``).

What the loop sees:

* agents: the env's ``possible_agents``; actions ``[n]`` in ``Discrete(n)`` (one size for all agents);
* observations: each agent's flattened and zero-padded at the end to the largest agent's size (or to
  ``obs_pad_to``); an agent that has left the episode keeps its last observation and its actions are not
  sent;
* the global state: the env's ``state()`` where it has one, else the agents' observations concatenated;
* reward: the agents' mean reward, which every agent receives (so the team return, summed over agents, is
  the env's summed reward): a cooperative signal, as medoe's curricula assume;
* episode end: when every agent has terminated or truncated; a truncation of any agent makes it a time
  limit, else a termination. The episode limit (evaluation's longest episode) is ``env.episode_limit``
  where given, else the env's int ``max_steps`` / ``max_cycles`` / ``max_episode_steps`` /
  ``episode_limit`` attribute. Finished copies are reset (``auto_reset``) with no new seed: the first reset of
  copy ``i`` is seeded ``seed + i``, later ones continue its own random stream.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..core.config import ConfigError

_EPISODE_LIMITS = ("max_steps", "max_cycles", "max_episode_steps", "episode_limit")


class PettingZooStep(NamedTuple):
    obs: np.ndarray
    state: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    final_obs: np.ndarray
    final_state: np.ndarray


class PettingZooTask:
    """What the host loop needs of a PettingZoo factory (agents, spaces, episode limit), and ``make_vec``."""

    host = True
    one_hot_obs = one_hot_state = obs_is_state = False
    obs_low, obs_high = -np.inf, np.inf
    batch_name = "PettingZoo copies stepped in turn"

    def __init__(self, cfg, obs_pad_to: int | None = None):
        from .imported import agent_spaces, call, resolve
        if getattr(cfg, "shaping", None) is not None:
            raise ConfigError(f"env.shaping: {cfg.id} is a PettingZoo env, stepped on the host, where medoe does not "
                              f"read shaped rewards yet; shaping works for JaxMARL envs (leave env.shaping out, or "
                              f"add the shaped reward to the env's own reward)")
        self.cfg, self.factory = cfg, resolve(cfg.id)
        probe = call(cfg.id, cfg.kwargs)
        self.name = cfg.id
        self.agents = tuple(probe.possible_agents)
        sizes, self.n_actions = agent_spaces(probe, self.agents, cfg.id)
        self._sizes = sizes
        self.raw_obs_dim = max(sizes)
        if obs_pad_to is not None and obs_pad_to < self.raw_obs_dim:
            raise ConfigError(f"obs_pad_to: got {obs_pad_to}; {cfg.id}'s observation has {self.raw_obs_dim} "
                              f"features already; expected at least that")
        self.obs_dim = obs_pad_to or self.raw_obs_dim
        limit = getattr(cfg, "episode_limit", None)       # env.episode_limit, medoe's key, first
        for holder in (probe, getattr(probe, "unwrapped", probe), getattr(probe, "aec_env", probe)):
            for attr in _EPISODE_LIMITS:
                if limit is None and isinstance(getattr(holder, attr, None), int):
                    limit = getattr(holder, attr)
        if limit is None:
            raise ConfigError(f"env.episode_limit: missing; {cfg.id} has no episode limit medoe can read (an int "
                              f"attribute named any of {', '.join(_EPISODE_LIMITS)}); give its episode length "
                              f"as env: {{id: ..., episode_limit: N}} (medoe's key, not passed to the env)")
        self.max_steps = int(limit)
        self.own_state = False
        try:
            probe.reset(seed=0)
            state = np.asarray(probe.state(), np.float32)
            self.own_state, self.state_dim = True, int(state.size)
        except (NotImplementedError, AttributeError):
            self.state_dim = self.obs_dim * len(self.agents)
        probe.close()

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    def return_bounds(self):
        return None

    def describe(self) -> dict:
        return {"wrapped": f"PettingZoo ParallelEnv from {self.cfg.id}",
                "observation sizes": dict(zip(self.agents, self._sizes)),
                "global state": "the env's state()" if self.own_state else "observations concatenated"}

    def arrays(self, device: str):
        if device == "gpu":
            raise ConfigError("device: got 'gpu'; a PettingZoo environment steps on the host in numpy (JAX's "
                              "update may still use a GPU with device: auto)")
        from .arrays import NumpyArrays
        return NumpyArrays()

    def make_vec(self, num_envs: int, device=None, seed: int = 0,
                 render_mode: str | None = None) -> "PettingZooVecEnv":
        return PettingZooVecEnv(self, num_envs, seed, render_mode)

    def make_one(self, render_mode: str | None = None):
        """One environment from the factory (``render_mode`` passed on where given)."""
        if render_mode is None:
            return self.factory(**self.cfg.kwargs)
        try:
            return self.factory(**{**self.cfg.kwargs, "render_mode": render_mode})
        except TypeError as err:
            if "render_mode" not in str(err):
                raise
            raise ConfigError(f"env.id: {self.cfg.id} takes no render_mode argument ({err}); to be drawn, its "
                              f"factory must accept render_mode='rgb_array' and pass it to the ParallelEnv, whose "
                              f"render() then returns an RGB array [H, W, 3]") from None


class PettingZooVecEnv:
    def __init__(self, task: PettingZooTask, num_envs: int, seed: int = 0, render_mode: str | None = None):
        self.task, self.num_envs = task, num_envs
        self.envs = [task.make_one(render_mode) for _ in range(num_envs)]
        self._seed = seed
        n, D = task.n_agents, task.obs_dim
        self._obs = np.zeros((num_envs, n, D), np.float32)
        self._done = np.zeros(num_envs, bool)

    def seed(self, seed: int) -> None:
        self._seed = seed

    def _write_obs(self, i: int, obs: dict) -> None:
        for j, a in enumerate(self.task.agents):
            if a in obs:
                flat = np.asarray(obs[a], np.float32).ravel()
                self._obs[i, j, :flat.size] = flat
                self._obs[i, j, flat.size:] = 0.0

    def _state_of(self, i: int) -> np.ndarray:
        if self.task.own_state:
            return np.asarray(self.envs[i].state(), np.float32).ravel()
        return self._obs[i].ravel()

    def reset(self) -> np.ndarray:
        for i, env in enumerate(self.envs):
            obs, _ = env.reset(seed=self._seed + i if self._seed is not None else None)
            self._write_obs(i, obs)
        self._seed = None
        self._done[:] = False
        return self._obs.copy()

    def state(self) -> np.ndarray:
        return np.stack([self._state_of(i) for i in range(self.num_envs)])

    def step(self, actions: np.ndarray, auto_reset: bool = True) -> PettingZooStep:
        B = self.num_envs
        reward, done, terminated = np.zeros(B, np.float32), np.zeros(B, bool), np.zeros(B, bool)
        truncated = np.zeros(B, bool)
        final_obs = np.empty_like(self._obs)
        final_state = np.zeros((B, self.task.state_dim), np.float32)
        for i, env in enumerate(self.envs):
            if self._done[i]:                   # (only without auto_reset) a finished episode stays finished
                done[i], final_obs[i], final_state[i] = True, self._obs[i], self._state_of(i)
                continue
            live = {a: int(actions[i, j]) for j, a in enumerate(self.task.agents) if a in env.agents}
            obs, rewards, terms, truncs, _ = env.step(live)
            self._write_obs(i, obs)
            reward[i] = float(np.sum([rewards.get(a, 0.0) for a in self.task.agents])) / self.task.n_agents
            over = not env.agents or all(terms.get(a, False) or truncs.get(a, False) for a in live)
            final_obs[i], final_state[i] = self._obs[i], self._state_of(i)
            if over:
                done[i] = True
                truncated[i] = any(truncs.get(a, False) for a in live)
                terminated[i] = not truncated[i]
                if auto_reset:
                    obs, _ = env.reset()
                    self._write_obs(i, obs)
                else:
                    self._done[i] = True
        return PettingZooStep(self._obs.copy(), self.state(), reward, done, terminated, truncated, final_obs,
                              final_state)

    def pictures(self) -> np.ndarray:
        """Every copy's own ``render()`` (made with ``render_mode="rgb_array"``): ``[B, H, W, 3]`` uint8."""
        out = []
        for env in self.envs:
            picture = env.render()
            arr = None if picture is None else np.asarray(picture)
            if arr is None or arr.ndim != 3 or arr.shape[-1] not in (3, 4) or arr.dtype != np.uint8:
                got = "None" if arr is None else f"a {arr.dtype} array of shape {arr.shape}"
                raise ConfigError(f"env.id: {self.task.cfg.id}'s render() returned {got} with "
                                  f"render_mode='rgb_array'; medoe render needs an RGB array, uint8 [H, W, 3]")
            out.append(arr[..., :3])
        if len({a.shape for a in out}) > 1:
            raise ConfigError(f"env.id: {self.task.cfg.id}'s copies rendered pictures of different sizes "
                              f"({sorted({a.shape for a in out})}); medoe render needs one size")
        return np.stack(out)

    def close(self) -> None:
        for env in self.envs:
            env.close()
