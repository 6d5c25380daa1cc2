"""How each algorithm learns from environments stepped on the host (VMAS football's vmas backend, a PettingZoo
ParallelEnv): its ``HostCollector`` (``protocol``), built for a population by ``Algorithm.host_collector`` and
driven by the one host stepper (``train.steppers.host``), which steps the simulator between its calls.

* PPO (``RolloutCollector``): ``n_steps`` steps in which the policy of every run samples actions, kept as a
  window of steps on the device; then one compiled update of every run on its window: what ``PPO.train_step``
  does after its rollout (``PPO.learn``: GAE, epochs, Adam, the experience buffer), with the same keys;
* QMIX (``ReplayCollector``): ``n_steps`` steps in which every run acts epsilon-greedily, each step written
  into the run's episode ring on the device as it comes (``QMIX.store_step``: staging rows, committed when an
  episode ends; the ring donated, so updated in place); then ``QMIX.finish_update``, as in ``QMIX.train_step``.

Every program is ``jax.vmap``-ed over the runs and compiled once for the population's shapes (``HostShapes``).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .protocol import HostShapes, HostStep
from .rollout import Transition, split_step_key


def _f32(*shape):
    return jax.ShapeDtypeStruct(shape, jnp.float32)


def _actions(shapes: HostShapes):
    return jax.ShapeDtypeStruct((shapes.runs, shapes.envs, shapes.agents), jnp.int32)


def _episodes_restarted(state):
    """``state`` (numpy) with every environment's running episode cleared."""
    return state._replace(episodes=state.episodes._replace(
        running_return=np.zeros_like(state.episodes.running_return),
        running_length=np.zeros_like(state.episodes.running_length)))


# ---- PPO: a window of steps, then one update ---------------------------------------------------------------
@dataclasses.dataclass
class Window:
    """An update's steps so far (``RolloutCollector``), each entry one step of every run [P, E, ...]; the global
    states and final observations only where the update reads them (else the lists stay empty)."""
    key: jax.Array                  # [P] each run's rollout key (``train_step``'s)
    obs: list = dataclasses.field(default_factory=list)
    state: list = dataclasses.field(default_factory=list)
    action: list = dataclasses.field(default_factory=list)
    logp: list = dataclasses.field(default_factory=list)       # the actions' log-probabilities under the acting policy
    flags: list = dataclasses.field(default_factory=list)
    final_obs: list = dataclasses.field(default_factory=list)
    final_state: list = dataclasses.field(default_factory=list)


class RolloutCollector:
    """PPO's (``PPO.host_collector``): acts with every run's policy (``PPO.act``), keeps the window, and learns from
    it in one compiled update per update (``PPO.learn``). MAPPO's critic reads the global states; the final
    observations only with ``bootstrap_truncation``."""

    def __init__(self, algo, states, hp, shapes: HostShapes):
        self.reads_state, self.reads_final = algo.central, algo.cfg.bootstrap_truncation
        central, bootstrap, T = self.reads_state, self.reads_final, algo.n_steps
        P, E, n, D, S = shapes

        def act_one(actor_params, frozen, h, obs, k_roll, t):
            _, action, logp = algo.act(actor_params, frozen, h, obs, jax.random.fold_in(k_roll, t))
            return action, logp

        def roll_key(key):
            return split_step_key(key).rollout                            # train_step's rollout key

        def update_one(state, h, obs, gs, action, logp, flags, fobs, fgs, last_obs, last_gs):
            keys = split_step_key(state.key)                              # train_step's key use
            next_key, k_update = keys.next, keys.update
            reward = jnp.broadcast_to(flags[0][..., None], action.shape)
            done, term = flags[1] > 0.5, flags[2] > 0.5
            final = algo.critic_input(fobs, fgs) if bootstrap else None
            traj = Transition(algo.actor_input(obs), algo.critic_input(obs, gs), action, logp, reward, done, term,
                              final)

            def record(ep, x):
                return ep.record(*x), None
            episodes, _ = jax.lax.scan(record, state.episodes.cleared(), (reward, done))
            return algo.learn(state._replace(episodes=episodes), traj, last_obs, last_gs, h, next_key, k_update)

        def update_all(states, hp, obs, gs, action, logp, flags, fobs, fgs, last_obs, last_gs):
            def stack(xs):
                return None if xs is None else jnp.stack(xs, axis=1)         # [P, T, ...]
            flags = jnp.moveaxis(jnp.stack(flags, axis=1), 2, 0)             # [P, 3, T, E]
            return jax.vmap(update_one)(states, hp, stack(obs), stack(gs), stack(action), stack(logp),
                                        flags, stack(fobs), stack(fgs), last_obs, last_gs)

        obs = _f32(P, E, n, D)
        gs = _f32(P, E, S) if central else None
        window = (hp, (obs,) * T, (gs,) * T if central else None, (_actions(shapes),) * T, (_f32(P, E, n),) * T,
                  (_f32(3, P, E),) * T,
                  (obs,) * T if bootstrap else None, (gs,) * T if bootstrap and central else None, obs, gs)
        update = jax.jit(update_all, donate_argnums=0).lower(states, *window)    # its statistics: out_info[1]
        self.stat_names = sorted(update.out_info[1])
        self._update = update.compile()
        self._act = jax.jit(jax.vmap(act_one, in_axes=(0, 0, 0, 0, 0, None))).lower(
            states.params["actor"], states.frozen, hp, obs, states.key, np.int32(0)).compile()
        self._roll_key = jax.jit(jax.vmap(roll_key)).lower(states.key).compile()

    def begin(self, states) -> Window:
        return Window(self._roll_key(states.key))

    def act(self, states, hp, rollout: Window, obs, t: int):
        action, logp = self._act(states.params["actor"], states.frozen, hp, obs, rollout.key, np.int32(t))
        rollout.logp.append(logp)
        return action

    def observe(self, rollout: Window, step: HostStep) -> None:
        rollout.obs.append(step.obs)
        rollout.action.append(step.action)
        rollout.flags.append(step.flags)
        if self.reads_state:
            rollout.state.append(step.state)
        if self.reads_final:
            rollout.final_obs.append(step.final_obs)
            if self.reads_state:
                rollout.final_state.append(step.final_state)

    def learn(self, states, hp, rollout: Window, last_obs, last_state):
        central, bootstrap = self.reads_state, self.reads_final
        return self._update(states, hp, tuple(rollout.obs), tuple(rollout.state) if central else None,
                            tuple(rollout.action), tuple(rollout.logp), tuple(rollout.flags),
                            tuple(rollout.final_obs) if bootstrap else None,
                            tuple(rollout.final_state) if bootstrap and central else None, last_obs, last_state)

    def restore(self, state):
        return _episodes_restarted(state)

    def describe(self, states) -> str:
        return ""


# ---- QMIX: every step into the replay ring, then the gradient steps ------------------------------------------
@dataclasses.dataclass
class ReplayWrites:
    """An update's writes so far into every run's replay ring (``ReplayCollector``)."""
    key: jax.Array       # [P] each run's rollout key (``train_step``'s)
    buffers: tuple       # (ring, ring_count, staging, staging_t, episodes) of every run, donated at each step


class ReplayCollector:
    """QMIX's (``QMIX.host_collector``): acts epsilon-greedily on every run's Q-values (``QMIX.act_step``), writes
    each step into the run's staging rows and ring (``QMIX.store_step``) and, after the update's steps, takes its
    gradient steps (``QMIX.finish_update``). Every run's state is ``QMIX.init``'s (networks, targets, optimiser,
    the episode ring and staging rows on the device), without environments."""

    reads_state = reads_final = True

    def __init__(self, algo, states, hp, shapes: HostShapes):
        P, E, n, D, S = shapes
        self.runs, spu = P, algo.steps_per_update

        def begin_one(key, episodes):
            return split_step_key(key).rollout, episodes.cleared()        # train_step's rollout key

        def act_one(actor_params, h, update, obs, k_roll, t):
            return algo.act_step(actor_params, h, obs, jax.random.fold_in(k_roll, t), update * spu + t * E)

        def store_one(buf, obs, gs, action, flags, fobs, fgs):
            ring, count, staging, t, episodes = buf
            reward = jnp.broadcast_to(flags[0][:, None], action.shape)   # every agent gets the team reward
            done, term = flags[1] > 0.5, flags[2] > 0.5
            ring, count, staging, t = algo.store_step(
                ring, count, staging, t, algo.store_obs(obs), algo.store_state(gs), action, reward, done, term,
                algo.store_obs(fobs), algo.store_state(fgs))
            return ring, count, staging, t, episodes.record(reward, done)

        def store_all(buf, obs, gs, action, flags, fobs, fgs):
            return jax.vmap(store_one)(buf, obs, gs, action, jnp.moveaxis(flags, 1, 0), fobs, fgs)

        def learn_one(state, h):
            keys = split_step_key(state.key)                              # train_step's key use
            return algo.finish_update(state, h, keys.next, keys.update)

        obs, gs = _f32(P, E, n, D), _f32(P, E, S)
        buffers = (states.ring, states.ring_count, states.staging, states.staging_t, states.episodes)
        learn = jax.jit(jax.vmap(learn_one), donate_argnums=0).lower(states, hp)    # its statistics: out_info[1]
        self.stat_names = sorted(learn.out_info[1])
        self._begin = jax.jit(jax.vmap(begin_one)).lower(states.key, states.episodes).compile()
        self._act = jax.jit(jax.vmap(act_one, in_axes=(0, 0, 0, 0, 0, None))).lower(
            states.params["actor"], hp, states.update, obs, states.key, np.int32(0)).compile()
        self._store = jax.jit(store_all, donate_argnums=0).lower(buffers, obs, gs, _actions(shapes),
                                                                 _f32(3, P, E), obs, gs).compile()
        self._learn = learn.compile()

    def begin(self, states) -> ReplayWrites:
        key, episodes = self._begin(states.key, states.episodes)
        return ReplayWrites(key, (states.ring, states.ring_count, states.staging, states.staging_t, episodes))

    def act(self, states, hp, rollout: ReplayWrites, obs, t: int):
        return self._act(states.params["actor"], hp, states.update, obs, rollout.key, np.int32(t))

    def observe(self, rollout: ReplayWrites, step: HostStep) -> None:
        rollout.buffers = self._store(rollout.buffers, step.obs, step.state, step.action, step.flags,
                                      step.final_obs, step.final_state)

    def learn(self, states, hp, rollout: ReplayWrites, last_obs, last_state):
        ring, count, staging, staging_t, episodes = rollout.buffers
        states = states._replace(ring=ring, ring_count=count, staging=staging, staging_t=staging_t,
                                 episodes=episodes)
        return self._learn(states, hp)

    def restore(self, state):
        # episodes in progress are dropped with the simulator: their staging rows start again
        state = state._replace(staging=state.staging._replace(filled=np.zeros_like(state.staging.filled)),
                               staging_t=np.zeros_like(state.staging_t))
        return _episodes_restarted(state)

    def describe(self, states) -> str:
        ring = sum(x.nbytes for x in jax.tree_util.tree_leaves(states.ring)) / self.runs
        return f"; replay ring {ring / 2 ** 30:.2f} GiB per run"


__all__ = ["ReplayCollector", "ReplayWrites", "RolloutCollector", "Window"]
