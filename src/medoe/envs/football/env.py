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
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..base import JaxEnv
from . import physics
from .ai import AIParams, AIState, FootballAI
from .config import FootballConfig, FootballTask

#: action -> unit force: 0 no-op, 1 -x, 2 +x, 3 -y, 4 +y
ACTION_DIRECTIONS = np.array([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1]], np.float32)


class FootballState(NamedTuple):
    pos: jax.Array          # [N, 2] blue agents, red agents, ball
    vel: jax.Array          # [N, 2]
    ai: AIState             # the red controller's memory, [n_red, ...]
    t: jax.Array            # int32 steps taken this episode


class FootballEnv(FootballTask, JaxEnv):
    """The fork's football for one ``FootballConfig`` (``backend: jax``)."""

    def __init__(self, cfg: FootballConfig, obs_pad_to: int | None = None):
        FootballTask.__init__(self, cfg, obs_pad_to)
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

    # ---- the JaxEnv contract -------------------------------------------------------------------------------
    def reset(self, key):
        k_pos, k_team, k_angle = jax.random.split(key, 3)
        n = self.n_blue + self.n_red
        u = jax.random.uniform(k_pos, (n, 2))
        pos = jnp.asarray(self.spawn_sign)[:, None] * (u * jnp.asarray(self.spawn_scale) + jnp.asarray(self.spawn_offset))
        if len(self.ball_team):
            who = jnp.asarray(self.ball_team, jnp.int32)[jax.random.randint(k_team, (), 0, len(self.ball_team))]
            theta = np.float32(self.cfg.ball_rotation) * (2 * jax.random.uniform(k_angle) - 1)
            reach = np.float32(self.cfg.ball_size + self.cfg.agent_size)
            ball = pos[who] + np.float32(self.ball_side) * reach * jnp.stack([jnp.cos(theta), jnp.sin(theta)])
        else:
            ball = jnp.zeros(2, jnp.float32)
        pos = jnp.concatenate([pos, ball[None]]).astype(jnp.float32)
        state = FootballState(pos, jnp.zeros_like(pos), AIState.zeros(self.n_red), jnp.zeros((), jnp.int32))
        return self.observe(state), state

    def step_env(self, key, state: FootballState, actions):
        noise = jax.random.normal(key, (self.n_red, 2), jnp.float32)
        red_force, ai_state = self.ai.act(state.pos, state.vel, state.ai, noise)
        ball_force = physics.ball_impulse(self.pitch, state.pos[-1], state.vel[-1])
        force = jnp.concatenate([jnp.asarray(self.blue_force)[actions], red_force, ball_force[None]])
        pos, vel = physics.step(self.pitch, state.pos, state.vel, force)
        state = FootballState(pos, vel, ai_state, state.t + 1)
        reward, terminated = self.outcome(pos[-1])
        truncated = (state.t >= self.max_steps) & ~terminated
        return self.observe(state), state, jnp.full((self.n_agents,), reward), terminated, truncated

    def global_state(self, state: FootballState):
        s = jnp.concatenate([state.pos, state.vel], axis=-1)              # [N, 4]
        return (s[self.state_index] * self.state_mask[:, None]).reshape(-1)

    # ---- pieces ------------------------------------------------------------------------------------------------
    def outcome(self, ball):
        """(blue's reward, terminated) for the ball at ``ball``: a goal either way, or out of a drill's half."""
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

    def observe(self, state: FootballState):
        s = jnp.concatenate([state.pos, state.vel], axis=-1)              # [N, 4]
        ego = s[: self.n_blue]
        rel = (s[self.obs_index] - ego[:, None]) * self.obs_mask[..., None]
        obs = jnp.concatenate([ego, rel.reshape(self.n_blue, -1)], axis=-1)
        pad = self.obs_dim - self.raw_obs_dim
        return jnp.pad(obs, ((0, 0), (0, pad))) if pad else obs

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
