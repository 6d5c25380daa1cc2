import os
import tempfile

# Two host devices whatever the machine, so population splitting is exercised; a compilation cache for this
# session only (tests compile many small programs, several of them more than once).
os.environ.setdefault("MEDOE_CPU_DEVICES", "2")
os.environ.setdefault("MEDOE_CACHE_DIR", tempfile.mkdtemp(prefix="medoe-test-xla-"))
