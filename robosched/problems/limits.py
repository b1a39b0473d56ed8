"""The magnitudes robosched supports, and the checks that refuse anything larger.

Time is integral everywhere in robosched (durations, deadlines, travel times are ``int``):
the papers' instances are integral and CP-SAT needs integers.

Supported magnitudes (README "Supported magnitudes"): every time in an instance is at
most :data:`MAX_TIME` in absolute value, an instance's horizon (its kind's ``horizon()``,
about the sum of all the work plus the latest release) at most :data:`MAX_HORIZON`, and
capacities, payloads and counts at most :data:`MAX_COUNT`. CP-SAT's domains and linear
sums are int64, and the MILP's times are doubles that HiGHS compares within tolerances of
1e-6 to 1e-9; inside these limits both hold every value and sum exactly. Anything larger
is refused at load (:func:`check_int`, :func:`check_horizon`), naming the field, so no
method can give a false answer on it.

Why a module of its own: the limits are one decision (what the backends hold exactly),
apart from the ids, fields and graphs :mod:`robosched.problems.common` checks.
"""

from __future__ import annotations

from collections.abc import Iterable

from robosched.errors import InputError, require

# The largest time (duration, release, deadline, wait, |STN bound|, travel, set-up,
# processing, failure or breakdown time) robosched accepts.
MAX_TIME = 10**9
# The largest horizon (a kind's ``horizon()``): far inside int64 (CP-SAT's sums of a few
# thousand such terms) and inside 2**53 (the doubles a MILP's times are).
MAX_HORIZON = 2**40
# The largest capacity, payload, team size or number of anything.
MAX_COUNT = 10**6
_WHAT = {MAX_TIME: "time", MAX_COUNT: "count", MAX_HORIZON: "horizon"}


def _too_large(field: str, limit: int, value: int, bound: str = "at most") -> InputError:
    what = _WHAT.get(limit, "value")
    return InputError(
        field,
        f"must be {bound} {limit} (robosched's {'smallest' if bound == 'at least' else 'largest'} supported "
        f'{what}; see README "Supported magnitudes"), got {value}',
    )


def check_int(value: object, field: str, *, minimum: int | None = 0, maximum: int = MAX_TIME) -> int:
    """An integer (bools refused) in ``[minimum, maximum]`` (``minimum`` ``None``: down to
    ``-maximum``). The default ``maximum`` is :data:`MAX_TIME`: use :data:`MAX_COUNT` for
    capacities and counts. Larger values are refused rather than solved, because beyond
    them CP-SAT's int64 sums and the MILP's doubles are no longer exact."""
    require(
        isinstance(value, int) and not isinstance(value, bool),
        field,
        f"must be an integer, got {value!r}",
    )
    if minimum is None:
        if value < -maximum:  # type: ignore[operator]
            raise _too_large(field, -maximum, value, "at least")  # type: ignore[arg-type]
    elif value < minimum:  # type: ignore[operator]
        raise InputError(field, f"must be >= {minimum}, got {value}")
    if value > maximum:  # type: ignore[operator]
        raise _too_large(field, maximum, value)  # type: ignore[arg-type]
    return value  # type: ignore[return-value]


def check_count(items: Iterable[object], field: str) -> None:
    """At most :data:`MAX_COUNT` entries in ``items`` (tasks, robots, jobs, ...)."""
    n = sum(1 for _ in items)
    if n > MAX_COUNT:
        raise InputError(
            field, f'has {n} entries; robosched supports at most {MAX_COUNT} (see README "Supported magnitudes")'
        )


def check_horizon(horizon: int, field: str = "horizon") -> None:
    """Refuse an instance whose horizon (its kind's ``horizon()``) exceeds :data:`MAX_HORIZON`:
    each time may be in range while their sum, which the models' domains and big-Ms span,
    is not."""
    if horizon > MAX_HORIZON:
        raise InputError(
            field,
            f"the instance's horizon (all the work plus the latest release) is {horizon}, more than "
            f'{MAX_HORIZON} (robosched\'s largest supported horizon; see README "Supported magnitudes")',
        )
