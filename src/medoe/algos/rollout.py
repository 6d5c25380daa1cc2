"""What one PPO run carries and the pure functions on it: its state (``RunState``), a rollout's window
(``Transition``), the episode statistics, the experience buffer's reservoir, the key splits, GAE and action
sampling. ``ppo.PPO`` builds on these; its host-stepped collector (``algos.host``) shares them.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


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


class Experience(NamedTuple):
    data: jax.Array         # [size, n, ...] actor inputs (a state index per agent for tables)
    seen: jax.Array         # [] observations offered so far


class RunState(NamedTuple):
    params: dict            # {"actor": stacked over agents, "critic": stacked over critics}
    opt_state: Any
    env_state: Any          # batched over n_envs
    obs: jax.Array          # [E, n, obs_dim]
    key: jax.Array
    update: jax.Array       # updates done
    episodes: EpisodeStats
    frozen: dict            # fine-tuning only: {"prior": source actors, "doe": expertise classifiers}
    experience: Any         # Experience, or None without a buffer


class LearnerState(NamedTuple):
    """One PPO run's learner without its environments: a run on a host-stepped environment, whose
    environments the stepper holds (``train.steppers.host``)."""
    params: dict            # {"actor": stacked over agents, "critic": stacked over critics}
    opt_state: Any
    key: jax.Array
    update: jax.Array
    episodes: EpisodeStats  # running returns of the run's environments, and the last update's finished episodes
    frozen: dict            # fine-tuning only: {"prior": source actors, "doe": expertise classifiers}
    experience: Any         # Experience, or None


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


class InitKeys(NamedTuple):
    """What a run's key is split into at the start (``PPO.init``; the host-stepped loop uses the same)."""
    actor: jax.Array
    critic: jax.Array
    env: jax.Array
    train: jax.Array


class StepKeys(NamedTuple):
    """What a run's key is split into at every update (``train_step``; QMIX's and the host loop's too)."""
    next: jax.Array           # the run's key after this update
    rollout: jax.Array
    update: jax.Array


def split_step_key(key: jax.Array) -> StepKeys:
    return StepKeys(*jax.random.split(key, 3))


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


def reservoir_add(buffer: Experience, items: jax.Array, key: jax.Array, mode: str) -> Experience:
    """Offer ``items`` [B, ...] to the buffer one by one (Algorithm R: item t replaces a uniform slot with
    probability size / (t + 1)); ``mode="first"`` keeps the first ``size`` items only."""
    size = buffer.data.shape[0]

    def offer(carry, item):
        data, seen = carry
        if mode == "first":
            slot = seen
        else:
            drawn = jax.random.randint(jax.random.fold_in(key, seen), (), 0, seen + 1)
            slot = jnp.where(seen < size, seen, drawn)
        keep = slot < size
        slot = jnp.minimum(slot, size - 1)
        data = data.at[slot].set(jnp.where(keep, item, data[slot]))
        return (data, seen + 1), None

    (data, seen), _ = jax.lax.scan(offer, (buffer.data, buffer.seen), items)
    return Experience(data, seen)


def record_experience(buffer: Experience, actor_in: jax.Array, key: jax.Array, mode: str,
                      obs_dim: int | None = None) -> Experience:
    """Offer one update's prepared actor inputs ``[T, E, n, ...]`` to the experience buffer (``mode`` as
    ``reservoir_add``), each cut to its first ``obs_dim`` features where given (dropping appended agent ids)."""
    items = actor_in.reshape((actor_in.shape[0] * actor_in.shape[1],) + actor_in.shape[2:])
    if obs_dim is not None:
        items = items[..., :obs_dim]
    return reservoir_add(buffer, items, jax.random.fold_in(key, 7), mode)
