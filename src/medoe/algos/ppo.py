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
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal, NamedTuple

import jax
import jax.numpy as jnp
import optax

from ..config import ConfigError, param
from ..nets import Net, NetConfig, inverse
from ..optim import adam


@dataclasses.dataclass
class PPOConfig:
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

    def validate(self, path: str) -> None:
        batch = self.n_envs * self.n_steps
        if batch % self.n_minibatches:
            raise ConfigError(f"{path}.n_minibatches: got {self.n_minibatches}; expected a divisor of "
                              f"n_envs * n_steps = {batch}")


#: Hyperparameters that may differ between the runs of one population (a sweep over them costs nothing).
HYPER_FIELDS = ("lr_actor", "lr_critic", "ent_coef", "clip_eps", "gamma", "gae_lambda", "temperature")


class Hyper(NamedTuple):
    lr_actor: jax.Array
    lr_critic: jax.Array
    ent_coef: jax.Array
    clip_eps: jax.Array
    gamma: jax.Array
    gae_lambda: jax.Array
    temperature: jax.Array

    @classmethod
    def from_config(cls, cfg: PPOConfig, **overrides) -> "Hyper":
        values = {name: overrides.get(name, getattr(cfg, name)) for name in HYPER_FIELDS}
        return cls(**{k: jnp.float32(v) for k, v in values.items()})


class EpisodeStats(NamedTuple):
    running_return: jax.Array   # [E, n] return so far of each environment's current episode
    running_length: jax.Array   # [E]
    return_sum: jax.Array       # [n] summed returns of the episodes completed since the stats were cleared
    length_sum: jax.Array       # []
    count: jax.Array            # [] completed episodes

    @classmethod
    def zeros(cls, n_envs: int, n_agents: int) -> "EpisodeStats":
        return cls(jnp.zeros((n_envs, n_agents)), jnp.zeros((n_envs,), jnp.int32), jnp.zeros((n_agents,)),
                   jnp.zeros(()), jnp.zeros(()))

    def cleared(self) -> "EpisodeStats":
        return self._replace(return_sum=jnp.zeros_like(self.return_sum), length_sum=jnp.zeros_like(self.length_sum),
                             count=jnp.zeros_like(self.count))

    def record(self, reward: jax.Array, done: jax.Array) -> "EpisodeStats":
        ret = self.running_return + reward
        length = self.running_length + 1
        d = done.astype(jnp.float32)
        return EpisodeStats(
            running_return=jnp.where(done[:, None], 0.0, ret),
            running_length=jnp.where(done, 0, length),
            return_sum=self.return_sum + jnp.sum(ret * d[:, None], axis=0),
            length_sum=self.length_sum + jnp.sum(length * d),
            count=self.count + jnp.sum(d),
        )


class RunState(NamedTuple):
    params: dict            # {"actor": stacked over agents, "critic": stacked over critics}
    opt_state: Any
    env_state: Any          # batched over n_envs
    obs: jax.Array          # [E, n, obs_dim]
    key: jax.Array
    update: jax.Array       # updates done
    episodes: EpisodeStats


class Transition(NamedTuple):
    """One step of ``n_envs`` environments, with observations already in the networks' input form
    (``Net.prepare``: a state index per agent for tables), which keeps tabular rollouts small."""
    actor_in: jax.Array       # [E, n, ...] each actor's input
    critic_in: jax.Array      # [E, C, ...] each critic's input (own observation, or the global state)
    action: jax.Array         # [E, n]
    logp: jax.Array           # [E, n] log-probability under the acting policy
    reward: jax.Array         # [E, n]
    done: jax.Array           # [E] episode ended (terminated or truncated)
    terminated: jax.Array     # [E]
    final_critic_in: Any      # [E, C, ...] critic input of the final observation (only to bootstrap truncation)


def gae(rewards, values, next_values, dones, terminals, gamma, lam, leak: bool = False):
    """GAE(lambda) advantages and n-step bootstrapped returns over a window, all arrays ``[T, ...]``.

    ``next_values[t]`` is the value of the observation that followed step ``t`` (at an episode end, of its
    final observation); it is not used where ``terminals[t]`` (no bootstrapping past a true end).
    ``dones[t]`` cuts both recursions at an episode end; with ``leak`` the advantage recursion is not
    cut, as in the authors' code. Returns ``(advantages, returns)``: ``returns[t]`` is the discounted
    reward sum to the end of the window or episode, bootstrapped with the value where it stops.
    """
    dones = _bcast(dones.astype(values.dtype), values)
    not_terminal = _bcast(1.0 - terminals.astype(values.dtype), values)
    deltas = rewards + gamma * not_terminal * next_values - values

    def backwards(carry, step):
        adv_next, ret_next = carry
        delta, done, cont_ok, next_value, reward = step
        adv = delta + gamma * lam * (adv_next if leak else (1.0 - done) * adv_next)
        ret = reward + gamma * cont_ok * jnp.where(done > 0, next_value, ret_next)
        return (adv, ret), (adv, ret)

    init = (jnp.zeros_like(values[-1]), next_values[-1])
    _, (advantages, returns) = jax.lax.scan(
        backwards, init, (deltas, jnp.broadcast_to(dones, values.shape), jnp.broadcast_to(not_terminal, values.shape),
                          next_values, rewards),
        reverse=True)
    return advantages, returns


def _bcast(mask, like):
    return jnp.reshape(mask, mask.shape + (1,) * (like.ndim - mask.ndim))


def sample_actions(key: jax.Array, logp_all: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Sample from log-probabilities [..., A] by inverting the CDF with one uniform per draw."""
    cdf = jnp.cumsum(jnp.exp(logp_all), axis=-1)
    u = jax.random.uniform(key, logp_all.shape[:-1])
    action = jnp.minimum(jnp.sum(cdf <= u[..., None], axis=-1), logp_all.shape[-1] - 1).astype(jnp.int32)
    return action, jnp.take_along_axis(logp_all, action[..., None], axis=-1)[..., 0]


class PPO:
    """IPPO / MAPPO for one run of ``env``; all methods are pure and jit-able."""

    def __init__(self, cfg: PPOConfig, env, cell_losses: bool = True):
        self.cfg, self.env = cfg, env
        self.n_agents = env.n_agents
        self.central = cfg.name == "mappo"
        self.n_critics = 1 if self.central else self.n_agents
        for role, net, one_hot in (("actor", cfg.actor, env.one_hot_obs),
                                   ("critic", cfg.critic, env.one_hot_state if self.central else env.one_hot_obs)):
            if net.kind == "tabular" and not one_hot:
                raise ConfigError(f"algo.{role}.kind: got 'tabular' but {env.name}'s "
                                  f"{'state' if role == 'critic' and self.central else 'observation'} is not "
                                  f"one-hot; expected 'mlp'")
        self.actor = Net(cfg.actor, env.obs_dim, env.n_actions)
        self.critic = Net(cfg.critic, env.state_dim if self.central else env.obs_dim, 1)
        # Tabular networks take their losses per table cell (see "losses" below); cell_losses=False keeps the
        # per-sample form, which is equal and slower (the tests compare the two).
        self.actor_cells = cell_losses and self.actor.tabular
        self.critic_cells = cell_losses and self.critic.tabular
        self.optimizer = adam(eps=cfg.adam_eps)
        self.batch_size = cfg.n_envs * cfg.n_steps
        self.steps_per_update = self.batch_size

    # ---- networks over agents ---------------------------------------------------------------------------
    # Inputs here are *prepared* (``Net.prepare``: a state index for a table); agents are the axis before
    # the input's own dimensions.
    def log_policy(self, actor_params, actor_in, temperature):
        """log pi(. | o) [..., n, A], each agent with its own actor."""
        axis = actor_in.ndim - 1 - self.actor.input_ndim
        return jax.vmap(self.actor.log_policy, in_axes=(0, axis, None), out_axes=axis)(
            actor_params, actor_in, temperature)

    def action_terms(self, actor_params, actor_in, action, temperature):
        """(log pi(action | o), entropy of pi(. | o)), each [..., n]."""
        axis = actor_in.ndim - 1 - self.actor.input_ndim
        return jax.vmap(self.actor.action_terms, in_axes=(0, axis, axis, None), out_axes=axis)(
            actor_params, actor_in, action, temperature)

    def critic_input(self, obs, global_state):
        """The critics' prepared inputs: own observations (IPPO) or the global state (MAPPO), [..., C, ...]."""
        return self.critic.prepare(global_state[..., None, :] if self.central else obs)

    def values(self, critic_params, critic_in):
        """[..., C] values."""
        axis = critic_in.ndim - 1 - self.critic.input_ndim
        return jax.vmap(self.critic.apply, in_axes=(0, axis), out_axes=axis)(critic_params, critic_in)[..., 0]

    def team_rewards(self, rewards):
        return rewards.mean(axis=-1, keepdims=True) if self.central else rewards

    # ---- state --------------------------------------------------------------------------------------------
    def init(self, key: jax.Array) -> RunState:
        k_actor, k_critic, k_env, k_train = jax.random.split(key, 4)
        params = {"actor": jax.vmap(self.actor.init)(jax.random.split(k_actor, self.n_agents)),
                  "critic": jax.vmap(self.critic.init)(jax.random.split(k_critic, self.n_critics))}
        obs, env_state = jax.vmap(self.env.reset)(jax.random.split(k_env, self.cfg.n_envs))
        return RunState(params, self.optimizer.init(params), env_state, obs, k_train, jnp.int32(0),
                        EpisodeStats.zeros(self.cfg.n_envs, self.n_agents))

    # ---- rollout ------------------------------------------------------------------------------------------
    def rollout(self, state: RunState, hp: Hyper, key: jax.Array):
        env = self.env

        def one_step(carry, step_key):
            env_state, obs, episodes = carry
            keys = jax.random.split(step_key, 1 + self.cfg.n_envs)
            actor_in = self.actor.prepare(obs)
            action, logp = sample_actions(keys[0], self.log_policy(state.params["actor"], actor_in, hp.temperature))
            critic_in = self.critic_input(obs, jax.vmap(env.global_state)(env_state))
            next_obs, env_state, reward, done, info = jax.vmap(env.step)(keys[1:], env_state, action)
            final = (self.critic_input(info.final_obs, info.final_global_state) if self.cfg.bootstrap_truncation
                     else None)
            step = Transition(actor_in, critic_in, action, logp, reward, done, info.terminated, final)
            return (env_state, next_obs, episodes.record(reward, done)), step

        carry = (state.env_state, state.obs, state.episodes)
        (env_state, obs, episodes), traj = jax.lax.scan(
            one_step, carry, jax.random.split(key, self.cfg.n_steps))
        return env_state, obs, episodes, traj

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
        return adv, returns

    # ---- losses -------------------------------------------------------------------------------------------
    # Each loss is a mean over the batch's samples. For a tabular actor, all samples of one (state, action)
    # cell share their probability ratio r, and the clipped surrogate is linear in the advantage once its
    # sign is fixed: min(r A, clip(r) A) = A min(r, 1+eps) for A >= 0 and A max(r, 1-eps) for A < 0. So a
    # batch reduces to per-cell sums (of positive and of negative advantages, and counts), built once per
    # update, and every epoch works on [A, D] tables instead of the batch. Likewise a tabular critic's
    # sum_i (G_i - V_s)^2 = sum_s (n_s V_s^2 - 2 V_s sum G + sum G^2). The two forms are equal (tested).

    def actor_data(self, old_actor_params, actor_in, action, adv, logp, hp: Hyper):
        """What the actor loss needs of a batch [B, n, ...]: the samples, or per-cell sums for tables."""
        if not self.actor_cells:
            return {"actor_in": actor_in, "action": action, "adv": adv, "logp": logp}

        def cells(params, state, act, a):
            zeros = jnp.zeros((self.env.n_actions, self.actor.in_dim))
            return {"adv_pos": zeros.at[act, state].add(jnp.maximum(a, 0.0)),
                    "adv_neg": zeros.at[act, state].add(jnp.minimum(a, 0.0)),
                    "count": zeros.at[act, state].add(1.0),
                    "old_log_pi": self.actor.table_log_policy(params, hp.temperature)}
        return jax.vmap(cells, in_axes=(0, 1, 1, 1))(old_actor_params, actor_in, action, adv)  # leaves [n, A, D]

    def critic_data(self, critic_in, returns):
        if not self.critic_cells:
            return {"critic_in": critic_in, "returns": returns}

        def cells(state, g):
            zeros = jnp.zeros((self.critic.in_dim,))
            return {"count": zeros.at[state].add(1.0), "sum": zeros.at[state].add(g),
                    "sum_sq": zeros.at[state].add(g * g)}
        return jax.vmap(cells, in_axes=1)(critic_in, returns)             # leaves [C, D]

    def actor_loss(self, actor_params, data, hp: Hyper, batch_size):
        """Per agent: (clipped-surrogate loss, mean entropy, approx KL, clip fraction), each [n]."""
        eps, temp = hp.clip_eps, hp.temperature
        if self.actor_cells:
            def per_agent(params, d):
                log_table = self.actor.table_log_policy(params, temp)                            # [A, D]
                log_ratio = jnp.where(d["count"] > 0, log_table - d["old_log_pi"], 0.0)
                ratio = jnp.exp(log_ratio)
                surrogate = jnp.minimum(ratio, 1 + eps) * d["adv_pos"] + jnp.maximum(ratio, 1 - eps) * d["adv_neg"]
                entropy = -jnp.sum(jnp.exp(log_table) * log_table, axis=0)                      # [D]
                return (-jnp.sum(surrogate) / batch_size,
                        jnp.sum(d["count"].sum(axis=0) * entropy) / batch_size,
                        jnp.sum(d["count"] * (ratio - 1 - log_ratio)) / batch_size,
                        jnp.sum(d["count"] * (jnp.abs(ratio - 1) > eps)) / batch_size)
            return jax.vmap(per_agent)(actor_params, data)

        def per_agent(params, d):
            logp, entropy = self.actor.action_terms(params, d["actor_in"], d["action"], temp)
            log_ratio = logp - d["logp"]
            ratio = jnp.exp(log_ratio)
            adv = d["adv"]
            surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - eps, 1 + eps) * adv)
            return (-surrogate.mean(), entropy.mean(), jnp.mean(ratio - 1 - log_ratio),
                    jnp.mean((jnp.abs(ratio - 1) > eps).astype(jnp.float32)))
        agent_axis = 1
        return jax.vmap(per_agent, in_axes=(0, agent_axis))(actor_params, data)

    def critic_loss(self, critic_params, data, batch_size):
        """Per critic: mean squared error to the targets, [C]."""
        if self.critic_cells:
            def per_critic(params, d):
                v = params["w"][0]
                return jnp.sum(d["count"] * v * v - 2 * v * d["sum"] + d["sum_sq"]) / batch_size
            return jax.vmap(per_critic)(critic_params, data)
        values = self.values(critic_params, data["critic_in"])                                 # [B, C]
        return jnp.square(data["returns"] - values).mean(axis=0)

    def loss(self, params, data: dict, hp: Hyper, batch_size):
        policy_loss, entropy, approx_kl, clip_frac = self.actor_loss(params["actor"], data["actor"], hp, batch_size)
        critic_loss = self.critic_loss(params["critic"], data["critic"], batch_size)
        total = jnp.sum(policy_loss - hp.ent_coef * entropy) + jnp.sum(critic_loss)
        stats = {"actor_loss": policy_loss.mean(), "critic_loss": critic_loss.mean(), "entropy": entropy.mean(),
                 "approx_kl": approx_kl.mean(), "clip_frac": clip_frac.mean()}
        return total, stats

    # ---- update -------------------------------------------------------------------------------------------
    def update(self, params, opt_state, traj: Transition, last_obs, last_global_state, hp: Hyper, key):
        cfg = self.cfg
        adv, returns = self.advantages(params["critic"], traj, last_obs, last_global_state, hp)
        if cfg.normalize_advantages:   # per agent over the whole batch; unbiased std as torch does
            flat = adv.reshape(-1, adv.shape[-1])
            adv = (adv - flat.mean(axis=0)) * inverse(jnp.std(flat, axis=0, ddof=1) + 1e-8)
        samples = {"actor_in": traj.actor_in, "action": traj.action, "logp": traj.logp, "adv": adv,
                   "critic_in": traj.critic_in, "returns": returns}
        samples = jax.tree_util.tree_map(lambda x: x.reshape((self.batch_size,) + x.shape[2:]), samples)
        grad_fn = jax.grad(lambda *args: self.loss(*args)[0])
        mb_size = self.batch_size // cfg.n_minibatches

        def loss_data(s):
            return {"actor": self.actor_data(params["actor"], s["actor_in"], s["action"], s["adv"], s["logp"], hp),
                    "critic": self.critic_data(s["critic_in"], s["returns"])}

        def minibatch_step(carry, data):
            params, opt_state = carry
            grads = grad_fn(params, data, hp, mb_size)
            if cfg.max_grad_norm is not None:
                scale = jnp.minimum(1.0, cfg.max_grad_norm / (optax.global_norm(grads) + 1e-6))
                grads = jax.tree_util.tree_map(lambda g: g * scale, grads)
            steps, opt_state = self.optimizer.update(grads, opt_state)
            params = {"actor": jax.tree_util.tree_map(lambda p, s: p - hp.lr_actor * s, params["actor"],
                                                      steps["actor"]),
                      "critic": jax.tree_util.tree_map(lambda p, s: p - hp.lr_critic * s, params["critic"],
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
        return new_params, opt_state, stats

    def train_step(self, state: RunState, hp: Hyper):
        """One rollout and one PPO update of one run."""
        key, k_roll, k_update = jax.random.split(state.key, 3)
        env_state, obs, episodes, traj = self.rollout(state, hp, k_roll)
        last_global_state = jax.vmap(self.env.global_state)(env_state)
        params, opt_state, stats = self.update(state.params, state.opt_state, traj, obs, last_global_state,
                                               hp, k_update)
        return RunState(params, opt_state, env_state, obs, key, state.update + 1, episodes), stats

    # ---- evaluation ---------------------------------------------------------------------------------------
    def evaluate(self, actor_params, hp: Hyper, key: jax.Array, n_episodes: int, greedy: bool,
                 temperature: jax.Array):
        """Returns of ``n_episodes`` episodes run side by side: ``[n_episodes, n_agents]``."""
        env = self.env
        k_reset, k_run = jax.random.split(key)
        obs, env_state = jax.vmap(env.reset)(jax.random.split(k_reset, n_episodes))

        def one_step(carry, step_key):
            env_state, obs, alive, returns = carry
            keys = jax.random.split(step_key, 1 + n_episodes)
            log_pi = self.log_policy(actor_params, self.actor.prepare(obs), temperature)
            if greedy:
                action = jnp.argmax(log_pi, axis=-1).astype(jnp.int32)
            else:
                action, _ = sample_actions(keys[0], log_pi)
            obs, env_state, reward, done, _ = jax.vmap(env.step)(keys[1:], env_state, action)
            returns = returns + reward * alive[:, None]
            return (env_state, obs, alive & ~done, returns), None

        init = (env_state, obs, jnp.ones((n_episodes,), bool), jnp.zeros((n_episodes, self.n_agents)))
        (_, _, _, returns), _ = jax.lax.scan(one_step, init, jax.random.split(k_run, env.max_steps))
        return returns
