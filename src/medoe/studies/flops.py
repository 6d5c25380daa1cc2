"""Useful arithmetic of the MLP PPO learner against this CPU's own float32 matmul rate.

``ppo_flops_per_update`` counts the multiply-adds (2 FLOP each) of the dense layers only -- what any
implementation of the same algorithm has to do: per agent sample, one actor and one critic forward pass in the
rollout, and per epoch a forward and a backward pass of both (backward = 2 x forward: the gradients with respect
to the inputs and to the weights). Biases, activations, the optimiser and the environment are left out, so the
fraction is a lower bound on how busy the learner keeps the FMA units.

``matmul_rate`` times one jitted float32 product (optionally batched) and returns its FLOP/s, best of
``repeats`` calls after a warm-up: at a large square size it is the machine's practical limit, at the learner's
own layer shapes the limit for those shapes.
"""

from __future__ import annotations

import time


def mlp_sizes(net_cfg, n_in: int, n_out: int) -> list[int]:
    return [n_in, *list(net_cfg.hidden), n_out]


def dense_flops(sizes: list[int]) -> int:
    """FLOP of one forward pass of one sample through dense layers ``sizes[0] -> ... -> sizes[-1]``."""
    return sum(2 * a * b for a, b in zip(sizes[:-1], sizes[1:]))


def ppo_flops_per_update(algo_cfg, env) -> dict:
    """Dense-layer FLOP of one PPO update of one run (rollout of ``n_envs x n_steps`` steps, then
    ``n_epochs`` passes over it), and the same per env step."""
    central = algo_cfg.centralised_critic
    actor = mlp_sizes(algo_cfg.actor, env.obs_dim, env.n_actions)
    critic = mlp_sizes(algo_cfg.critic, env.state_dim if central else env.obs_dim, 1)
    steps = algo_cfg.n_envs * algo_cfg.n_steps
    # the actor runs once per agent sample; a central critic once per env step, independent ones per agent
    fwd = steps * (env.n_agents * dense_flops(actor) + (1 if central else env.n_agents) * dense_flops(critic))
    total = fwd * (1 + 3 * algo_cfg.n_epochs)
    rows = algo_cfg.n_envs * algo_cfg.n_steps // max(algo_cfg.n_minibatches, 1)     # per agent (own weights)
    shapes = [(rows, a, b) for net in (actor, critic) for a, b in zip(net[:-1], net[1:])]
    return {"flop_per_update": total, "flop_per_env_step": total / (algo_cfg.n_envs * algo_cfg.n_steps),
            "actor": actor, "critic": critic, "minibatch_rows_per_agent": rows, "layer_shapes": shapes}


def matmul_rate(m: int, k: int, n: int, batch: int = 1, repeats: int = 5, inner: int = 8,
                precision: str | None = None) -> float:
    """FLOP/s of a jitted float32 ``[batch, m, k] @ [batch, k, n]`` (``inner`` products per call, chained so
    XLA cannot drop them), best of ``repeats`` timed calls. ``precision``: None is JAX's default (on a GPU
    with tensor cores, Ampere and Hopper, float32 products then run in TF32), ``"highest"`` true float32."""
    import jax
    import jax.numpy as jnp
    ka, kb = jax.random.split(jax.random.PRNGKey(0))
    a = jax.random.normal(ka, (batch, m, k), jnp.float32)
    b = jax.random.normal(kb, (batch, k, n), jnp.float32) / k

    @jax.jit
    def run(a, b):
        def body(acc, i):
            return acc + jnp.matmul(a * (1.0 + i * 1e-6), b, precision=precision), None
        acc, _ = jax.lax.scan(body, jnp.zeros((batch, m, n), jnp.float32), jnp.arange(inner, dtype=jnp.float32))
        return acc
    run(a, b).block_until_ready()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(a, b).block_until_ready()
        best = min(best, time.perf_counter() - t0)
    return 2.0 * batch * m * k * n * inner / best


def machine_limits(shapes, batch: int = 1, large: float | None = None, precision: str | None = None,
                   large_size: int = 2048) -> dict:
    """The large-matmul rate (``large_size`` cubed, 2048 by default) and the rate of each learner layer shape
    ``(rows, in, out)``
    (``batch`` of them at once: one per agent and run), and their FLOP-weighted harmonic mean: the rate at which
    the learner's own products would run back to back."""
    large = large or matmul_rate(large_size, large_size, large_size, inner=2, precision=precision)
    per_shape = [(s, matmul_rate(*s, batch=batch, precision=precision)) for s in shapes]
    work = [2 * m * k * n for (m, k, n), _ in per_shape]
    layers = sum(work) / sum(w / r for w, (_, r) in zip(work, per_shape))
    return {"large_flop_per_s": large, "layer_flop_per_s": layers,
            "per_shape": [{"shape": list(s), "flop_per_s": r} for s, r in per_shape]}


def flop_line(label: str, env_steps_per_s: float, flop_per_env_step: float, limits: dict) -> str:
    useful = env_steps_per_s * flop_per_env_step
    return (f"{label}: {useful / 1e9:6.1f} GFLOP/s useful = {useful / limits['large_flop_per_s']:5.1%} of the "
            f"large-matmul rate ({limits['large_flop_per_s'] / 1e9:.0f} GFLOP/s), "
            f"{useful / limits['layer_flop_per_s']:5.1%} of the rate at the learner's layer shapes "
            f"({limits['layer_flop_per_s'] / 1e9:.0f} GFLOP/s)")
