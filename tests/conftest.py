import os
import subprocess
import sys
import tempfile

from helpers import ELEMENTAL_EMITTERS

# Two host devices whatever the machine, so population splitting is exercised; a compilation cache for this
# session only (tests compile many small programs, several of them more than once).
os.environ.setdefault("MEDOE_CPU_DEVICES", "2")
if "MEDOE_CACHE_DIR" not in os.environ:        # (the workers and the processes they start inherit the folder)
    os.environ["MEDOE_CACHE_DIR"] = tempfile.mkdtemp(prefix="medoe-test-xla-")
# every program kept, however short its compile: the subprocesses and other tests compile the same ones again
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")


def _xla_knows(flag: str) -> bool:
    """XLA aborts a process whose XLA_FLAGS name a flag it does not know: a throwaway process asks first."""
    probe = subprocess.run([sys.executable, "-c", "import jax; jax.devices()"], capture_output=True,
                           env={**os.environ, "XLA_FLAGS": flag, "JAX_PLATFORMS": "cpu"}, timeout=120)
    return probe.returncode == 0


# XLA's CPU compiler at optimisation level 0, for this process and every medoe it starts. The suite compiles
# hundreds of small programs and runs most of them for moments, so LLVM's optimisation was most of its cost.
# Measured idle on 2 cores (issue 46): the default 10 min 21 s and 1,110 s of CPU; level 1 8 min 08 s and 849 s;
# level 0 7 min 52 s and 789 s (it runs a program up to 2.7 times slower, which the few long runs pay).
# The default selection (not `slow`) also compiles with XLA's older elemental emitters, where this jaxlib knows
# the flag (asked once, here; the workers inherit the answer): a tabular, an MLP and a QMIX population built and
# run in 25.8 s of CPU instead of 36.6 s, the suite in 4 min 17 s to 5 min 16 s instead of 5 min 23 s to
# 5 min 52 s (three idle runs each). Under them a run's last bits can follow its place in its population, so
# the tests of that property run on the fusion emitters users' runs compile with
# (helpers.on_the_products_emitters), and so do the `slow` learning runs, where compiling is a small part.
# The tests compare runs with runs made under the same flags, never with numbers from another build; a level
# the user set wins, and then no flag is added. (Set here, before any test module is imported and before
# xdist starts its workers.)
#
# MEDOE_TEST_XLA=product: no flag at all, the compiler users' runs get. README's test command (and `.ci/run`)
# runs the default selection without the `product_xla` tests (determinism, population independence, resume),
# then those tests alone under it; a plain `pytest` runs them in the default selection, the population tests on
# the fusion emitters through helpers.on_the_products_emitters.
def pytest_configure(config):
    if os.environ.get("MEDOE_TEST_XLA") == "product":
        return
    if "--xla_backend_optimization_level" in os.environ.get("XLA_FLAGS", ""):
        return
    fast = "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true"
    if config.option.markexpr.startswith("not slow") and _xla_knows(ELEMENTAL_EMITTERS):
        fast += f" {ELEMENTAL_EMITTERS}"
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {fast}".strip()


# The longest files first. The suite runs whole files on two workers (`--dist loadfile`), and xdist would
# otherwise start the files with the most tests first, leaving a long file of few tests (Ray's, 45 s) to run
# alone at the end. Longest first (by `--durations`, seconds on the 2-core CPU at the list's last update) keeps
# both workers busy to the end; a file not named keeps its place after these, and a stale list costs only time.
# Ray's starts fourth, the second worker's second file: after the curriculum's, whose programs it compiles
# again (from XLA's persistent cache then; side by side, both compiled them: 49 s became 85 s).
LONGEST_FIRST = ["test_curriculum.py",    # 105 (its module fixture: a whole tiny curriculum, 45)
                 "test_runner.py",        # 122
                 "test_ppo.py",           # 87
                 "test_ray_executor.py",  # 49, one test
                 "test_host_runner.py",   # 72
                 "test_football_jax.py",  # 58
                 "test_qmix.py",          # 50
                 "test_chainball.py",     # 31
                 "test_imported_envs.py",  # 28
                 "test_docs.py"]          # 20


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))      # stable: each file's own order kept
