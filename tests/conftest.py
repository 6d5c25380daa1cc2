import os
import tempfile

# Two host devices whatever the machine, so population splitting is exercised; a compilation cache for this
# session only (tests compile many small programs, several of them more than once).
os.environ.setdefault("MEDOE_CPU_DEVICES", "2")
os.environ.setdefault("MEDOE_CACHE_DIR", tempfile.mkdtemp(prefix="medoe-test-xla-"))

# XLA's CPU compiler at optimisation level 1, for this process and every medoe it starts. The suite compiles
# hundreds of small programs and runs most of them for moments, so LLVM's full optimisation was most of its cost;
# level 1 halves a tabular PPO population's compile and runs it as fast (level 0 compiles a little faster and
# runs 2.7 times slower). The tests compare runs with runs made under the same flags, never with numbers from
# another build; an optimisation level the user set wins.
if "--xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} --xla_backend_optimization_level=1".strip()
