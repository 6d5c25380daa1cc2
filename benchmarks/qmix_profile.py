"""Where QMIX's time goes: one population update of P runs, split into its pieces, per loss form.

    python benchmarks/qmix_profile.py [--config configs/chainball/qmix.yaml] [--runs 16] [KEY=VALUE ...]

For each loss form (``algo.joint_table=false``: Q_tot per sampled (state, joint action), the form before the
joint table; ``true``: Q_tot once per (state, joint action) cell, where the env allows it), the wall time of
each piece of ``QMIX.train_step`` jitted alone over P runs split over the CPU devices as the trainer splits
them, batched (``batching: vmap``) or one run after another on each device (``loop``, the default for
networks on a CPU) (best of 5 after a warm-up, on a state 6 updates in): the rollout (90-step episodes into the ring), the whole ``learn`` (``train_steps`` gradient
steps), and per gradient step the batch sampling, loss + gradient, Adam and the target update; then the
whole train_step and the env-steps/s it gives. The pieces do not add up exactly to the whole (XLA fuses across
them inside ``learn``).
"""

from __future__ import annotations

import argparse
import functools
import time

import jax
import jax.numpy as jnp
from jax.sharding import NamedSharding, PartitionSpec


def best_time(fn, *args, repeats: int = 5) -> float:
    fn = jax.jit(fn)
    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def population_mesh(runs: int):
    """The trainer's split: the runs over every CPU device (one per core) that divides them evenly."""
    from jax.sharding import Mesh
    devices = jax.devices()
    n = max(d for d in range(1, len(devices) + 1) if runs % d == 0)
    return Mesh(devices[:n], ("pop",))


def over_runs(fn, batching: str, mesh):
    """``fn`` of one run over the population split along ``mesh`` as the trainer splits it: batched (vmap)
    or one run after another on each device (``batching: loop``), by the runner's own ``map_runs``."""
    from medoe.train.devices import map_runs
    mapped = map_runs(fn, batching, mesh, in_axes=(0,) * fn.__code__.co_argcount)

    def call(*args):
        runs = jax.tree_util.tree_leaves(args[0])[0].shape[0]
        n_dev = mesh.devices.size
        return mapped(*args, jnp.full((n_dev,), runs // n_dev, jnp.int32))
    return call


def profile(config: str, runs: int, overrides: list[str], batchings=("vmap", "loop")) -> list[dict]:
    from medoe.algos.qmix import QMIX, Hyper, _sample_without_replacement
    from medoe.envs.build import build_env
    from medoe.train.config import load_config
    from medoe.core.runtime import setup_jax
    setup_jax()
    rows = []
    for joint, batching in [(j, b) for j in (False, True) for b in batchings]:
        cfg = load_config(config, [*overrides, f"algo.joint_table={str(joint).lower()}"])
        env = build_env(cfg)
        algo = QMIX(cfg.algo, env)
        if joint and not algo.joint_cells:
            print(f"{cfg.env.id}: the joint table does not apply (observations are not the one-hot state)")
            continue
        hp = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (runs,)), Hyper.from_config(cfg.algo))
        states = jax.jit(jax.vmap(algo.init))(jax.random.split(jax.random.PRNGKey(0), runs))
        step = jax.jit(jax.vmap(algo.train_step))
        for _ in range(6):
            states, _ = step(states, hp)
        jax.block_until_ready(states)
        c = cfg.algo

        def sample(st):
            idx = _sample_without_replacement(st.key, jnp.minimum(st.ring_count, c.buffer_episodes),
                                              c.buffer_episodes, c.batch_episodes)
            batch = jax.tree_util.tree_map(lambda x: x[idx], st.ring)
            if not algo.one_hot_obs:
                batch = batch._replace(obs=batch.obs.astype(jnp.float32))
            if not algo.one_hot_state:
                batch = batch._replace(state=batch.state.astype(jnp.float32))
            return batch
        batch = jax.jit(jax.vmap(sample))(states)

        def grad(st, b, h):
            return jax.grad(lambda p: algo.loss(p, st.target, b, b.reward, h)[0])(st.params)
        grads = jax.jit(jax.vmap(grad))(states, batch, hp)
        mesh = population_mesh(runs)
        put = functools.partial(jax.device_put, device=NamedSharding(mesh, PartitionSpec("pop")))
        states, batch, grads, hp = put(states), put(batch), put(grads), put(hp)
        pop = functools.partial(over_runs, batching=batching, mesh=mesh)
        t = {
            "rollout": best_time(pop(lambda s, h: algo.rollout(s, h, s.key)), states, hp),
            "learn": best_time(pop(lambda s, h: algo.learn(s, h, s.key)), states, hp),
            "sample": best_time(pop(lambda s: sample(s)), states),
            "loss+grad": best_time(pop(lambda s, b, h: grad(s, b, h)), states, batch, hp),
            "adam": best_time(pop(lambda s, g: algo.optimizer.update(g, s.opt_state)), states, grads),
            "target": best_time(pop(lambda s, h: algo.update_target(s.target, s.params, 1, h)), states, hp),
            "train_step": best_time(pop(lambda s, h: algo.train_step(s, h)), states, hp),
        }
        env_steps = runs * algo.steps_per_update
        row = {"env": cfg.env.id, "joint_table": joint, "batching": batching, "runs": runs, "train_steps": c.train_steps,
               "env_steps_per_update": env_steps, **{k + "_ms": v * 1e3 for k, v in t.items()},
               "env_steps_per_s": env_steps / t["train_step"]}
        rows.append(row)
        print(f"{cfg.env.id}, joint_table {joint}, {batching}, P = {runs}: per population update ({env_steps:,} env steps, "
              f"{c.train_steps} gradient steps of {c.batch_episodes} episodes)")
        print(f"  rollout {t['rollout'] * 1e3:8.1f} ms | learn {t['learn'] * 1e3:8.1f} ms | whole train_step "
              f"{t['train_step'] * 1e3:8.1f} ms -> {row['env_steps_per_s']:>9,.0f} env-steps/s")
        print(f"  per gradient step: sample {t['sample'] * 1e3:6.2f} ms, loss + gradient {t['loss+grad'] * 1e3:6.2f} "
              f"ms, Adam {t['adam'] * 1e3:6.2f} ms, target update {t['target'] * 1e3:6.2f} ms", flush=True)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="configs/chainball/qmix.yaml")
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args(argv)
    profile(args.config, args.runs, args.overrides)


if __name__ == "__main__":
    main()
