"""PPO for cooperative multi-agent tasks: IPPO and MAPPO, tabular or MLP, for one run.

Read top to bottom: config -> state -> rollout -> GAE -> loss -> update -> evaluation. Everything here
describes *one* run; the runner ``vmap``s these functions over a population of runs and ``jit``s them
together with the rollout, so P runs cost one compiled program.

* IPPO: every agent has its own actor and its own critic on its own observation and reward.
* MAPPO: decentralised actors, one centralised critic on the environment's global state, trained on the
  team reward (the mean of the agents' rewards); its advantage is shared by all actors.

Per update: ``n_steps`` steps of ``n_envs`` environments; values of the whole window computed once with
the current critic; GAE(lambda) advantages with episode ends masked; critic targets are the n-step
bootstrapped returns to the end of the window (or the lambda-returns); then ``n_epochs`` passes of
``n_minibatches`` minibatches of the clipped surrogate with an entropy bonus and a squared-error critic
loss, Adam (one learning rate for the actors, one for the critics).

Fine-tuning from the agent zoo adds two optional, frozen pieces to a run (``RunState.frozen``):

* ``prior``: the source actors, for the behaviour-prior term kappa * KL(pi_theta || pi_BP) (STC + BP);
* ``doe``: the domain-of-expertise classifiers D_i(o) in [0, 1], which modulate the acting temperature, the
  entropy and KL coefficients (and the clip) per sample, with importance weights (MEDoE): the rule, Eq. 5's
  coefficients, is ``algos/medoe.py``. With every boost 1 the modulation is the identity, so Naive STC,
  STC + BP, MEDoE and every ablation cell are one algorithm with different per-run coefficients.

A run may also keep an experience buffer of its agents' observations (``experience``): a reservoir
sample over the whole of training, or the reference code's first-N, for the zoo's DoE classifiers.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar, Literal, NamedTuple

import jax
import jax.numpy as jnp
import optax

from ..core.config import ConfigError, param
from ..core.nets import Activation, NetConfig, inverse
from ..core.optim import adam
from ..envs.base import batch_global_state, batch_reset, batch_step
from . import medoe, tabular
from .doe import DEFAULT_HIDDEN
from .host import RolloutCollector
from .medoe import FineTuneStart, ModulationConfig, sample_actor_loss
from .protocol import HostShapes, RunStart, Temporaries
from .rollout import (EpisodeStats, Experience, InitKeys, LearnerState, RunState, Transition, gae, record_experience,
                      sample_actions, split_step_key)
from .samples import ActorSamples, Batch, CriticSamples, Samples
from .team import TeamNetworks


@dataclasses.dataclass
class ExperienceConfig:
    """Each agent's buffer of observations seen in training (what the zoo keeps for DoE classifiers)."""
    size: int = param(40_000, ge=0, doc="observations kept per agent when saving to the zoo (0 = none)")
    mode: Literal["reservoir", "first"] = param(
        "reservoir", doc="reservoir: a uniform sample of all of training; first: the first `size` (reference C2)")


@dataclasses.dataclass
class PPOConfig:
    """What a PPO run trains; the class also declares what the algorithm needs of the trainer (``fine_tunes``,
    ``centralised_critic``, ``exploration_anneal_steps``) and which environments it learns on (``check_env``), so
    that no caller tests its name (``protocol.AlgorithmConfig``)."""
    #: the ``algo.name`` values this class configures, and the algorithm it builds (``PPO``, set below)
    names: ClassVar[tuple[str, ...]] = ("ippo", "mappo")
    algorithm: ClassVar[type]
    #: the per-run hyperparameters (``HYPER_PATHS``, set below)
    hyper_paths: ClassVar[dict[str, str]]
    #: starts from zoo teams (sub-task curricula, MEDoE)
    fine_tunes: ClassVar[bool] = True
    name: Literal["ippo", "mappo"] = param("ippo", doc="ippo: a critic per agent; mappo: one critic on the state")
    actor: NetConfig = param(default_factory=NetConfig)
    critic: NetConfig = param(default_factory=NetConfig)
    n_envs: int = param(8, ge=1, doc="parallel environments per run")
    n_steps: int = param(4, ge=1, doc="rollout length per update")
    n_epochs: int = param(16, ge=1, doc="passes over each rollout")
    n_minibatches: int = param(1, ge=1, doc="minibatches per epoch")
    lr_actor: float = param(0.02, gt=0, doc="Adam learning rate of the actors")
    lr_critic: float = param(0.04, gt=0, doc="Adam learning rate of the critics")
    ent_coef: float = param(0.004, ge=0, doc="entropy bonus coefficient")
    clip_eps: float = param(0.1, gt=0, doc="PPO ratio clipping")
    gamma: float = param(0.99, ge=0, le=1, doc="discount")
    gae_lambda: float = param(0.95, ge=0, le=1, doc="GAE lambda")
    temperature: float = param(1.0, gt=0, doc="softmax temperature when acting and learning")
    adam_eps: float = param(1e-5, gt=0, doc="Adam epsilon")
    max_grad_norm: float | None = param(None, gt=0, doc="clip each run's global gradient norm (null = off)")
    normalize_advantages: bool = param(True, doc="standardise advantages per agent over each batch")
    critic_target: Literal["nstep", "lambda"] = param("nstep", doc="n-step returns or lambda-returns")
    bootstrap_truncation: bool = param(False, doc="bootstrap from the final observation at time-limit ends")
    reference_gae_leak: bool = param(False, doc="the authors' GAE: advantages leak across episode ends (C6)")
    kl_coef: float = param(0.0, ge=0, doc="behaviour-prior coefficient kappa (fine-tuning from the zoo only)")
    medoe: ModulationConfig = param(default_factory=ModulationConfig)
    experience: ExperienceConfig = param(default_factory=ExperienceConfig)
    # The options peers use (CleanRL, PureJaxRL, JaxMARL, BenchMARL), with their meanings; at their defaults
    # the algorithm is what it was before they existed (and config hashes are unchanged: ``added``).
    activation: Activation = param("relu", added="0.2", doc="hidden-layer nonlinearity of actors and critics: "
                                                            "relu, or tanh (PureJaxRL, JaxMARL)")
    anneal_lr: Literal[False, "linear"] = param(
        False, added="0.2", doc="false: constant learning rates; linear: both scaled by 1 - update / updates, "
                                "reaching 0 at total_steps (CleanRL, JaxMARL)")
    share_parameters: bool = param(False, added="0.2", doc="one actor (and, for IPPO, one critic) for all agents, "
                                                           "their samples pooled (BenchMARL's share_policy_params); "
                                                           "not in a curriculum")
    agent_id: bool = param(False, added="0.2", doc="with share_parameters: a one-hot agent id appended to the "
                                                   "shared networks' inputs (mlp)")
    vf_coef: float = param(2.0, gt=0, added="0.2", doc="critic loss = vf_coef * 0.5 * mean squared error (CleanRL, "
                                                       "JaxMARL: 0.5); the default 2.0 is the plain squared error")
    clip_value: bool = param(False, added="0.2", doc="clip the new value to the old one +- clip_eps and take the "
                                                     "larger squared error (CleanRL, JaxMARL)")
    advantage_norm: Literal["batch", "minibatch"] = param(
        "batch", added="0.2", doc="with normalize_advantages: per agent over the whole batch; or over each "
                                  "minibatch, all agents together (CleanRL, JaxMARL)")

    @property
    def centralised_critic(self) -> bool:
        """One critic on the environment's global state (MAPPO) rather than one per agent on its observation."""
        return self.name == "mappo"

    @property
    def exploration_anneal_steps(self) -> int | None:
        """Env steps before exploration reaches its final setting: none for PPO (its entropy bonus is fixed)."""
        return None

    def for_population(self, keep_experience: bool) -> "PPOConfig":
        """This config, without the experience buffer unless it is kept (the curriculum's source runs)."""
        if keep_experience:
            return self
        return dataclasses.replace(self, experience=dataclasses.replace(self.experience, size=0))

    def check_env(self, env, path: str = "algo") -> None:
        """A table needs one-hot inputs: the actor's the observation, the critic's the observation (IPPO) or the
        global state (MAPPO). ``env``: the built environment, or what its config declares
        (``envs.registry.declared_spaces``)."""
        central = self.centralised_critic
        for role, net, one_hot in (("actor", self.actor, env.one_hot_obs),
                                   ("critic", self.critic, env.one_hot_state if central else env.one_hot_obs)):
            if net.kind == "tabular" and not one_hot:
                raise ConfigError(f"{path}.{role}.kind: got 'tabular' but {env.name}'s "
                                  f"{'state' if role == 'critic' and central else 'observation'} is not "
                                  f"one-hot; expected 'mlp'")

    def validate(self, path: str) -> None:
        batch = self.n_envs * self.n_steps
        if batch % self.n_minibatches:
            raise ConfigError(f"{path}.n_minibatches: got {self.n_minibatches}; expected a divisor of "
                              f"n_envs * n_steps = {batch}")
        if self.agent_id and not self.share_parameters:
            raise ConfigError(f"{path}.agent_id: true needs {path}.share_parameters: true (agents with their own "
                              f"networks know who they are)")
        if self.agent_id and "tabular" in (self.actor.kind, self.critic.kind):
            raise ConfigError(f"{path}.agent_id: true needs mlp networks; {path}.actor.kind / critic.kind is "
                              f"'tabular' (a table has one row per observation)")


#: Hyperparameters that may differ between the runs of one population (a sweep over them costs nothing):
#: name -> dotted path inside PPOConfig.
HYPER_PATHS = {"lr_actor": "lr_actor", "lr_critic": "lr_critic", "ent_coef": "ent_coef", "clip_eps": "clip_eps",
               "gamma": "gamma", "gae_lambda": "gae_lambda", "temperature": "temperature", "kl_coef": "kl_coef",
               "temp_boost": "medoe.temp_boost", "ent_boost": "medoe.ent_boost", "kl_boost": "medoe.kl_boost",
               "clip_boost": "medoe.clip_boost"}
HYPER_FIELDS = tuple(HYPER_PATHS)
PPOConfig.hyper_paths = HYPER_PATHS


def hyper_default(cfg: PPOConfig, name: str) -> float:
    value = cfg
    for part in HYPER_PATHS[name].split("."):
        value = getattr(value, part)
    return float(value)


class Hyper(NamedTuple):
    lr_actor: jax.Array
    lr_critic: jax.Array
    ent_coef: jax.Array
    clip_eps: jax.Array
    gamma: jax.Array
    gae_lambda: jax.Array
    temperature: jax.Array
    kl_coef: jax.Array
    temp_boost: jax.Array
    ent_boost: jax.Array
    kl_boost: jax.Array
    clip_boost: jax.Array

    @classmethod
    def from_config(cls, cfg: PPOConfig, **overrides) -> "Hyper":
        values = {name: overrides.get(name, hyper_default(cfg, name)) for name in HYPER_FIELDS}
        return cls(**{k: jnp.float32(v) for k, v in values.items()})


def lr_scale(cfg: PPOConfig, total_updates: int | None, update):
    """The learning rates' factor in update ``update`` (0-based): None (1), or with ``anneal_lr: linear``
    1 - update / total_updates (CleanRL's and JaxMARL's schedule), from the run's own update count, so it is
    per run and survives a resume."""
    if not cfg.anneal_lr:
        return None
    if total_updates is None:
        raise ConfigError("algo.anneal_lr: 'linear' needs the run's total_steps to anneal over (PPO(..., "
                          "total_steps=N); medoe train and the curricula pass it)")
    return jnp.maximum(0.0, 1.0 - jnp.asarray(update, jnp.float32) * inverse(jnp.float32(total_updates)))


class PPO(TeamNetworks):
    """IPPO / MAPPO for one run of ``env``; all methods are pure and jit-able. The team's networks (critic
    input, parameter sharing, tabular or MLP) are ``TeamNetworks``'; this class is the PPO update on them.

    ``prior``: runs carry frozen source actors (behaviour prior); ``doe``: runs carry DoE classifiers in the
    form ``"table"`` (D per state, for tabular actors) or ``"mlp"`` (an MLP per agent on the observation),
    and ``modulation`` (``algos.medoe.Modulation``) applies MEDoE's rule with them (None without).
    """

    def __init__(self, cfg: PPOConfig, env, cell_losses: bool = True, prior: bool = False,
                 doe: Literal["table", "mlp"] | None = None, doe_hidden: tuple[int, ...] = DEFAULT_HIDDEN,
                 total_steps: int | None = None):
        if cfg.share_parameters and (prior or doe is not None):
            raise ConfigError("algo.share_parameters: true in fine-tuning; every agent of a curriculum's target "
                              "team comes from its own zoo team, so each keeps its own network (set it false)")
        super().__init__(cfg, env)
        # Tabular networks take their losses per table cell (see "losses" below); cell_losses=False keeps the
        # per-sample form, which is equal and slower (the tests compare the two). A clipped value loss needs
        # each sample's old value, so it keeps the per-sample form.
        self.actor_cells = cell_losses and self.actor.tabular
        self.critic_cells = cell_losses and self.critic.tabular and not cfg.clip_value
        self.optimizer = adam(eps=cfg.adam_eps)
        self.n_steps = cfg.n_steps
        self.batch_size = cfg.n_envs * cfg.n_steps
        self.steps_per_update = self.batch_size
        #: updates over which anneal_lr falls to 0: total_steps // (n_envs * n_steps), as CleanRL and JaxMARL
        #: (None where the algorithm only acts or is analysed: then no update may anneal)
        self.total_updates = None if total_steps is None else max(1, total_steps // self.batch_size)
        self.schedule_updates = self.total_updates if cfg.anneal_lr else None    # what the programs read
        self.prior, self.doe = prior, doe
        self.modulation = None if doe is None else medoe.Modulation(self, doe, doe_hidden, cfg.medoe)
        # the Trainer's interface (shared with QMIX)
        self.Hyper, self.hyper_paths = Hyper, HYPER_PATHS
        self.matmul_free = self.actor.tabular and self.critic.tabular

    def hyper_default(self, name: str) -> float:
        return hyper_default(self.cfg, name)

    def update_temporaries(self) -> Temporaries:
        """The rollout window (``n_envs x n_steps`` transitions of every agent: observation, action,
        log-probability, value, reward, done, advantage, return, and the global state) and the networks'
        activations over a minibatch (``train.memory``)."""
        cfg, env = self.cfg, self.env
        n, transitions = env.n_agents, cfg.n_envs * cfg.n_steps
        per_transition = n * (env.obs_dim + 8) * 4 + getattr(env, "state_dim", 0) * 4
        hidden = sum(h for spec in (cfg.actor, cfg.critic) if spec.kind != "tabular" for h in spec.hidden)
        minibatch = math.ceil(transitions / max(1, cfg.n_minibatches)) * n
        return Temporaries(transitions * per_transition, minibatch * hidden)

    def host_collector(self, states, hp, shapes: HostShapes) -> RolloutCollector:
        """The population's updates on a host-stepped environment: a window of ``n_steps`` steps, then one update
        of every run (``algos.host``)."""
        return RolloutCollector(self, states, hp, shapes)

    def default_hyper(self) -> Hyper:
        return Hyper.from_config(self.cfg)

    # ---- MEDoE's modulation (algos/medoe.py) -----------------------------------------------------------
    def policy_temperature(self, hp: Hyper):
        """The temperature of the learned (and evaluated) policy: ``medoe.policy_temperature`` for a modulated
        run, else algo.temperature."""
        return hp.temperature if self.doe is None else medoe.policy_temperature(hp, self.cfg.medoe)

    def coefficients(self, hp: Hyper, d) -> medoe.Coefficients:
        """Per-sample (alpha, kappa, eps) for expertise ``d`` (``medoe.coefficients``); constants without a
        classifier."""
        return medoe.Coefficients(hp.ent_coef, hp.kl_coef, hp.clip_eps) if self.doe is None else medoe.coefficients(hp, d)

    # ---- state --------------------------------------------------------------------------------------------
    @staticmethod
    def split_init_key(key: jax.Array) -> InitKeys:
        return InitKeys(*jax.random.split(key, 4))

    def init(self, key: jax.Array, start: RunStart | None = None) -> RunState | LearnerState:
        """A fresh run; ``start`` (a fine-tuning run's ``RunStart``) gives its initial ``params`` and its ``frozen``
        pieces. On a host-stepped environment (``env.host``: the stepper holds the environments) the run's learner
        alone (``LearnerState``), else with its ``n_envs`` environments reset (``RunState``)."""
        keys = self.split_init_key(key)
        params = self.fresh_params(keys)
        frozen = {}
        if start is not None:
            params = start["params"]
            frozen = start.get("frozen", {})
        exp_cfg = self.cfg.experience
        experience = None
        if exp_cfg.size:
            shape = (exp_cfg.size, self.n_agents) + ((self.env.obs_dim,) if not self.actor.tabular else ())
            experience = Experience(jnp.zeros(shape, jnp.int32 if self.actor.tabular else jnp.float32),
                                    jnp.int32(0))
        learner = LearnerState(params, self.optimizer.init(params), keys.train, jnp.int32(0),
                               EpisodeStats.zeros(self.cfg.n_envs, self.n_agents), frozen, experience)
        if getattr(self.env, "host", False):
            return learner
        obs, env_state = batch_reset(self.env, jax.random.split(keys.env, self.cfg.n_envs))
        return RunState(learner.params, learner.opt_state, env_state, obs, learner.key, learner.update,
                        learner.episodes, learner.frozen, learner.experience)

    def check_runs(self, hypers, start: FineTuneStart | None) -> None:
        """MEDoE's boosts need the DoE classifiers, and the behaviour prior's coefficient the source policies,
        both from the zoo (``start``: the population's ``FineTuneStart``, or None); ``hypers``: each run's
        per-run hyperparameters."""
        for h in hypers:
            for b in medoe.BOOSTS if start is None or start.classifiers is None else ():
                value = h.get(b, self.hyper_default(b))
                if value != 1.0:
                    raise ConfigError(f"algo.medoe.{b}: got {value}; modulation needs DoE classifiers (fine-tune "
                                      f"from the zoo with 'medoe curriculum run'); expected 1 here")
        no_prior = start is None or start.prior is None
        if no_prior and any(h.get("kl_coef", self.cfg.kl_coef) != 0 for h in hypers):
            raise ConfigError("algo.kl_coef: a behaviour prior needs source policies (fine-tune from the zoo "
                              "with 'medoe curriculum run'); expected 0 here")

    # ---- acting -------------------------------------------------------------------------------------------
    # The one acting path: the compiled rollout below and the host-stepped collector (algos.host) both call it.
    def act(self, actor_params, frozen, hp: Hyper, obs, key):
        """Sample actions for observations ``obs`` [..., n, obs_dim]: ``(actor_in, action, logp)``, the actors'
        prepared inputs, the actions [..., n] and their log-probabilities under the acting policy: at
        ``hp.temperature``, or (modulated runs) at each agent's T_act = T_base * b_T^(1 - D(o))."""
        actor_in = self.actor_input(obs)
        if self.doe is None:
            log_pi = self.log_policy(actor_params, actor_in, hp.temperature)
        else:
            log_pi = self.modulation.acting_log_policy(actor_params, frozen["doe"], hp, actor_in)
        action, logp = sample_actions(key, log_pi)
        return actor_in, action, logp

    # ---- rollout ------------------------------------------------------------------------------------------
    def shaping_coefficient(self, update):
        """The weight of the env's shaped reward in an update (``env.shaping``, annealed over the run's env
        steps before the update, as JaxMARL's Overcooked baselines), or None without shaping."""
        shaping = getattr(self.env, "shaping", None)
        if shaping is None:
            return None
        return shaping.coefficient(jnp.asarray(update, jnp.float32) * self.batch_size)

    def rollout(self, state: RunState, hp: Hyper, key: jax.Array):
        """``n_steps`` steps of ``n_envs`` environments: ``(env_state, obs, episodes, traj, shaped)``. The
        episode statistics count the task's reward; ``traj.reward`` is what the update learns from, the task's
        reward plus the annealed shaped reward under ``env.shaping`` (then ``shaped`` [T, E, n] is the shaped
        part, else None)."""
        env = self.env
        coef = self.shaping_coefficient(state.update)

        def one_step(carry, step_key):
            env_state, obs, episodes = carry
            keys = jax.random.split(step_key, 1 + self.cfg.n_envs)
            actor_in, action, logp = self.act(state.params["actor"], state.frozen, hp, obs, keys[0])
            critic_in = self.critic_input(obs, batch_global_state(env, env_state))
            next_obs, env_state, reward, done, info = batch_step(env, keys[1:], env_state, action)
            final = (self.critic_input(info.final_obs, info.final_global_state) if self.cfg.bootstrap_truncation
                     else None)
            learned = reward if coef is None else reward + coef * info.shaped
            step = Transition(actor_in, critic_in, action, logp, learned, done, info.terminated, final)
            return (env_state, next_obs, episodes.record(reward, done)), (step, info.shaped)

        carry = (state.env_state, state.obs, state.episodes)
        (env_state, obs, episodes), (traj, shaped) = jax.lax.scan(
            one_step, carry, jax.random.split(key, self.cfg.n_steps))
        return env_state, obs, episodes, traj, shaped

    # ---- advantages ---------------------------------------------------------------------------------------
    def advantages(self, critic_params, traj: Transition, last_obs, last_global_state, hp: Hyper):
        cfg = self.cfg
        values = self.values(critic_params, traj.critic_in)                                      # [T, E, C]
        last_value = self.values(critic_params, self.critic_input(last_obs, last_global_state))  # [E, C]
        next_values = jnp.concatenate([values[1:], last_value[None]], axis=0)
        if cfg.bootstrap_truncation:
            final_values = self.values(critic_params, traj.final_critic_in)
            next_values = jnp.where(traj.done[..., None], final_values, next_values)
            terminals = traj.terminated
        else:
            terminals = traj.done
        adv, returns = gae(self.team_rewards(traj.reward), values, next_values, traj.done, terminals,
                           hp.gamma, hp.gae_lambda, leak=cfg.reference_gae_leak)
        if cfg.critic_target == "lambda":
            returns = adv + values
        adv = jnp.broadcast_to(adv, traj.action.shape)   # MAPPO: every actor gets the shared advantage
        return adv, returns, values

    # ---- losses -------------------------------------------------------------------------------------------
    # Each loss is a mean over the batch's samples: ``sample_actor_loss`` (Eq. 5) and the critic's squared
    # error. Tabular networks take the same losses from per-cell sums of the batch (``algos.tabular``: equal,
    # tested, and much faster: every epoch works on [A, D] tables instead of the batch).

    def actor_data(self, old_actor_params, frozen, s: Samples, hp: Hyper):
        """What the actor loss needs of a batch of samples ``s`` (leaves [B, n, ...]; see ``update``): the
        samples themselves (``ActorSamples``), or per-cell sums for tables (``ActorCells``)."""
        t_policy = self.policy_temperature(hp)
        if not self.actor_cells:
            return ActorSamples(action=s.action, actor_in=s.actor_in, adv=s.adv, doe=s.doe, logp=s.logp,
                                prior_log_pi=s.prior_log_pi, weight=s.weight)
        data = tabular.actor_cells(self.actor, old_actor_params, s.actor_in, s.action, s.adv, s.weight,
                                   t_policy, self._param_axis())                                 # leaves [n, A, D]
        if self.doe is not None:
            data = data._replace(doe=frozen["doe"]["table"])                                    # [n, D]
        if self.prior:
            data = data._replace(prior_log_pi=jax.vmap(self.actor.table_log_policy, in_axes=(0, None))(
                frozen["prior"], t_policy))
        return data

    def critic_data(self, critic_in, returns, weight=None, old_values=None):
        """What the critic loss needs of a batch: the samples (``CriticSamples``), or per-state sums for tables."""
        if not self.critic_cells:
            return CriticSamples(critic_in=critic_in, returns=returns, weight=weight,
                                 old_values=old_values if self.cfg.clip_value else None)
        return tabular.critic_cells(self.critic, critic_in, returns, weight)                     # [C, D]

    def actor_loss(self, actor_params, data, hp: Hyper, batch_size):
        """Per agent, each [n]: the loss terms (surrogate, entropy bonus, KL penalty) and diagnostics
        (mean entropy, mean KL to the prior, approx KL to the old policy, clip fraction): ``sample_actor_loss``
        on each agent's samples, or for tabular actors ``cell_actor_loss`` on its per-cell sums (equal)."""
        temp = self.policy_temperature(hp)
        modulated = self.doe is not None

        def coefficients(d):
            return self.coefficients(hp, d.doe if modulated else None)

        if self.actor_cells:
            def per_agent(params, d):
                alpha, kappa, eps = coefficients(d)
                return tabular.cell_actor_loss(self.actor.table_log_policy(params, temp), d, eps, alpha,
                                               kappa if self.prior else None, modulated, batch_size)
            return jax.vmap(per_agent, in_axes=(self._param_axis(), 0))(actor_params, data)

        def per_agent(params, d):
            alpha, kappa, eps = coefficients(d)
            return sample_actor_loss(self.actor.log_policy(params, d.actor_in, temp), d.action, d.adv, d.logp, eps,
                                     alpha, kappa if self.prior else None, d.prior_log_pi, d.weight, modulated)
        return jax.vmap(per_agent, in_axes=(self._param_axis(), 1))(actor_params, data)

    def critic_loss(self, critic_params, data, batch_size, clip_eps=None):
        """Per critic: mean (importance-weighted) squared error to the targets, [C]; with ``clip_value`` the
        larger of it and the error of the value clipped to the old value +- ``clip_eps`` (CleanRL, JaxMARL)."""
        if self.critic_cells:
            return jax.vmap(lambda params, d: tabular.cell_critic_loss(params, d, batch_size),
                            in_axes=(self._param_axis(critic=True), 0))(critic_params, data)
        values = self.values(critic_params, data.critic_in)                                    # [B, C]
        sq = jnp.square(data.returns - values)
        if self.cfg.clip_value:
            old = data.old_values
            clipped = old + jnp.clip(values - old, -clip_eps, clip_eps)
            sq = jnp.maximum(sq, jnp.square(data.returns - clipped))
        if data.weight is not None:
            sq = data.weight * sq
        return sq.mean(axis=0)

    def loss(self, params, data: Batch, hp: Hyper, batch_size):
        """The update's objective: the actors' Eq. (5) terms plus vf_coef * 0.5 * the critics' loss, summed
        over agents (each its own network), or averaged over them for a shared network (the mean over the
        pooled samples, as one network's loss)."""
        t = self.actor_loss(params["actor"], data.actor, hp, batch_size)
        critic_loss = self.critic_loss(params["critic"], data.critic, batch_size, hp.clip_eps)
        actor_total = t.surrogate - t.ent_bonus + (t.kl_penalty if self.prior else 0.0)
        critic_total = (jnp.mean if self.shared_critic else jnp.sum)(critic_loss)
        weight = 0.5 * self.cfg.vf_coef
        if weight != 1.0:                 # the default (2.0) is the plain squared error, left untouched
            critic_total = weight * critic_total
        total = (jnp.mean if self.shared_actor else jnp.sum)(actor_total) + critic_total
        stats = {"actor_loss": t.surrogate.mean(), "critic_loss": critic_loss.mean(),
                 "entropy": t.entropy.mean(), "approx_kl": t.approx_kl.mean(), "clip_frac": t.clip_frac.mean()}
        if self.prior:
            stats["prior_kl"] = t.prior_kl.mean()
        return total, stats

    # ---- update -------------------------------------------------------------------------------------------
    def update(self, params, opt_state, frozen, traj: Transition, last_obs, last_global_state, hp: Hyper, key,
               update_index=0):
        cfg = self.cfg
        adv, returns, old_values = self.advantages(params["critic"], traj, last_obs, last_global_state, hp)
        per_minibatch = cfg.normalize_advantages and cfg.advantage_norm == "minibatch"
        if cfg.normalize_advantages and not per_minibatch:   # per agent over the whole batch; unbiased std
            flat = adv.reshape(-1, adv.shape[-1])
            adv = (adv - flat.mean(axis=0)) * inverse(jnp.std(flat, axis=0, ddof=1) + 1e-8)
        samples = Samples(action=traj.action, actor_in=traj.actor_in, adv=adv, critic_in=traj.critic_in,
                          logp=traj.logp, old_values=old_values if cfg.clip_value else None, returns=returns)
        samples = jax.tree_util.tree_map(lambda x: x.reshape((self.batch_size,) + x.shape[2:]), samples)
        weight_stats = {}
        if self.doe is not None:   # decoupled objective: ratios against pi_old at T_policy, weights to behaviour
            samples = samples._replace(doe=self.modulation.expertise(frozen["doe"], samples.actor_in))  # once
            logp, weight = self.modulation.importance(params["actor"], samples, hp)
            samples = samples._replace(logp=logp, weight=weight)
            weight_stats = {"imp_weight_mean": weight.mean(), "imp_weight_min": weight.min(),
                            "imp_weight_max": weight.max(), "doe_mean": samples.doe.mean()}
        if self.prior and not self.actor_cells:    # the frozen prior's policy, once per update
            samples = samples._replace(prior_log_pi=self.log_policy(frozen["prior"], samples.actor_in,
                                                                    self.policy_temperature(hp)))
        grad_fn = jax.grad(lambda *args: self.loss(*args)[0])
        mb_size = self.batch_size // cfg.n_minibatches
        lr_actor, lr_critic = hp.lr_actor, hp.lr_critic
        scale = lr_scale(cfg, self.total_updates, update_index)
        if scale is not None:
            lr_actor, lr_critic = lr_actor * scale, lr_critic * scale

        def loss_data(s: Samples) -> Batch:
            if per_minibatch:   # over the (mini)batch, all agents together; torch's unbiased std, as JaxMARL
                s = s._replace(adv=(s.adv - s.adv.mean()) * inverse(jnp.std(s.adv, ddof=1) + 1e-8))
            return Batch(actor=self.actor_data(params["actor"], frozen, s, hp),
                         critic=self.critic_data(s.critic_in, s.returns, s.weight, s.old_values))

        def minibatch_step(carry, data):
            # One Adam and one global-norm clip over all of a run's actors and critics (the peers' joint
            # optimiser: with lr_actor = lr_critic it is exactly theirs; Adam is elementwise, so two learning
            # rates are two optimisers in all but the shared clip).
            params, opt_state = carry
            grads = grad_fn(params, data, hp, mb_size)
            if cfg.max_grad_norm is not None:
                clip = jnp.minimum(1.0, cfg.max_grad_norm / (optax.global_norm(grads) + 1e-6))
                grads = jax.tree_util.tree_map(lambda g: g * clip, grads)
            steps, opt_state = self.optimizer.update(grads, opt_state)
            params = {"actor": jax.tree_util.tree_map(lambda p, s: p - lr_actor * s, params["actor"],
                                                      steps["actor"]),
                      "critic": jax.tree_util.tree_map(lambda p, s: p - lr_critic * s, params["critic"],
                                                       steps["critic"])}
            return (params, opt_state), None

        full_batch = loss_data(samples)          # built once, used by every epoch
        if cfg.n_minibatches == 1:
            def epoch(carry, _):
                return minibatch_step(carry, full_batch)
        else:
            def epoch(carry, epoch_key):
                order = jax.random.permutation(epoch_key, self.batch_size)
                mbs = jax.tree_util.tree_map(
                    lambda x: x[order].reshape((cfg.n_minibatches, mb_size) + x.shape[1:]), samples)
                return jax.lax.scan(minibatch_step, carry, jax.vmap(loss_data)(mbs))

        (new_params, opt_state), _ = jax.lax.scan(epoch, (params, opt_state), jax.random.split(key, cfg.n_epochs))
        # Diagnostics of the update as a whole: the final policy against the batch it learned from.
        _, stats = self.loss(new_params, full_batch, hp, self.batch_size)
        if scale is not None:
            stats["lr_scale"] = scale
        return new_params, opt_state, {**stats, **weight_stats}

    def train_step(self, state: RunState, hp: Hyper):
        """One rollout and one PPO update of one run."""
        keys = split_step_key(state.key)
        env_state, obs, episodes, traj, shaped = self.rollout(state, hp, keys.rollout)
        state = state._replace(env_state=env_state, obs=obs, episodes=episodes)
        new_state, stats = self.learn(state, traj, obs, batch_global_state(self.env, env_state), hp, keys.next,
                                      keys.update)
        if shaped is not None:   # logged beside the task's return, never in it
            stats = {**stats, "shaping_coef": self.shaping_coefficient(state.update),
                     "shaped_reward": shaped.sum(axis=-1).mean()}
        return new_state, stats

    def learn(self, state, traj: Transition, last_obs, last_global_state, hp: Hyper, next_key, k_update):
        """The update half of ``train_step``, once ``traj`` holds the update's window: the PPO update, the
        experience buffer and the next key. (The host-stepped collector, ``algos.host``, calls it directly.) ``state`` is any
        NamedTuple with ``params``, ``opt_state``, ``frozen``, ``experience``, ``key`` and ``update``."""
        params, opt_state, stats = self.update(state.params, state.opt_state, state.frozen, traj, last_obs,
                                               last_global_state, hp, k_update, state.update)
        experience = None if state.experience is None else record_experience(
            state.experience, traj.actor_in, k_update, self.cfg.experience.mode,
            self.env.obs_dim if self.cfg.agent_id else None)      # the buffer keeps observations, not the ids
        return state._replace(params=params, opt_state=opt_state, key=next_key, update=state.update + 1,
                              experience=experience), stats


PPOConfig.algorithm = PPO
