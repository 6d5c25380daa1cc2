"""What every bench shares: the shipped configs' folder and the timing of a compiled loop (``raw_env_rate``,
``best_rate``). Below ``bench`` and ``bench_overcooked``, which both import it."""

from __future__ import annotations

import time
from pathlib import Path

import jax

from ..core.config import ConfigError
from ..envs.base import batch_reset, batch_step

CONFIGS = Path(__file__).resolve().parents[3] / "configs"


def _config_path(name: str) -> Path:
    path = CONFIGS / name
    if not path.is_file():
        raise ConfigError(f"benchmark config {path} not found: run the benchmarks from a clone of the repository")
    return path


def raw_env_rate(env, n_envs: int, n_steps: int = 2000, repeats: int = 1, with_obs: bool = False) -> float:
    """Env-steps/s of stepping ``n_envs`` environments with uniformly random actions (auto-reset on): compiled
    once, the best of ``repeats`` timed calls; with ``with_obs`` the observations are summed into the carry,
    so they are computed too."""
    return best_rate(random_loop(env, n_envs, n_steps, with_obs), n_envs * n_steps, repeats)


def random_loop(env, n_envs: int, n_steps: int, with_obs: bool = False):
    """``run(key)``: ``n_steps`` steps of ``n_envs`` environments with uniformly random actions in a
    ``lax.scan`` (auto-reset on), returning the sum of the rewards (and, ``with_obs``, the observations)."""
    def run(key):
        obs, state = batch_reset(env, jax.random.split(key, n_envs))

        def body(carry, k):
            state, total = carry
            k_act, k_env = jax.random.split(k)
            actions = jax.random.randint(k_act, (n_envs, env.n_agents), 0, env.n_actions)
            obs, state, reward, _, _ = batch_step(env, jax.random.split(k_env, n_envs), state, actions)
            return (state, total + reward.sum() + (obs.sum() if with_obs else 0.0)), None
        (_, total), _ = jax.lax.scan(body, (state, 0.0), jax.random.split(key, n_steps))
        return total
    return run


def best_rate(run, n_items: int, repeats: int = 1) -> float:
    """``n_items`` / the best wall time of ``repeats`` calls of ``run(key)``, compiled and warmed up first."""
    fn = jax.jit(run).lower(jax.random.PRNGKey(0)).compile()
    jax.block_until_ready(fn(jax.random.PRNGKey(0)))
    best = float("inf")
    for r in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(jax.random.PRNGKey(r + 1)))
        best = min(best, time.perf_counter() - t0)
    return n_items / best
