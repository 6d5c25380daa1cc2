"""The stepper of host-stepped environments (VMAS football's vmas backend, a PettingZoo ParallelEnv): ``HostStepper``,
one for every algorithm. The environment's side is its task (``envs.host``): for VMAS one vmas world and torch
tensors, for PettingZoo copies stepped in turn and numpy arrays. The algorithm's side is its ``HostCollector``
(``algos.protocol``, ``algos.host``): what it does at each step and at the end of an update.

``medoe train`` picks this stepper when the config's environment is a host environment
(``trainers.make_trainer``).
The population's P runs x E environments are **one** vmas world of P * E environments, and JAX's side of
every step is compiled programs ``jax.vmap``-ed over the runs. Actions go to torch and observations
come back through DLPack (no copies where torch and JAX share a device: CPU, or one GPU). Per update,
``algo.n_steps`` host steps, each one the collector's ``act`` (every run's actions), the simulator's step and
the collector's ``observe`` (the step kept, or written into every run's replay ring), then its ``learn`` (one
compiled update of every run):

* PPO: the policy of every run samples actions; the update is PPO's on the window (GAE, epochs, Adam), with
  the same losses, hyperparameters (per-run sweeps included) and fine-tuning pieces (behaviour prior, DoE
  modulation, experience buffers) as the JAX-native ``compiled.CompiledStepper``;
* QMIX: every run acts epsilon-greedily on its agents' Q-values and each step's observations, global states,
  actions, rewards, ends and final observations are written into the run's episode ring on the device
  (staging rows, committed when an episode ends; the ring is updated in place); the update is the
  ``train_steps`` gradient steps on episodes sampled from the ring, target updates and the epsilon schedule,
  as in ``QMIX.train_step``.

Outputs, resume and the loop are ``loop.PopulationTrainer``'s: ``config.yaml``, ``population.json``,
``run-XXX/metrics.jsonl`` with the same metric names, ``tensorboard/``, ``checkpoints/update-*.npz``
(parameters, optimiser, PRNG keys, QMIX's replay ring, running sums), ``snapshots/`` and ``summary.json``,
with a progress display. Evaluation runs ``eval.episodes`` episodes per run side by side in a second vmas
world (to the episode limit or until all have ended) with the algorithm's ``eval_action``: QMIX evaluates at
epsilon 0 with ``eval.greedy``, else at ``algo.eval_epsilon``.

Differences from the compiled stepper, by construction:

* the environments' randomness (spawns, the AI's samples) is one stream for the whole batch, seeded from
  the population's seeds, so a run's results depend on the population it is trained in (the same config
  and seed on the same machine still give identical results);
* a checkpoint does not hold the simulator: on ``resume`` every environment is reset (episodes in
  progress at the checkpoint are dropped, QMIX's partly written staging rows included: the collector's
  ``restore``; the simulator is reseeded from the seeds and the update), so a resumed run continues from the
  checkpoint's networks, optimiser, replay ring and keys but is not bit-identical to an uninterrupted one;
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
from ...algos.protocol import HostShapes, HostStep
from ...algos.rollout import LearnerState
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
    """What a host stepper compiles for a population: its initial state's program, the algorithm's collector
    (``algos.protocol.HostCollector``: its acting, collecting and learning programs) and the evaluation's
    acting program."""
    init: Any
    collector: Any
    eval_act: Any


class HostStepper:
    """One population of one config (any algorithm: PPO, QMIX) on a host environment (``Stepper``). ``env`` and
    ``algo``: the host task and the algorithm, when the trainer has built them already (else built here). What
    differs between algorithms is their ``HostCollector`` (``algo.host_collector``)."""

    checkpoint_meta = {"kind": "host"}
    memory_guarded = False         # the trainer's memory estimate (train.memory) covers JAX environments only
    # a host simulator (vmas, any PettingZoo ParallelEnv) has no general snapshot-and-restore, and pickling a
    # user's env objects into checkpoints would make loading one run code: so it is not checkpointed
    resume_note = ("; environments reset (a host-stepped simulator is not checkpointed: episodes in progress "
                   "are dropped, so the resumed run is not bit-identical to an uninterrupted one)")

    def __init__(self, cfg, runs, start, algo_cfg, env=None, algo=None):
        self.cfg, self.n_runs, self.compile_time = cfg, len(runs), 0.0
        self.task = self.env = env if env is not None else host_task(cfg)
        self.algo = algo if algo is not None else make_algo(algo_cfg, self.task, start, self.cfg.total_steps)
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
        task = self.task
        self.shapes = HostShapes(self.n_runs, self.algo.cfg.n_envs, task.n_agents, task.obs_dim, task.state_dim)

    # ---- compiled programs ----------------------------------------------------------------------------------
    def place(self, tree):
        return jax.device_put(tree, self.device)

    def build(self, tables):
        """The population's fresh state and the names of an update's statistics, its programs compiled
        (``_compile``) or kept from an earlier build of the same population in this process (``programs.reuse``)."""
        self.tables = tables
        t0 = time.perf_counter()
        init_arguments = (self.place(tables.init_keys), None if tables.start is None else self.place(tables.start))
        made = []                       # a compile's own fresh state (``_compile`` makes one to lower against)
        built = programs.reuse(programs.program_key(self, tables, ()),
                               lambda: self._compile(tables, made, init_arguments))
        self.collector, self._eval_act = built.collector, built.eval_act
        states = made[0] if made else built.init(*init_arguments)
        self.compile_time = time.perf_counter() - t0
        self.fresh_states = states
        return states, self.collector.stat_names

    def _compile(self, tables, made: list, init_arguments: tuple) -> HostPrograms:
        init = jax.jit(jax.vmap(self.algo.init))
        states = init(*init_arguments)
        made.append(states)
        hp = self.place(tables.hyper)
        collector = self.algo.host_collector(states, hp, self.shapes)
        return HostPrograms(init, collector, self._compile_eval_act(states.params["actor"], hp))

    def _compile_eval_act(self, actor_params, hp):
        """``_eval_act(actor_params, hp, obs [P, episodes, n, D], keys, t)``: the evaluation's actions."""
        algo, cfg = self.algo, self.cfg
        P, k, n, D = self.n_runs, cfg.eval.episodes, self.task.n_agents, self.task.obs_dim

        def eval_act_one(actor_params, h, obs, key, t):
            return algo.eval_action(actor_params, obs, jax.random.fold_in(key, t), cfg.eval.greedy,
                                    eval_temperature(algo, cfg.eval.temperature, h))

        return jax.jit(jax.vmap(eval_act_one, in_axes=(0, 0, 0, 0, None))).lower(
            actor_params, hp, jax.ShapeDtypeStruct((P, k, n, D), jnp.float32), self.place(self.tables.eval_roots),
            np.int32(0)).compile()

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
        return self.place(self.collector.restore(state))

    @property
    def population_fields(self) -> dict:
        return {"simulator_device": str(self.sim_device), "environments": self.n_runs * self.shapes.envs}

    def describe(self) -> str:
        return (f"{self.n_runs} runs x {self.shapes.envs} envs in {self.task.batch_name} on {self.sim_device}, "
                f"JAX on {self.device}{self.collector.describe(self.fresh_states)}")

    def records(self, steps_done: int) -> tuple[dict, dict]:
        train_s = self.times.rollout_s + self.times.update_s
        timing = {"training_env_steps_per_s": steps_done * self.n_runs / train_s if train_s > 0 else None,
                  **dataclasses.asdict(self.times)}
        return timing, {"backend": self.device.platform, "device_kind": self.device.device_kind}

    def advance(self, states, hp, update: int, n_updates: int, seconds: float | None = None, chunk_sums=None):
        """Every piece is one whole update: nothing is carried between pieces (``chunk_sums`` is always None)."""
        if self._train_env is None:
            self._train_env = self._make_env(self.n_runs * self.shapes.envs, _seed_of(*self._seeds, update))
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
        hp = self.place(self.tables.hyper)
        keys = self.place(np.asarray(jax.vmap(jax.random.fold_in, in_axes=(0, None))(self.tables.eval_roots,
                                                                                      update)))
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
        """One update of every run: ``algo.n_steps`` host steps handed to the algorithm's collector, then its
        compiled update."""
        xs, collector = self.arrays, self.collector
        t0 = time.perf_counter()
        P, E, n, D, S = self.shapes
        reads_state, reads_final = collector.reads_state, collector.reads_final

        def global_state(x):
            return self._jax(x, (P, E, S)) if reads_state else None

        rollout = collector.begin(states)
        obs_j, gs_j = self._jax(obs, (P, E, n, D)), global_state(gs)
        for t in range(self.algo.n_steps):
            action = collector.act(states, hp, rollout, obs_j, t)
            out = env.step(self._host_actions(action))
            flags = self._jax(xs.stack([out.reward, xs.f32(out.done), xs.f32(out.terminated)]), (3, P, E))
            final_obs = self._jax(out.final_obs, (P, E, n, D)) if reads_final else None
            final_state = global_state(out.final_state) if reads_final else None
            collector.observe(rollout, HostStep(obs_j, gs_j, action, flags, final_obs, final_state))
            obs, gs = out.obs, out.state
            obs_j, gs_j = self._jax(obs, (P, E, n, D)), global_state(gs)
        t1 = time.perf_counter()
        states, stats = collector.learn(states, hp, rollout, obs_j, gs_j)
        stats = jax.device_get(stats)
        self.times.rollout_s += t1 - t0
        self.times.update_s += time.perf_counter() - t1
        return states, stats, obs, gs


__all__ = ["HostStepper", "HostRunState"]
