"""Adam as an optax ``GradientTransformation`` whose results do not depend on how many runs share a program.

``optax.scale_by_adam`` computes its bias corrections as ``b ** count``: a transcendental of one scalar per
run. XLA vectorises it over the runs of a population, and a vector ``pow`` is not bit-identical to a scalar
one, so a run's parameters would depend (by an ulp, then by chaos) on the population's size. Here the powers
are kept in the state and updated by one multiplication per step, which IEEE arithmetic rounds the same way
in any vector width. Otherwise this is Adam exactly: m / (sqrt(v) + eps) with bias-corrected moments.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax


class AdamState(NamedTuple):
    b1_power: jax.Array      # b1 ** t
    b2_power: jax.Array      # b2 ** t
    mu: optax.Params
    nu: optax.Params


def adam(eps: float = 1e-8, b1: float = 0.9, b2: float = 0.999) -> optax.GradientTransformation:
    """Adam's step directions (multiply by -learning_rate to apply)."""

    def init(params):
        zeros = jax.tree_util.tree_map(jnp.zeros_like, params)
        return AdamState(jnp.float32(1.0), jnp.float32(1.0), zeros, jax.tree_util.tree_map(jnp.zeros_like, params))

    def update(grads, state, params=None):
        del params
        mu = jax.tree_util.tree_map(lambda m, g: b1 * m + (1 - b1) * g, state.mu, grads)
        nu = jax.tree_util.tree_map(lambda v, g: b2 * v + (1 - b2) * g * g, state.nu, grads)
        b1_power, b2_power = state.b1_power * b1, state.b2_power * b2
        # Explicit reciprocals: XLA would rewrite ``x / broadcast(c)`` as ``x * broadcast(1 / c)`` in some
        # shapes and not others; written this way every shape rounds alike.
        c1, c2 = 1.0 / (1.0 - b1_power), 1.0 / (1.0 - b2_power)
        steps = jax.tree_util.tree_map(lambda m, v: (m * c1) / (jnp.sqrt(v * c2) + eps), mu, nu)
        return steps, AdamState(b1_power, b2_power, mu, nu)

    return optax.GradientTransformation(init, update)
