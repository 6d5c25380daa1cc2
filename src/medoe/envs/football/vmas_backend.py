"""The ``vmas`` backend of football (``env.backend: vmas``): PyPI's vmas 1.5.2 simulator and its own AI behind
``FootballTask``: a vmas scenario, a batched host environment, DLPack hand-over to JAX, and a PettingZoo
``ParallelEnv``. Its AI is not the paper's opponent (it only dribbles; red never shoots); the default
``jax`` backend (``env.py``) is.

* ``DrillScenario`` subclasses vmas 1.5.2's own football ``Scenario`` (used through ``vmas.make_env``) and
  adds what its keyword arguments cannot express (spec B.6): per-role spawn boxes, the ball at a team's or
  an agent's feet, the half-restriction that ends a drill with 0 reward, the sparse +-1 reward, the role /
  padded observation layouts, the physics substeps, and a batched reset of any subset of environments
  (vmas's ``reset_at`` takes one index at a time). Red is vmas's own ``AgentPolicy`` AI.
* ``FootballVecEnv``: ``num_envs`` environments in one vmas world. ``reset() -> obs``,
  ``step(actions) -> FootballStep`` with auto-reset of the finished environments (the final observation
  and state are kept), ``state()``; observations ``[num_envs, n_agents, obs_dim]`` float32, actions
  ``[num_envs, n_agents]`` in 0..4 (no-op, -x, +x, -y, +y), mapped to vmas's 3 x 3 discrete grid.
  Each instance keeps its own random streams (vmas keeps one for the whole process), so two instances
  (training and evaluation, say) do not disturb each other.
* ``to_jax`` / ``to_torch``: DLPack both ways (no copy where both sides are on one device).
* ``FootballParallelEnv``: one environment, numpy in and out, for others' code.
"""

from __future__ import annotations

import contextlib
import functools
import math
from typing import NamedTuple

import numpy as np
import torch
import vmas
from vmas.scenarios.football import Scenario as VmasFootball
from vmas.simulator.environment.environment import Environment, local_seed

from ...core.config import ConfigError
from ..arrays import torch_device
from ..pettingzoo import finish_step, joint_action
from .config import FootballConfig, FootballTask

def _or(value, default):
    return default if value is None else value


#: Our action a -> vmas's flat discrete index: 1.5.2 flattens (x, y) choices in {stay, -, +} as 3 * x + y.
VMAS_ACTION = (0, 3, 6, 1, 2)


class DrillScenario(VmasFootball):
    """vmas football with the target and drill settings of a ``FootballTask``."""

    def __init__(self, task: FootballTask):
        super().__init__()
        self.task = task
        self._obs_cache = None
        self._entities_cache = None

    # ---- construction --------------------------------------------------------------------------------------
    @staticmethod
    def vmas_kwargs(cfg: FootballConfig) -> dict:
        return dict(n_blue_agents=len(cfg.agents), n_red_agents=len(cfg.opponents), ai_red_agents=True,
                    ai_blue_agents=False, pitch_length=cfg.pitch_length, pitch_width=cfg.pitch_width,
                    goal_size=cfg.goal_size, goal_depth=cfg.goal_depth, agent_size=cfg.agent_size,
                    ball_size=cfg.ball_size, ball_mass=cfg.ball_mass, u_multiplier=cfg.u_multiplier,
                    max_speed=cfg.max_speed, ball_max_speed=cfg.ball_max_speed,
                    ai_strength=_or(cfg.ai_strength, 1.0), ai_decision_strength=_or(cfg.ai_decision_strength, 1.0),
                    ai_precision_strength=_or(cfg.ai_precision_strength, 1.0), dense_reward=False,
                    scoring_reward=cfg.score_reward)

    def make_world(self, batch_dim: int, device: torch.device, **kwargs):
        task = self.task
        dev = torch.device(device)
        self._spawn_offset = torch.as_tensor(task.spawn_offset, device=dev)
        self._spawn_scale = torch.as_tensor(task.spawn_scale, device=dev)
        self._spawn_sign = torch.as_tensor(task.spawn_sign, device=dev)[:, None]
        self._obs_index = torch.as_tensor(task.obs_index, device=dev)
        self._obs_mask = torch.as_tensor(task.obs_mask, device=dev)[None, :, :, None]
        self._state_index = torch.as_tensor(task.state_index, device=dev)
        self._state_mask = torch.as_tensor(task.state_mask, device=dev)[None, :, None]
        self._reward = torch.zeros(batch_dim, device=dev)
        self._ball_team, self._ball_side = task.ball_team, task.ball_side
        world = super().make_world(batch_dim, device, **kwargs)
        self._blue_index = {id(a): i for i, a in enumerate(self.blue_agents)}
        self._dynamic = [*self.blue_agents, *self.red_agents, self.ball]
        return world

    def init_world(self, batch_dim: int, device: torch.device):
        world = super().init_world(batch_dim, device)
        world._substeps = _or(self.task.cfg.substeps, 1)      # vmas 1.5.2 builds its football world with 2
        world._sub_dt = world._dt / world._substeps
        return world

    # ---- resets --------------------------------------------------------------------------------------------
    def reset_world_at(self, env_index: int | None = None):
        """vmas's reset entry point: every environment (``None``) or one index."""
        if env_index is None:
            self._spawn(None)
            self._done[:] = False
        else:
            mask = torch.zeros(self.world.batch_dim, dtype=torch.bool, device=self.world.device)
            mask[env_index] = True
            self._spawn(mask)
            self._done[env_index] = False
        self.reset_walls(env_index)
        self.reset_goals(env_index)
        self.reset_controllers(env_index)

    def reset_envs(self, mask: torch.Tensor) -> None:
        """Reset the environments where ``mask`` [batch] is true, all at once (walls and goals never move)."""
        m = mask[:, None]
        for entity in self._dynamic:
            state = entity.state
            for attr in ("vel", "force", "ang_vel", "torque"):
                value = getattr(state, attr)
                if value is not None:
                    setattr(state, attr, torch.where(m, 0.0, value))
            if entity.action.u is not None:
                entity.action.u = torch.where(m, 0.0, entity.action.u)
        self._spawn(mask)
        for controller in (self.red_controller, self.blue_controller):
            if controller is None or not controller.initialised:
                continue
            controller.team_disps = {}
            for objectives in controller.objectives.values():
                for value in objectives.values():
                    value.masked_fill_(mask.view(-1, *([1] * (value.dim() - 1))), 0.0)
        self._done = self._done & ~mask

    def _spawn(self, mask: torch.Tensor | None) -> None:
        """Draw agent positions from their boxes and place the ball, where ``mask`` is true (or everywhere)."""
        world = self.world
        agents = [*self.blue_agents, *self.red_agents]
        u = torch.rand(world.batch_dim, len(agents), 2, device=world.device)
        pos = self._spawn_sign * (u * self._spawn_scale + self._spawn_offset)       # [B, n, 2]
        if self._ball_team:
            choice = torch.randint(len(self._ball_team), (world.batch_dim,), device=world.device)
            team = torch.as_tensor(self._ball_team, device=world.device)[choice]
            feet = pos[torch.arange(world.batch_dim, device=world.device), team]
            theta = (torch.rand(world.batch_dim, device=world.device) * 2 - 1) * self.task.cfg.ball_rotation
            reach = self.task.cfg.ball_size + self.task.cfg.agent_size
            ball = feet + reach * torch.stack([self._ball_side * torch.cos(theta), torch.sin(theta)], dim=-1)
        else:
            ball = torch.zeros(world.batch_dim, 2, device=world.device)
        rot = torch.full((world.batch_dim, 1), math.pi, device=world.device)
        for k, agent in enumerate(agents):
            new = pos[:, k] if mask is None else torch.where(mask[:, None], pos[:, k], agent.state.pos)
            agent.set_pos(new, batch_index=None)
            if agent in self.red_agents:
                agent.set_rot(rot if mask is None else torch.where(mask[:, None], rot, agent.state.rot), None)
        self.ball.set_pos(ball if mask is None else torch.where(mask[:, None], ball, self.ball.state.pos), None)
        self._obs_cache = self._entities_cache = None

    # ---- reward, termination, observations -------------------------------------------------------------------
    def reward(self, agent):
        if agent is None or agent is self.world.agents[0]:
            cfg = self.task.cfg
            x, y = self.ball.state.pos[:, 0], self.ball.state.pos[:, 1]
            line = cfg.pitch_length / 2 + cfg.ball_size / 2
            mouth = y.abs() <= cfg.goal_size / 2
            scored, conceded = (x > line) & mouth, (x < -line) & mouth
            goal = scored | conceded
            if cfg.restrict_half == "blue":
                out = (x > 0) & ~goal
            elif cfg.restrict_half == "red":
                out = (x < 0) & ~goal
            else:
                out = torch.zeros_like(goal)
            self._reward = scored.float() * cfg.score_reward + conceded.float() * cfg.concede_reward
            self._done = goal | out
        return self._reward if agent is None or agent in self.blue_agents else -self._reward

    def done(self):
        return self._done

    def info(self, agent):
        return {}

    def entities(self) -> torch.Tensor:
        """[B, n_entities, 4]: position and velocity of every blue agent, red agent and the ball."""
        if self._entities_cache is None:
            self._entities_cache = torch.stack(
                [torch.cat([e.state.pos, e.state.vel], dim=-1) for e in self._dynamic], dim=1)
        return self._entities_cache

    def all_observations(self) -> torch.Tensor:
        """[B, n_agents, obs_dim] for every blue agent at once."""
        self._entities_cache = None
        s = self.entities()
        ego = s[:, : self.task.n_blue]                                                     # [B, n, 4]
        rel = (s[:, self._obs_index] - ego[:, :, None]) * self._obs_mask                  # [B, n, K, 4]
        obs = torch.cat([ego, rel.flatten(2)], dim=-1)
        pad = self.task.obs_dim - self.task.raw_obs_dim
        if pad:
            obs = torch.nn.functional.pad(obs, (0, pad))
        return obs

    def global_state(self) -> torch.Tensor:
        """[B, state_dim]: every role's absolute position and velocity, then the ball's (absent roles 0)."""
        s = self.entities()
        return (s[:, self._state_index] * self._state_mask).flatten(1)

    def observation(self, agent, **kwargs):
        i = self._blue_index[id(agent)]
        if i == 0 or self._obs_cache is None:
            self._obs_cache = self.all_observations()
        return self._obs_cache[:, i]


class FootballStep(NamedTuple):
    obs: torch.Tensor          # [B, n, obs_dim] the next observation (of a fresh episode where done)
    state: torch.Tensor        # [B, state_dim] the next global state (likewise)
    reward: torch.Tensor       # [B] the team reward (every agent gets it)
    done: torch.Tensor         # [B] bool: the episode ended (terminated or truncated)
    terminated: torch.Tensor   # [B] bool: a goal, or the ball left the drill's half
    truncated: torch.Tensor    # [B] bool: the step limit, without termination
    final_obs: torch.Tensor    # [B, n, obs_dim] the observation the step reached, before any reset
    final_state: torch.Tensor  # [B, state_dim]


class FootballVecEnv:
    """``num_envs`` football environments of one ``FootballTask``, batched in one vmas world."""

    def __init__(self, task: FootballTask, num_envs: int, device: str | torch.device = "cpu", seed: int = 0):
        threads = _or(task.cfg.torch_threads, 1)
        if torch.get_num_threads() != threads:
            torch.set_num_threads(threads)
        self.task, self.num_envs = task, num_envs
        self.device = device if isinstance(device, torch.device) else torch_device(device)
        self.agents = task.agents
        self.n_agents, self.obs_dim, self.state_dim = task.n_agents, task.obs_dim, task.state_dim
        self.scenario = DrillScenario(task)
        self._action_table = torch.as_tensor(VMAS_ACTION, device=self.device)
        self._rng = None
        self._cuda_rng = None
        with self._own_rng(seed):
            self.env = vmas.make_env(self.scenario, num_envs=num_envs, device=self.device, continuous_actions=False,
                                     max_steps=task.cfg.max_steps, seed=seed, terminated_truncated=True,
                                     **DrillScenario.vmas_kwargs(task.cfg))

    @contextlib.contextmanager
    def _own_rng(self, seed: int | None = None):
        """Run vmas with this instance's random streams. vmas swaps one process-wide state (torch, numpy,
        random) in around each call; here that state is this instance's for the duration."""
        shared = Environment.vmas_random_state
        saved = list(shared)
        cuda = self.device.type == "cuda"
        saved_cuda = torch.cuda.get_rng_state(self.device) if cuda else None
        if self._rng is not None and seed is None:
            shared[:] = self._rng
            if cuda:
                torch.cuda.set_rng_state(self._cuda_rng, self.device)
        elif cuda:
            torch.cuda.manual_seed(seed or 0)
        try:
            yield
        finally:
            self._rng = list(shared)
            shared[:] = saved
            if cuda:
                self._cuda_rng = torch.cuda.get_rng_state(self.device)
                torch.cuda.set_rng_state(saved_cuda, self.device)

    def seed(self, seed: int) -> None:
        """Restart this instance's random streams from ``seed`` (takes effect from the next reset)."""
        with self._own_rng(seed):
            self.env.seed(seed)

    def reset(self) -> torch.Tensor:
        """Reset every environment; returns the observations [B, n, obs_dim]."""
        with self._own_rng():
            self.env.reset(return_observations=False)
        return self.scenario.all_observations()

    def observations(self) -> torch.Tensor:
        return self.scenario.all_observations()

    def state(self) -> torch.Tensor:
        """The global state [B, state_dim]."""
        return self.scenario.global_state()

    def actions_to_vmas(self, actions: torch.Tensor) -> list[torch.Tensor]:
        if actions.device != self.device:
            actions = actions.to(self.device)
        flat = self._action_table[actions.long()]
        return [flat[:, i] for i in range(self.n_agents)]

    def step(self, actions: torch.Tensor, auto_reset: bool = True) -> FootballStep:
        """One step of every environment with ``actions`` [B, n] in 0..4. With ``auto_reset``, finished
        environments start a new episode and ``obs``/``state`` are its first; ``final_obs`` and
        ``final_state`` are always those the step reached."""
        with self._own_rng():
            _, rewards, terminated, truncated, _ = self.env.step(self.actions_to_vmas(actions))
            obs, state = self.scenario._obs_cache, self.scenario.global_state()
            terminated = terminated.clone()
            truncated = truncated & ~terminated
            done = terminated | truncated
            final_obs, final_state = obs, state
            if auto_reset and bool(done.any()):
                with local_seed(Environment.vmas_random_state):     # vmas swaps the streams in only around its
                    self.scenario.reset_envs(done)                   # own calls; the spawns draw from them too
                self.env.steps.masked_fill_(done, 0)
                obs, state = self.scenario.all_observations(), self.scenario.global_state()
        return FootballStep(obs, state, rewards[0].clone(), done, terminated, truncated, final_obs, final_state)


# ---- PettingZoo -----------------------------------------------------------------------------------------------------
def _parallel_env_base():
    from pettingzoo.utils.env import ParallelEnv
    return ParallelEnv


class FootballParallelEnv(_parallel_env_base()):
    """One football environment as a PettingZoo ``ParallelEnv`` (numpy float32 observations, int actions).

        env = FootballParallelEnv(env_config("football-attack"))
        obs, infos = env.reset(seed=0)
        obs, rewards, terminations, truncations, infos = env.step({a: 2 for a in env.agents})

    Every agent ends its episode at once; ``env.agents`` is then empty until ``reset``. ``state()`` is the
    global state.
    """

    def __init__(self, cfg: FootballConfig | FootballTask, device: str = "cpu", render_mode: str | None = None):
        from gymnasium import spaces
        self.task = cfg if isinstance(cfg, FootballTask) else FootballTask(cfg)
        self.device = device
        self.possible_agents = list(self.task.agents)
        self.agents: list[str] = []
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode: got {render_mode!r}; expected None or 'rgb_array' (a picture of the "
                              f"pitch drawn from the simulator's positions; there is no window)")
        self.render_mode = render_mode
        self.metadata = {"name": self.task.name, "render_modes": ["rgb_array"]}
        self._vec: FootballVecEnv | None = None
        self._obs_space = spaces.Box(-np.inf, np.inf, (self.task.obs_dim,), np.float32)
        self._action_space = spaces.Discrete(self.task.n_actions)
        self.state_space = spaces.Box(-np.inf, np.inf, (self.task.state_dim,), np.float32)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return self._action_space

    def _obs_dict(self, obs: torch.Tensor) -> dict:
        obs = obs[0].cpu().numpy().astype(np.float32)
        return {a: obs[i] for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if self._vec is None:
            first = seed if seed is not None else int(np.random.SeedSequence().entropy % (2 ** 31))
            self._vec = FootballVecEnv(self.task, 1, device=self.device, seed=first)
            self._action_space.seed(first)
        elif seed is not None:
            self._vec.seed(seed)
            self._action_space.seed(seed)
        obs = self._vec.reset()
        self.agents = list(self.possible_agents)
        return self._obs_dict(obs), {a: {} for a in self.agents}

    def step(self, actions: dict):
        joint = torch.tensor([joint_action(self, actions)], dtype=torch.int64)
        out = self._vec.step(joint, auto_reset=False)
        reward = float(out.reward[0])
        return finish_step(self, self._obs_dict(out.obs), {a: reward for a in self.agents},
                           bool(out.terminated[0]), bool(out.truncated[0]))

    def state(self) -> np.ndarray:
        return self._vec.state()[0].cpu().numpy().astype(np.float32)

    def render(self):
        """With ``render_mode="rgb_array"``: a ``[H, W, 3]`` uint8 picture of the pitch (``FootballTask.render_rgb``);
        else None."""
        if self.render_mode != "rgb_array" or self._vec is None:
            return None
        return self.task.render_rgb(self.state())

    def close(self):
        pass
