"""A team's networks, over its agents: what varies between PPO's forms, in one place.

* the critic's input: each agent's own observation (IPPO: one critic per agent) or the environment's global
  state (MAPPO, ``centralised_critic``: one critic, on the team reward);
* parameter sharing (``share_parameters``): one actor (and IPPO's one critic) that every agent's vmap lane
  reads, so its gradient sums over the agents; else parameters stacked over agents;
* tabular or MLP (``core.nets.Net``), with a one-hot agent id appended under ``agent_id``.

Inputs here are *prepared* (``Net.prepare``: a state index for a table); agents are the axis before the
input's own dimensions. ``ppo.PPO`` is a ``TeamNetworks`` with the PPO update on top.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..core.nets import Net, inverse
from ..envs.base import episode_returns
from .rollout import sample_actions


def member_templates(cfg, env) -> tuple[dict, dict]:
    """The structure and shapes (``jax.ShapeDtypeStruct`` leaves) of one agent's actor parameters and one
    critic's: what a zoo member's weights load into (the networks ``PPO`` builds for ``cfg``, a ``PPOConfig``,
    on ``env``)."""
    actor = Net(cfg.actor, env.obs_dim, env.n_actions)
    critic = Net(cfg.critic, env.state_dim if cfg.centralised_critic else env.obs_dim, 1)
    key = jax.random.PRNGKey(0)
    return jax.eval_shape(actor.init, key), jax.eval_shape(critic.init, key)


class TeamNetworks:
    """The actors and critics of one run's team on ``env`` under ``cfg`` (a ``ppo.PPOConfig``)."""

    def __init__(self, cfg, env):
        self.cfg, self.env = cfg, env
        self.n_agents = env.n_agents
        self.central = cfg.centralised_critic
        self.n_critics = 1 if self.central else self.n_agents
        #: one network shared by all agents (and by IPPO's critics): its parameters carry no agent axis
        self.shared_actor = cfg.share_parameters
        self.shared_critic = cfg.share_parameters and not self.central
        cfg.check_env(env)       # tables need one-hot inputs (``PPOConfig.check_env``; a PPO built directly too)
        ids = self.n_agents if cfg.agent_id else 0
        self.actor = Net(cfg.actor, env.obs_dim + ids, env.n_actions, cfg.activation)
        self.critic = Net(cfg.critic, env.state_dim if self.central else env.obs_dim + ids, 1, cfg.activation)

    def _agent_axis(self, x, net=None):
        return x.ndim - 1 - (net or self.actor).input_ndim

    def _param_axis(self, critic: bool = False):
        return None if (self.shared_critic if critic else self.shared_actor) else 0

    def actor_input(self, obs):
        """The actors' prepared inputs of observations [..., n, obs_dim]: the observation (a state index for a
        table), with a one-hot agent id appended under ``agent_id``."""
        return self._with_id(self.actor.prepare(obs))

    def _with_id(self, x):
        if not self.cfg.agent_id:
            return x
        ids = jnp.broadcast_to(jnp.eye(self.n_agents, dtype=x.dtype), x.shape[:-1] + (self.n_agents,))
        return jnp.concatenate([x, ids], axis=-1)

    def log_policy(self, actor_params, actor_in, temperature):
        """log pi(. | o) [..., n, A], each agent with its own (or the shared) actor, at one temperature."""
        axis = self._agent_axis(actor_in)
        return jax.vmap(self.actor.log_policy, in_axes=(self._param_axis(), axis, None), out_axes=axis)(
            actor_params, actor_in, temperature)

    def log_policy_each(self, actor_params, actor_in, temperature):
        """log pi(. | o) [..., n, A] with a temperature per sample and agent (``temperature`` [..., n])."""
        axis = self._agent_axis(actor_in)
        logits = jax.vmap(self.actor.apply, in_axes=(self._param_axis(), axis), out_axes=axis)(actor_params,
                                                                                                actor_in)
        return jax.nn.log_softmax(logits * inverse(temperature)[..., None], axis=-1)

    def action_terms(self, actor_params, actor_in, action, temperature):
        """(log pi(action | o), entropy of pi(. | o)), each [..., n]."""
        axis = self._agent_axis(actor_in)
        return jax.vmap(self.actor.action_terms, in_axes=(self._param_axis(), axis, axis, None), out_axes=axis)(
            actor_params, actor_in, action, temperature)

    def critic_input(self, obs, global_state):
        """The critics' prepared inputs: own observations (IPPO, with the agent id under ``agent_id``) or the
        global state (MAPPO), [..., C, ...]."""
        if self.central:
            return self.critic.prepare(global_state[..., None, :])
        return self._with_id(self.critic.prepare(obs))

    def values(self, critic_params, critic_in):
        """[..., C] values."""
        axis = self._agent_axis(critic_in, self.critic)
        return jax.vmap(self.critic.apply, in_axes=(self._param_axis(critic=True), axis), out_axes=axis)(
            critic_params, critic_in)[..., 0]

    def team_rewards(self, rewards):
        return rewards.mean(axis=-1, keepdims=True) if self.central else rewards

    def fresh_params(self, keys) -> dict:
        """Newly initialised actors and critics (one of each for all agents with ``share_parameters``) from
        ``keys`` (``ppo.InitKeys``)."""
        actor = (self.actor.init(keys.actor) if self.shared_actor
                 else jax.vmap(self.actor.init)(jax.random.split(keys.actor, self.n_agents)))
        critic = (self.critic.init(keys.critic) if self.shared_critic
                  else jax.vmap(self.critic.init)(jax.random.split(keys.critic, self.n_critics)))
        return {"actor": actor, "critic": critic}

    def eval_action(self, actor_params, obs, key, greedy: bool, temperature):
        """Evaluation actions [..., n] for observations [..., n, obs_dim]: greedy, or sampled at ``temperature``
        (the runners pass ``policy_temperature``, or the config's ``eval.temperature``)."""
        log_pi = self.log_policy(actor_params, self.actor_input(obs), temperature)
        if greedy:
            return jnp.argmax(log_pi, axis=-1).astype(jnp.int32)
        return sample_actions(key, log_pi)[0]

    def evaluate(self, actor_params, hp, key: jax.Array, n_episodes: int, greedy: bool, temperature: jax.Array):
        """Returns of ``n_episodes`` episodes run side by side: ``[n_episodes, n_agents]``."""
        return episode_returns(self.env, key, n_episodes,
                               lambda obs, k: self.eval_action(actor_params, obs, k, greedy, temperature))
