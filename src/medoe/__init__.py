"""medoe: learning complex teamwork tasks from a given sub-task decomposition (Fosong et al., AAMAS 2024)."""

import os as _os

__version__ = "0.2.0"


def _split_cpu_into_devices() -> None:
    """Expose one XLA host device per core, so a population can be split across cores.

    XLA reads this when JAX first initialises its CPU backend, so it must be set before any JAX
    computation. ``MEDOE_CPU_DEVICES`` sets the count; an ``XLA_FLAGS`` that already names it wins.
    """
    flags = _os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags:
        return
    count = _os.environ.get("MEDOE_CPU_DEVICES") or str(len(_os.sched_getaffinity(0))
                                                         if hasattr(_os, "sched_getaffinity") else _os.cpu_count())
    _os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}".strip()


_split_cpu_into_devices()


#: the Python API (``medoe.api``), importable from the package itself: ``medoe.load_run``, ``medoe.load_team``
_API = ("load_run", "load_team", "Policy", "Episodes")


def __getattr__(name):
    if name in _API:
        import importlib
        return getattr(importlib.import_module(f"{__name__}.api"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
