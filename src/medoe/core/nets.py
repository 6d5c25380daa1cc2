"""Actor and critic networks as pure functions of parameter pytrees.

* ``tabular``: a table of logits (actor) or values (critic) per state, zero-initialised, for one-hot
  inputs. ``x @ w`` with a one-hot ``x`` is the row of the state, so we look the row up instead: on the
  CPU a matmul batched over runs and agents becomes many tiny GEMMs, a gather stays one loop, and its
  gradient is one scatter-add. Policy terms (log-softmax, entropy) are computed once per table row and
  then gathered, which is exact and cheaper than per sample.
* ``mlp``: Linear -> ReLU (or tanh: ``algo.activation``) -> ... -> Linear, orthogonal initialisation (gain
  ``hidden_gain`` on hidden layers, ``output_gain`` on the last), zero biases; or (``init: torch``)
  torch.nn.Linear's default uniform initialisation of weights and biases.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import jax
import jax.numpy as jnp

from .config import ConfigError, param


@dataclasses.dataclass
class NetConfig:
    kind: Literal["tabular", "mlp"] = param("tabular", doc="tabular (one-hot inputs) or mlp")
    hidden: list[int] = param([64, 64], doc="mlp hidden layer sizes")
    hidden_gain: float = param(1.0, gt=0, doc="orthogonal init gain of hidden layers")
    output_gain: float = param(1.0, gt=0, doc="orthogonal init gain of the output layer")
    init: Literal["orthogonal", "torch"] = param(
        "orthogonal", doc="mlp weights: orthogonal with the gains above, zero biases; or torch.nn.Linear's "
                          "default, weights and biases U(-1/sqrt(fan_in), 1/sqrt(fan_in)) (what EPyMARL's QMIX has)")

    def validate(self, path: str) -> None:
        if any(h < 1 for h in self.hidden):
            raise ConfigError(f"{path}.hidden: got {self.hidden!r}; expected positive layer sizes")


def inverse(x):
    """``1 / x`` for scaling by it. Dividing by a per-run scalar lets XLA choose, shape by shape, between a
    division and a multiplication by the reciprocal, which round differently; multiplying by an explicit
    reciprocal keeps a run's numbers independent of its population's size."""
    return 1.0 / x


def one_hot_index(x: jax.Array) -> jax.Array:
    """The index of the 1 in each one-hot row of ``x`` [..., D] (int32)."""
    return jnp.sum(jnp.where(x > 0.5, jnp.arange(x.shape[-1], dtype=jnp.int32), 0), axis=-1)


def _householder_q(a: jax.Array) -> jax.Array:
    """Q of the QR decomposition of a tall matrix ``a`` [n, m] (n >= m), signs fixed so that diag(R) > 0.

    Written with matrix products only: XLA's CPU QR (LAPACK through a custom call) runs its batch on the
    intra-op thread pool and can deadlock when two such calls wait on a two-thread pool.
    """
    n, m = a.shape
    rows = jnp.arange(n)

    def reflect(k, carry):
        r, q = carry
        x = jnp.where(rows >= k, r[:, k], 0.0)
        norm = jnp.sqrt(jnp.sum(x * x))
        alpha = jnp.where(x[k] >= 0, -norm, norm)
        v = x - alpha * (rows == k)
        v = v * inverse(jnp.maximum(jnp.sqrt(jnp.sum(v * v)), 1e-30))
        r = r - 2.0 * v[:, None] * (v @ r)[None, :]
        q = q - 2.0 * (q @ v)[:, None] * v[None, :]
        return r, q

    r, q = jax.lax.fori_loop(0, m, reflect, (a, jnp.eye(n, dtype=a.dtype)))
    return q[:, :m] * jnp.where(jnp.diagonal(r)[:m] < 0, -1.0, 1.0)


def orthogonal(key: jax.Array, shape: tuple[int, int], gain: float) -> jax.Array:
    """A random matrix with orthonormal rows or columns (whichever are fewer), times ``gain``."""
    n_in, n_out = shape
    tall = jax.random.normal(key, (max(n_in, n_out), min(n_in, n_out)), jnp.float32)
    q = _householder_q(tall)
    return gain * (q if n_in >= n_out else q.T)


#: the hidden layers' nonlinearity by name (``algo.activation``)
ACTIVATIONS = {"relu": jax.nn.relu, "tanh": jnp.tanh}
Activation = Literal["relu", "tanh"]


class Net:
    """One network: ``init(key) -> params``, ``apply(params, x) -> [..., out_dim]`` and the policy terms."""

    def __init__(self, cfg: NetConfig, in_dim: int, out_dim: int, activation: Activation = "relu"):
        self.cfg, self.in_dim, self.out_dim = cfg, in_dim, out_dim
        self.activation = ACTIVATIONS[activation]
        self.tabular = cfg.kind == "tabular"
        #: dimensions of one prepared input: a state index (0) or a vector (1)
        self.input_ndim = 0 if self.tabular else 1
        self.sizes = [in_dim, *cfg.hidden, out_dim] if not self.tabular else [in_dim, out_dim]

    def init(self, key: jax.Array) -> dict:
        if self.tabular:   # stored output-major, [out_dim, in_dim]: reductions over actions are across rows
            return {"w": jnp.zeros((self.out_dim, self.in_dim), jnp.float32)}
        layers = []
        if self.cfg.init == "torch":     # one draw for the whole network: each PRNG call is a lot of program
            shapes = [s for n_in, n_out in zip(self.sizes[:-1], self.sizes[1:]) for s in ((n_in, n_out), (n_out,))]
            flat = jax.random.uniform(key, (sum(math.prod(s) for s in shapes),), jnp.float32, -1.0, 1.0)
            offset = 0
            for n_in, n_out in zip(self.sizes[:-1], self.sizes[1:]):
                bound = 1.0 / float(n_in) ** 0.5
                w = flat[offset:offset + n_in * n_out].reshape(n_in, n_out) * bound
                offset += n_in * n_out
                layers.append({"w": w, "b": flat[offset:offset + n_out] * bound})
                offset += n_out
            return {"layers": layers}
        keys = jax.random.split(key, len(self.sizes) - 1)
        for i, (k, n_in, n_out) in enumerate(zip(keys, self.sizes[:-1], self.sizes[1:])):
            gain = self.cfg.output_gain if i == len(self.sizes) - 2 else self.cfg.hidden_gain
            w = orthogonal(k, (n_in, n_out), gain)
            layers.append({"w": w, "b": jnp.zeros((n_out,), jnp.float32)})
        return {"layers": layers}

    def prepare(self, x: jax.Array) -> jax.Array:
        """The network's input form of observations ``x`` [..., in_dim]: the state index for a table.

        Every other method takes prepared inputs, so a batch used for many epochs is prepared once.
        """
        return one_hot_index(x) if self.tabular else x

    def apply(self, params: dict, x: jax.Array) -> jax.Array:
        """Outputs [..., out_dim] for prepared inputs ``x``."""
        if self.tabular:
            return jnp.moveaxis(params["w"][:, x], 0, -1)
        layers = params["layers"]
        for layer in layers[:-1]:
            x = self.activation(x @ layer["w"] + layer["b"])
        return x @ layers[-1]["w"] + layers[-1]["b"]

    def log_policy(self, params: dict, x: jax.Array, temperature) -> jax.Array:
        """log pi(. | x) at ``temperature`` for prepared inputs: [..., A]."""
        if self.tabular:
            return jnp.moveaxis(self.table_log_policy(params, temperature)[:, x], 0, -1)
        return jax.nn.log_softmax(self.apply(params, x) * inverse(temperature), axis=-1)

    def table_log_policy(self, params: dict, temperature) -> jax.Array:
        """Tabular actors: log pi(a | s) for every action and state, [A, D]."""
        return jax.nn.log_softmax(params["w"] * inverse(temperature), axis=0)

    def action_terms(self, params: dict, x: jax.Array, action: jax.Array, temperature):
        """(log pi(action | x), entropy of pi(. | x)) at ``temperature`` for prepared inputs, each [...]."""
        log_all = self.log_policy(params, x, temperature)
        logp = jnp.take_along_axis(log_all, action[..., None], axis=-1)[..., 0]
        return logp, -jnp.sum(jnp.exp(log_all) * log_all, axis=-1)
