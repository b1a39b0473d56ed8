"""The settings every method takes: one frozen :class:`SolveSettings` value.

Why a module of its own, below the methods: formulations, heuristics and learned
policies all receive it, and none of them should import the method registry above them
to name the type.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from robosched.problems import Schedule

#: the keywords a built model's ``solve_model`` reads as its run settings (see :func:`run_settings`)
RUN_KEYWORDS = ("time_limit", "seed", "threads", "log")


@dataclass(frozen=True)
class SolveSettings:
    """The arguments every method takes, checked once by :func:`robosched.solve.solve`.

    Why one value: the five common arguments and the clock they start are written once
    here, not repeated at the top of every method. ``threads`` is explicit (``None``
    already resolved to :func:`robosched.threads.default_threads`), so every backend runs
    with a known count; ``started`` is the :func:`time.perf_counter` value the time limit
    counts from (when the settings were made, unless given).
    """

    time_limit: float = 10.0
    warm_start: Schedule | None = None
    seed: int = 0
    threads: int = 1
    log: bool = False
    started: float = field(default_factory=time.perf_counter, compare=False)

    @classmethod
    def checked(cls, time_limit: float = 10.0, warm_start: Schedule | None = None, seed: int = 0,
                threads: int | None = None, log: bool = False) -> SolveSettings:
        """The settings with the time limit and thread count checked (``threads=None``:
        the default count); bad values raise :class:`~robosched.errors.InputError`."""
        from robosched.problems.common import check_time_limit
        from robosched.threads import resolve_threads

        return cls(check_time_limit(time_limit, "time_limit"), warm_start, seed, resolve_threads(threads), log)

    def deadline(self) -> float:
        """The :func:`time.perf_counter` value at which the run must stop: every method
        checks it inside its loops (model building counts too), so each returns within its
        limit with its best schedule so far or ``unknown``."""
        return self.started + float(self.time_limit)

    def left(self) -> float:
        """Seconds left of the time limit now, never negative. Why no floor: a stage given
        more than is left ends past the caller's limit; one given too little is not started
        (:data:`robosched.learning.handoff.EXACT_MIN_S`)."""
        return max(0.0, self.deadline() - time.perf_counter())

    def stage(self, time_limit: float, *, warm_start: Schedule | None = None) -> SolveSettings:
        """The settings for a stage that starts now with ``time_limit`` seconds (a hand-off
        calling another method): same seed, threads and log."""
        return SolveSettings(time_limit, warm_start, self.seed, self.threads, self.log)

    def rest(self, floor: float = 0.05) -> SolveSettings:
        """The settings for the rest of this run, starting now: the time left (at least
        ``floor`` s, so that a solver still gets a moment after a long build), same seed,
        threads and log, no warm start (a method hands that to its model itself)."""
        return self.stage(max(floor, self.left()))


def run_settings(settings: SolveSettings | None, options: dict[str, Any], *, warm_start: bool = False) -> SolveSettings:
    """The run settings of a built model's ``solve_model``: ``settings``, or the run keywords
    taken out of ``options``.

    Why one reader: every ``solve_model`` (CP-SAT and MILP, each kind) runs with the same
    settings as the methods, so a caller holding a :class:`SolveSettings` passes it on,
    while the keyword calls (``solve_model(cm, time_limit=5, seed=1)``) keep working. The
    run keywords and their defaults are those of :class:`SolveSettings`: ``time_limit``
    (seconds, a finite number > 0; 10), ``seed`` (the solver's random seed; 0),
    ``threads`` (solver threads; ``None``, the default: :func:`robosched.threads.default_threads`)
    and ``log`` (print the solver's log; off). A CP-SAT model also reads ``log_callback``
    (a callable given each line of CP-SAT's log; :func:`robosched.formulations.cpsat.run.model_run`).
    A setting given both in ``settings`` and as a keyword is refused.

    Parameters
    ----------
    settings
        The run's settings; ``None``: the run keywords in ``options``.
    options
        The keywords ``solve_model`` was given; the run keywords are removed from it, and
        what stays is the solver's own parameters.
    warm_start
        Whether the model reads a warm start (a schedule to hint) as a run setting too:
        ``settings.warm_start``, or the keyword ``warm_start``. Where it does not, a
        ``settings`` with a warm start is refused (hint the model itself before solving).

    Returns
    -------
    SolveSettings
        The settings, with the time limit checked and the thread count resolved.

    Raises
    ------
    InputError
        A bad time limit or thread count, a setting given twice, or a warm start the
        model does not read.
    """
    from robosched.errors import InputError

    names = (*RUN_KEYWORDS, "warm_start") if warm_start else RUN_KEYWORDS
    given = {name: options.pop(name) for name in names if name in options}
    if settings is None:
        return SolveSettings.checked(**given)
    if given:
        raise InputError(", ".join(given), "given both in settings and as a keyword; pass it one way")
    if settings.warm_start is not None and not warm_start:
        raise InputError("warm_start", "this model does not read a warm start from its settings; hint the model "
                         "before solving it")
    return SolveSettings.checked(settings.time_limit, settings.warm_start, settings.seed, settings.threads, settings.log)


__all__ = ["RUN_KEYWORDS", "SolveSettings", "run_settings"]
