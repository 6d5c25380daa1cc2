"""Domain-of-expertise classifiers (paper section 5.1): D_i(o) = P(o comes from agent i's source task).

For every target agent i an MLP with a sigmoid output is trained with binary cross-entropy on the
observations in the target team's experience buffers: positives are the buffers of the agents trained in
i's source task (i's own included), negatives those of every other source task. The rows are split into a
training and a held-out validation part; training runs in epochs of shuffled minibatches until the
validation loss has not improved for ``patience`` epochs, and the parameters of the best epoch are kept.
All agents' classifiers train side by side (``vmap`` over agents), seeded.

The ``reference`` switches reproduce the authors' classifier (spec §4.2, C3, C4): ``split: reference``
trains on ``validation_fraction`` of the rows and validates on the rest (their inverted split), and
``max_epochs: 1`` is their single pass.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from ..core.config import param
from ..core.nets import Net, NetConfig
from ..core.optim import adam


#: hidden layer sizes of a DoE classifier's MLP unless a curriculum's ``classifier.hidden`` says otherwise
DEFAULT_HIDDEN = (128,)


@dataclasses.dataclass
class ClassifierConfig:
    hidden: list[int] = param(list(DEFAULT_HIDDEN), doc="hidden layer sizes of each agent's MLP")
    lr: float = param(0.01, gt=0, doc="Adam learning rate")
    adam_eps: float = param(1e-8, gt=0, doc="Adam epsilon")
    batch_size: int = param(512, ge=1, doc="minibatch size")
    validation_fraction: float = param(0.2, gt=0, lt=1, doc="share of rows held out for validation")
    split: Literal["proper", "reference"] = param(
        "proper", doc="proper: train on the rest; reference: train on the held-out share only (C3)")
    max_epochs: int = param(100, ge=1, doc="epochs at most (reference: 1)")
    patience: int = param(5, ge=1, doc="stop after this many epochs without a better validation loss")
    min_delta: float = param(1e-4, ge=0, doc="an improvement smaller than this does not count")
    seed: int = param(0, ge=0, doc="initialisation, split and shuffling seed")


def dataset(buffers: list[np.ndarray], groups: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Rows and labels [n_agents, N]: agent i's label of a row is 1 iff the row's source is i's."""
    x = np.concatenate([np.asarray(b, np.float32) for b in buffers])
    row_group = np.concatenate([np.full(len(b), g) for b, g in zip(buffers, groups)])
    y = np.stack([(row_group == g).astype(np.float32) for g in groups])
    return x, y


#: A classifier is "at chance" when its validation accuracy closes less than this share of the gap between
#: chance (the majority class's share of the rows: 0.5 for two sources with equal buffers, 2/3 for three) and
#: 1: below 0.6 for two equal sources. MEDoE then has no domain signal to work with.
CHANCE_MARGIN = 0.2


def chance_accuracy(sizes: list[int], groups: list[int]) -> list[float]:
    """Per agent, the accuracy of always answering the majority class: its source's share of the rows
    (``sizes``: each agent's buffer rows; ``groups``: each agent's source) or one minus that."""
    total = float(sum(sizes)) or 1.0
    shares = [sum(n for n, h in zip(sizes, groups) if h == g) / total for g in groups]
    return [max(p, 1.0 - p) for p in shares]


def chance_warnings(team: str, agents: list[str], accuracy: list[float], chance: list[float] | None = None,
                    margin: float = CHANCE_MARGIN) -> list[dict]:
    """The classifiers of ``team`` at chance (see ``CHANCE_MARGIN``), one record per agent: team, agent,
    validation accuracy, chance, threshold and a one-line message. ``chance`` defaults to 0.5 per agent."""
    chance = [0.5] * len(agents) if chance is None else chance
    out = []
    for agent, acc, c in zip(agents, accuracy, chance):
        threshold = c + margin * (1.0 - c)
        if not acc >= threshold:                 # (a NaN accuracy is at chance too)
            out.append({"team": team, "agent": agent, "validation_accuracy": float(acc), "chance": float(c),
                        "threshold": float(threshold),
                        "message": f"warning: DoE classifier of team {team}, agent {agent} is at chance: "
                                   f"validation accuracy {acc:.3f} (chance {c:.3f}, warned below {threshold:.3f}); "
                                   f"its sources' observations look alike, so MEDoE has little to work with"})
    return out


def _bce(logits, y):
    return jnp.mean(jnp.maximum(logits, 0) - logits * y + jnp.log1p(jnp.exp(-jnp.abs(logits))))


def train(buffers: list[np.ndarray], groups: list[int], cfg: ClassifierConfig) -> tuple[dict, dict]:
    """Train one classifier per agent. Returns (params stacked over agents, report)."""
    x, y = dataset(buffers, groups)
    n_agents, n_rows = y.shape
    rng = np.random.default_rng(cfg.seed)
    order = rng.permutation(n_rows)
    n_held = max(1, int(round(cfg.validation_fraction * n_rows)))
    held, rest = order[:n_held], order[n_held:]
    train_idx, val_idx = (held, rest) if cfg.split == "reference" else (rest, held)
    net = Net(NetConfig(kind="mlp", hidden=list(cfg.hidden)), x.shape[1], 1)
    opt = adam(eps=cfg.adam_eps)
    params = jax.vmap(net.init)(jax.random.split(jax.random.PRNGKey(cfg.seed), n_agents))
    opt_state = opt.init(params)
    batch = min(cfg.batch_size, len(train_idx))
    n_batches = max(1, len(train_idx) // batch)
    x_tr, y_tr = jnp.asarray(x[train_idx]), jnp.asarray(y[:, train_idx])
    x_val, y_val = jnp.asarray(x[val_idx]), jnp.asarray(y[:, val_idx])
    epoch = _epoch_fn(tuple(cfg.hidden), x.shape[1], float(cfg.lr), float(cfg.adam_eps), batch, n_batches)
    metrics = _metrics_fn(tuple(cfg.hidden), x.shape[1])

    best_loss = np.full(n_agents, np.inf)
    best_params = params
    best_epoch = np.zeros(n_agents, int)
    since_best = 0
    history = []
    for e in range(cfg.max_epochs):
        params, opt_state, (val_loss, val_acc) = epoch(params, opt_state, jnp.asarray(rng.permutation(len(train_idx))),
                                                       x_tr, y_tr, x_val, y_val)
        val_loss, val_acc = np.asarray(val_loss), np.asarray(val_acc)
        history.append({"epoch": e + 1, "val_loss": val_loss.tolist(), "val_accuracy": val_acc.tolist()})
        better = val_loss < best_loss - cfg.min_delta
        if better.any():
            mask = jnp.asarray(better)
            best_params = jax.tree_util.tree_map(
                lambda new, old: jnp.where(mask.reshape((-1,) + (1,) * (new.ndim - 1)), new, old), params, best_params)
            best_loss = np.where(better, val_loss, best_loss)
            best_epoch = np.where(better, e + 1, best_epoch)
            since_best = 0
        else:
            since_best += 1
            if since_best >= cfg.patience:
                break
    tr_loss, tr_acc = metrics(best_params, x_tr, y_tr)
    val_loss, val_acc = metrics(best_params, x_val, y_val)
    report = {"rows": int(n_rows), "train_rows": int(len(train_idx)), "validation_rows": int(len(val_idx)),
              "epochs_run": len(history), "best_epoch": best_epoch.tolist(),
              "train_loss": np.asarray(tr_loss).tolist(), "train_accuracy": np.asarray(tr_acc).tolist(),
              "validation_loss": np.asarray(val_loss).tolist(), "validation_accuracy": np.asarray(val_acc).tolist(),
              "history": history}
    return jax.device_get(best_params), report


@functools.lru_cache(maxsize=None)
def _metrics_fn(hidden: tuple, obs_dim: int):
    net = Net(NetConfig(kind="mlp", hidden=list(hidden)), obs_dim, 1)

    def metrics(p, xs, ys):                       # all agents: (loss [n], accuracy [n])
        logits = jax.vmap(lambda q: net.apply(q, xs)[..., 0])(p)
        return jax.vmap(_bce)(logits, ys), jnp.mean((logits > 0) == (ys > 0.5), axis=1)
    return jax.jit(metrics)


@functools.lru_cache(maxsize=None)
def _epoch_fn(hidden: tuple, obs_dim: int, lr: float, eps: float, batch: int, n_batches: int):
    """One compiled epoch (shuffled minibatches, all agents side by side), shared by every team of a shape."""
    net = Net(NetConfig(kind="mlp", hidden=list(hidden)), obs_dim, 1)
    opt = adam(eps=eps)
    metrics = _metrics_fn(hidden, obs_dim)

    def loss_fn(p, xb, yb):                       # one agent
        return _bce(net.apply(p, xb)[..., 0], yb)

    def epoch(p, s, perm, x_tr, y_tr, x_val, y_val):
        def step(carry, idx):
            p, s = carry
            grads = jax.vmap(jax.grad(loss_fn), in_axes=(0, None, 0))(p, x_tr[idx], y_tr[:, idx])
            steps, s = opt.update(grads, s)
            return (jax.tree_util.tree_map(lambda a, b: a - lr * b, p, steps), s), None
        (p, s), _ = jax.lax.scan(step, (p, s), perm[: n_batches * batch].reshape(n_batches, batch))
        return p, s, metrics(p, x_val, y_val)
    return jax.jit(epoch)


def to_bytes(params: dict) -> bytes:
    """Classifier parameters (stacked over agents) as safetensors: ``layers/<i>/w`` and ``layers/<i>/b``."""
    from safetensors.numpy import save
    return save({f"layers/{i}/{k}": np.ascontiguousarray(layer[k]) for i, layer in enumerate(params["layers"])
                 for k in ("w", "b")})


def from_bytes(blob: bytes) -> dict:
    from safetensors.numpy import load
    flat = load(blob)
    n_layers = len({k.split("/")[1] for k in flat})
    return {"layers": [{"w": flat[f"layers/{i}/w"], "b": flat[f"layers/{i}/b"]} for i in range(n_layers)]}


def predict(params: dict, hidden: list[int], x: np.ndarray) -> np.ndarray:
    """D [n_agents, N] for observations ``x`` [N, obs_dim]."""
    net = Net(NetConfig(kind="mlp", hidden=list(hidden)), x.shape[-1], 1)
    logits = jax.vmap(lambda p: net.apply(p, jnp.asarray(x, jnp.float32))[..., 0])(params)
    return np.asarray(jax.nn.sigmoid(logits))
