"""The stepper of host-stepped environments (VMAS football's vmas backend, a PettingZoo ParallelEnv):
``HostStepper`` (PPO: IPPO / MAPPO), ``HostQMIXStepper`` (QMIX). The environment's side is its task (``envs.host``):
for VMAS one vmas world and torch tensors, for PettingZoo copies stepped in turn and numpy arrays.

``medoe train`` picks these steppers when the config's environment is a host environment
(``trainers.make_trainer``).
The population's P runs x E environments are **one** vmas world of P * E environments, and JAX's side of
every step is one jit-compiled program ``jax.vmap``-ed over the runs. Actions go to torch and observations
come back through DLPack (no copies where torch and JAX share a device: CPU, or one GPU). Per update:

* PPO: ``n_steps`` host steps in which the policy of every run samples actions, then one jit-compiled PPO
  update of every run on its window (GAE, epochs, Adam), with the same losses, hyperparameters (per-run
  sweeps included) and fine-tuning pieces (behaviour prior, DoE modulation, experience buffers) as the
  JAX-native ``compiled.CompiledStepper``;
* QMIX: ``n_steps`` host steps in which every run acts epsilon-greedily on its agents' Q-values and each
  step's observations, global states, actions, rewards, ends and final observations are written into the
  run's episode ring on the device (``QMIX.store_step``: staging rows, committed when an episode ends;
  the ring is updated in place), then ``QMIX.finish_update``: the update's ``train_steps`` gradient steps
  on episodes sampled from the ring, target updates and the epsilon schedule, as in ``QMIX.train_step``.

Outputs, resume and the loop are ``loop.PopulationTrainer``'s: ``config.yaml``, ``population.json``,
``run-XXX/metrics.jsonl`` with the same metric names, ``tensorboard/``, ``checkpoints/update-*.npz``
(parameters, optimiser, PRNG keys, QMIX's replay ring, running sums), ``snapshots/`` and ``summary.json``,
with a progress display. Evaluation runs ``eval.episodes`` episodes per run side by side in a second vmas
world (to the episode limit or until all have ended); QMIX evaluates at epsilon 0 with ``eval.greedy``,
else at ``algo.eval_epsilon``.

Differences from the compiled stepper, by construction:

* the environments' randomness (spawns, the AI's samples) is one stream for the whole batch, seeded from
  the population's seeds, so a run's results depend on the population it is trained in (the same config
  and seed on the same machine still give identical results);
* a checkpoint does not hold the simulator: on ``resume`` every environment is reset (episodes in
  progress at the checkpoint are dropped, QMIX's partly written staging rows included; the simulator is
  reseeded from the seeds and the update), so a resumed run continues from the checkpoint's networks,
  optimiser, replay ring and keys but is not bit-identical to an uninterrupted one;
* the population is not split across devices: JAX runs it on the first device of ``device``.
"""

from __future__ import annotations

import dataclasses
import time
import zlib
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ...algos import eval_temperature, make_algo
from ...algos.rollout import LearnerState, Transition, split_step_key
from ...core.config import ConfigError
from ...envs.host import host_task
from ..devices import select_devices
from . import Advance, programs


#: one run's PPO learner (the environments live on the host, outside this state): ``PPO.init``'s on a host env
HostRunState = LearnerState


@dataclasses.dataclass
class HostTimes:
    """Seconds a host stepper spent stepping the simulator with the policy acting, in compiled updates, and in
    evaluation (``summary.json``'s timing)."""
    rollout_s: float = 0.0
    update_s: float = 0.0
    eval_s: float = 0.0


def _seed_of(*parts: int) -> int:
    return zlib.crc32(",".join(str(int(p)) for p in parts).encode()) & 0x7FFFFFFF


class HostPrograms(NamedTuple):
    """What a host stepper compiles for a population: its initial state's program, the programs it sets as
    attributes (by attribute name), and the names of an update's statistics."""
    init: Any
    programs: dict[str, Any]
    stat_names: list[str]


class HostStepper:
    """One population of one PPO config (ippo, mappo) on a host environment (``Stepper``). Subclasses for other
    algorithms replace ``build`` (what their init takes), ``_compile`` and ``_rollout_and_update``."""

    checkpoint_meta = {"kind": "host"}
    #: the algorithms this stepper trains: those without (PPO) or with (QMIX) an episode replay buffer
    replay = False
    memory_guarded = False         # the trainer's memory estimate (train.memory) covers JAX environments only
    # a host simulator (vmas, any PettingZoo ParallelEnv) has no general snapshot-and-restore, and pickling a
    # user's env objects into checkpoints would make loading one run code: so it is not checkpointed
    resume_note = ("; environments reset (a host-stepped simulator is not checkpointed: episodes in progress "
                   "are dropped, so the resumed run is not bit-identical to an uninterrupted one)")

    def __init__(self, cfg, runs, start, algo_cfg, env=None):
        self.cfg, self.n_runs, self.compile_time = cfg, len(runs), 0.0
        self.task = self.env = env if env is not None else host_task(cfg)
        if algo_cfg.replay != self.replay:
            raise ConfigError(f"algo.name: got {algo_cfg.name!r}; {type(self).__name__} trains "
                              f"{'QMIX' if self.replay else 'ippo or mappo'} on {cfg.env.id} (make_trainer "
                              f"picks the host stepper of each algorithm)")
        self.algo = make_algo(algo_cfg, self.task, start, self.cfg.total_steps)
        self.start_options = None if start is None else start.algo_options()
        self.padded = self.n_runs
        self.device = select_devices(cfg)[0]
        self.devices = [self.device]
        # the simulator's array library and device (torch on the CPU or a GPU for vmas; numpy for PettingZoo)
        self.arrays = self.task.arrays("cpu" if cfg.device == "auto" and self.device.platform == "cpu"
                                       else cfg.device)
        self.sim_device = self.arrays.device
        self._seeds = [r.seed for r in runs]
        self.times = HostTimes()
        self._train_env = self._eval_env = None

    # ---- compiled programs ----------------------------------------------------------------------------------
    def place(self, tree):
        return jax.device_put(tree, self.device)

    _put = place

    def _f32(self, *shape):
        return jax.ShapeDtypeStruct(shape, jnp.float32)

    def build(self, tables):
        self.tables = tables
        self._central, self._bootstrap = self.algo.central, self.cfg.algo.bootstrap_truncation
        start = None if tables.start is None else self._put(tables.start)
        return self._built(tables, self._put(tables.init_keys), start)

    def _built(self, tables, *init_arguments):
        """The population's fresh state and statistics' names, its programs compiled (``_compile``) or kept
        from an earlier build of the same population in this process (``programs.reuse``)."""
        t0 = time.perf_counter()
        made = []                       # a compile's own fresh state (``_compile`` makes one to lower against)
        built = programs.reuse(programs.program_key(self, tables, ()),
                               lambda: self._compile(tables, made, init_arguments))
        for name, program in built.programs.items():
            setattr(self, name, program)
        states = made[0] if made else built.init(*init_arguments)
        self.compile_time = time.perf_counter() - t0
        self.fresh_states = states
        return states, built.stat_names

    def _compile(self, tables, made: list, init_arguments: tuple) -> "HostPrograms":
        algo, cfg, task = self.algo, self.cfg, self.task
        P, E, T, n = self.n_runs, cfg.algo.n_envs, cfg.algo.n_steps, task.n_agents
        D, S = task.obs_dim, task.state_dim
        central, bootstrap = algo.central, cfg.algo.bootstrap_truncation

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
            flags = jnp.moveaxis(flags, 2, 0)                                # [P, 3, T, E]
            return jax.vmap(update_one)(states, hp, stack(obs), stack(gs), stack(action), stack(logp),
                                        flags, stack(fobs), stack(fgs), last_obs, last_gs)

        init = jax.jit(jax.vmap(algo.init))
        states = init(*init_arguments)
        made.append(states)
        hp = self._put(tables.hyper)
        obs = self._f32(P, E, n, D)
        gs = self._f32(P, E, S) if central else None
        acts = jax.ShapeDtypeStruct((P, E, n), jnp.int32)
        t_scalar = np.int32(0)
        window = (hp, (obs,) * T, (gs,) * T if central else None, (acts,) * T, (self._f32(P, E, n),) * T,
                  self._f32(3, T, P, E),
                  (obs,) * T if bootstrap else None, (gs,) * T if bootstrap and central else None, obs, gs)
        update = jax.jit(update_all, donate_argnums=0).lower(states, *window)    # its statistics: out_info[1]
        compiled = {
            "_act": jax.jit(jax.vmap(act_one, in_axes=(0, 0, 0, 0, 0, None))).lower(
                states.params["actor"], states.frozen, hp, obs, states.key, t_scalar).compile(),
            "_roll_key": jax.jit(jax.vmap(roll_key)).lower(states.key).compile(),
            "_update": update.compile(),
            "_eval_act": self._compile_eval_act(states.params["actor"], hp)}
        return HostPrograms(init, compiled, sorted(update.out_info[1]))

    def _compile_eval_act(self, actor_params, hp):
        """``_eval_act(actor_params, hp, obs [P, episodes, n, D], keys, t)``: the evaluation's actions."""
        algo, cfg = self.algo, self.cfg
        P, k, n, D = self.n_runs, cfg.eval.episodes, self.task.n_agents, self.task.obs_dim

        def eval_act_one(actor_params, h, obs, key, t):
            return algo.eval_action(actor_params, obs, jax.random.fold_in(key, t), cfg.eval.greedy,
                                    eval_temperature(algo, cfg.eval.temperature, h))

        return jax.jit(jax.vmap(eval_act_one, in_axes=(0, 0, 0, 0, None))).lower(
            actor_params, hp, self._f32(P, k, n, D), self._put(self.tables.eval_roots), np.int32(0)).compile()

    # ---- host <-> JAX ---------------------------------------------------------------------------------------
    def _jax(self, tensor, shape):
        return self.arrays.to_jax(tensor, shape, self.device)

    def _host_actions(self, action):
        return self.arrays.from_jax(action, self.task.n_agents)

    def _make_env(self, num_envs: int, seed: int):
        return self.task.make_vec(num_envs, device=self.sim_device, seed=seed)

    # ---- the Stepper's pieces ------------------------------------------------------------------------------
    def restore(self, state):
        # the simulator is not checkpointed: every environment starts a fresh episode
        state = state._replace(episodes=state.episodes._replace(
            running_return=np.zeros_like(state.episodes.running_return),
            running_length=np.zeros_like(state.episodes.running_length)))
        return self._put(state)

    @property
    def population_fields(self) -> dict:
        return {"simulator_device": str(self.sim_device), "environments": self.n_runs * self.cfg.algo.n_envs}

    def describe(self) -> str:
        return (f"{self.n_runs} runs x {self.cfg.algo.n_envs} envs in {self.task.batch_name} on {self.sim_device}, "
                f"JAX on {self.device}")

    def records(self, steps_done: int) -> tuple[dict, dict]:
        train_s = self.times.rollout_s + self.times.update_s
        timing = {"training_env_steps_per_s": steps_done * self.n_runs / train_s if train_s > 0 else None,
                  **dataclasses.asdict(self.times)}
        return timing, {"backend": self.device.platform, "device_kind": self.device.device_kind}

    def advance(self, states, hp, update: int, n_updates: int, seconds: float | None = None, chunk_sums=None):
        """Every piece is one whole update: nothing is carried between pieces (``chunk_sums`` is always None)."""
        if self._train_env is None:
            self._train_env = self._make_env(self.n_runs * self.cfg.algo.n_envs, _seed_of(*self._seeds, update))
            self._obs, self._gs = self._train_env.reset(), self._train_env.state()
        for _ in range(n_updates):
            states, stats, self._obs, self._gs = self._rollout_and_update(states, hp, self._train_env, self._obs,
                                                                          self._gs)
            yield Advance(states, 1, stats, jax.device_get(states.episodes))

    def evaluate(self, states, hp, eval_roots, update: int) -> np.ndarray:
        return self.evaluate_actors(states.params["actor"], update)

    # ---- evaluation ----------------------------------------------------------------------------------------
    def evaluate_actors(self, actor_params, update: int) -> np.ndarray:
        """Returns ``[P, episodes, n_agents]`` of ``eval.episodes`` episodes per run, run side by side."""
        xs = self.arrays
        t0 = time.perf_counter()
        P, k, n = self.n_runs, self.cfg.eval.episodes, self.task.n_agents
        seed = _seed_of(*self._seeds, update, 1)
        if self._eval_env is None:
            self._eval_env = self._make_env(P * k, seed)
        else:
            self._eval_env.seed(seed)
        env = self._eval_env
        obs = env.reset()
        hp = self._put(self.tables.hyper)
        keys = self._put(np.asarray(jax.vmap(jax.random.fold_in, in_axes=(0, None))(self.tables.eval_roots, update)))
        alive = xs.ones_bool(P * k)
        returns = xs.zeros(P * k)
        shape = (P, k, n, self.task.obs_dim)
        for t in range(self.task.max_steps):
            action = self._eval_act(actor_params, hp, self._jax(obs, shape), keys, np.int32(t))
            out = env.step(self._host_actions(action), auto_reset=False)
            returns += out.reward * alive
            alive &= ~out.done
            if not bool(alive.any()):
                break
            obs = out.obs
        self.times.eval_s += time.perf_counter() - t0
        team = xs.numpy(returns).reshape(P, k).astype(np.float64)
        return np.repeat(team[:, :, None], n, axis=2)     # every agent gets the team reward

    # ---- one update ----------------------------------------------------------------------------------------
    def _rollout_and_update(self, states, hp, env, obs, gs):
        """One update of every run: n_steps host steps, then the compiled PPO update."""
        xs = self.arrays
        t0 = time.perf_counter()
        P, E, T, n = self.n_runs, self.cfg.algo.n_envs, self.cfg.algo.n_steps, self.task.n_agents
        D, S = self.task.obs_dim, self.task.state_dim
        k_roll = self._roll_key(states.key)
        obs_seq, gs_seq, action_seq, logp_seq, fobs_seq, fgs_seq, flags = [], [], [], [], [], [], []
        obs_j = self._jax(obs, (P, E, n, D))
        gs_j = self._jax(gs, (P, E, S)) if self._central else None
        actor, frozen = states.params["actor"], states.frozen
        for t in range(T):
            action, logp = self._act(actor, frozen, hp, obs_j, k_roll, np.int32(t))
            out = env.step(self._host_actions(action))
            obs_seq.append(obs_j)
            gs_seq.append(gs_j)
            action_seq.append(action)
            logp_seq.append(logp)
            flags.append(xs.stack([out.reward, xs.f32(out.done), xs.f32(out.terminated)]))
            if self._bootstrap:
                fobs_seq.append(self._jax(out.final_obs, (P, E, n, D)))
                if self._central:
                    fgs_seq.append(self._jax(out.final_state, (P, E, S)))
            obs, gs = out.obs, out.state
            obs_j = self._jax(obs, (P, E, n, D))
            gs_j = self._jax(gs, (P, E, S)) if self._central else None
        flags_j = self._jax(xs.stack(flags, axis=1), (3, T, P, E))
        t1 = time.perf_counter()
        states, stats = self._update(
            states, hp, tuple(obs_seq), tuple(gs_seq) if self._central else None, tuple(action_seq),
            tuple(logp_seq), flags_j, tuple(fobs_seq) if self._bootstrap else None,
            tuple(fgs_seq) if self._bootstrap and self._central else None, obs_j, gs_j)
        stats = jax.device_get(stats)
        self.times.rollout_s += t1 - t0
        self.times.update_s += time.perf_counter() - t1
        return states, stats, obs, gs


class HostQMIXStepper(HostStepper):
    """One population of one QMIX config on a host environment (``make_trainer`` picks it for
    ``algo.name: qmix``). Every run's state is ``QMIX.init``'s (networks, targets, optimiser, the episode ring
    and staging rows on the device), without environments. Per update: ``n_steps`` host steps, each one
    compiled call that acts and one that stores the step in every run's ring (the ring donated, so written in
    place), then one compiled call of ``QMIX.finish_update`` for every run."""

    replay = True

    def build(self, tables):
        self.tables = tables
        return self._built(tables, self._put(tables.init_keys))

    def _compile(self, tables, made: list, init_arguments: tuple) -> "HostPrograms":
        algo, cfg, task = self.algo, self.cfg, self.task
        P, E, n = self.n_runs, cfg.algo.n_envs, task.n_agents
        D, S = task.obs_dim, task.state_dim
        spu = algo.steps_per_update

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

        init = jax.jit(jax.vmap(algo.init))
        states = init(*init_arguments)
        made.append(states)
        hp = self._put(tables.hyper)
        obs, gs = self._f32(P, E, n, D), self._f32(P, E, S)
        acts = jax.ShapeDtypeStruct((P, E, n), jnp.int32)
        buf = (states.ring, states.ring_count, states.staging, states.staging_t, states.episodes)
        learn = jax.jit(jax.vmap(learn_one), donate_argnums=0).lower(states, hp)    # its statistics: out_info[1]
        compiled = {
            "_begin": jax.jit(jax.vmap(begin_one)).lower(states.key, states.episodes).compile(),
            "_act": jax.jit(jax.vmap(act_one, in_axes=(0, 0, 0, 0, 0, None))).lower(
                states.params["actor"], hp, states.update, obs, states.key, np.int32(0)).compile(),
            "_store": jax.jit(store_all, donate_argnums=0).lower(buf, obs, gs, acts, self._f32(3, P, E), obs,
                                                                 gs).compile(),
            "_learn": learn.compile(),
            "_eval_act": self._compile_eval_act(states.params["actor"], hp)}
        return HostPrograms(init, compiled, sorted(learn.out_info[1]))

    def restore(self, state):
        # episodes in progress are dropped with the simulator: their staging rows start again
        state = state._replace(staging=state.staging._replace(filled=np.zeros_like(state.staging.filled)),
                               staging_t=np.zeros_like(state.staging_t))
        return super().restore(state)

    def describe(self) -> str:
        ring = sum(x.nbytes for x in jax.tree_util.tree_leaves(self.fresh_states.ring)) / self.n_runs
        return f"{super().describe()}; replay ring {ring / 2 ** 30:.2f} GiB per run"

    def _rollout_and_update(self, states, hp, env, obs, gs):
        """One update of every run: n_steps host steps stored in the rings, then the compiled gradient steps."""
        xs = self.arrays
        t0 = time.perf_counter()
        P, E, T, n = self.n_runs, self.cfg.algo.n_envs, self.algo.n_steps, self.task.n_agents
        D, S = self.task.obs_dim, self.task.state_dim
        k_roll, episodes = self._begin(states.key, states.episodes)
        buf = (states.ring, states.ring_count, states.staging, states.staging_t, episodes)
        actor = states.params["actor"]
        obs_j, gs_j = self._jax(obs, (P, E, n, D)), self._jax(gs, (P, E, S))
        for t in range(T):
            action = self._act(actor, hp, states.update, obs_j, k_roll, np.int32(t))
            out = env.step(self._host_actions(action))
            flags = xs.stack([out.reward, xs.f32(out.done), xs.f32(out.terminated)])
            buf = self._store(buf, obs_j, gs_j, action, self._jax(flags, (3, P, E)),
                              self._jax(out.final_obs, (P, E, n, D)), self._jax(out.final_state, (P, E, S)))
            obs, gs = out.obs, out.state
            obs_j, gs_j = self._jax(obs, (P, E, n, D)), self._jax(gs, (P, E, S))
        ring, count, staging, staging_t, episodes = buf
        states = states._replace(ring=ring, ring_count=count, staging=staging, staging_t=staging_t,
                                 episodes=episodes)
        t1 = time.perf_counter()
        states, stats = self._learn(states, hp)
        stats = jax.device_get(stats)
        self.times.rollout_s += t1 - t0
        self.times.update_s += time.perf_counter() - t1
        return states, stats, obs, gs


__all__ = ["HostStepper", "HostQMIXStepper", "HostRunState"]
