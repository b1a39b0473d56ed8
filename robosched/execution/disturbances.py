"""What can go wrong while a schedule runs: duration noise and robot failures, seeded.

Why a separate module: the simulator (:mod:`.simulator`) must not know how disturbances
are drawn, and a run must be reproducible from ``(disturbances, seed, run index)`` alone,
so that a user can re-run one bad run and look at it.

* **Duration noise**: every task (coalition, temporal) or operation (transport) takes
  ``round(planned * f)`` with one factor ``f`` per task and run, drawn from
  ``distribution`` with scale ``noise``: ``lognormal`` (``exp(N(0, noise))``, the usual
  model of task times: positive, skewed to delays), ``normal`` (``1 + N(0, noise)``,
  clipped at 0.05) or ``uniform`` (``U(1 - noise, 1 + noise)``). A planned duration of
  0 stays 0; a positive one stays at least 1. ``noise`` is at most ``MAX_NOISE`` (2: a
  lognormal factor of e^2 = 7.4 is one standard deviation), and a factor at most
  ``MAX_FACTOR`` (100), so a realised duration stays within the supported magnitudes
  (a noise of 50 drew factors of e^150 and overflowed).
* **Delays**: noise is not a disruption, unless a task ends more than
  ``delay_threshold`` x the planned makespan later than the current plan says; then a
  re-planning policy re-plans from there (at most ``MAX_DELAY_REPLANS`` times a run).
* **Task arrivals**: ``random_arrivals`` new tasks, each a copy of a random instance
  task, arriving at a time drawn uniformly over the plan's makespan (:class:`Arrival`).
* **Robot failures**: given ones (``R3@40``: robot R3 stops at time 40 for good) and
  ``random_failures`` more, each a robot not yet failing, drawn uniformly, failing at a
  time drawn uniformly over the plan's makespan.
* **Machine breakdowns** (transport): given ones (``M2@40+30``: machine M2 is down from
  40 for 30, then repaired) and ``random_breakdowns`` more, each a machine drawn
  uniformly, breaking down at a time drawn uniformly over the plan's makespan, for
  ``repair`` (default: a tenth of the planned makespan).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robosched.errors import InputError

DISTRIBUTIONS = ("lognormal", "normal", "uniform")
MAX_NOISE = 2.0
MAX_FACTOR = 100.0
_FAILURE = re.compile(r"^\s*([^@\s]+)\s*@\s*(\d+)\s*$")
_BREAKDOWN = re.compile(r"^\s*([^@\s]+)\s*@\s*(\d+)\s*\+\s*(\d+)\s*$")


@dataclass(frozen=True, slots=True)
class RobotDown:
    """Robot ``robot`` stops at ``time`` and does nothing more (its running task is lost)."""

    robot: str
    time: int


@dataclass(frozen=True, slots=True)
class MachineDown:
    """Machine ``machine`` is down over ``[time, time + repair)`` (transport)."""

    machine: str
    time: int
    repair: int


@dataclass(frozen=True, slots=True)
class Arrival:
    """A task that appears at ``time``: not in the plan, known from then on.

    ``like``: the id of the instance task it copies (durations or duration, capabilities,
    payload, location); the new task has id ``id``, no deadline and (temporal) release
    ``time``."""

    id: str
    like: str
    time: int


@dataclass(frozen=True)
class Disturbances:
    noise: float = 0.0
    distribution: str = "lognormal"
    failures: tuple[RobotDown, ...] = ()
    random_failures: int = 0
    delay_threshold: float | None = None
    random_arrivals: int = 0
    breakdowns: tuple[MachineDown, ...] = ()
    random_breakdowns: int = 0
    repair: int | None = None  # repair time of a random breakdown (None: a tenth of the planned makespan)

    def __post_init__(self) -> None:
        if not (self.noise >= 0 and np.isfinite(self.noise)):
            raise InputError("--noise", f"must be a number >= 0, got {self.noise!r}")
        if self.noise > MAX_NOISE:
            raise InputError("--noise", f"must be at most {MAX_NOISE:g} (a scale, 0.1 is about 10%), got {self.noise!r}")
        if self.distribution not in DISTRIBUTIONS:
            raise InputError("--distribution", f"unknown distribution {self.distribution!r} (one of {', '.join(DISTRIBUTIONS)})")
        if self.delay_threshold is not None and not self.delay_threshold > 0:
            raise InputError("--delay-threshold", f"must be > 0, got {self.delay_threshold!r}")
        if self.random_arrivals < 0:
            raise InputError("--random-arrivals", f"must be >= 0, got {self.random_arrivals}")
        if self.random_failures < 0:
            raise InputError("--random-failures", f"must be >= 0, got {self.random_failures}")
        if self.random_breakdowns < 0:
            raise InputError("--random-breakdowns", f"must be >= 0, got {self.random_breakdowns}")
        if self.repair is not None and self.repair < 1:
            raise InputError("--repair-time", f"must be >= 1, got {self.repair}")

    def factors(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` duration factors (1 everywhere without noise)."""
        if self.noise == 0 or n == 0:
            return np.ones(n)
        if self.distribution == "lognormal":
            return np.minimum(MAX_FACTOR, np.exp(rng.normal(0.0, self.noise, n)))
        if self.distribution == "normal":
            return np.clip(1.0 + rng.normal(0.0, self.noise, n), 0.05, MAX_FACTOR)
        return rng.uniform(max(0.0, 1.0 - self.noise), 1.0 + self.noise, n)

    def failures_for(self, rng: np.random.Generator, robots: Sequence[str], makespan: int) -> tuple[RobotDown, ...]:
        """The given failures plus ``random_failures`` drawn ones (distinct robots)."""
        out = list(self.failures)
        free = [r for r in robots if r not in {f.robot for f in out}]
        for _ in range(min(self.random_failures, len(free))):
            r = free.pop(int(rng.integers(len(free))))
            out.append(RobotDown(r, int(rng.integers(0, max(1, makespan)))))
        return tuple(sorted(out, key=lambda f: (f.time, f.robot)))


    def breakdowns_for(self, rng: np.random.Generator, machines: Sequence[str], makespan: int) -> tuple[MachineDown, ...]:
        """The given breakdowns plus ``random_breakdowns`` drawn ones (no draw without them,
        so runs without breakdowns meet the same noise and failures as before)."""
        out = list(self.breakdowns)
        repair = self.repair if self.repair is not None else max(1, round(0.1 * makespan))
        for _ in range(self.random_breakdowns if machines else 0):
            m = machines[int(rng.integers(len(machines)))]
            out.append(MachineDown(m, int(rng.integers(0, max(1, makespan))), repair))
        return tuple(sorted(out, key=lambda b: (b.time, b.machine)))

    def arrivals_for(self, rng: np.random.Generator, tasks: Sequence[str], makespan: int) -> tuple[Arrival, ...]:
        """``random_arrivals`` new tasks, each like a random instance task, arriving
        uniformly within the plan's makespan (no draw at all without arrivals, so runs
        without them are the same as before arrivals existed)."""
        out = []
        for k in range(self.random_arrivals):
            like = tasks[int(rng.integers(len(tasks)))]
            out.append(Arrival(f"new{k + 1}", like, int(rng.integers(0, max(1, makespan)))))
        return tuple(sorted(out, key=lambda a: (a.time, a.id)))


def realised(duration: int, factor: float) -> int:
    """The executed length of a planned ``duration`` under ``factor``."""
    if duration <= 0:
        return 0
    return max(1, round(duration * float(factor)))


def _time(digits: str, field_name: str) -> int:
    """A time given on the command line, refused above MAX_TIME like an instance's times
    (a digit string too long for ``int`` is refused without parsing it)."""
    from robosched.problems.common import MAX_TIME, check_int

    if len(digits) > 20:
        raise InputError(field_name, f"a time must be at most {MAX_TIME}, got a {len(digits)}-digit number "
                                     '(see README "Supported magnitudes")')
    return check_int(int(digits), field_name)


def parse_failures(specs: Sequence[str] | str | None, robots: Sequence[str], field_name: str = "--failures") -> tuple[RobotDown, ...]:
    """``"R3@40,R1@100"`` (or a list of such) -> failures; unknown robots are bad input."""
    if not specs:
        return ()
    items = specs.split(",") if isinstance(specs, str) else [x for s in specs for x in s.split(",")]
    out = []
    known = set(robots)
    for item in (x for x in items if x.strip()):
        m = _FAILURE.match(item)
        if not m:
            raise InputError(field_name, f"expected ROBOT@TIME such as R3@40, got {item.strip()!r}")
        if m.group(1) not in known:
            raise InputError(field_name, f"unknown robot {m.group(1)!r} (robots: {', '.join(robots)})")
        out.append(RobotDown(m.group(1), _time(m.group(2), field_name)))
    if len({f.robot for f in out}) != len(out):
        raise InputError(field_name, "a robot can fail only once")
    return tuple(out)


def parse_breakdowns(specs: Sequence[str] | str | None, machines: Sequence[str],
                     field_name: str = "--breakdowns") -> tuple[MachineDown, ...]:
    """``"M2@40+30"`` (machine M2 down from 40 for 30; comma-separated or a list) -> breakdowns."""
    if not specs:
        return ()
    items = specs.split(",") if isinstance(specs, str) else [x for s in specs for x in s.split(",")]
    out = []
    for item in (x for x in items if x.strip()):
        m = _BREAKDOWN.match(item)
        if not m:
            raise InputError(field_name, f"expected MACHINE@TIME+REPAIR such as M2@40+30, got {item.strip()!r}")
        if m.group(1) not in set(machines):
            raise InputError(field_name, f"unknown machine {m.group(1)!r} (machines: {', '.join(machines)})")
        if int(m.group(3)) < 1:
            raise InputError(field_name, f"a repair takes at least 1, got {item.strip()!r}")
        out.append(MachineDown(m.group(1), _time(m.group(2), field_name), _time(m.group(3), field_name)))
    return tuple(out)
