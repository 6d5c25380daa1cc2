"""PPO's losses for tabular networks, from per-cell sums of a batch: an optimisation of ``medoe.sample_actor_loss``
and the critic's squared error, exactly equal to them (``tests/test_ppo.py`` compares the two forms).

For a tabular actor, all samples of one (state, action) cell share their probability ratio r, and the clipped
surrogate is linear in the advantage once its sign is fixed: min(r A, clip(r) A) = A min(r, 1+eps) for A >= 0
and A max(r, 1-eps) for A < 0. So a batch reduces to per-cell sums (of positive and of negative advantages,
and counts), built once per update (``actor_cells``), and every epoch works on [A, D] tables instead of the
batch (``cell_actor_loss``). Likewise a tabular critic's sum_i (G_i - V_s)^2 = sum_s (n_s V_s^2 - 2 V_s sum G
+ sum G^2) (``critic_cells``, ``cell_critic_loss``). Importance weights w > 0 keep the sign, so they fold into
those sums (w A, w, w G, w G^2); with tabular actors D, and so every modulated coefficient, is a function of
the state.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .samples import ActorCells, ActorTerms, CriticCells


def actor_cells(actor, old_actor_params, actor_in, action, adv, weight, t_policy, param_axis=0) -> ActorCells:
    """Per agent, the per-cell sums of a batch for ``cell_actor_loss``: ``adv_pos`` / ``adv_neg`` (summed
    positive / negative, importance-weighted advantages), ``count`` and ``old_log_pi`` (log pi_old at
    ``t_policy``), each [n, A, D]. ``actor_in`` (state indices), ``action``, ``adv``, ``weight`` (or None):
    [B, n]; ``actor``: the tabular ``Net``, ``old_actor_params`` stacked over agents (``param_axis`` 0) or one
    table for all (None)."""
    def cells(params, state, act, a, w):
        zeros = jnp.zeros((actor.out_dim, actor.in_dim))
        wa = a if w is None else w * a
        return ActorCells(adv_pos=zeros.at[act, state].add(jnp.maximum(wa, 0.0)),
                          adv_neg=zeros.at[act, state].add(jnp.minimum(wa, 0.0)),
                          count=zeros.at[act, state].add(1.0),
                          old_log_pi=actor.table_log_policy(params, t_policy))
    return jax.vmap(cells, in_axes=(param_axis, 1, 1, 1, None if weight is None else 1))(
        old_actor_params, actor_in, action, adv, weight)


def cell_actor_loss(log_table, cells: ActorCells, eps, alpha, kappa=None, modulated: bool = False,
                    batch_size=1) -> ActorTerms:
    """``sample_actor_loss`` for a tabular actor, from per-cell sums of the batch (exactly equal; an
    optimisation): all samples of one (state, action) cell share their probability ratio r, and the clipped
    surrogate is linear in the advantage once its sign is fixed, min(r A, clip(r) A) = A min(r, 1 + eps) for
    A >= 0 and A max(r, 1 - eps) for A < 0; entropy and KL depend on the state alone. ``log_table`` [A, D]:
    log pi_theta(a|s) of every cell; ``cells``: ``adv_pos`` / ``adv_neg`` (summed positive / negative weighted
    advantages), ``count`` [A, D], ``old_log_pi`` [A, D], and ``prior_log_pi`` [A, D] with a behaviour prior;
    ``alpha``, ``kappa``, ``eps``: constants, or per state [D] under MEDoE (D(o) is a function of the state)."""
    log_ratio = jnp.where(cells.count > 0, log_table - cells.old_log_pi, 0.0)
    ratio = jnp.exp(log_ratio)
    surrogate = jnp.minimum(ratio, 1 + eps) * cells.adv_pos + jnp.maximum(ratio, 1 - eps) * cells.adv_neg
    visits = cells.count.sum(axis=0)                                                     # [D]
    entropy = -jnp.sum(jnp.exp(log_table) * log_table, axis=0)                           # [D]
    mean_entropy = jnp.sum(visits * entropy) / batch_size
    terms = ActorTerms(surrogate=-jnp.sum(surrogate) / batch_size, entropy=mean_entropy,
                       approx_kl=jnp.sum(cells.count * (ratio - 1 - log_ratio)) / batch_size,
                       clip_frac=jnp.sum(cells.count * (jnp.abs(ratio - 1) > eps)) / batch_size,
                       ent_bonus=(jnp.sum(visits * alpha * entropy) / batch_size if modulated
                                  else alpha * mean_entropy))
    if kappa is not None:
        kl = jnp.sum(jnp.exp(log_table) * (log_table - cells.prior_log_pi), axis=0)      # [D]
        prior_kl = jnp.sum(visits * kl) / batch_size
        terms = terms._replace(prior_kl=prior_kl, kl_penalty=jnp.sum(visits * kappa * kl) / batch_size if modulated
                               else kappa * prior_kl)
    return terms


def critic_cells(critic, critic_in, returns, weight=None) -> CriticCells:
    """Per critic, the per-state sums of a batch: ``count``, ``sum`` and ``sum_sq`` of the (weighted) returns,
    each [C, D]."""
    def cells(state, g, w):
        zeros = jnp.zeros((critic.in_dim,))
        if w is None:
            return CriticCells(count=zeros.at[state].add(1.0), sum=zeros.at[state].add(g),
                               sum_sq=zeros.at[state].add(g * g))
        return CriticCells(count=zeros.at[state].add(w), sum=zeros.at[state].add(w * g),
                           sum_sq=zeros.at[state].add(w * g * g))
    return jax.vmap(cells, in_axes=(1, 1, None if weight is None else 1))(critic_in, returns, weight)


def cell_critic_loss(params, cells: CriticCells, batch_size) -> jax.Array:
    """One tabular critic's mean (weighted) squared error from its per-state sums."""
    v = params["w"][0]
    return jnp.sum(cells.count * v * v - 2 * v * cells.sum + cells.sum_sq) / batch_size


__all__ = ["actor_cells", "cell_actor_loss", "critic_cells", "cell_critic_loss"]
