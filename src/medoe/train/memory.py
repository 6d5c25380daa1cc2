"""The memory guard: before compiling, a population's peak memory estimated from its shapes, and a refusal in
one line when it would not fit in the memory available.

The estimate, in bytes (``Estimate``):

* **this process now** (its resident memory when the guard runs: Python, JAX, the environment, the tables);
* **XLA's compilation and first runs** (``COMPILE_BYTES``, a constant: the compiler's working memory, the
  runtime's thread pools and buffers, the evaluation program);
* **the runs' state** x ``STATE_COPIES``: every array a run carries from update to update (parameters, optimiser
  state, the environments' states and observations, the experience reservoir, QMIX's replay buffer), exactly,
  from ``jax.eval_shape`` of the algorithm's ``init`` (nothing is allocated); held on the device, the update's
  new copy beside the old one, the host copy of a checkpoint and its serialisation (for a fine-tuning stage, its
  start tables built once more on the host);
* **one update's temporaries** per run computed at a time (all of them under ``vmap``, ``block_size`` under
  ``blocks``, one under ``loop``), x ``TEMPORARY_FACTOR``, as the algorithm counts them
  (``Algorithm.update_temporaries``): PPO's rollout (``n_envs x n_steps`` transitions of
  every agent: observation, action, log-probability, value, reward, done, advantage, return) and its networks'
  activations and their gradients over a minibatch; QMIX's sampled episodes and the agent network's activations
  over them.

The three constants are measured (``benchmarks/memory_estimate.py``: peak resident memory of eight populations,
every env with each of its algorithms, the paper's networks, QMIX's replay rings, a checkpoint each; 2-core
x86-64, JAX 0.10): with them the estimate lies between 1.1x and 1.8x of every measured peak. Before, with 400 MB,
2.5 copies and the temporaries counted once, it was 0.65x to 0.99x of the peaks of every population with a
network (football's IPPO 0.65x), and the 4v4 QMIX study the guard passed was killed by the kernel at 22 GB.

``check`` refuses a population whose estimate exceeds the memory available (``available_bytes``: the host's
MemAvailable, or a GPU's free memory), naming the estimate, what is available and the largest ``seeds`` that
fits; ``memory_guard: false`` (``--force``) runs it anyway, unless it exceeds the machine's whole memory and
swap. ``benchmarks/memory_estimate.py`` and a slow test
set the estimate beside the measured peak resident memory of three populations.
"""

from __future__ import annotations

import dataclasses
import os

import jax
import numpy as np

from ..core.config import ConfigError

#: the compiler's working memory and what the runtime holds once the programs have run (measured: a tabular
#: Chainball population with no state to speak of peaks at 0.53 GB, of which 0.25 GB is the process before it)
COMPILE_BYTES = 700 * 2**20
#: copies of the runs' state at the peak: on the device, the update's new copy beside it, the host copy of a
#: checkpoint and its serialisation (measured: QMIX's replay rings, which dominate their populations' state,
#: peak at 3.3-3.6 copies beside the other pieces)
STATE_COPIES = 4.0
#: the measured peak beside the shapes' count of one update's temporaries (football's IPPO: 1.6x; XLA's own
#: count of its temporaries is below the shapes' count, the rest is the runtime's working buffers)
TEMPORARY_FACTOR = 1.9
#: bytes of activations (and their gradients, and ReLU masks) per hidden unit and sample in an update
ACTIVATION_BYTES = 4 * 4


@dataclasses.dataclass(frozen=True)
class Estimate:
    """A population's estimated peak memory, its pieces in bytes."""
    process: int                  # this process when the guard runs
    compile: int
    state_per_run: int            # one run's carried arrays (eval_shape of init)
    temporaries_per_run: int      # one update of one run
    runs: int                     # the population's runs (padded to the device layout)
    concurrent: int               # runs whose temporaries are live at once (vmap: all; blocks; loop: 1)

    @property
    def total(self) -> int:
        return int(self.process + self.compile + STATE_COPIES * self.state_per_run * self.runs
                   + TEMPORARY_FACTOR * self.temporaries_per_run * self.concurrent)

    def largest_runs(self, available: int) -> int:
        """The most runs whose estimate fits in ``available`` bytes (0: not even one)."""
        fixed = self.process + self.compile
        temporaries = TEMPORARY_FACTOR * self.temporaries_per_run
        per_run = STATE_COPIES * self.state_per_run + (temporaries if self.concurrent == self.runs else 0)
        live = 0 if self.concurrent == self.runs else temporaries * self.concurrent
        room = available - fixed - live
        return max(0, int(room // per_run)) if per_run > 0 else self.runs


def tree_bytes(tree) -> int:
    return int(sum(np.prod(x.shape, dtype=np.int64) * np.dtype(x.dtype).itemsize
                   for x in jax.tree_util.tree_leaves(tree)))


def resident_bytes() -> int:
    """This process's resident memory now (Linux: /proc/self/statm; elsewhere 0)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def available_bytes(platform: str = "cpu") -> int | None:
    """Memory a population may take: a GPU's free memory (JAX's ``memory_stats``), else the host's MemAvailable
    (Linux), else free physical pages; None when unknown."""
    if platform != "cpu":
        try:
            stats = jax.devices(platform)[0].memory_stats() or {}
            if "bytes_limit" in stats:
                return int(stats["bytes_limit"] - stats.get("bytes_in_use", 0))
        except Exception:       # noqa: BLE001 - an unknown device: the guard says nothing
            return None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def update_temporaries(algo, env=None) -> int:
    """Bytes one update of one run holds beyond its state (see the module's docstring): the algorithm's own count
    (``algo.update_temporaries()``, ``algos.protocol.Temporaries``), its activations at ``ACTIVATION_BYTES``
    each. ``env`` is the algorithm's (``algo.env``; kept for callers that pass it)."""
    temporaries = algo.update_temporaries()
    return int(temporaries.array_bytes + temporaries.activations * ACTIVATION_BYTES)


def estimate(algo, env, first_start, runs: int, concurrent: int) -> Estimate:
    """The population's ``Estimate``: ``first_start`` one run's fine-tuning start (shapes) or None."""
    state = jax.eval_shape(algo.init, jax.ShapeDtypeStruct((2,), np.uint32), first_start)
    return Estimate(process=resident_bytes(), compile=COMPILE_BYTES, state_per_run=tree_bytes(state),
                    temporaries_per_run=update_temporaries(algo, env), runs=runs, concurrent=concurrent)


def _gb(b: float) -> str:
    return (f"{b / 2**30:.1f} GB" if b >= 2**30 else f"{b / 2**20:.0f} MB" if b >= 2**20 else
            f"{b / 2**10:.0f} kB")


def total_bytes() -> int | None:
    """The host's physical memory plus swap (Linux: MemTotal + SwapTotal); None when unknown."""
    try:
        with open("/proc/meminfo") as f:
            fields = {line.split(":")[0]: int(line.split()[1]) * 1024 for line in f if line.split()[1:]}
        return fields["MemTotal"] + fields.get("SwapTotal", 0)
    except (OSError, KeyError, ValueError, IndexError):
        return None


def check(est: Estimate, available: int | None, seeds: int, runs_per_seed: int, what: str,
          force: bool = False) -> None:
    """Refuse ``est`` above ``available`` (one line: the estimate, what is available, the largest ``seeds``);
    with ``force``, refuse only an estimate above the machine's whole memory and swap (``total_bytes``), which
    no run can take."""
    if force:
        whole = total_bytes()
        if whole is not None and est.total > whole:
            raise ConfigError(f"{what}: needs about {_gb(est.total)} of memory, more than this machine's "
                              f"{_gb(whole)} of memory and swap in all: refused even with --force; the largest "
                              f"seeds that fits is {est.largest_runs(available or whole) // max(1, runs_per_seed)}")
        return
    if available is None or est.total <= available:
        return
    fit = est.largest_runs(available) // max(1, runs_per_seed)
    advice = (f"the largest seeds that fits is {fit}" if fit >= 1 else
              "not even one seed fits: smaller networks, fewer envs (algo.n_envs) or a smaller experience buffer")
    each = STATE_COPIES * est.state_per_run + TEMPORARY_FACTOR * est.temporaries_per_run * est.concurrent / est.runs
    raise ConfigError(f"{what}: needs about {_gb(est.total)} of memory ({est.runs:,} runs x {_gb(each)}"
                      f" each, and {_gb(est.process + est.compile)} for this process and the compiler), but "
                      f"{_gb(available)} is available; {advice}, or pass --force (memory_guard=false) to run it "
                      f"anyway")


__all__ = ["COMPILE_BYTES", "STATE_COPIES", "TEMPORARY_FACTOR", "Estimate", "available_bytes", "check", "estimate",
           "resident_bytes", "total_bytes", "tree_bytes", "update_temporaries"]
