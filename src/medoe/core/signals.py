"""Which signal stopped this process, for its exit status: ``128 + N``, the shell's convention, so that a
scheduler's wrapper tells a SIGTERM (143: SLURM, Kubernetes, ``kill``) from a Ctrl-C (130, SIGINT). The
handlers that turn either signal into a stop (``train.stopping.StopRequest``, ``cli_parse.sigterm_as_ctrl_c``)
note it here; a KeyboardInterrupt with no signal noted is a Ctrl-C."""

from __future__ import annotations

import signal

_received: int | None = None


def note_stop_signal(signum: int) -> None:
    """Record the signal that asked this process to stop (the first one counts)."""
    global _received
    if _received is None:
        _received = int(signum)


def stop_signal_name() -> str:
    """"SIGTERM", "SIGINT", ...: the signal noted, or SIGINT (Ctrl-C) when none was."""
    return signal.Signals(_received if _received is not None else signal.SIGINT).name


def stop_exit_code() -> int:
    """The exit status after a stop: 128 + the signal's number (130 for Ctrl-C, 143 for SIGTERM)."""
    return 128 + (_received if _received is not None else int(signal.SIGINT))


def forget_stop_signal() -> None:
    """Clear the record (a process that goes on after a stop it handled, e.g. the test suite)."""
    global _received
    _received = None
