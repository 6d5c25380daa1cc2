"""``medoe bench overcooked``: env-steps/s of the Overcooked kitchen, raw and in PPO training.

Raw: the loop of ``bench.raw_env_rate`` (one jitted ``lax.scan`` of uniformly random joint actions under
``vmap``, auto-reset on; the observations are not consumed, so XLA drops them) and the same loop with every
observation summed into the carry ("with obs"), at each number of environments; one CPU device, compiled once,
best of ``repeats`` timed calls after a warm-up call. Both include the loop's own random numbers (a threefry key
split per environment and the random actions); "harness only" is the same loop around a do-nothing environment
that consumes its keys and actions -- the ceiling for any environment in this loop; "kitchen alone" steps the
kitchen (observations included) with cheap hashed actions and one key per step, i.e. without those random
numbers.

Training: IPPO with the paper's Overcooked MLP settings (``configs/overcooked/ippo.yaml``: actor and critic
[256, 128], 32 envs per run, n_steps 16, 16 epochs, lr 4e-4 / 8e-4, entropy 8e-3) trained by the real runner
for a short budget, evaluation (100 episodes) at the start and the end, at each population size P. Reported:
compile seconds, training seconds (after compilation), env-steps/s of the whole population and per run.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp

from ..envs import env_config, make_env


class HarnessOnly:
    """A do-nothing stand-in with the Overcooked spaces that still consumes each step's key and actions: the
    loop's own cost (key splits and random actions), which bounds any environment's rate in it."""
    name, agents, n_actions, obs_dim = "harness-only", ("a", "b"), 8, 21

    @property
    def n_agents(self):
        return len(self.agents)

    def reset(self, key):
        return jnp.zeros((2, 21), jnp.float32), jnp.int32(0)

    def step(self, key, state, actions):
        bits = jax.random.key_data(key) if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else key
        reward = (actions + (bits[0] & 1).astype(jnp.int32)).astype(jnp.float32)
        return jnp.zeros((2, 21), jnp.float32), state + 1, reward, state > 100, None


def env_rate(env, n_envs: int, n_steps: int = 2000, repeats: int = 3, with_obs: bool = False) -> float:
    """Env-steps/s of ``bench.raw_env_rate``'s loop, best of ``repeats``."""
    from .rates import raw_env_rate
    return raw_env_rate(env, n_envs, n_steps, repeats, with_obs)


def kitchen_alone_rate(env, n_envs: int, n_steps: int = 2000, repeats: int = 3) -> float:
    """Env-steps/s of the environment without the loop's random numbers: the joint actions are a cheap hash of
    the state and the step's single key is broadcast to every environment (timing only; observations summed)."""
    def run(key):
        _, state = jax.vmap(env.reset)(jax.random.split(key, n_envs))
        lanes = jnp.arange(n_envs, dtype=jnp.uint32)[:, None] * jnp.uint32(2654435761) + jnp.arange(2, dtype=jnp.uint32)

        def body(carry, k):
            state, total, c = carry
            h = lanes ^ (state.world.astype(jnp.uint32)[:, None] * jnp.uint32(0x9E3779B1)) ^ c
            actions = ((h >> 13) % env.n_actions).astype(jnp.int32)
            obs, state, reward, _, _ = jax.vmap(env.step)(jnp.broadcast_to(k, (n_envs,) + k.shape), state, actions)
            return (state, total + reward.sum() + obs.sum(), c + jnp.uint32(0x85EBCA6B)), None
        (_, total, _), _ = jax.lax.scan(body, (state, 0.0, jnp.uint32(1)), jax.random.split(key, n_steps))
        return total
    from .rates import best_rate
    return best_rate(run, n_envs * n_steps, repeats)


def overcooked(env_counts=(1, 32, 1024, 4096, 8192), populations=(1, 4, 16), steps_per_run: int | None = None,
               training: bool = True, env_id: str = "overcooked", repeats: int = 3, out: str | None = None):
    from .rates import _config_path
    from ..train.steppers import programs
    from ..train.trainers import Trainer
    from ..train.config import load_config
    from ..core.runtime import setup_jax
    setup_jax()
    env = make_env(env_config(env_id))
    print(f"{env_id}: {env.n_agents} agents, Discrete({env.n_actions}), obs {env.obs_dim}; random actions, "
          f"auto-reset; one CPU device of {len(jax.devices('cpu'))}; best of {repeats} timed calls")
    print(f"{'envs':>6} {'steps':>6} {'raw env-steps/s':>16} {'with obs':>12} {'harness only':>13} "
          f"{'kitchen alone':>14}")
    rows = {"env": [], "training": []}
    for n in env_counts:
        n_steps = 2000 if n >= 32 else 20000
        raw = env_rate(env, n, n_steps, repeats)
        with_obs = env_rate(env, n, n_steps, repeats, with_obs=True)
        harness = env_rate(HarnessOnly(), n, n_steps, repeats)
        alone = kitchen_alone_rate(env, n, n_steps, repeats)
        rows["env"].append({"n_envs": n, "raw_env_steps_per_s": raw, "with_obs_env_steps_per_s": with_obs,
                            "harness_only_steps_per_s": harness, "kitchen_alone_steps_per_s": alone})
        print(f"{n:>6} {n_steps:>6} {raw:>16,.0f} {with_obs:>12,.0f} {harness:>13,.0f} {alone:>14,.0f}", flush=True)
    if not training:
        return rows
    root = Path(out) if out else Path(tempfile.mkdtemp(prefix="medoe-bench-overcooked-"))
    print("\nIPPO training (configs/overcooked/ippo.yaml: MLP [256, 128], 32 envs/run, n_steps 16, 16 epochs; "
          "100 evaluation episodes at the start and the end)")
    print(f"{'P':>4} {'steps/run':>10} {'compile s':>10} {'train s':>8} {'env-steps/s':>12} {'per run':>9}")
    for p in populations:
        steps = steps_per_run or 16 * 32 * 40          # 40 updates per run
        cfg = load_config(_config_path("overcooked/ippo.yaml"),
                          [f"seeds={p}", f"total_steps={steps}", "eval.period=0", "checkpoint.period=0",
                           "log.progress=off", "log.tensorboard=false"])
        with programs.compiling():                      # compile_s: a build from nothing
            trainer = Trainer(cfg, root / f"P{p}", progress="off")
        summary = trainer.run()
        rate = summary.env_steps_per_s
        rows["training"].append({"P": p, "steps_per_run": steps, "compile_s": trainer.compile_time,
                                 "train_s": summary.train_s, "env_steps_per_s": rate})
        print(f"{p:>4} {steps:>10,} {trainer.compile_time:>10.1f} {summary.train_s:>8.1f} "
              f"{rate:>12,.0f} {rate / p:>9,.0f}", flush=True)
    print(f"(runs written to {root})")
    rows["flops"] = flop_fractions(cfg.algo, env, rows["training"])
    return rows


def flop_fractions(algo_cfg, env, training_rows) -> list[dict]:
    """Per population size, the learner's useful dense-layer FLOP/s (``flops.ppo_flops_per_update``) as a
    fraction of this CPU's float32 matmul rate at 2048^3 and at the learner's own layer shapes (one product per
    agent and run, batched), both measured now, in the same process."""
    from .flops import flop_line, machine_limits, matmul_rate, ppo_flops_per_update
    work = ppo_flops_per_update(algo_cfg, env)
    large = matmul_rate(2048, 2048, 2048, inner=2)
    print(f"\nUseful arithmetic: {work['flop_per_update'] / 1e9:.2f} GFLOP per update per run "
          f"(dense layers, actor {work['actor']}, critic {work['critic']}, {algo_cfg.n_epochs} epochs)")
    out = []
    for row in training_rows:
        limits = machine_limits(work["layer_shapes"], batch=env.n_agents * row["P"], large=large)
        print(flop_line(f"P = {row['P']:>3}", row["env_steps_per_s"], work["flop_per_env_step"], limits), flush=True)
        out.append({"P": row["P"], "useful_flop_per_s": row["env_steps_per_s"] * work["flop_per_env_step"], **limits})
    return out


if __name__ == "__main__":
    overcooked()
