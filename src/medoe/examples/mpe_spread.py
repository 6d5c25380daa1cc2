"""MPE *simple spread* as a sub-task curriculum, on environments medoe did not write: JaxMARL's
``SimpleSpreadMPE`` (a JAX ``MultiAgentEnv``, trained inside the compiled loop) and PettingZoo's MPE
(``mpe2.simple_spread_v4``, a ``ParallelEnv`` stepped on the host).

The target: 4 agents must cover 4 landmarks (reward: minus the summed distance from each landmark to its
nearest agent, minus 1 per collision). The decomposition: two sub-teams of 2 agents, each trained on the
2-agent, 2-landmark spread -- the skill the target needs of every pair (split up, each to a landmark, without
colliding) -- whose agents then fill the target's roles (agents 0, 1 from one drill team, 2, 3 from another).

This module is the glue a user writes so that a drill agent's observation means the same, slot for slot, as a
target agent's (the role-aligned layout of ``docs/environments.md``): both envs' observations are
``[own velocity 2, own position 2, landmarks 2 x L, other agents 2 x (N-1), their messages 2 x (N-1)]``; here
every env of a *world* of ``world_agents`` agents and ``world_landmarks`` landmarks lays them out in the
world's slots (4 landmarks, 3 others, 3 messages: 24 features) with zeros in the slots of agents and
landmarks the env does not have. Nothing else of the envs is changed.
"""

from __future__ import annotations

import numpy as np


def _layout(n_agents: int, n_landmarks: int, world_agents: int, world_landmarks: int):
    """Source index (or -1: zero) of every slot of the world's observation layout."""
    if n_agents > world_agents or n_landmarks > world_landmarks:
        raise ValueError(f"the env ({n_agents} agents, {n_landmarks} landmarks) must fit in its world "
                         f"({world_agents}, {world_landmarks})")
    own = list(range(4))
    land = [4 + i if i < 2 * n_landmarks else -1 for i in range(2 * world_landmarks)]
    base = 4 + 2 * n_landmarks
    others = [base + i if i < 2 * (n_agents - 1) else -1 for i in range(2 * (world_agents - 1))]
    base += 2 * (n_agents - 1)
    comm = [base + i if i < 2 * (n_agents - 1) else -1 for i in range(2 * (world_agents - 1))]
    return np.asarray(own + land + others + comm)


# ---- JaxMARL ---------------------------------------------------------------------------------------------------
def jaxmarl_spread(num_agents: int = 2, num_landmarks: int = 2, world_agents: int = 4, world_landmarks: int = 4,
                   local_ratio: float = 0.5, max_steps: int = 25):
    """JaxMARL's ``SimpleSpreadMPE`` with the world's observation layout (a JaxMARL ``MultiAgentEnv``)."""
    import jax.numpy as jnp
    from jaxmarl.environments.mpe.simple_spread import SimpleSpreadMPE
    from jaxmarl.environments.spaces import Box

    index = _layout(num_agents, num_landmarks, world_agents, world_landmarks)
    mask = jnp.asarray(index >= 0, jnp.float32)
    gather = jnp.asarray(np.maximum(index, 0))

    class WorldLayoutSpread(SimpleSpreadMPE):
        def get_obs(self, state):
            return {a: o[gather] * mask for a, o in super().get_obs(state).items()}

    env = WorldLayoutSpread(num_agents=num_agents, num_landmarks=num_landmarks, local_ratio=local_ratio,
                            max_steps=max_steps)
    env.observation_spaces = {a: Box(-jnp.inf, jnp.inf, (len(index),)) for a in env.agents}
    return env


# ---- PettingZoo ------------------------------------------------------------------------------------------------
def pettingzoo_spread(N: int = 2, world_agents: int = 4, local_ratio: float = 0.5, max_cycles: int = 25,
                      render_mode: str | None = None):
    """PettingZoo's MPE simple spread (``mpe2``, N agents and N landmarks, discrete actions) with the world's
    observation layout (a ``ParallelEnv``; ``render_mode="rgb_array"``: mpe2's own pictures, which ``medoe
    render`` draws)."""
    from gymnasium import spaces
    from mpe2 import simple_spread_v4
    from pettingzoo.utils.wrappers import BaseParallelWrapper

    index = _layout(N, N, world_agents, world_agents)
    mask = (index >= 0).astype(np.float32)
    gather = np.maximum(index, 0)
    space = spaces.Box(-np.inf, np.inf, (len(index),), np.float32)

    class WorldLayout(BaseParallelWrapper):
        def observation_space(self, agent):
            return space

        def reset(self, seed=None, options=None):
            obs, infos = self.env.reset(seed=seed, options=options)
            return {a: (o[gather] * mask).astype(np.float32) for a, o in obs.items()}, infos

        def step(self, actions):
            obs, rewards, terms, truncs, infos = self.env.step(actions)
            return ({a: (o[gather] * mask).astype(np.float32) for a, o in obs.items()}, rewards, terms, truncs,
                    infos)

    return WorldLayout(simple_spread_v4.parallel_env(N=N, local_ratio=local_ratio, max_cycles=max_cycles,
                                                     continuous_actions=False, render_mode=render_mode))
