"""Where a training job reports: TensorBoard event files per run, and a progress display.

``TensorBoardWriter`` writes scalar events synchronously (no background thread per run, so a population of
hundreds of runs costs hundreds of small files, not hundreds of threads). After a resume it writes a
``SessionLog.START`` at the resumed step, which tells TensorBoard to drop the events of the killed run that
came after that step; ``tensorboard_held_through`` says how far a run's event files go (a write that failed, a
full disk say, leaves them short), so that a resume sends the rows they lack.

``Progress`` shows a tqdm bar (steps, steps/s, ETA) on a terminal and plain log lines elsewhere.
"""

from __future__ import annotations

import os
import struct
import sys
import time
from pathlib import Path



def _import_tensorboardx_without_torch():
    """tensorboardX's package imports torch when it is installed (1.6 s and ~300 MB, to recognise torch
    tensors); medoe writes numpy scalars only, so a process that has not imported torch does not for it. The
    block is lifted at once: a later ``import torch`` (the vmas backend) works as usual."""
    if "torch" in sys.modules:
        import tensorboardX  # noqa: F401
        return
    sys.modules["torch"] = None          # makes "import torch" raise ImportError, which tensorboardX catches
    try:
        import tensorboardX  # noqa: F401
    finally:
        del sys.modules["torch"]


_import_tensorboardx_without_torch()
from tensorboardX.event_file_writer import EventsWriter  # noqa: E402
from tensorboardX.proto import event_pb2, summary_pb2  # noqa: E402
from google.protobuf.message import DecodeError  # noqa: E402


class TensorBoardWriter:
    def __init__(self, logdir: str | Path, purge_step: int | None = None):
        Path(logdir).mkdir(parents=True, exist_ok=True)
        # a session's file is named by the second it starts in: a later one (a resume) numbered after the files
        # there, so that one in the same second neither overwrites nor sorts before them
        earlier = len(list(Path(logdir).glob("events.out.tfevents.*")))
        self._writer = EventsWriter(str(Path(logdir) / "events"), f".{earlier:03d}" if earlier else "")
        if purge_step is not None:
            self._writer.write_event(event_pb2.Event(
                wall_time=time.time(), step=purge_step,
                session_log=event_pb2.SessionLog(status=event_pb2.SessionLog.START)))

    def scalars(self, step: int, values: dict[str, float]) -> None:
        summary = summary_pb2.Summary(value=[summary_pb2.Summary.Value(tag=k, simple_value=float(v))
                                             for k, v in values.items()])
        self._writer.write_event(event_pb2.Event(wall_time=time.time(), step=int(step), summary=summary))

    def flush(self) -> None:
        self._writer.flush()

    def close(self) -> None:
        self._writer.close()


def tensorboard_held_through(logdir: str | Path) -> int:
    """The last env step of a run's TensorBoard folder that its event files hold: the step of the last whole
    event in its newest file that has one (a session's purge record at step S: S - 1, as TensorBoard drops
    from S on); -1 for none. Records are skipped by their length headers, so a file is not parsed; a record
    torn by a full disk or a kill ends its file."""
    header = struct.Struct("<QI")             # the record's length and its checksum; then data, data checksum
    for path in sorted(Path(logdir).glob("events.out.tfevents.*"), reverse=True):
        last = None
        try:
            with open(path, "rb") as f:
                size, at = os.fstat(f.fileno()).st_size, 0
                while at + header.size <= size:
                    length = header.unpack(f.read(header.size))[0]
                    if at + header.size + length + 4 > size:
                        break
                    last = (at + header.size, length)
                    at += header.size + length + 4
                    f.seek(at)
                if last is not None:
                    f.seek(last[0])
                    event = event_pb2.Event.FromString(f.read(last[1]))
        except (OSError, DecodeError):        # unreadable: as if it held nothing
            continue
        if last is None:
            continue
        if event.HasField("summary"):
            return int(event.step)
        if event.HasField("session_log") and event.session_log.status == event_pb2.SessionLog.START:
            return int(event.step) - 1
    return -1


def _fmt_rate(x: float) -> str:
    for unit, scale in (("M", 1e6), ("k", 1e3)):
        if x >= scale:
            return f"{x / scale:.2f}{unit}"
    return f"{x:.0f}"


def _fmt_time(s: float) -> str:
    s = int(max(s, 0))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class Progress:
    """Progress of one population: ``total`` env-steps per run, ``runs`` runs. In ``lines`` mode a line comes at
    every chunk's end (``update``) and, between them, at least every ``quiet_s`` seconds of wall time
    (``heartbeat``, from the step counter of each piece of work the device hands back), so a long chunk never
    looks hung."""

    quiet_s = 30.0

    def __init__(self, total: int, runs: int, mode: str = "auto", start: int = 0, stream=None):
        self.stream = stream or sys.stderr
        if mode == "auto":
            mode = "bar" if getattr(self.stream, "isatty", lambda: False)() else "lines"
        self.mode, self.total, self.runs, self.done = mode, total, runs, start
        self._t0, self._start = time.perf_counter(), start
        self._last_line = self._t0
        self._bar = None
        if mode == "bar":
            from tqdm import tqdm
            try:   # some (pseudo-)terminals report a 0 x 0 size, which makes tqdm hide the bar
                size_known = min(os.get_terminal_size(self.stream.fileno())) > 0
            except (OSError, AttributeError, ValueError):
                size_known = False
            self._bar = tqdm(total=total, initial=start, unit="step", unit_scale=True, file=self.stream,
                             dynamic_ncols=size_known, ncols=None if size_known else 120,
                             nrows=None if size_known else 24, desc=f"{runs} run{'s' if runs != 1 else ''}")

    def restart_clock(self) -> None:
        """Measure speed from now (call after compilation)."""
        self._t0, self._start = time.perf_counter(), self.done

    def rate(self) -> float:
        """Aggregate env-steps per second over all runs since the clock started: the training loop's speed
        (its updates and the evaluations between them; not the compile or the first evaluation, which the run's
        summary rate, start to end, includes)."""
        dt = time.perf_counter() - self._t0
        return (self.done - self._start) * self.runs / dt if dt > 0 else 0.0

    def update(self, done: int, summary: str = "") -> None:
        delta, self.done = done - self.done, done
        if self.mode == "bar":
            self._bar.update(delta)
            self._bar.set_postfix_str(f"{_fmt_rate(self.rate())} env-steps/s in the loop {summary}".strip())
        elif self.mode == "lines":
            rate = self.rate()
            eta = (self.total - done) * self.runs / rate if rate > 0 else float("nan")
            eta_s = _fmt_time(eta) if eta == eta else "?"
            print(f"[step {done:,}/{self.total:,}] {_fmt_rate(rate)} env-steps/s in the loop, ETA {eta_s}"
                  f"{'  ' + summary if summary else ''}", file=self.stream, flush=True)
            self._last_line = time.perf_counter()

    def heartbeat(self, done: int, next_in: float = 0.0) -> None:
        """Between chunk ends: the bar moves; in ``lines`` mode a line, once waiting for the next piece of work
        (``next_in`` seconds: about as long as the last, with half again for its spread) would leave ``quiet_s``
        or more since the last line."""
        if self.mode == "bar":
            self.update(done)
        elif self.mode == "lines" and time.perf_counter() - self._last_line + 1.5 * next_in >= self.quiet_s:
            self.update(done)

    def message(self, text: str) -> None:
        if self.mode == "bar":
            self._bar.write(text, file=self.stream)
        elif self.mode == "lines":
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
