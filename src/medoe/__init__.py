"""medoe: learning complex teamwork tasks from a given sub-task decomposition (Fosong et al., AAMAS 2024)."""

import os as _os

__version__ = "0.1.0"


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


#: modules that lived at the top of the package before it was split into layers (core, train, analysis,
#: studies): ``import medoe.runner`` and ``from medoe.config import ...`` still work, as the new module
_MOVED = {"config": "core.config", "io": "core.io", "stats": "core.stats", "optim": "core.optim", "nets": "core.nets",
          "runtime": "core.runtime", "monitor": "core.monitor", "search": "train.search", "runner": "train.runner",
          "host_runner": "train.host_runner", "trainers": "train.trainers", "equilibrium": "analysis.equilibrium",
          "forgetting": "analysis.forgetting", "report": "analysis.report", "reproduce": "studies.reproduce",
          "identify": "studies.identify", "tune": "studies.tune", "estimate": "studies.estimate",
          "flops": "studies.flops", "bench": "studies.bench", "bench_overcooked": "studies.bench_overcooked",
          "bench_football": "studies.bench_football"}


class _MovedModules:
    """A finder that answers an old module name with the module at its new place (the same module object)."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        head, _, tail = name.partition(".")
        if head != __name__ or tail not in _MOVED:
            return None
        import importlib
        import importlib.util
        module = importlib.import_module(f"{__name__}.{_MOVED[tail]}")
        return importlib.util.spec_from_loader(name, _AliasLoader(module))


class _AliasLoader:
    """Gives the import system the already imported module; it keeps its own ``__name__`` and ``__spec__``."""

    def __init__(self, module):
        self.module = module

    def create_module(self, spec):
        return self.module

    def exec_module(self, module):
        pass


def _install_moved_modules() -> None:
    import sys
    if _MovedModules not in sys.meta_path:
        sys.meta_path.append(_MovedModules)


_install_moved_modules()


#: the Python API (``medoe.api``), importable from the package itself: ``medoe.load_run``, ``medoe.load_team``
_API = ("load_run", "load_team", "Policy", "Episodes")


def __getattr__(name):
    if name in _API:
        import importlib
        return getattr(importlib.import_module(f"{__name__}.api"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
