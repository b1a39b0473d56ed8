"""What the commands share: terminal-safe output, option checks, the result summary, and
the Ctrl-C / SIGTERM machinery.

Kept in one place so every command keeps the same error contract (one line, exit 2) and
the same stop behaviour (best result so far, exit 130 or 143).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import typer

from robosched.errors import InputError
from robosched.launch import INTERRUPTED  # the shell's exit status for SIGINT (one definition)
from robosched.textsafe import terminal

STOP_GRACE_S = 2.0  # after a Ctrl-C, how long a solve may take to return its best so far
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)  # both stop a solve politely (exit 130 or 143)
QUIET_HELP = "No live status line on the terminal (it shows only when stderr is a terminal)."


# ---------------------------------------------------------------------------- terminal-safe output
def console() -> Any:
    """A rich console that neither highlights nor wraps what it prints."""
    from rich.console import Console

    return Console(highlight=False, soft_wrap=True)


def esc(text: object) -> str:
    """User text (ids, names, paths) made safe to print through rich: ``[a; 1]`` is not markup,
    and control characters (escape sequences) are shown, not sent (:func:`~robosched.textsafe.terminal`)."""
    from rich.markup import escape

    return escape(terminal(text))


def one_line(text: str) -> str:
    """``text`` with its whitespace runs (newlines included) folded to single spaces."""
    return " ".join(str(text).split())


def error_line(exc: BaseException) -> str:
    """The one stderr line an input or output error becomes: ``robosched: error: ...``."""
    if isinstance(exc, OSError):  # an output path that cannot be written (a file where a folder should be, ...)
        where = f"{exc.filename}: " if exc.filename else ""
        return f"robosched: error: {terminal(where)}{terminal(one_line(exc.strerror or str(exc)))}\n"
    return f"robosched: error: {terminal(one_line(str(exc)))}\n"


# ---------------------------------------------------------------------------- option checks
def check_time_limit_option(time_limit: float) -> None:
    """``--time-limit``: a finite number of seconds > 0."""
    from robosched.problems.common import check_time_limit

    check_time_limit(time_limit, "--time-limit")


def check_threads(threads: int | None) -> None:
    """``--threads``: unset (the method's choice) or at least 1."""
    if threads is not None and threads < 1:
        raise InputError("--threads", f"must be >= 1, got {threads}")


def check_figure(path: Path | None, option: str) -> None:
    """Refuse, before any work, a figure path whose suffix matplotlib cannot write (``g.txt``
    solved and then crashed); no suffix is PNG."""
    if path is None or not path.suffix:
        return
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    if path.suffix.lstrip(".").lower() not in formats:
        raise InputError(option, f"cannot draw a figure as {path.suffix!r} (one of {', '.join(sorted(formats))})")


def check_run_options(time_limit: float, threads: int | None, out: Path | None, gantt: Path | None) -> None:
    """The options every command that runs a method takes (``--time-limit``, ``--threads``,
    ``--out``, ``--gantt``), checked before any work, in this order, so ``solve`` and
    ``adapt`` refuse the same input with the same line."""
    from robosched.io import check_writable

    check_time_limit_option(time_limit)
    check_threads(threads)
    check_writable(out, "--out")
    check_writable(gantt, "--gantt", "gantt.png")
    check_figure(gantt, "--gantt")


# ---------------------------------------------------------------------------- the result summary
def show_and_write(problem: Any, result: Any, out: Path | None, gantt: Path | None, title: str) -> None:
    """Print a result's summary, then write its JSON and Gantt chart where asked
    (shared by ``solve`` and ``adapt``)."""
    from robosched.io import save_result

    def fmt(x: float | None) -> str:
        return "-" if x is None else f"{x:g}"

    gap = result.gap
    # names, ids and messages come from files: printed with their control characters made visible
    typer.echo(f"instance   {terminal(result.instance)} ({result.kind})")
    typer.echo(f"method     {terminal(result.method)}")
    typer.echo(f"status     {result.status}" + (f" ({terminal(result.solver_status)})" if result.solver_status else ""))
    typer.echo(f"objective  {fmt(result.objective)}")
    typer.echo(f"bound      {fmt(result.bound)}")
    typer.echo(f"gap        {'-' if gap is None else f'{100 * gap:.2f}%'}")
    typer.echo(f"runtime_s  {result.runtime_s:.3f}")
    if result.message:
        typer.echo(f"message    {terminal(result.message)}")
    if out is not None:
        save_result(result, out)
        typer.echo(f"wrote {out}")
    if gantt is not None:
        if result.schedule is None:
            typer.echo("no schedule to draw; --gantt skipped", err=True)
        else:
            from robosched.plotting import gantt as draw

            draw(problem, result.schedule, gantt, title=title, objective=result.objective)  # objective in the title
            typer.echo(f"wrote {gantt}")


# ---------------------------------------------------------------------------- Ctrl-C and SIGTERM
def _solver_running() -> bool:
    """Whether a solver has registered a stop function (it will return its best on a stop)."""
    from robosched import progress

    return progress.running()


@contextlib.contextmanager
def sigint_stops() -> Iterator[None]:
    """While the block runs, the first Ctrl-C asks the running solver to stop and return
    its best so far (:func:`robosched.progress.request_stop`; the CP-SAT run layer polls
    it, HiGHS registered its interrupt). Where nothing stops within ``STOP_GRACE_S``
    (model building, a heuristic), and on a second Ctrl-C, KeyboardInterrupt is raised
    in the block, which ends it promptly."""
    import _thread

    from robosched import progress

    progress.reset_stop()
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    state = {"inside": True, "timer": None}
    lock = threading.Lock()

    def give_up() -> None:  # the grace is over: interrupt the main thread for real
        with lock:
            if state["inside"]:
                _thread.interrupt_main(signal.SIGINT)

    def on_sigint(signum: int, frame: Any) -> None:
        progress.note_signal(signum)
        again = progress.stop_requested()
        progress.request_stop()
        if again:
            raise KeyboardInterrupt
        if not _solver_running():
            timer = threading.Timer(STOP_GRACE_S, give_up)
            timer.daemon = True
            state["timer"] = timer
            timer.start()

    # SIGTERM (timeout, CI runners, container stops) is a stop request like Ctrl-C
    previous = {sig: signal.signal(sig, on_sigint) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        with lock:
            state["inside"] = False
            if state["timer"] is not None:
                state["timer"].cancel()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def run_interruptibly(run: Callable[[], Any], on_interrupt: Callable[[float], Any], *, live: bool) -> tuple[Any, bool]:
    """``run()`` under the Ctrl-C handler (and the live status line when ``live``).

    Returns (result, interrupted). A Ctrl-C that could not stop a solver politely
    (none was running yet, or a second Ctrl-C) gives ``on_interrupt(elapsed)``, the best
    result available without one."""
    from robosched import progress
    from robosched.cli.live import live_progress

    t0 = time.perf_counter()
    with sigint_stops():
        try:
            with live_progress(live):
                result = run()
        except KeyboardInterrupt:
            progress.request_stop()
            result = on_interrupt(time.perf_counter() - t0)
        return result, progress.stop_requested()


def run_method(problem: Any, method: str, run: Callable[[], Any], *, live: bool) -> tuple[Any, bool]:
    """``run()``, the result of ``method`` on ``problem``, under :func:`run_interruptibly`:
    (result, interrupted). A stopped run's result says which signal stopped it
    (:func:`note_interrupt`); one stopped before its solver returned is
    :func:`interrupted_result`."""
    result, interrupted = run_interruptibly(run, lambda elapsed: interrupted_result(problem, method, elapsed), live=live)
    return (note_interrupt(result) if interrupted else result), interrupted


def interrupted_result(problem: Any, method: str, elapsed: float) -> Any:
    """The result of a run stopped before its solver returned one: unknown, no schedule."""
    from robosched.heuristics.common import no_schedule_result
    from robosched.identity import fingerprint
    from robosched.result import Status

    return no_schedule_result(
        problem, method, Status.UNKNOWN, elapsed, f"{interruption()} before the solver returned a result",
        instance_fingerprint=fingerprint(problem),
    )


def interruption() -> str:
    """How a message names the stop signal received: by the user (Ctrl-C) or by SIGTERM."""
    from robosched import progress

    return "interrupted by the user (Ctrl-C)" if progress.signal_words() == "Ctrl-C" else "interrupted by SIGTERM"


def note_interrupt(result: Any) -> Any:
    """``result`` with its message saying which signal stopped it (unless it says so already)."""
    from dataclasses import replace

    note = interruption()
    if "interrupted" in result.message:  # the run layer said so already
        return result
    return replace(result, message=f"{result.message}; {note}" if result.message else note)


def finish_interrupted() -> None:
    """End an interrupted command, after its output is written, with the signal's exit status."""
    from robosched import progress

    typer.echo("interrupted" if progress.signal_words() == "Ctrl-C" else "terminated (SIGTERM)", err=True)
    raise typer.Exit(progress.exit_status())


def on_sigterm(signum: int, frame: Any) -> None:
    """SIGTERM outside a solve ends the command as Ctrl-C does (its clean-up runs, its
    finished work is kept), exit 143; inside one :func:`sigint_stops` takes over."""
    from robosched import progress

    progress.note_signal(signum)
    raise KeyboardInterrupt


def exit_interrupted() -> None:
    """One line saying which stop it was, and the shell's exit status for it (130 or 143)."""
    from robosched import progress

    sys.stderr.write("interrupted\n" if progress.signal_words() == "Ctrl-C" else "terminated (SIGTERM)\n")
    sys.exit(progress.exit_status())


def swallowed_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is typer's ``Exit(130)`` raised *from* a KeyboardInterrupt that no
    command handled (a command that handles one says so itself and exits on its own)."""
    seen: BaseException | None = exc
    while seen is not None:
        if isinstance(seen.__cause__, KeyboardInterrupt):
            return getattr(seen, "exit_code", getattr(seen, "code", None)) == INTERRUPTED
        seen = seen.__context__
    return False
