"""What PPO's update passes between its pieces, typed: one update's ``Samples``, the ``Batch`` a loss reads
(per-sample arrays, or per-cell sums for tabular networks) and the actor loss's ``ActorTerms``.

Every field is optional (None: not carried; a None field holds no arrays, so ``jax.vmap``, ``lax.scan`` and
``tree_map`` pass over it), and the fields are in alphabetical order: a pytree's leaves are then in the order
a dict with the same keys flattens to, so the compiled update is the one the dicts gave.
"""

from __future__ import annotations

from typing import Any, NamedTuple


class Samples(NamedTuple):
    """One update's samples, [T, E, ...] from the rollout and then [B, ...] flattened."""
    action: Any = None          # [B, n]
    actor_in: Any = None        # [B, n, ...] the actors' prepared inputs
    adv: Any = None             # [B, n] advantages (normalised per batch, unless per minibatch)
    critic_in: Any = None       # [B, C, ...] the critics' inputs
    doe: Any = None             # MEDoE: D_i(o) of every sample [B, n]
    logp: Any = None            # [B, n] log pi_old(a | o) (MEDoE: at the learned policy's temperature)
    old_values: Any = None      # clip_value: the critics' values before the update [B, C]
    prior_log_pi: Any = None    # the behaviour prior's log pi(. | o) [B, n, A] (per-sample actors)
    returns: Any = None         # [B, C] the critics' targets
    weight: Any = None          # MEDoE: importance weights [B, n]


class ActorSamples(NamedTuple):
    """What a per-sample actor loss reads of a batch."""
    action: Any = None
    actor_in: Any = None
    adv: Any = None
    doe: Any = None
    logp: Any = None
    prior_log_pi: Any = None
    weight: Any = None


class ActorCells(NamedTuple):
    """A tabular actor's per-cell sums of a batch, per agent [n, A, D] (``tabular.actor_cells``)."""
    adv_neg: Any = None         # summed negative (importance-weighted) advantages
    adv_pos: Any = None         # summed positive ones
    count: Any = None           # samples per (action, state)
    doe: Any = None             # MEDoE: D of every state [n, D]
    old_log_pi: Any = None      # log pi_old of every cell
    prior_log_pi: Any = None    # the behaviour prior's log pi of every cell


class CriticSamples(NamedTuple):
    """What a per-sample critic loss reads of a batch."""
    critic_in: Any = None
    old_values: Any = None
    returns: Any = None
    weight: Any = None


class CriticCells(NamedTuple):
    """A tabular critic's per-state sums of a batch, per critic [C, D] (``tabular.critic_cells``)."""
    count: Any = None
    sum: Any = None
    sum_sq: Any = None


class Batch(NamedTuple):
    """What the update's loss reads: the actors' part and the critics' part."""
    actor: Any = None           # ActorSamples or ActorCells
    critic: Any = None          # CriticSamples or CriticCells


class ActorTerms(NamedTuple):
    """One agent's actor loss terms (``surrogate`` = -mean w PPOClip, ``ent_bonus``, ``kl_penalty``) and
    diagnostics (mean entropy, mean KL to the prior, approximate KL to the old policy, clip fraction)."""
    approx_kl: Any = None
    clip_frac: Any = None
    ent_bonus: Any = None
    entropy: Any = None
    kl_penalty: Any = None      # with a behaviour prior
    prior_kl: Any = None        # with a behaviour prior
    surrogate: Any = None


__all__ = ["Samples", "ActorSamples", "ActorCells", "CriticSamples", "CriticCells", "Batch", "ActorTerms"]
