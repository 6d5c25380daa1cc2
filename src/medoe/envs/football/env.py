"""VMAS football as the paper's fork plays it, in JAX: a ``JaxEnv`` (``envs.base``) that trains in the compiled
stepper like Chainball and Overcooked.

One environment's state is the spheres' positions and velocities (world order: blue agents, red agents,
the ball), the red AI's memory (``ai.AIState``) and the step count. A step: the blue agents' actions become
forces (``u_multiplier`` along an axis), the red AI chooses its forces (``ai.FootballAI``, its random sample
from the step's key), the ball's anti-stick impulse is added, the physics steps once (``physics.step``), and
the episode ends on a goal (the ball's centre past ``L/2 + ball_r / 2`` beyond either goal line: the walls
keep it to the mouth), when the ball leaves a drill's half (0 reward), or after ``max_steps`` steps
(truncation; the fork cuts after 1,025, this after 1,024, as the paper says).

A reset draws every agent from its spawn box and places the ball at the centre or at the feet of an agent
(of the team, drawn per environment; the fork draws one agent index for the whole batch on a full reset)
at an angle drawn from ``U(-r, r)`` about the agent's attacking direction. The red AI's memory starts empty.

**Batched first.** The step is written for a batch of environments in ``physics``'s batch-minor layout
(``_advance``: environments on the last axis), and the env offers it whole: ``reset_batch``, ``step_batch``
(auto-reset included) and ``global_state_batch`` take and give env-major arrays (``[B, ...]``, as ``vmap``
of the one-environment methods would), moving them into the batch-minor layout and back at the edges
(a few hundred bytes per environment: nothing beside the AI's work). ``envs.base.batch_step`` and its
siblings, which the algorithms' rollouts call, prefer these to ``vmap``. The one-environment methods of the
``JaxEnv`` contract (``reset``, ``step_env``, ``step``, ``global_state``) are the batched ones on a batch of one,
so there is one source of truth, and ``vmap`` of them still works (slower). Every environment's numbers
depend only on its own inputs: the batch is never reduced over.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base import JaxEnv, StepInfo
from . import physics
from .ai import AIParams, AIState, FootballAI
from .config import FootballConfig, FootballTask

#: action -> unit force: 0 no-op, 1 -x, 2 +x, 3 -y, 4 +y
ACTION_DIRECTIONS = np.array([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1]], np.float32)


class FootballState(NamedTuple):
    """One environment's state (a batch's: the same with a leading axis ``[B, ...]``)."""
    pos: jax.Array          # [N, 2] blue agents, red agents, ball
    vel: jax.Array          # [N, 2]
    ai: AIState             # the red controller's memory, [n_red, ...]
    t: jax.Array            # int32 steps taken this episode


def _one(tree):
    """A batch of one: a leading axis of size 1 on every leaf."""
    return jax.tree_util.tree_map(lambda x: x[None], tree)


def _only(tree):
    """The one environment of a batch of one."""
    return jax.tree_util.tree_map(lambda x: x[0], tree)


class FootballEnv(FootballTask, JaxEnv):
    """The fork's football for one ``FootballConfig`` (``backend: jax``)."""

    def __init__(self, cfg: FootballConfig):
        FootballTask.__init__(self, cfg)
        nb, nr = self.n_blue, self.n_red
        self.pitch = physics.make_pitch(cfg, nb + nr)
        defaults = AIParams()
        params = defaults._replace(
            start_vel_mag=cfg.ai_start_vel_mag if cfg.ai_start_vel_mag is not None else defaults.start_vel_mag,
            dribble_speed=cfg.ai_dribble_speed if cfg.ai_dribble_speed is not None else defaults.dribble_speed,
            behind_frac=cfg.ai_behind_frac if cfg.ai_behind_frac is not None else defaults.behind_frac)
        self.ai = FootballAI(self.pitch, nb, nr, params, cfg.u_multiplier)
        self.blue_force = (ACTION_DIRECTIONS * np.float32(cfg.u_multiplier)).astype(np.float32)
        self.goal_line = np.float32(cfg.pitch_length / 2 + cfg.ball_size / 2)

    # ---- the JaxEnv contract: one environment, a batch of one ------------------------------------------------
    def reset(self, key):
        return _only(self.reset_batch(key[None]))

    def step_env(self, key, state: FootballState, actions):
        noise = jax.random.normal(key, (self.n_red, 2), jnp.float32)
        out = self._step_major(_one(state), actions[None], noise[None])
        return _only(out[:2]) + tuple(x[0] for x in out[2:])

    def step(self, key, state: FootballState, actions):
        return _only(self.step_batch(key[None], _one(state), actions[None]))

    def global_state(self, state: FootballState):
        return self.global_state_batch(_one(state))[0]

    # ---- batches (env-major at the edges: [B, ...]) ------------------------------------------------------------
    def _draws(self, key):
        """One reset's random numbers, as the one-environment reset has always drawn them."""
        k_pos, k_team, k_angle = jax.random.split(key, 3)
        u = jax.random.uniform(k_pos, (self.n_blue + self.n_red, 2))
        who = jax.random.randint(k_team, (), 0, max(len(self.ball_team), 1))
        return u, who, jax.random.uniform(k_angle)

    @jax.named_scope("reset")
    def _reset_minor(self, keys):
        """Fresh states of ``keys`` ``[B]``, batch-minor: (pos, vel ``[2, N, B]``)."""
        u, who, angle = jax.vmap(self._draws)(keys)
        agents = physics.column(self.spawn_sign, 2) * (physics.to_minor(u) * self.spawn_scale.T[:, :, None]
                                                      + self.spawn_offset.T[:, :, None])       # [2, n, B]
        if len(self.ball_team):
            feet = agents[:, self.ball_team[0]]
            for i, k in enumerate(self.ball_team[1:], start=1):
                feet = jnp.where(who == i, agents[:, k], feet)
            theta = np.float32(self.cfg.ball_rotation) * (2 * angle - 1)
            reach = np.float32(self.cfg.ball_size + self.cfg.agent_size)
            ball = feet + np.float32(self.ball_side) * reach * jnp.stack([jnp.cos(theta), jnp.sin(theta)])
        else:
            ball = jnp.zeros((2, keys.shape[0]), jnp.float32)
        pos = jnp.concatenate([agents, ball[:, None]], axis=1).astype(jnp.float32)
        return pos, jnp.zeros_like(pos)

    def reset_batch(self, keys):
        pos, vel = self._reset_minor(keys)
        batch = (keys.shape[0],)
        state = FootballState(physics.to_major(pos), physics.to_major(vel), AIState.zeros(self.n_red, batch),
                              jnp.zeros(batch, jnp.int32))
        return physics.to_major(self._observe(pos, vel), vector=False), state

    def _advance(self, pos, vel, ai_state: AIState, t, actions, noise):
        """One transition of a batch-minor batch, no reset: (pos, vel, ai_state, t, reward [B], terminated [B],
        truncated [B]); ``actions`` ``[n_blue, B]``, ``noise`` ``[2, n_red, B]``."""
        red_force, ai_state = self.ai.act(pos, vel, ai_state, noise)
        ball_force = physics.ball_impulse(self.pitch, pos[:, -1], vel[:, -1])
        u = np.float32(self.cfg.u_multiplier)          # the blue actions' forces, ACTION_DIRECTIONS * u
        blue_force = jnp.stack([jnp.where(actions == 1, -u, jnp.where(actions == 2, u, np.float32(0.0))),
                                jnp.where(actions == 3, -u, jnp.where(actions == 4, u, np.float32(0.0)))])
        force = jnp.concatenate([blue_force, red_force, ball_force[:, None]], axis=1)
        pos, vel = physics.step(self.pitch, pos, vel, force)
        t = t + 1
        reward, terminated = self.outcome(pos[:, -1])
        truncated = (t >= self.max_steps) & ~terminated
        return pos, vel, ai_state, t, reward, terminated, truncated

    def _step_major(self, state: FootballState, actions, noise):
        """``step_env`` of an env-major batch with the AI's draws ``noise`` ``[B, n_red, 2]``."""
        pos, vel, ai_state, t, reward, terminated, truncated = self._advance(
            physics.to_minor(state.pos), physics.to_minor(state.vel), state.ai.to_minor(), state.t,
            physics.to_minor(actions, vector=False), physics.to_minor(noise))
        obs = physics.to_major(self._observe(pos, vel), vector=False)
        state = FootballState(physics.to_major(pos), physics.to_major(vel), ai_state.to_major(), t)
        rewards = jnp.broadcast_to(reward[:, None], (reward.shape[0], self.n_agents))
        return obs, state, rewards, terminated, truncated

    def step_batch(self, keys, state: FootballState, actions):
        """``vmap(step)`` of the same batch, computed batch-minor: the step, its observation and global state,
        a fresh episode where it ended (obs, state, reward ``[B, n]``, done ``[B]``, ``StepInfo``)."""
        key_step, key_reset = jnp.moveaxis(jax.vmap(jax.random.split)(keys), 1, 0)
        noise = jax.vmap(lambda k: jax.random.normal(k, (self.n_red, 2), jnp.float32))(key_step)
        pos, vel, ai_state, t, reward, terminated, truncated = self._advance(
            physics.to_minor(state.pos), physics.to_minor(state.vel), state.ai.to_minor(), state.t,
            physics.to_minor(actions, vector=False), physics.to_minor(noise))
        done = terminated | truncated
        final_obs = self._observe(pos, vel)
        info = StepInfo(terminated, truncated, physics.to_major(final_obs, vector=False),
                        self._global_state_minor(pos, vel).T)
        fresh_pos, fresh_vel = self._reset_minor(key_reset)
        pos, vel = jnp.where(done, fresh_pos, pos), jnp.where(done, fresh_vel, vel)
        ai_state = jax.tree_util.tree_map(lambda z, s: jnp.where(done, z, s),
                                          AIState.zeros(self.n_red, (reward.shape[0],)).to_minor(), ai_state)
        t = jnp.where(done, 0, t)
        obs = physics.to_major(self._observe(pos, vel), vector=False)
        state = FootballState(physics.to_major(pos), physics.to_major(vel), ai_state.to_major(), t)
        rewards = jnp.broadcast_to(reward[:, None], (reward.shape[0], self.n_agents))
        return obs, state, rewards, done, info

    def global_state_batch(self, state: FootballState):
        return self._global_state_minor(physics.to_minor(state.pos), physics.to_minor(state.vel)).T

    # ---- the pieces on env-major batches (the tests' and the fidelity benchmark's way in) ------------------------
    def ai_act(self, pos, vel, memory: AIState, noise):
        """The red AI on ``[B, N, 2]`` positions and velocities, its memory ``[B, n_red, ...]`` and draws
        ``[B, n_red, 2]``: (forces ``[B, n_red, 2]``, memory after)."""
        force, memory = self.ai.act(physics.to_minor(pos), physics.to_minor(vel), memory.to_minor(),
                                    physics.to_minor(noise))
        return physics.to_major(force), memory.to_major()

    def ball_impulse(self, pos, vel):
        """The ball's anti-stick impulse ``[B, 2]`` of ``[B, N, 2]`` positions and velocities."""
        return physics.to_major(physics.ball_impulse(self.pitch, physics.to_minor(pos)[:, -1],
                                                     physics.to_minor(vel)[:, -1]))

    def physics_step(self, pos, vel, force, line_mask=None):
        """One physics step of ``[B, N, 2]`` positions, velocities and forces (``line_mask``: ``physics.step``'s)."""
        pos, vel = physics.step(self.pitch, physics.to_minor(pos), physics.to_minor(vel), physics.to_minor(force),
                                line_mask)
        return physics.to_major(pos), physics.to_major(vel)

    # ---- pieces (batch-minor) --------------------------------------------------------------------------------
    def outcome(self, ball):
        """(blue's reward, terminated) for the ball at ``ball`` ``[2, ...]``: a goal either way, or out of a
        drill's half."""
        cfg = self.cfg
        scored, conceded = ball[0] > self.goal_line, ball[0] < -self.goal_line
        reward = (jnp.where(scored, np.float32(cfg.score_reward), 0.0)
                  + jnp.where(conceded, np.float32(cfg.concede_reward), 0.0))
        done = scored | conceded
        if cfg.restrict_half == "blue":
            done = done | (ball[0] > 0)
        elif cfg.restrict_half == "red":
            done = done | (ball[0] < 0)
        return reward.astype(jnp.float32), done

    def _features(self, pos, vel):
        """Every entity's ``[p, v]`` features as rows ``[N][4]`` of ``[B]`` arrays."""
        return [[pos[0, e], pos[1, e], vel[0, e], vel[1, e]] for e in range(pos.shape[1])]

    @jax.named_scope("observations")
    def _observe(self, pos, vel):
        """The observations ``[n_blue, obs_dim, B]``: ``[p, v]`` of the agent, then ``[p, v]`` of each slot
        relative to it (times the slot's mask). (Zero-padding is ``envs.base.PaddedObs``'s, around the env.)"""
        rows = self._features(pos, vel)
        out = []
        for i in range(self.n_blue):
            ego = rows[i]
            feats = list(ego)
            for j, m in zip(self.obs_index[i], self.obs_mask[i]):
                feats += [(rows[j][c] - ego[c]) * np.float32(m) for c in range(4)]
            out.append(jnp.stack(feats))
        return jnp.stack(out)

    @jax.named_scope("observations")
    def _global_state_minor(self, pos, vel):
        """The global state ``[state_dim, B]``: ``[p, v]`` of every role's slot (times its mask), the ball last."""
        rows = self._features(pos, vel)
        return jnp.stack([rows[j][c] * np.float32(m) for j, m in zip(self.state_index, self.state_mask)
                          for c in range(4)])

    def observe(self, state: FootballState):
        """One environment's observations ``[n_blue, obs_dim]``."""
        pos, vel = physics.to_minor(state.pos[None]), physics.to_minor(state.vel[None])
        return self._observe(pos, vel)[..., 0]

    @property
    def n_agents(self) -> int:
        return len(self.agents)
    # ---- drawing (medoe render): the state as ``FootballTask`` draws it, from the global state -------------------
    def _as_global(self, state):
        return np.asarray(self.global_state(state)) if isinstance(state, FootballState) else state

    def positions(self, state) -> dict[str, tuple[float, float]]:
        return FootballTask.positions(self, self._as_global(state))

    drawn_state = positions

    def render_rgb(self, state, px_per_unit: int = 200) -> np.ndarray:
        return FootballTask.render_rgb(self, self._as_global(state), px_per_unit)
