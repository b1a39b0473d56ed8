"""CP-SAT model of the transport kind: a (flexible) job shop whose jobs robots carry.

Why this shape: each operation is a fixed-size master interval with one presence literal
per eligible machine (the OR-Tools flexible job-shop pattern); each machine's *occupancy*
(non-blocking: ``[start - setup, end]``; blocking: from the job's arrival to its pick-up)
is an optional interval in that machine's ``NoOverlap``. With robots, every job has a fixed
chain of moves (see :mod:`robosched.analysis.transport`); a move is an interval
``[pick-up, drop-off]`` at least as long as the loaded travel, with one literal per robot.
Each robot's moves form an ``AddCircuit`` through a depot node (its start station) whose
arc literals carry the sequence-dependent empty travel, so a schedule fixes every literal
and a warm start becomes a *complete* hint. Zones are a ``NoOverlap`` over the moves that
touch them (a robot's own moves never overlap, so only other robots' moves are affected);
move conflicts are pairwise ``NoOverlap``.

Buffers: with ``buffers=True`` a job may rest in one buffer between two consecutive
operations (an optional pair of moves instead of the direct one, the stay in a
``Cumulative`` of the buffer's capacity). Off by default: the model has several times the
robot-circuit nodes, and on the IFAC cell it is slow to find anything better than the
no-buffer optimum (see docs/studies/transport-exact.md).
Either way, where an instance has buffers the model is a restriction, so the result is
``optimal`` only when it meets a bound valid for the instance itself (robot-free
relaxation and robot workload, :mod:`.bounds`, added
as a redundant constraint by :func:`solve`).

Warm start: the default hint is the always-feasible serial plan
(:func:`~robosched.analysis.transport.serial_schedule`); with blocking, CP-SAT
alone may find no schedule at all on the IFAC cell. A classic job shop (no robots,
no blocking) gets no default hint: there it only slows CP-SAT down (:func:`needs_serial_hint`).

Modules, one job each: :mod:`.variables` (the model record), :mod:`.constraints` and
:mod:`.robots` (one function per constraint family), :mod:`.model` (:data:`FAMILIES` and
:func:`build`), :mod:`.symmetry`, :mod:`.solution` (hints, :func:`schedule_values`,
extraction), :mod:`.bounds`, :mod:`.solving` (:func:`solve_model`) and :mod:`.method`
(:func:`solve`, the registered method).

Custom formulations::

    cm = build(problem)                          # every variable is in cm
    cm.model.add(cm.start[(0, 0)] >= 20)         # job 0 may not start before 20
    result = solve_model(cm, time_limit=10)      # or change cm.model's objective first
"""

from robosched.formulations.cpsat.transport.method import needs_serial_hint, solve
from robosched.formulations.cpsat.transport.model import FAMILIES, build
from robosched.formulations.cpsat.transport.solution import add_hint, extract, objective_on_values, schedule_values
from robosched.formulations.cpsat.transport.solving import (
    DYNAMIC_PRECEDENCE_MIN_OPERATIONS,
    default_parameters,
    solve_model,
)
from robosched.formulations.cpsat.transport.symmetry import (
    break_robot_symmetry,
    canonical_robots,
    interchangeable_robots,
)
from robosched.formulations.cpsat.transport.variables import Slot, TransportCpModel

__all__ = [
    "DYNAMIC_PRECEDENCE_MIN_OPERATIONS",
    "FAMILIES",
    "Slot",
    "TransportCpModel",
    "add_hint",
    "break_robot_symmetry",
    "build",
    "canonical_robots",
    "default_parameters",
    "extract",
    "interchangeable_robots",
    "needs_serial_hint",
    "objective_on_values",
    "schedule_values",
    "solve",
    "solve_model",
]
