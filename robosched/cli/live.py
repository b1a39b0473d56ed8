"""The live status line a long solve shows on a terminal: incumbent, bound and gap as they
improve, so a user sees progress without the solver's log."""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

from robosched.cli.common import esc


class LiveStatus:
    """A transient rich status line on stderr: elapsed time, incumbent, bound and gap,
    fed by :mod:`robosched.progress`; it appears only after ``delay`` seconds. Notes
    (e.g. "warm start accepted") are printed once each, as lines of their own."""

    def __init__(self, console: Any, delay: float = 2.0) -> None:
        self.console = console
        self.delay = delay
        self.t0 = time.monotonic()
        self.objective: float | None = None
        self.bound: float | None = None
        self.source = ""
        self.notes: set[str] = set()
        self._status: Any = None
        self._timer: threading.Timer | None = None
        self._lock = threading.Lock()

    def __call__(self, p: Any) -> None:  # a progress listener
        if p.note and p.note not in self.notes:
            self.notes.add(p.note)
            self.console.print(esc(p.note))
        if p.objective is not None:
            self.objective = p.objective
        if p.bound is not None:
            self.bound = p.bound
        if p.source:
            self.source = p.source

    def text(self) -> str:
        """The line as shown now."""
        from robosched.result import relative_gap

        def fmt(x: float | None) -> str:
            return "-" if x is None else f"{x:g}"

        gap = relative_gap(self.objective, self.bound)
        shown = "-" if gap is None else f"{100 * gap:.2f}%"
        source = f"{self.source}  " if self.source else ""
        return (
            f"{source}{time.monotonic() - self.t0:.1f} s  incumbent {fmt(self.objective)}  "
            f"bound {fmt(self.bound)}  gap {shown}"
        )

    def __rich__(self) -> str:
        return esc(self.text())

    def _show(self) -> None:
        from rich.live import Live
        from rich.spinner import Spinner

        with self._lock:
            if self._timer is None:  # already closed
                return
            # no redirection of sys.stdout/sys.stderr: solvers capture those themselves
            self._status = Live(
                Spinner("dots", text=self), console=self.console, refresh_per_second=4, transient=True,
                redirect_stdout=False, redirect_stderr=False,
            )
            self._status.start()

    def __enter__(self) -> LiveStatus:
        self._timer = threading.Timer(self.delay, self._show)
        self._timer.daemon = True
        self._timer.start()
        return self

    def __exit__(self, *exc: object) -> None:
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            if self._status is not None:
                self._status.stop()
                self._status = None


@contextlib.contextmanager
def live_progress(enabled: bool) -> Iterator[None]:
    """The live status line on a terminal's stderr, unless ``enabled`` is false."""
    if not enabled or not sys.stderr.isatty():
        yield
        return
    import os

    from rich.console import Console

    from robosched import progress

    # A duplicate of the terminal's descriptor: HiGHS (through Pyomo) redirects fds 1 and 2
    # while it runs, and the line must stay on the terminal meanwhile.
    try:
        stream = os.fdopen(os.dup(sys.stderr.fileno()), "w", buffering=1, encoding="utf-8", errors="replace")
    except (OSError, ValueError, AttributeError):
        stream = sys.stderr
    try:
        with LiveStatus(Console(file=stream, highlight=False)) as live, progress.listening(live):
            yield
    finally:
        if stream is not sys.stderr:
            stream.close()
