"""Shared test helpers."""

import functools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# the suite's compiles use XLA's older elemental emitters where the jaxlib has them (tests/conftest.py)
ELEMENTAL_EMITTERS = "--xla_cpu_use_fusion_emitters=false"


def on_the_products_emitters(test):
    """Run ``test`` on XLA's fusion emitters, the ones a user's runs compile with. A test of what a run's bits do
    not depend on (its population, its place in a block of runs) asserts a property of those emitters: under
    the suite's elemental emitters a run's last bits can follow its lane in a block (a tabular Chainball run),
    or its population (MLP MAPPO on Chainball, IPPO on Overcooked). Under them, the test runs again by itself
    in a pytest of its own without the flag (a few seconds' start), and passes when that does."""
    @functools.wraps(test)
    def wrapper(*args, **kwargs):
        flags = os.environ.get("XLA_FLAGS", "")
        if ELEMENTAL_EMITTERS not in flags.split():
            return test(*args, **kwargs)
        node = os.environ["PYTEST_CURRENT_TEST"].rsplit(" ", 1)[0]
        env = {**os.environ, "XLA_FLAGS": " ".join(f for f in flags.split() if f != ELEMENTAL_EMITTERS)}
        proc = subprocess.run([sys.executable, "-m", "pytest", node, "-o", "addopts=", "-p", "no:xdist",
                               "-p", "no:cacheprovider", "-q"], cwd=ROOT, env=env, capture_output=True, text=True,
                              timeout=900)
        assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    return wrapper


def kill_at_first_file(cmd: list[str], folder: Path, pattern: str, timeout: float = 400) -> None:
    """Start ``cmd``, SIGKILL it as soon as a file matching ``pattern`` appears under ``folder``."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + timeout
    while time.time() < deadline and not list(Path(folder).glob(pattern)):
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()


def signal_at_first_file(cmd: list[str], folder: Path, pattern: str, sig: int, log: Path,
                         timeout: float = 400) -> int:
    """Start ``cmd`` (stdout and stderr to ``log``), send it ``sig`` as soon as a file matching ``pattern``
    appears under ``folder``; returns its exit status."""
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
        deadline = time.time() + timeout
        while time.time() < deadline and proc.poll() is None and not list(Path(folder).glob(pattern)):
            time.sleep(0.01)
        if proc.poll() is None:
            proc.send_signal(sig)
        return proc.wait(timeout=timeout)
