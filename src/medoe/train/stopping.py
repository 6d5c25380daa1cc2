"""A stop asked of a training run: Ctrl-C (SIGINT) or SIGTERM caught while it trains (``StopRequest``), and
what the trainer says of it (``stop_notice``, ``stopped_note``)."""

from __future__ import annotations

import signal
import threading

from ..core.signals import note_stop_signal


class StopRequest:
    """Ctrl-C (SIGINT) or SIGTERM (what SLURM and Kubernetes send before a kill) during training: the first asks
    the loop to stop at the next consistent point and save a checkpoint there (``requested``); a second stops
    at once. ``on_first`` is called with what arrived ("interrupt" or "SIGTERM"). Installed only in the main
    thread (signal handlers cannot be set elsewhere); restores the previous handlers on exit."""

    def __init__(self, on_first=None):
        self.requested, self._on_first, self._previous = False, on_first, {}

    def _handle(self, signum, frame):
        note_stop_signal(signum)
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        if self._on_first:
            self._on_first("interrupt" if signum == signal.SIGINT else signal.Signals(signum).name)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc):
        for sig, previous in self._previous.items():
            signal.signal(sig, previous if previous is not None else signal.SIG_DFL)
        self._previous = {}
        return False


def stop_notice(what: str, grace: float) -> str:
    """What is said when the first stop (``what``: "interrupt" or "SIGTERM") arrives; ``grace``: log.stop_grace."""
    return (f"{what}: stopping after the current piece of work to save a checkpoint, within about {grace:g} s "
            f"(log.stop_grace; Ctrl-C or SIGTERM again to stop at once)")


def stopped_note(update: int, steps_per_update: int) -> str:
    """What is said once a stopped run's checkpoint is saved at ``update``."""
    return (f"interrupted: checkpoint saved at update {update:,} (step {update * steps_per_update:,}); "
            f"resume continues from there")


__all__ = ["StopRequest", "stop_notice", "stopped_note"]
