"""Shared test helpers."""

import os
import signal
import subprocess
import time
from pathlib import Path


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
