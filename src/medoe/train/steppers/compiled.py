"""The stepper of JAX environments: chunks of updates, each one compiled call.

The runner maps the algorithm's ``train_step`` (rollout and update) over the runs (``devices.map_runs``: on a
CPU in blocks of a fixed size for tables and one run after another for networks, ``vmap``-ped on a GPU;
``batching``), loops over updates inside ``jit``, and splits the population across the CPU cores (one XLA
host device per core) or runs it on a GPU. The environments live in the population state, so a checkpoint
holds them and a resumed run is bit-identical to an uninterrupted one.
"""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ...algos import eval_temperature, make_algo
from ...envs.build import build_env
from ..devices import layout, map_runs, resolve_batching, resolve_block, select_devices
from . import Advance, programs


class CompiledStepper:
    """One population on a JAX environment (``Stepper``). ``env`` and ``algo``: the environment and the algorithm,
    when the trainer has built them already (else built here)."""

    checkpoint_meta: dict = {}
    resume_note = ""
    population_fields: dict = {}
    memory_guarded = True          # the trainer estimates its memory before building it (train.memory)

    def __init__(self, cfg, runs, start, algo_cfg, env=None, algo=None):
        self.cfg, self.n_runs = cfg, len(runs)
        self.env = env if env is not None else build_env(cfg)
        self.algo = algo if algo is not None else make_algo(algo_cfg, self.env, start, cfg.total_steps)
        self.start_options = None if start is None else start.algo_options()
        devices = select_devices(cfg)
        self.batching = resolve_batching(cfg, self.algo, devices[0].platform)
        self.block = resolve_block(cfg, self.batching)
        split = layout(self.n_runs, devices, self.batching, self.block, self.algo.matmul_free)
        self.padded, self.share = split.padded, split.share
        # runs one after another on each device (``loop``) take a count of updates and a "chunk starts" flag per
        # run (0 for a padding slot, which is left as it was)
        self.per_run_counts = self.batching == "loop"
        self.mesh = Mesh(np.array(split.devices), ("pop",))
        self.devices = list(self.mesh.devices.flat)
        self.sharding = NamedSharding(self.mesh, PartitionSpec("pop"))
        self._n_local = jax.device_put(np.array(split.real, np.int32), self.sharding)
        self._real = np.arange(self.padded) < self.n_runs
        self.compile_time = 0.0
        self._per_update = None

    def place(self, tree):
        return jax.device_put(tree, self.sharding)

    restore = place

    def build(self, tables):
        place, n_local = self.place, self._n_local
        t0 = time.perf_counter()
        key = programs.program_key(self, tables, (self.batching, self.block, self.per_run_counts))
        made = []                       # a compile's own fresh state (``_compile`` makes one to lower against)
        init_fn, chunk_fn, eval_fn, stat_names = programs.reuse(key, lambda: self._compile(tables, made))
        states = made[0] if made else init_fn(place(tables.init_keys), place(tables.start), n_local)
        self._zero_sums = place({k: np.zeros(self.padded, np.float32) for k in stat_names})
        self._chunk_fn = chunk_fn
        self._eval_fn = lambda params, hp, roots, update: eval_fn(params, hp, roots, update, n_local)
        self.programs = (chunk_fn, eval_fn)         # the compiled programs themselves (their text: tests)
        self.compile_time = time.perf_counter() - t0
        return states, stat_names

    def _compile(self, tables, made: list):
        """(the initial state's program, the chunk's, the evaluation's, the names of an update's statistics)."""
        algo, cfg = self.algo, self.cfg
        first_start = (None if tables.start is None else
                       jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(x.shape[1:], x.dtype), tables.start))
        stat_shapes = jax.eval_shape(
            lambda s: algo.train_step(algo.init(jax.random.PRNGKey(0), s), algo.default_hyper())[1],
            first_start)
        stat_names = sorted(stat_shapes)

        def run_chunk(state, h, n_updates, sums, fresh):
            """``n_updates`` updates of one run, its statistics added to ``sums``; ``fresh``: a chunk's first
            piece (its episode sums start from zero; a later piece carries them on, as it carries ``sums``,
            so a chunk cut into pieces adds exactly as in one piece)."""
            def body(_, carry):
                s, acc = carry
                s, stats = algo.train_step(s, h)
                return s, {k: acc[k] + stats[k] for k in acc}
            episodes = jax.tree_util.tree_map(lambda zero, kept: jnp.where(fresh, zero, kept),
                                              state.episodes.cleared(), state.episodes)
            return jax.lax.fori_loop(0, n_updates, body, (state._replace(episodes=episodes), sums))

        def evaluate_run(params, h, root, update):
            return algo.evaluate(params, h, jax.random.fold_in(root, update), cfg.eval.episodes,
                                 cfg.eval.greedy, eval_temperature(algo, cfg.eval.temperature, h))

        def unchanged(states, hp, n_updates, sums, fresh):
            return states, sums

        runs = functools.partial(map_runs, batching=self.batching, mesh=self.mesh, block=self.block)
        per_run = 0 if self.per_run_counts else None
        chunk = runs(run_chunk, in_axes=(0, 0, per_run, 0, per_run), initial=unchanged)
        evaluate = runs(evaluate_run, in_axes=(0, 0, 0, None))
        init = runs(algo.init, in_axes=(0, 0 if tables.start is not None else None))

        place, n_local = self.place, self._n_local
        init_fn = jax.jit(init, out_shardings=self.sharding)
        states = init_fn(place(tables.init_keys), place(tables.start), n_local)
        made.append(states)
        hp = place(tables.hyper)
        zero_sums = place({k: np.zeros(self.padded, np.float32) for k in stat_names})
        counts, flags = ((place(np.ones(self.padded, np.int32)), place(np.ones(self.padded, bool)))
                         if self.per_run_counts else (np.int32(1), np.bool_(True)))
        chunk_fn = jax.jit(chunk, donate_argnums=0).lower(states, hp, counts, zero_sums, flags,
                                                          n_local).compile()
        eval_fn = jax.jit(evaluate).lower(states.params["actor"], hp, place(tables.eval_roots), np.int32(0),
                                          n_local).compile()
        return init_fn, chunk_fn, eval_fn, stat_names

    def advance(self, states, hp, update: int, n_updates: int, seconds: float | None = None, chunk_sums=None):
        """The chunk ``update`` .. ``update + n_updates`` in pieces of about ``seconds`` at most (by the measured
        time per update; the first piece of a trainer is one update, to measure it), or in one piece. A piece
        before the chunk's last yields no statistics: they are carried on the device into the next piece (its
        ``Advance.chunk_sums``, and ``chunk_sums`` of a checkpoint taken there), so the chunk's sums are those
        of one piece."""
        sums, fresh = (self.place(chunk_sums), False) if chunk_sums is not None else (self._zero_sums, True)
        left = n_updates
        while left > 0:
            n = left
            if seconds is not None:
                n = 1 if self._per_update is None else min(left, max(1, int(seconds / self._per_update)))
            t = time.perf_counter()
            states, sums = self._piece(states, hp, n, sums, fresh)
            fresh, left = False, left - n
            if left == 0:
                out = jax.device_get(sums), jax.device_get(states.episodes)
                self._per_update = (time.perf_counter() - t) / n
                yield Advance(states, n, *out)
            else:
                jax.block_until_ready(sums)
                self._per_update = (time.perf_counter() - t) / n
                yield Advance(states, n, None, None, sums)

    def _piece(self, states, hp, n: int, sums, fresh: bool):
        """``n`` updates of every run in one call; under ``loop`` a count per run, 0 for the padding slots."""
        if not self.per_run_counts:
            return self._chunk_fn(states, hp, np.int32(n), sums, np.bool_(fresh), self._n_local)
        counts = np.where(self._real, n, 0).astype(np.int32)
        return self._chunk_fn(states, hp, self.place(counts), sums, self.place(self._real & fresh), self._n_local)

    def evaluate(self, states, hp, eval_roots, update: int) -> np.ndarray:
        returns = np.asarray(self._eval_fn(states.params["actor"], hp, eval_roots, np.int32(update)))
        return returns[: self.n_runs]

    def describe(self) -> str:
        return f"{self.n_runs} runs on {self.mesh.devices.size} {self.mesh.devices.flat[0].platform} device(s)"

    def records(self, steps_done: int) -> tuple[dict, dict]:
        device = self.devices[0]
        return {}, {"backend": device.platform, "device_kind": device.device_kind, "batching": self.batching,
                    "block": self.block}


__all__ = ["CompiledStepper"]
