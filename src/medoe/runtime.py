"""Process-wide JAX settings medoe relies on.

* One XLA host device per CPU core (set in ``medoe/__init__``, before JAX starts its CPU backend), so the
  runner can split a population across cores.
* A persistent compilation cache, so running a config again skips XLA's compile (several seconds per
  program on a small CPU). ``MEDOE_CACHE_DIR`` chooses the folder (default ``~/.cache/medoe/xla``);
  ``MEDOE_CACHE_DIR=off`` disables it. A cache folder the user already gave JAX is left alone.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

_done = False


def setup_jax() -> None:
    global _done
    if _done:
        return
    _done = True
    choice = os.environ.get("MEDOE_CACHE_DIR", "")
    if choice.lower() in ("off", "0", "none", "false"):
        return
    if jax.config.jax_compilation_cache_dir:
        return
    folder = Path(choice) if choice else Path.home() / ".cache" / "medoe" / "xla"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
