"""MEDoE on one screen: how the domain-of-expertise classifier D(o) in [0, 1] modulates one PPO step (paper
section 5, Eq. 5), and Eq. 5 itself, the actor loss of every PPO run (``sample_actor_loss``: Naive STC, STC +
BP and MEDoE differ only in its coefficients), and ``Modulation``, the rule applied to one team's networks.
``ppo.PPO`` calls these; nothing else of MEDoE lives elsewhere, except the classifier itself (``algos.doe``),
the per-cell form of the loss for tables (``algos.tabular``), and what a fine-tuning run starts from
(``FineTuneStart``, below).

Every coefficient c with boost b >= 1 has a base c / sqrt(b) and is modulated per sample by its exponent::

    T_act  = T_base     * b_T ** (1 - D)      acting temperature (the actions are sampled at it)
    alpha  = alpha_base * b_alpha ** (1 - D)  entropy bonus
    kappa  = kappa_base * b_kappa ** D        behaviour-prior KL penalty (STC + BP's term)
    eps    = eps_base   * b_eps ** (1 - D)    PPO clip (the authors' code; off in the paper: b_eps = 1)

so that D = 1/2 gives the coefficient itself, an expert (D = 1) explores less and keeps closer to its prior,
and a novice (D = 0) the other way round. The learned and evaluated policy is the one at T_pol = T_base
(``policy_temperature``). The actions were sampled at T_act, so the surrogate and the critic's error are
weighted by ``importance_weight`` w = pi_old(a | o; T_pol) / pi_old(a | o; T_act), with no gradient. With every
boost 1 all of this is the identity (w = 1): Naive STC, STC + BP, MEDoE and the ablation cells are one
algorithm with different per-run boosts.

``hp`` below is a run's hyperparameters (``ppo.Hyper``): ``temperature``, ``ent_coef``, ``kl_coef``,
``clip_eps`` and the four boosts, each a scalar of that run.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal, NamedTuple

import jax
import jax.numpy as jnp

from ..core.config import ConfigError, param
from ..core.nets import Net, NetConfig, inverse
from .doe import DEFAULT_HIDDEN
from .samples import ActorTerms


@dataclasses.dataclass
class ModulationConfig:
    """MEDoE's per-sample modulation by the DoE classifier (paper section 5; all boosts 1 = off)."""
    temp_boost: float = param(1.0, ge=1, doc="b_T: act at T_base * b_T^(1-D), T_base = temperature / sqrt(b_T)")
    ent_boost: float = param(1.0, ge=1, doc="b_alpha: entropy coef alpha_base * b_alpha^(1-D)")
    kl_boost: float = param(1.0, ge=1, doc="b_kappa: behaviour-prior coef kappa_base * b_kappa^D")
    clip_boost: float = param(1.0, ge=1, doc="b_eps: PPO clip eps_base * b_eps^(1-D) (the authors' code; off)")
    importance_weights: bool = param(True, doc="weight losses by pi(a|o; T_base) / pi(a|o; T_acting)")
    behaviour_temperature: Literal["stored", "reference_linear"] = param(
        "stored", doc="T of the behaviour policy in the weights: the stored acting T, or the authors' linear "
                      "T_base * (b_T - (b_T - 1) D) (reference C5)")
    policy_temperature: Literal["base", "one"] = param(
        "base", doc="T of the learned and evaluated policy: T_base (paper) or algo.temperature (reference: 1)")


#: the per-run boosts of the rule below (b_T, b_alpha, b_kappa, b_eps): 1 everywhere is plain PPO
BOOSTS = ("temp_boost", "ent_boost", "kl_boost", "clip_boost")


class Coefficients(NamedTuple):
    """The loss's per-sample coefficients (arrays shaped like D, or scalars without a classifier)."""
    alpha: object       # entropy bonus
    kappa: object       # behaviour-prior KL penalty
    eps: object         # PPO clip


def modulated(base, boost, exponent):
    """base / sqrt(boost) * boost ** exponent: the paper's base-and-boost rule."""
    return base * inverse(jnp.sqrt(boost)) * jnp.power(boost, exponent)


def coefficients(hp, d) -> Coefficients:
    """alpha, kappa and eps for expertise ``d``."""
    return Coefficients(modulated(hp.ent_coef, hp.ent_boost, 1.0 - d), modulated(hp.kl_coef, hp.kl_boost, d),
                        modulated(hp.clip_eps, hp.clip_boost, 1.0 - d))


def acting_temperature(hp, d):
    """T_act = T_base * b_T ** (1 - D): the temperature the actions are sampled at."""
    return modulated(hp.temperature, hp.temp_boost, 1.0 - d)


def policy_temperature(hp, cfg: ModulationConfig):
    """T_pol, the temperature of the learned and evaluated policy: T_base, or with ``policy_temperature: one``
    (the authors' code) the configured temperature."""
    if cfg.policy_temperature == "one":
        return hp.temperature
    return hp.temperature * inverse(jnp.sqrt(hp.temp_boost))


def reference_behaviour_temperature(hp, d):
    """The authors' update-time temperature of the behaviour policy, T_base * (b_T + (1 - b_T) D): linear in D,
    not the acting temperature (``behaviour_temperature: reference_linear``; reference C5)."""
    return hp.temperature * inverse(jnp.sqrt(hp.temp_boost)) * (hp.temp_boost + (1 - hp.temp_boost) * d)


def importance_weight(logp_policy, logp_behaviour):
    """w = pi_old(a | o; T_pol) / pi_old(a | o; T_act), from the two log-probabilities."""
    return jnp.exp(logp_policy - logp_behaviour)


def sample_actor_loss(log_pi, action, adv, logp_old, eps, alpha, kappa=None, prior_log_pi=None, weight=None,
                      modulated: bool = False) -> ActorTerms:
    """One agent's actor loss over a batch of samples, the paper's Eq. (5) averaged over the batch:

        L(theta) = mean[ w * PPOClip(A, pi_theta(a|o), eps) ] - mean[ alpha * H(pi_theta(.|o)) ]
                   + mean[ kappa * KL(pi_theta(.|o) || pi_BP(.|o)) ]

    ``log_pi`` [B, A]: log pi_theta(.|o) at the learned policy's temperature; ``action``, ``adv`` (normalised
    advantages), ``logp_old`` (log pi_old(a|o), the ratio's denominator) [B]; ``eps``, ``alpha``, ``kappa``:
    constants, or per sample [B] under MEDoE (``modulated``: alpha_i = alpha_base b_alpha^(1 - D), kappa_i =
    kappa_base b_kappa^D, eps_i likewise); ``weight`` [B]: MEDoE's importance weights pi(a|o; T_base) /
    pi(a|o; T_i), else None (w = 1); ``prior_log_pi`` [B, A]: the frozen behaviour prior, or None (no KL term).
    Returns the three terms (``surrogate`` = -mean w PPOClip, ``ent_bonus``, ``kl_penalty``) and diagnostics."""
    logp = jnp.take_along_axis(log_pi, action[..., None], axis=-1)[..., 0]
    entropy = -jnp.sum(jnp.exp(log_pi) * log_pi, axis=-1)
    log_ratio = logp - logp_old
    ratio = jnp.exp(log_ratio)
    surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - eps, 1 + eps) * adv)
    if weight is not None:
        surrogate = weight * surrogate
    mean_entropy = entropy.mean()
    terms = ActorTerms(surrogate=-surrogate.mean(), entropy=mean_entropy, approx_kl=jnp.mean(ratio - 1 - log_ratio),
                       clip_frac=jnp.mean((jnp.abs(ratio - 1) > eps).astype(jnp.float32)),
                       ent_bonus=jnp.mean(alpha * entropy) if modulated else alpha * mean_entropy)
    if prior_log_pi is not None:
        kl = jnp.sum(jnp.exp(log_pi) * (log_pi - prior_log_pi), axis=-1)
        prior_kl = kl.mean()
        terms = terms._replace(prior_kl=prior_kl,
                               kl_penalty=jnp.mean(kappa * kl) if modulated else kappa * prior_kl)
    return terms


class Modulation:
    """The rule above applied to one team (``nets``: an ``algos.team.TeamNetworks``) with DoE classifiers of
    form ``kind``: ``"table"`` (D per state, for tabular actors) or ``"mlp"`` (an MLP per agent on the
    observation, hidden layers ``hidden``). ``ppo.PPO`` holds one for a modulated run (``PPO.modulation``)."""

    def __init__(self, nets, kind: Literal["table", "mlp"], hidden: tuple[int, ...], cfg: ModulationConfig):
        if nets.central:
            raise ConfigError("algo.name: got 'mappo' with DoE modulation; MEDoE fine-tunes with 'ippo'")
        if kind == "table" and not nets.actor.tabular:
            raise ConfigError("DoE classifiers as tables need tabular actors; use the 'mlp' form")
        self.nets, self.kind, self.cfg = nets, kind, cfg
        self.doe_net = Net(NetConfig(kind="mlp", hidden=list(hidden)), nets.env.obs_dim, 1) if kind == "mlp" else None

    def expertise(self, doe_params, actor_in):
        """D_i(o) in [0, 1] for prepared actor inputs [..., n, ...] -> [..., n]."""
        if self.kind == "table":       # doe_params["table"]: [n, D], D of every state
            return jax.vmap(lambda t, x: t[x], in_axes=(0, actor_in.ndim - 1), out_axes=-1)(
                doe_params["table"], actor_in)
        axis = self.nets._agent_axis(actor_in)
        logits = jax.vmap(self.doe_net.apply, in_axes=(0, axis), out_axes=axis)(doe_params["mlp"], actor_in)
        return jax.nn.sigmoid(logits[..., 0])

    def acting_log_policy(self, actor_params, doe_params, hp, actor_in):
        """log pi(. | o) [..., n, A] at each agent's T_act = T_base * b_T^(1 - D(o))."""
        t_act = acting_temperature(hp, self.expertise(doe_params, actor_in))
        return self.nets.log_policy_each(actor_params, actor_in, t_act)

    def importance(self, old_actor_params, samples, hp):
        """(log pi_old(a | o; T_policy), importance weight w) per sample [B, n] (``samples``: ``samples.Samples``,
        whose ``doe`` holds D of every sample)."""
        actor_in, action = samples.actor_in, samples.action
        logp_prox, _ = self.nets.action_terms(old_actor_params, actor_in, action, policy_temperature(hp, self.cfg))
        if not self.cfg.importance_weights:
            return logp_prox, jnp.ones_like(logp_prox)
        if self.cfg.behaviour_temperature == "stored":
            logp_behaviour = samples.logp
        else:   # the authors' update: T_base * (b + (1 - b) D), linear in D
            log_all = self.nets.log_policy_each(old_actor_params, actor_in,
                                                reference_behaviour_temperature(hp, samples.doe))
            logp_behaviour = jnp.take_along_axis(log_all, action[..., None], axis=-1)[..., 0]
        return logp_prox, importance_weight(logp_prox, logp_behaviour)


@dataclasses.dataclass(frozen=True)
class FineTuneStart:
    """What every run of a fine-tuning population starts from, as numpy trees with a leading run axis (in the
    population's run order): its team's ``params`` (``{"actor", "critic"}`` from the zoo), the behaviour
    ``prior`` (the same source actors, frozen: STC + BP's KL term; None: no prior), and the DoE ``classifiers`` (None when no
    arm of the stage is modulated) in the form ``classifier_form``: ``"table"`` (D per state, for tabular
    actors: ``{"table": [n, D]}``) or ``"mlp"`` (``{"mlp": params}``, hidden layers ``classifier_hidden``).

    Whether a run *is* MEDoE, STC + BP or Naive STC is its arm's per-run hyperparameters (the boosts and
    ``kl_coef``: ``curriculum.config.arm_hyper``), not these pieces: one population holds every arm."""
    params: Any
    prior: Any = None
    classifiers: Any = None
    classifier_form: Literal["table", "mlp"] | None = None
    classifier_hidden: tuple[int, ...] = DEFAULT_HIDDEN

    def __post_init__(self):
        if (self.classifiers is None) != (self.classifier_form is None):
            raise ValueError("FineTuneStart: classifiers and classifier_form go together")

    def pieces(self) -> "FineTunePieces":
        """Which pieces these runs carry, without their arrays (what ``make_algo`` builds ``PPO`` for)."""
        return FineTunePieces(self.prior is not None, self.classifier_form, tuple(self.classifier_hidden))

    def algo_options(self) -> dict:
        """``PPO``'s fine-tuning arguments for runs carrying these pieces (``pieces`` by name)."""
        return self.pieces()._asdict()

    def state_tree(self) -> dict:
        """The pieces in the layout of a run's state and checkpoints: every run's ``protocol.RunStart``,
        ``{"params", "frozen": {"prior", "doe"}}``, each leaf with a leading run axis (``frozen`` is the state
        field that carries them; its keys are on disk in every checkpoint)."""
        frozen = {} if self.prior is None else {"prior": self.prior}
        if self.classifiers is not None:
            frozen["doe"] = self.classifiers
        return {"params": self.params, "frozen": frozen}


class FineTunePieces(NamedTuple):
    """Which fine-tuning pieces a population's runs carry, without their arrays (``FineTuneStart.pieces``; or
    what an analysis of a fine-tuned run rebuilds its algorithm with): a behaviour ``prior``, and DoE
    classifiers of form ``doe`` (None: none) with hidden layers ``doe_hidden``. ``PPO``'s keyword arguments."""
    prior: bool = False
    doe: Literal["table", "mlp"] | None = None
    doe_hidden: tuple[int, ...] = DEFAULT_HIDDEN


def classifier_form(actor_kind: str) -> Literal["table", "mlp"]:
    """The DoE classifiers' form for actors of ``actor_kind``: tables for tabular actors (D is then a function
    of the state, which the per-cell loss needs), MLPs otherwise."""
    return "table" if actor_kind == "tabular" else "mlp"
