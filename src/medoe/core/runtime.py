"""Process-wide JAX settings medoe relies on.

* One XLA host device per CPU core (set in ``medoe/__init__``, before JAX starts its CPU backend), so the
  runner can split a population across cores.
* A persistent compilation cache, so running a config again skips XLA's compile (several seconds per
  program on a small CPU). ``MEDOE_CACHE_DIR`` chooses the folder (default ``~/.cache/medoe/xla``);
  ``MEDOE_CACHE_DIR=off`` disables it. A cache folder the user already gave JAX is left alone; programs that
  compiled in under 0.5 s are not kept unless ``JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS`` says otherwise.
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
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in os.environ:     # the user's threshold wins
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


_machine: dict | None = None


def machine_info() -> dict:
    """What computed a result, for every run's ``summary.json``: the CPU (``lscpu``'s model name and its
    widest vector extension) and the JAX / jaxlib versions (the trainer adds its device and batching). Numbers are identical
    only for the same config and seed on the same kind of machine."""
    global _machine
    if _machine is None:
        import platform
        import subprocess
        model, isa = platform.processor() or platform.machine(), "unknown"
        try:
            text = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
            fields = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)
            model = fields.get("Model name", model).strip() or model
            flags = fields.get("Flags", "").split()
            isa = ("avx512f" if "avx512f" in flags else "avx2" if "avx2" in flags else
                   "sse4_2" if "sse4_2" in flags else "other") if flags else isa
        except (OSError, subprocess.SubprocessError):
            pass
        import jaxlib
        _machine = {"cpu": model, "cpu_vector_isa": isa, "cpu_cores": os.cpu_count(),
                    "jax": jax.__version__, "jaxlib": getattr(jaxlib, "__version__", "unknown")}
    return dict(_machine)


def code_version() -> dict:
    """What code is running: medoe's version and, when it runs from a git checkout, the commit and whether the
    checkout has uncommitted changes to tracked files (``dirty``); ``commit`` None otherwise."""
    import subprocess
    from .. import __version__
    here = Path(__file__).resolve().parent
    out = {"medoe": __version__, "commit": None, "dirty": None}
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10)
        if commit.returncode == 0:
            out["commit"] = commit.stdout.strip()
            status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                                    capture_output=True, text=True, timeout=10)
            out["dirty"] = bool(status.stdout.strip()) if status.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        pass
    return out

