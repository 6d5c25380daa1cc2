"""Where a population's runs are computed: the devices (``select_devices``), how a device computes its share
(``resolve_batching``, ``resolve_block``), how the population is padded and split (``Layout``), and the
population-wide form of a one-run function (``map_runs``)."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
from jax.sharding import Mesh, PartitionSpec

from ..core.config import ConfigError

if TYPE_CHECKING:
    from .config import TrainConfig


def select_devices(cfg: "TrainConfig") -> list:
    if cfg.device == "gpu":
        try:
            devices = jax.devices("gpu")
        except RuntimeError:
            raise ConfigError("device: got 'gpu' but JAX finds no GPU; expected 'cpu' or 'auto' "
                              "(install a CUDA build of jax to use a GPU)") from None
    elif cfg.device == "cpu":
        devices = jax.devices("cpu")
    else:
        devices = jax.devices()
    if devices[0].platform == "cpu" and cfg.cpu_devices is not None:
        devices = devices[:cfg.cpu_devices]
    return devices


def resolve_batching(cfg: "TrainConfig", algo, platform: str) -> str:
    """``cfg.batching`` with ``auto`` decided: vmap off the CPU; on a CPU blocks for learners without matrix
    products (tables) and loop for networks (benchmarks/README.md, "Blocks": blocks of 8 keep tables at vmap's
    speed for the paper's populations; looped, MLP populations train 1.2-1.9x faster than vmap-ped)."""
    if cfg.batching != "auto":
        return cfg.batching
    if platform != "cpu":
        return "vmap"
    return "blocks" if algo.matmul_free else "loop"


#: runs per block for ``batching: blocks`` when ``block_size`` is null (benchmarks/README.md, "Blocks")
DEFAULT_BLOCK = 8


def resolve_block(cfg: "TrainConfig", batching: str) -> int:
    """Runs computed together in one block: 1 for ``loop``, ``block_size`` (default ``DEFAULT_BLOCK``) for
    ``blocks``; unused (1) for ``vmap``."""
    if batching == "blocks":
        return cfg.block_size or DEFAULT_BLOCK
    return 1


def map_runs(fn, batching: str, mesh: Mesh, in_axes: tuple, initial=None, block: int = 1):
    """``fn`` (one run's arguments -> one run's outputs) over a population sharded along ``mesh``'s "pop"
    axis; arguments with ``in_axes`` 0 carry the run axis, ``None`` ones are shared. Returns ``g(*args,
    n_local)``: ``n_local`` [devices] says how many of each device's runs are real (see ``Trainer``).

    * ``vmap``: one program batched over all of a device's runs (``n_local`` unused).
    * ``loop`` / ``blocks``: on each device, ``fn`` batched over a block of exactly ``block`` runs (``loop``:
      one), one block after another up to the block holding its last real run; each device's share is a
      whole number of blocks. The outputs start as ``initial(*args)`` (default zeros), which blocks of
      padding copies keep. Every run is computed by the same program of the same shape whatever the
      population (and its lanes round alike on XLA's default emitters: ``layout`` says what is built in and
      what is tested); the trip count is a runtime value, so XLA never inlines a one-block loop into a
      differently fused program.
    """
    if batching == "vmap":
        batched = jax.vmap(fn, in_axes=in_axes)
        return lambda *args_and_n: batched(*args_and_n[:-1])
    run_axis_args = lambda args: [a for a, ax in zip(args, in_axes) if ax == 0]   # noqa: E731
    one_block = jax.vmap(fn, in_axes=in_axes) if block > 1 else fn

    def local(*args_and_n):
        *args, n_local = args_and_n
        size = jax.tree_util.tree_leaves(run_axis_args(args))[0].shape[0]

        def take(x, i):
            if block == 1:
                return x[i]
            return jax.lax.dynamic_slice_in_dim(x, i * block, block)

        def blockwise(i):
            return one_block(*[jax.tree_util.tree_map(lambda x: take(x, i), a) if ax == 0 else a
                               for a, ax in zip(args, in_axes)])
        if initial is None:
            outs = jax.tree_util.tree_map(
                lambda sd: jnp.zeros((size,) + sd.shape[1 if block > 1 else 0:], sd.dtype),
                jax.eval_shape(blockwise, 0))
        else:
            outs = initial(*args)

        def put(o, r, i):
            if block == 1:
                return o.at[i].set(r)
            return jax.lax.dynamic_update_slice_in_dim(o, r, i * block, 0)

        def body(i, outs):
            return jax.tree_util.tree_map(lambda o, r: put(o, r, i), outs, blockwise(i))
        n_blocks = (n_local[0] + block - 1) // block
        return jax.lax.fori_loop(0, n_blocks, body, outs)

    pop, shared = PartitionSpec("pop"), PartitionSpec()
    return jax.shard_map(local, mesh=mesh, in_specs=tuple(pop if ax == 0 else shared for ax in in_axes) + (pop,),
                         out_specs=pop, check_vma=False)




@dataclasses.dataclass
class Layout:
    """A population split over devices: ``padded`` slots (the runs, then copies of the last one), ``share``
    slots per device, ``real[d]`` of device d's slots holding real runs."""
    batching: str
    block: int
    devices: list
    share: int
    padded: int
    real: list[int]


def layout(n_runs: int, devices: list, batching: str, block: int, matmul_free: bool) -> Layout:
    """Split ``n_runs`` over ``devices``, padding the population with copies of its last run to equal shares of
    whole blocks.

    A run's numbers must never depend on the population it is part of. What is built in, and what is checked:

    * **built in** (whatever the compiler): in blocks (``loop`` is blocks of one) every run is computed by the
      same program of the same shape whatever the population, and blocks of padding copies are skipped; the
      program's shape and trip count never depend on the population.
    * **checked, not built in**: that the same program gives a run the same bits wherever in a block it sits
      (a vectorised lane of a block is not bound to round as another lane does). This holds on XLA's default
      (fusion) emitters, the ones users' runs compile with, and is tested on them: the tests marked
      ``product_xla`` run in README's test command under ``MEDOE_TEST_XLA=product`` (no flag added) and, in
      the default selection, through ``helpers.on_the_products_emitters``. It does not hold on XLA's older
      elemental emitters, which the rest of the default test selection compiles with for speed: there a
      tabular run's last bits can follow its lane in a block, and MLP MAPPO and Overcooked IPPO runs their
      population (measured; docs/performance.md).
    * **not claimed**: batched over a whole share (vmap), XLA compiles a batch of one run otherwise than one of
      several (a degenerate axis is dropped, reductions and products are fused and ordered otherwise): there a
      device holds at least two runs with networks, and a run's numbers can still move with its population to
      rounding."""
    min_share = 2 if batching == "vmap" and not matmul_free else block
    n_dev = min(len(devices), math.ceil(n_runs / min_share))
    share = max(math.ceil(n_runs / n_dev), min_share)
    share = math.ceil(share / block) * block
    real = [min(share, max(0, n_runs - d * share)) for d in range(n_dev)]
    return Layout(batching, block, list(devices[:n_dev]), share, share * n_dev, real)


__all__ = ["select_devices", "resolve_batching", "resolve_block", "DEFAULT_BLOCK", "map_runs", "Layout", "layout"]
