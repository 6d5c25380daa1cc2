"""QMIX (Rashid et al. 2018) for cooperative multi-agent tasks, for one run.

Read top to bottom: config -> networks (agent utilities, monotonic mixer) -> episode buffer -> rollout ->
loss -> update -> evaluation. As in ``ppo.py`` everything here describes *one* run and the runner ``vmap``s it
over a population, so every run has its own networks, target networks, replay buffer, epsilon schedule and
PRNG key, all on the device, and the whole update (rollout, buffer writes, sampling, gradient steps) is one
compiled program.

* Agents: one Q-network per agent on its own observation (MLP, [256, 256]), or with ``share_params`` one
  network for all on (observation, one-hot agent id).
* Mixer: Q_tot(s, q) = w_2(s) . elu(W_1(s) q + b_1(s)) + V(s), where |W_1| and |w_2| come from hypernetworks of
  the global state s, so dQ_tot / dq_i >= 0 for every agent (monotonic).
* Targets: y = r + gamma (1 - terminated) Q_tot^-(s', q^-(o', a')) with a' = argmax q(o') of the online
  networks (double Q; plain max without ``double_q``). Episodes cut by the time limit bootstrap from their
  final observation. Target networks follow the online ones softly (tau each gradient step) or are copied
  every ``hard_update_every`` gradient steps.
* Exploration: epsilon-greedy, epsilon annealed linearly over the run's env steps; evaluation acts at
  ``eval_epsilon`` (0: greedy).
* Replay: a ring of ``buffer_episodes`` whole episodes, [N, T + 1, ...] with T the episode limit. Each of the
  ``n_envs`` environments writes its current episode into a staging row; when the episode ends the row is
  committed to the ring. A batch is ``batch_episodes`` distinct committed episodes; the loss is the mean
  squared TD error over their filled steps. The ring is the big piece of a run's state: about
  ``buffer_episodes * (T + 1) * (n * obs_dim + state_dim)`` stored floats (one-hot inputs are stored as
  indices); with ``buffer_dtype: float16`` observations and states are stored in half precision (half the
  memory) and read back as float32.
* Rewards: the team reward is the sum of the agents' rewards (what EPyMARL trains on; under ``env.shaping``
  plus the annealed shaped reward, as PPO's, at the update's first env step); with
  ``standardise_rewards`` it is standardised by a running mean and variance of the sampled rewards.

Per update: ``n_steps`` steps of ``n_envs`` environments, then ``train_steps`` gradient steps once the ring
holds a batch. With one-hot observations (Chainball) an MLP sees only ``obs_dim`` distinct inputs per agent,
so Q-values are computed once per distinct input -- a table [n, obs_dim, A] -- and gathered per sample; the
mixer's hypernetworks likewise on a one-hot state. Where moreover every agent observes the state itself
(``env.obs_is_state``, Chainball: 13 locations) the chosen Q-values, and so Q_tot, depend only on (state, joint
action): the loss computes Q_tot once for each of the S x A^n pairs (``joint_table``; 13 x 256 on Chainball)
and the targets once per state, and gathers one number per sample, instead of mixing every sample of the
batch. Both are the same network and the same loss (only the order of summation in the gradient differs),
at a small fraction of the arithmetic; ``joint_table: false`` keeps the per-sample form (a test compares).
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, Literal, NamedTuple

import jax
import jax.numpy as jnp

from ..core.config import ConfigError, param
from ..envs.base import batch_global_state, batch_reset, batch_step, episode_returns
from ..core.nets import Activation, Net, NetConfig, inverse, one_hot_index
from ..core.optim import adam
from .host import ReplayCollector
from .protocol import HostShapes, RunStart, Temporaries
from .rollout import EpisodeStats, split_step_key


@dataclasses.dataclass
class QMIXConfig:
    """What a QMIX run trains, what the algorithm needs of the trainer and which environments it learns on (as
    ``PPOConfig`` declares them)."""
    #: the ``algo.name`` values this class configures, and the algorithm it builds (``QMIX``, set below)
    names: ClassVar[tuple[str, ...]] = ("qmix",)
    algorithm: ClassVar[type]
    #: the per-run hyperparameters (``HYPER_PATHS``, set below)
    hyper_paths: ClassVar[dict[str, str]]
    #: a from-scratch baseline only: it does not start from zoo teams
    fine_tunes: ClassVar[bool] = False
    #: value decomposition (a mixer), no critic
    centralised_critic: ClassVar[bool] = False
    name: Literal["qmix"] = param("qmix", doc="qmix: per-agent Q-networks and a monotonic mixer")
    agent: NetConfig = param(default_factory=lambda: NetConfig(kind="mlp", hidden=[256, 256], init="torch"),
                             doc="each agent's Q-network (mlp; torch's default init, as in EPyMARL)")
    share_params: bool = param(False, doc="one Q-network for all agents, with a one-hot agent id as input")
    activation: Activation = param("relu", added="0.2", doc="hidden-layer nonlinearity of the agents' "
                                                            "Q-networks: relu, or tanh")
    mixer_embed: int = param(64, ge=1, doc="width of the mixing network")
    hypernet_embed: int = param(64, ge=1, doc="hidden width of the hypernetworks")
    n_envs: int = param(8, ge=1, doc="parallel environments per run")
    n_steps: int | None = param(None, ge=1, doc="env steps of each environment per update (null = the "
                                                "environment's episode limit)")
    train_steps: int = param(1, ge=1, doc="gradient steps per update")
    batch_episodes: int = param(32, ge=1, doc="episodes per gradient step")
    buffer_episodes: int = param(5000, ge=1, doc="episodes the replay ring holds")
    buffer_dtype: Literal["float32", "float16"] = param(
        "float32", doc="storage of vector observations and states in the ring (float16 halves its memory; "
                       "read back as float32)")
    lr: float = param(5e-4, gt=0, doc="Adam learning rate")
    adam_eps: float = param(1e-5, gt=0, doc="Adam epsilon")
    gamma: float = param(0.99, ge=0, le=1, doc="discount")
    epsilon_start: float = param(1.0, ge=0, le=1, doc="exploration epsilon at the start")
    epsilon_finish: float = param(0.05, ge=0, le=1, doc="exploration epsilon after the anneal")
    epsilon_anneal_steps: int = param(50_000, ge=0, doc="env steps over which epsilon falls linearly")
    eval_epsilon: float = param(0.0, ge=0, le=1, doc="epsilon when evaluating (0 = greedy)")
    target_update: Literal["soft", "hard"] = param("soft", doc="soft: Polyak averaging; hard: periodic copies")
    tau: float = param(0.01, gt=0, le=1, doc="soft target update rate per gradient step")
    hard_update_every: int = param(200, ge=1, doc="hard target updates: copy every this many gradient steps")
    double_q: bool = param(True, doc="target actions from the online networks (double Q-learning)")
    standardise_rewards: bool = param(True, doc="standardise rewards by their running mean and std")
    max_grad_norm: float | None = param(10.0, gt=0, doc="clip the global gradient norm (null = off)")
    joint_table: bool = param(True, doc="where every agent observes the one-hot state, compute Q_tot once per "
                                        "(state, joint action) rather than per sample (the same loss)")

    @property
    def exploration_anneal_steps(self) -> int | None:
        """Env steps before epsilon reaches its floor (``epsilon_finish``)."""
        return self.epsilon_anneal_steps

    def for_population(self, keep_experience: bool) -> "QMIXConfig":
        """The config a population trains: this one (QMIX keeps no experience buffer for the zoo)."""
        return self

    def check_env(self, env, path: str = "algo") -> None:
        """Nothing to refuse: its agents' MLPs learn on any observation (one-hot ones exactly and cheaply) and
        its mixer on any global state."""

    def validate(self, path: str) -> None:
        if self.agent.kind != "mlp":
            raise ConfigError(f"{path}.agent.kind: got {self.agent.kind!r}; expected 'mlp' (QMIX's agent "
                              f"networks are MLPs; one-hot observations are handled exactly and cheaply)")
        if self.buffer_episodes < self.batch_episodes:
            raise ConfigError(f"{path}.buffer_episodes: got {self.buffer_episodes}; expected at least "
                              f"batch_episodes = {self.batch_episodes}")


#: Hyperparameters that may differ between the runs of one population: name -> field of QMIXConfig.
HYPER_PATHS = {name: name for name in ("lr", "gamma", "tau", "epsilon_start", "epsilon_finish",
                                       "epsilon_anneal_steps")}
HYPER_FIELDS = tuple(HYPER_PATHS)
QMIXConfig.hyper_paths = HYPER_PATHS


class Hyper(NamedTuple):
    lr: jax.Array
    gamma: jax.Array
    tau: jax.Array
    epsilon_start: jax.Array
    epsilon_finish: jax.Array
    epsilon_anneal_steps: jax.Array

    @classmethod
    def from_config(cls, cfg: QMIXConfig, **overrides) -> "Hyper":
        return cls(**{k: jnp.float32(overrides.get(k, getattr(cfg, k))) for k in HYPER_FIELDS})


# ---- replay -------------------------------------------------------------------------------------------------
class Episodes(NamedTuple):
    """Whole episodes, [rows, T + 1, ...]: the ring ([N, ...]) and the staging rows ([n_envs, ...]) alike.
    Position t holds the observation and state before step t; position T + 1 of a step's row is never read
    beyond the episode's end (``filled`` masks it)."""
    obs: jax.Array          # [rows, T + 1, n, obs_dim] float, or [rows, T + 1, n] indices for one-hot obs
    state: jax.Array        # [rows, T + 1, state_dim] float, or [rows, T + 1] indices for a one-hot state
    action: jax.Array       # [rows, T, n]
    reward: jax.Array       # [rows, T] team reward
    terminated: jax.Array   # [rows, T] the episode ended in a terminal state (not by the time limit)
    filled: jax.Array       # [rows, T] the step happened


class RewardStats(NamedTuple):
    mean: jax.Array
    var: jax.Array
    count: jax.Array


class QMIXState(NamedTuple):
    params: dict            # {"actor": the agents' Q-networks (what acts), "mixer": the mixing hypernetworks}
    target: dict            # target copies of params
    opt_state: Any
    env_state: Any          # batched over n_envs
    obs: jax.Array          # [E, n, obs_dim]
    key: jax.Array
    update: jax.Array       # updates done
    episodes: EpisodeStats
    ring: Episodes          # [N, ...]
    ring_count: jax.Array   # [] episodes committed so far
    staging: Episodes       # [E, ...] the episodes being played
    staging_t: jax.Array    # [E] the step each environment is at in its episode
    reward_stats: RewardStats
    grad_steps: jax.Array   # [] gradient steps done


#: above this many (state, joint action) cells the per-sample loss is used
_MAX_JOINT_CELLS = 1 << 16


def _index_dtype(size: int):
    return jnp.uint8 if size <= 256 else jnp.int32


def _sample_without_replacement(key, n_valid, capacity: int, k: int):
    """``k`` distinct indices, uniform among ``range(n_valid)`` (Gumbel top-k over the filled slots)."""
    scores = jax.random.gumbel(key, (capacity,))
    scores = jnp.where(jnp.arange(capacity) < n_valid, scores, -jnp.inf)
    return jax.lax.top_k(scores, k)[1]


# ---- networks -----------------------------------------------------------------------------------------------
class MixerParts(NamedTuple):
    """The mixer's four pieces, as networks (``Mixer.nets``) or as the weights they give (``Mixer.weights``)."""
    w1: Any            # the first layer's weights, >= 0 ([..., n, embed])
    b1: Any            # its bias ([..., embed])
    w2: Any            # the second layer's weights, >= 0 ([..., embed])
    v: Any             # the state value ([...])


class Mixer:
    """The monotonic mixing network; its weights are functions of the global state (hypernetworks)."""

    def __init__(self, n_agents: int, state_dim: int, embed: int, hyper_embed: int):
        def mlp(hidden, out):
            return Net(NetConfig(kind="mlp", hidden=hidden, init="torch"), state_dim, out)
        self.n_agents, self.embed = n_agents, embed
        self.nets = MixerParts(w1=mlp([hyper_embed], n_agents * embed), b1=mlp([], embed),
                               w2=mlp([hyper_embed], embed), v=mlp([embed], 1))

    def init(self, key: jax.Array) -> dict:
        """The hypernetworks' parameters, a dict by piece name (the parameter tree checkpoints name)."""
        keys = jax.random.split(key, len(self.nets))
        return {name: net.init(k) for (name, net), k in zip(self.nets._asdict().items(), keys)}

    def weights(self, params: dict, state: jax.Array) -> MixerParts:
        """The mixing weights for global states [..., state_dim]: w1 [..., n, embed] and w2 [..., embed] >= 0."""
        lead = state.shape[:-1]
        nets = self.nets
        return MixerParts(w1=jnp.abs(nets.w1.apply(params["w1"], state)).reshape(lead + (self.n_agents, self.embed)),
                          b1=nets.b1.apply(params["b1"], state), w2=jnp.abs(nets.w2.apply(params["w2"], state)),
                          v=nets.v.apply(params["v"], state)[..., 0])

    @staticmethod
    def mix_joint(weights: MixerParts, q: jax.Array) -> jax.Array:
        """Q_tot [S, A^n] of every joint action in every state, from per-state weights (``weights`` leaves
        [S, ...]) and every agent's Q-values in every state ``q`` [n, S, A]. The first layer's input of a joint
        action is a sum of one term per agent, so it is a broadcast sum of [S, A, e] tables, one per agent:
        no gather of per-cell Q-values and no matrix product with an inner dimension of n."""
        n, S, A = q.shape
        per_agent = q[..., None] * jnp.moveaxis(weights.w1, 1, 0)[:, :, None, :]      # [n, S, A, embed]
        embed = per_agent.shape[-1]
        hidden = weights.b1.reshape((S,) + (1,) * n + (embed,))
        for i in range(n):
            shape = [S] + [1] * n + [embed]
            shape[1 + i] = A
            hidden = hidden + per_agent[i].reshape(shape)
        hidden = jax.nn.elu(hidden)                                                        # [S, A, ..., A, embed]
        out = jnp.sum(hidden * weights.w2.reshape((S,) + (1,) * n + (embed,)), axis=-1)
        return (out + weights.v.reshape((S,) + (1,) * n)).reshape(S, A ** n)

    @staticmethod
    def mix(weights: MixerParts, q: jax.Array) -> jax.Array:
        """Q_tot [...] of the agents' chosen Q-values ``q`` [..., n]."""
        # a sum of n products, not a batched [1, n] x [n, embed] matrix product (XLA's CPU loops over those)
        hidden = jax.nn.elu(jnp.sum(q[..., :, None] * weights.w1, axis=-2) + weights.b1)
        return jnp.sum(hidden * weights.w2, axis=-1) + weights.v


class QMIX:
    """QMIX for one run of ``env``; all methods are pure and jit-able."""

    def __init__(self, cfg: QMIXConfig, env):
        self.cfg, self.env = cfg, env
        self.n_agents, self.n_actions = env.n_agents, env.n_actions
        in_dim = env.obs_dim + (env.n_agents if cfg.share_params else 0)
        self.agent = Net(cfg.agent, in_dim, env.n_actions, cfg.activation)
        self.mixer = Mixer(env.n_agents, env.state_dim, cfg.mixer_embed, cfg.hypernet_embed)
        self.one_hot_obs, self.one_hot_state = env.one_hot_obs, env.one_hot_state
        self.episode_limit = env.max_steps
        self.n_steps = cfg.n_steps or env.max_steps
        self.steps_per_update = cfg.n_envs * self.n_steps
        self.optimizer = adam(eps=cfg.adam_eps)
        #: Q_tot as a table over (state, joint action), see the module's docstring
        self.joint_cells = (cfg.joint_table and env.one_hot_obs and env.one_hot_state and env.obs_is_state and
                            env.state_dim * env.n_actions ** env.n_agents <= _MAX_JOINT_CELLS)
        # the Trainer's interface (shared with PPO)
        self.Hyper, self.hyper_paths = Hyper, HYPER_PATHS
        self.matmul_free = False
        self.schedule_updates = None          # its exploration anneals over a fixed number of steps

    # ---- the Trainer's interface --------------------------------------------------------------------------
    def hyper_default(self, name: str) -> float:
        return float(getattr(self.cfg, HYPER_PATHS[name]))

    def default_hyper(self) -> Hyper:
        return Hyper.from_config(self.cfg)

    def policy_temperature(self, hp: Hyper):
        return jnp.float32(1.0)     # no softmax policy; evaluation acts at eval_epsilon

    def check_runs(self, hypers, start) -> None:
        """Nothing to check: QMIX has no fine-tuning pieces (``make_algo`` refuses a ``FineTuneStart``)."""

    def update_temporaries(self) -> Temporaries:
        """The sampled episodes through the agent networks (their inputs and activations, forwards and for the
        targets) and the update's ``n_envs x n_steps`` steps of every agent (``train.memory``)."""
        cfg, env = self.cfg, self.env
        n, T = env.n_agents, self.n_steps
        samples = cfg.batch_episodes * T * n
        hidden = sum(cfg.agent.hidden) if cfg.agent.kind != "tabular" else 0
        return Temporaries(samples * env.obs_dim * 4 * 2 + cfg.n_envs * T * n * (env.obs_dim + 4) * 4,
                           samples * hidden * 2)

    def host_collector(self, states, hp, shapes: HostShapes) -> ReplayCollector:
        """The population's updates on a host-stepped environment: every step written into each run's replay
        ring, then the update's gradient steps (``algos.host``)."""
        return ReplayCollector(self, states, hp, shapes)

    # ---- inputs as stored: an index per agent for one-hot observations, else the vector -------------------
    def store_obs(self, obs):
        return one_hot_index(obs).astype(_index_dtype(self.env.obs_dim)) if self.one_hot_obs else obs

    def store_state(self, state):
        return one_hot_index(state).astype(_index_dtype(self.env.state_dim)) if self.one_hot_state else state

    # ---- agent Q-values --------------------------------------------------------------------------------------
    def _agent_inputs(self, obs):
        """Network inputs [..., n, in_dim] for observation vectors [..., n, obs_dim]."""
        if not self.cfg.share_params:
            return obs
        ids = jnp.broadcast_to(jnp.eye(self.n_agents, dtype=obs.dtype), obs.shape[:-1] + (self.n_agents,))
        return jnp.concatenate([obs, ids], axis=-1)

    def _apply_agents(self, actor_params, x):
        """Q-values [..., n, A] of inputs [..., n, in_dim]."""
        if self.cfg.share_params:
            return self.agent.apply(actor_params, x)
        out = jax.vmap(self.agent.apply)(actor_params, jnp.moveaxis(x, -2, 0))
        return jnp.moveaxis(out, 0, -2)

    def q_table(self, actor_params):
        """One-hot observations: every agent's Q-values for every observation, [n, obs_dim, A]."""
        eye = jnp.broadcast_to(jnp.eye(self.env.obs_dim, dtype=jnp.float32),
                               (self.n_agents, self.env.obs_dim, self.env.obs_dim))
        x = self._agent_inputs(jnp.moveaxis(eye, 0, 1))        # [obs_dim, n, in_dim]
        return jnp.moveaxis(self._apply_agents(actor_params, x), 0, 1)

    def q_values(self, actor_params, obs_in, table=None):
        """Q-values [..., n, A] of stored observations [..., n(, obs_dim)]; ``table`` = ``q_table`` if known."""
        if self.one_hot_obs:
            table = self.q_table(actor_params) if table is None else table              # [n, obs_dim, A]
            return table[jnp.arange(self.n_agents), obs_in.astype(jnp.int32)]
        return self._apply_agents(actor_params, self._agent_inputs(obs_in))

    def mixer_weights(self, mixer_params, state_in):
        if self.one_hot_state:
            table = self.mixer.weights(mixer_params, jnp.eye(self.env.state_dim, dtype=jnp.float32))
            return jax.tree_util.tree_map(lambda t: t[state_in.astype(jnp.int32)], table)
        return self.mixer.weights(mixer_params, state_in)

    def q_total(self, mixer_params, q_chosen, state_in):
        return self.mixer.mix(self.mixer_weights(mixer_params, state_in), q_chosen)

    # ---- state -----------------------------------------------------------------------------------------------
    def _empty_episodes(self, rows: int) -> Episodes:
        T, n, env = self.episode_limit, self.n_agents, self.env
        stored = jnp.dtype(self.cfg.buffer_dtype)
        obs = (jnp.zeros((rows, T + 1, n), _index_dtype(env.obs_dim)) if self.one_hot_obs else
               jnp.zeros((rows, T + 1, n, env.obs_dim), stored))
        state = (jnp.zeros((rows, T + 1), _index_dtype(env.state_dim)) if self.one_hot_state else
                 jnp.zeros((rows, T + 1, env.state_dim), stored))
        return Episodes(obs, state, jnp.zeros((rows, T, n), _index_dtype(self.n_actions)),
                        jnp.zeros((rows, T), jnp.float32), jnp.zeros((rows, T), bool), jnp.zeros((rows, T), bool))

    def init(self, key: jax.Array, start: RunStart | None = None) -> QMIXState:
        if start is not None:
            raise ConfigError("algo.name: got 'qmix' for fine-tuning; QMIX is a from-scratch baseline")
        k_agent, k_mixer, k_env, k_train = jax.random.split(key, 4)
        if self.cfg.share_params:
            actor = self.agent.init(k_agent)
        else:
            actor = jax.vmap(self.agent.init)(jax.random.split(k_agent, self.n_agents))
        params = {"actor": actor, "mixer": self.mixer.init(k_mixer)}
        if getattr(self.env, "host", False):     # stepped from Python: the trainer holds the environments
            obs = env_state = None
        else:
            obs, env_state = batch_reset(self.env, jax.random.split(k_env, self.cfg.n_envs))
        E = self.cfg.n_envs
        return QMIXState(params, params, self.optimizer.init(params), env_state, obs, k_train, jnp.int32(0),
                         EpisodeStats.zeros(E, self.n_agents), self._empty_episodes(self.cfg.buffer_episodes),
                         jnp.int32(0), self._empty_episodes(E), jnp.zeros((E,), jnp.int32),
                         RewardStats(jnp.float32(0.0), jnp.float32(1.0), jnp.float32(1e-4)), jnp.int32(0))

    # ---- acting ----------------------------------------------------------------------------------------------
    def epsilon(self, hp: Hyper, env_steps):
        frac = jnp.clip(env_steps * inverse(jnp.maximum(hp.epsilon_anneal_steps, 1.0)), 0.0, 1.0)
        return hp.epsilon_start + frac * (hp.epsilon_finish - hp.epsilon_start)

    def act(self, key, q, epsilon):
        """Epsilon-greedy actions [...] from Q-values [..., A]."""
        k_explore, k_random = jax.random.split(key)
        greedy = jnp.argmax(q, axis=-1).astype(jnp.int32)
        random = jax.random.randint(k_random, greedy.shape, 0, self.n_actions, jnp.int32)
        return jnp.where(jax.random.uniform(k_explore, greedy.shape) < epsilon, random, greedy)

    def act_step(self, actor_params, hp: Hyper, obs, key, env_steps, table=None):
        """Epsilon-greedy actions [..., n] for observations [..., n, obs_dim] at ``env_steps`` env steps into the
        run (the epsilon schedule); ``table``: the one-hot Q-table if already computed. The compiled rollout
        and the host-stepped loop both act through this."""
        q = self.q_values(actor_params, self.store_obs(obs), table)
        return self.act(key, q, self.epsilon(hp, env_steps.astype(jnp.float32)))

    def eval_action(self, actor_params, obs, key, greedy: bool, temperature=None, table=None):
        """Evaluation actions at ``eval_epsilon`` (greedy: epsilon 0); ``temperature`` is not read (no softmax
        policy: the protocol's argument)."""
        epsilon = jnp.float32(0.0 if greedy else self.cfg.eval_epsilon)
        return self.act(key, self.q_values(actor_params, self.store_obs(obs), table), epsilon)

    # ---- rollout into the replay ring ----------------------------------------------------------------------
    def store_step(self, ring: Episodes, count, staging: Episodes, t, obs_in, state_in, action, reward, done,
                   terminated, final_obs_in, final_state_in):
        """Write one step of the ``n_envs`` environments into their staging rows (inputs in stored form); an
        episode that ended gets its final observation after its last step, is committed to the next ring slot
        and its row cleared for the environment's next episode. Returns (ring, count, staging, t)."""
        rows, T = jnp.arange(self.cfg.n_envs), self.episode_limit
        obs_dt, state_dt = staging.obs.dtype, staging.state.dtype
        staging = Episodes(
            staging.obs.at[rows, t].set(obs_in.astype(obs_dt)),
            staging.state.at[rows, t].set(state_in.astype(state_dt)),
            staging.action.at[rows, t].set(action.astype(staging.action.dtype)),
            staging.reward.at[rows, t].set(reward.sum(axis=-1)),
            staging.terminated.at[rows, t].set(terminated), staging.filled.at[rows, t].set(True))
        end_t = jnp.where(done, t + 1, T + 1)                    # T + 1 is out of range: not written
        staging = staging._replace(obs=staging.obs.at[rows, end_t].set(final_obs_in.astype(obs_dt), mode="drop"),
                                   state=staging.state.at[rows, end_t].set(final_state_in.astype(state_dt),
                                                                           mode="drop"))
        n = ring.reward.shape[0]
        slot = jnp.where(done, (count + jnp.cumsum(done) - 1) % n, n)          # n is out of range: not written
        ring = jax.tree_util.tree_map(lambda r, st: r.at[slot].set(st, mode="drop"), ring, staging)
        staging = staging._replace(filled=jnp.where(done[:, None], False, staging.filled))
        return ring, count + jnp.sum(done).astype(jnp.int32), staging, jnp.where(done, 0, t + 1)

    def rollout(self, state: QMIXState, hp: Hyper, key: jax.Array):
        env, E = self.env, self.cfg.n_envs
        table = self.q_table(state.params["actor"]) if self.one_hot_obs else None   # fixed during a rollout
        first_step = state.update * self.steps_per_update
        shaping = getattr(env, "shaping", None)     # env.shaping: the ring stores what is learned from

        def one_step(carry, xs):
            step_key, i = xs
            env_state, obs, episodes, ring, count, staging, t = carry
            keys = jax.random.split(step_key, 1 + E)
            obs_in = self.store_obs(obs)
            action = self.act_step(state.params["actor"], hp, obs, keys[0], first_step + i * E, table)
            state_in = self.store_state(batch_global_state(env, env_state))
            next_obs, env_state, reward, done, info = batch_step(env, keys[1:], env_state, action)
            learned = reward if shaping is None else reward + shaping.coefficient(first_step) * info.shaped
            ring, count, staging, t = self.store_step(
                ring, count, staging, t, obs_in, state_in, action, learned, done, info.terminated,
                self.store_obs(info.final_obs), self.store_state(info.final_global_state))
            return (env_state, next_obs, episodes.record(reward, done), ring, count, staging, t), None

        carry = (state.env_state, state.obs, state.episodes, state.ring, state.ring_count, state.staging,
                 state.staging_t)
        carry, _ = jax.lax.scan(one_step, carry, (jax.random.split(key, self.n_steps), jnp.arange(self.n_steps)))
        return carry

    # ---- loss -------------------------------------------------------------------------------------------------
    def loss(self, params, target, batch: Episodes, reward, hp: Hyper):
        """Mean squared TD error over the filled steps of ``batch`` [B, ...] with team rewards ``reward``."""
        if self.joint_cells:
            q_tot, q_tot_next = self._joint_q_tot(params, target, batch)
        else:
            q_tot, q_tot_next = self._sample_q_tot(params, target, batch)
        y = reward + hp.gamma * (1.0 - batch.terminated.astype(jnp.float32)) * q_tot_next
        mask = batch.filled.astype(jnp.float32)
        td = (q_tot - jax.lax.stop_gradient(y)) * mask
        n_filled = jnp.maximum(mask.sum(), 1.0)
        loss = jnp.sum(td * td) * inverse(n_filled)
        return loss, {"loss": loss, "q_taken": jnp.sum(q_tot * mask) * inverse(n_filled),
                      "td_abs": jnp.sum(jnp.abs(td)) * inverse(n_filled)}

    def _joint_q_tot(self, params, target, batch: Episodes):
        """(Q_tot of the taken joint actions [B, T], target Q_tot of the next states [B, T]) where every agent
        observes the one-hot state: Q_tot over every (state, joint action) and the target per state, gathered."""
        n, A, S = self.n_agents, self.n_actions, self.env.state_dim
        eye = jnp.eye(S, dtype=jnp.float32)
        q = self.q_table(params["actor"])                                                # [n, S, A]
        q_tot_table = self.mixer.mix_joint(self.mixer.weights(params["mixer"], eye), q)  # [S, A^n]
        q_target = self.q_table(target["actor"])                                         # [n, S, A]
        if self.cfg.double_q:
            next_action = jnp.argmax(jax.lax.stop_gradient(q), axis=-1)                  # [n, S]
            q_next = jnp.take_along_axis(q_target, next_action[..., None], axis=-1)[..., 0]
        else:
            q_next = q_target.max(axis=-1)
        next_table = self.mixer.mix(self.mixer.weights(target["mixer"], eye), q_next.T)  # [S]
        strides = A ** jnp.arange(n - 1, -1, -1, dtype=jnp.int32)
        cell = jnp.sum(batch.action.astype(jnp.int32) * strides, axis=-1)                # [B, T]
        state = batch.state.astype(jnp.int32)
        return q_tot_table[state[:, :-1], cell], next_table[state[:, 1:]]

    def _sample_q_tot(self, params, target, batch: Episodes):
        """The same two quantities, mixing every sample of the batch."""
        q = self.q_values(params["actor"], batch.obs)                                    # [B, T+1, n, A]
        action = batch.action.astype(jnp.int32)
        q_taken = jnp.take_along_axis(q[:, :-1], action[..., None], axis=-1)[..., 0]     # [B, T, n]
        q_next_target = self.q_values(target["actor"], batch.obs[:, 1:])                 # [B, T, n, A]
        if self.cfg.double_q:
            next_action = jnp.argmax(jax.lax.stop_gradient(q[:, 1:]), axis=-1)
            q_next = jnp.take_along_axis(q_next_target, next_action[..., None], axis=-1)[..., 0]
        else:
            q_next = q_next_target.max(axis=-1)
        q_tot = self.q_total(params["mixer"], q_taken, batch.state[:, :-1])              # [B, T]
        return q_tot, self.q_total(target["mixer"], q_next, batch.state[:, 1:])

    # ---- update -----------------------------------------------------------------------------------------------
    def standardise(self, stats: RewardStats, reward, mask):
        """Update the running reward statistics with a batch and return the batch standardised."""
        if not self.cfg.standardise_rewards:
            return stats, reward
        n = mask.sum()
        batch_mean = jnp.sum(reward * mask) * inverse(jnp.maximum(n, 1.0))
        batch_var = jnp.sum(mask * (reward - batch_mean) ** 2) * inverse(jnp.maximum(n, 1.0))
        total = stats.count + n
        delta = batch_mean - stats.mean
        mean = stats.mean + delta * n * inverse(total)
        m2 = stats.var * stats.count + batch_var * n + delta * delta * stats.count * n * inverse(total)
        stats = RewardStats(mean, m2 * inverse(total), total)
        return stats, (reward - stats.mean) * inverse(jnp.sqrt(stats.var) + 1e-8)

    def update_target(self, target, params, grad_steps, hp: Hyper):
        """The target networks after gradient step number ``grad_steps``: Polyak-averaged towards ``params``
        (soft), or ``params`` themselves every ``hard_update_every`` steps (hard)."""
        if self.cfg.target_update == "soft":
            return jax.tree_util.tree_map(lambda t, p: t + hp.tau * (p - t), target, params)
        copy = grad_steps % self.cfg.hard_update_every == 0
        return jax.tree_util.tree_map(lambda t, p: jnp.where(copy, p, t), target, params)

    def learn(self, state: QMIXState, hp: Hyper, key: jax.Array):
        """``train_steps`` gradient steps on batches from the ring (none until it holds a batch)."""
        cfg = self.cfg
        n_valid = jnp.minimum(state.ring_count, cfg.buffer_episodes)
        can_learn = n_valid >= cfg.batch_episodes
        grad_fn = jax.grad(lambda p, *a: self.loss(p, *a), has_aux=True)

        def one(carry, step_key):
            params, target, opt_state, reward_stats, grad_steps = carry
            idx = _sample_without_replacement(step_key, n_valid, cfg.buffer_episodes, cfg.batch_episodes)
            batch = jax.tree_util.tree_map(lambda x: x[idx], state.ring)
            if not self.one_hot_obs:
                batch = batch._replace(obs=batch.obs.astype(jnp.float32))
            if not self.one_hot_state:
                batch = batch._replace(state=batch.state.astype(jnp.float32))
            new_stats, reward = self.standardise(reward_stats, batch.reward, batch.filled.astype(jnp.float32))
            grads, stats = grad_fn(params, target, batch, reward, hp)
            grad_norm = jnp.sqrt(sum(jnp.sum(g * g) for g in jax.tree_util.tree_leaves(grads)))
            if cfg.max_grad_norm is not None:
                scale = jnp.minimum(1.0, cfg.max_grad_norm * inverse(grad_norm + 1e-6))
                grads = jax.tree_util.tree_map(lambda g: g * scale, grads)
            steps, new_opt = self.optimizer.update(grads, opt_state)
            new_params = jax.tree_util.tree_map(lambda p, s: p - hp.lr * s, params, steps)
            new = (new_params, self.update_target(target, new_params, grad_steps + 1, hp), new_opt, new_stats,
                   grad_steps + 1)
            return new, {**stats, "grad_norm": grad_norm}

        # Whether the ring holds a batch is fixed for the whole update, so the steps run unconditionally and the
        # update is kept or dropped once at the end (rather than selected at every step).
        before = (state.params, state.target, state.opt_state, state.reward_stats, state.grad_steps)
        after, stats = jax.lax.scan(one, before, jax.random.split(key, cfg.train_steps))
        carry = jax.tree_util.tree_map(lambda a, b: jnp.where(can_learn, a, b), after, before)
        stats = {k: jnp.where(can_learn, v.mean(), 0.0) for k, v in stats.items()}
        return carry, {**stats, "trained": can_learn.astype(jnp.float32)}

    def train_step(self, state: QMIXState, hp: Hyper):
        """One rollout into the ring and the update's gradient steps, for one run."""
        keys = split_step_key(state.key)
        env_state, obs, episodes, ring, count, staging, t = self.rollout(state, hp, keys.rollout)
        state = state._replace(env_state=env_state, obs=obs, episodes=episodes, ring=ring, ring_count=count,
                               staging=staging, staging_t=t)
        return self.finish_update(state, hp, keys.next, keys.update)

    def finish_update(self, state: QMIXState, hp: Hyper, next_key: jax.Array, k_learn: jax.Array):
        """The second half of ``train_step``, after the update's steps are in the ring: the gradient steps,
        the update's statistics and the next key. (A trainer stepping host environments calls it directly.)"""
        (params, target, opt_state, reward_stats, grad_steps), stats = self.learn(state, hp, k_learn)
        epsilon = self.epsilon(hp, ((state.update + 1) * self.steps_per_update).astype(jnp.float32))
        stats = {**stats, "epsilon": epsilon,
                 "buffer_episodes": jnp.minimum(state.ring_count, self.cfg.buffer_episodes)}
        return state._replace(params=params, target=target, opt_state=opt_state, reward_stats=reward_stats,
                              grad_steps=grad_steps, key=next_key, update=state.update + 1), stats

    # ---- evaluation -------------------------------------------------------------------------------------------
    def evaluate(self, actor_params, hp: Hyper, key: jax.Array, n_episodes: int, greedy: bool,
                 temperature: jax.Array):
        """Returns of ``n_episodes`` episodes at ``eval_epsilon`` (greedy: epsilon 0): [n_episodes, n_agents]."""
        del temperature
        table = self.q_table(actor_params) if self.one_hot_obs else None
        return episode_returns(self.env, key, n_episodes,
                               lambda obs, k: self.eval_action(actor_params, obs, k, greedy, table=table))


QMIXConfig.algorithm = QMIX
