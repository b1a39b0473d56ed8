"""Live progress of a running solve, and a polite way to stop it.

Why a module of its own: the solver run layers (CP-SAT's ``formulations/cpsat/run.py``,
the MILPs' ``formulations/milp/common.py``) know when an incumbent or a bound improves,
and the command line knows how to show it; neither should import the other. The run
layers call :func:`emit`; whoever wants to watch (the CLI's status line, a notebook)
wraps the solve in :func:`listening`. Likewise a Ctrl-C handler calls
:func:`request_stop`; a running solver either polls :func:`stop_requested` (the CP-SAT
run layer, which must not call ``stop_search`` before its search has begun) or has
registered, through :func:`stoppable`, the function that makes it return its best result
so far (HiGHS's interrupt), so what was proved is kept rather than lost.

Everything here is per process and cheap when nobody listens.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Progress:
    """One observation of a running solver: ``elapsed`` s since it started, its
    incumbent ``objective`` and ``bound`` (``None`` where it has none), which backend
    (``source``, e.g. ``"cpsat"``) and free text (``note``, e.g. "warm start accepted")."""

    elapsed: float
    objective: float | None
    bound: float | None
    source: str = ""
    note: str = ""


Listener = Callable[[Progress], None]

_lock = threading.Lock()
_listeners: list[Listener] = []
_stoppers: list[Callable[[], None]] = []
_stop = threading.Event()
_signal: list[int] = []  # the first stop signal received (SIGINT or SIGTERM), for the exit status


@contextlib.contextmanager
def listening(listener: Listener) -> Iterator[None]:
    """Call ``listener`` with every :class:`Progress` emitted while the block runs."""
    with _lock:
        _listeners.append(listener)
    try:
        yield
    finally:
        with _lock:
            _listeners.remove(listener)


def emit(progress: Progress) -> None:
    """Hand ``progress`` to every listener (a failing listener never stops a solve)."""
    with _lock:
        listeners = list(_listeners)
    for fn in listeners:
        with contextlib.suppress(Exception):
            fn(progress)


@contextlib.contextmanager
def stoppable(stop: Callable[[], None]) -> Iterator[None]:
    """Register ``stop`` (it makes a running solver return its best so far) for the block.

    If a stop was already requested, ``stop`` is called at once: a Ctrl-C during model
    building still ends the solve that follows promptly.
    """
    with _lock:
        _stoppers.append(stop)
    if _stop.is_set():
        with contextlib.suppress(Exception):
            stop()
    try:
        yield
    finally:
        with _lock:
            _stoppers.remove(stop)


def running() -> bool:
    """Whether a solver that stops on request (through :func:`stoppable`) is running now."""
    with _lock:
        return bool(_stoppers)


def request_stop() -> None:
    """Ask every running solver to stop and return what it has (safe from a signal handler)."""
    _stop.set()
    with _lock:
        stoppers = list(_stoppers)
    for fn in stoppers:
        with contextlib.suppress(Exception):
            fn()


def stop_requested() -> bool:
    """Whether :func:`request_stop` was called since the last :func:`reset_stop`."""
    return _stop.is_set()


def reset_stop() -> None:
    """Forget an earlier stop request (before the next independent solve)."""
    _stop.clear()


def note_signal(signum: int) -> None:
    """Remember the first stop signal received (Ctrl-C's SIGINT, or the SIGTERM that
    ``timeout``, CI runners and container stops send), so the command can exit as a
    shell expects (``128 + signum``) and say which it was. Later ones (a second Ctrl-C,
    the grace timer's simulated SIGINT) do not overwrite it."""
    if not _signal:
        _signal.append(int(signum))


def stop_signal() -> int:
    """The stop signal :func:`note_signal` recorded, SIGINT where none was."""
    return _signal[0] if _signal else int(signal.SIGINT)


def exit_status() -> int:
    """The shell's exit status for the recorded stop signal: 130 (SIGINT) or 143 (SIGTERM)."""
    return 128 + stop_signal()


def signal_words() -> str:
    """How to name the stop in a message: "Ctrl-C" or "SIGTERM"."""
    return "SIGTERM" if stop_signal() == signal.SIGTERM else "Ctrl-C"


__all__ = [
    "Listener", "Progress", "emit", "exit_status", "listening", "note_signal", "request_stop", "reset_stop", "running",
    "signal_words", "stop_requested", "stop_signal", "stoppable",
]
