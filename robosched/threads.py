"""One default thread count for every solver robosched runs.

Why one: the exact methods (CP-SAT's portfolio, HiGHS) used to choose for themselves
(CP-SAT all cores, the transport model 2), so the same command behaved differently per
kind and the report could oversubscribe a machine. ``solve()`` now passes
:func:`default_threads` to every method whose caller did not choose: the cores this
process may run on, at most 8 (CP-SAT's portfolio gains little beyond 8 workers on
instances of these sizes, and more workers only dilute each one). Heuristics and the
learned policies are single-threaded and ignore it. ``--threads`` overrides it.
"""

from __future__ import annotations

import contextlib
import os

MAX_DEFAULT_THREADS = 8


def default_threads() -> int:
    """The cores this process may use (its CPU affinity), capped at 8, at least 1."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        cores = os.cpu_count() or 1
    return max(1, min(MAX_DEFAULT_THREADS, cores))


def resolve_threads(threads: int | None) -> int:
    """``threads`` if given (it must be >= 1), else :func:`default_threads`."""
    from robosched.errors import InputError

    if threads is None:
        return default_threads()
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InputError("threads", f"must be a whole number >= 1, got {threads!r}")
    return threads


def reset_highs_scheduler() -> None:
    """Reset HiGHS's process-wide thread scheduler before a solve.

    HiGHS sizes one scheduler for the whole process at its first solve; a later solve
    asking for another thread count then fails at once (status unknown, no solution).
    Every HiGHS solve robosched makes (the Pyomo MILPs, Tercio's cvxpy allocation) calls
    this first, so one method's thread count never breaks another's.
    """
    with contextlib.suppress(Exception):  # highspy absent or without the call: nothing to reset
        import highspy

        highspy.Highs.resetGlobalScheduler(True)
