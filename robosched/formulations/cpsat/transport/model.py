"""Building the transport CP-SAT model: :data:`FAMILIES`, the constraint families in the
order :func:`build` adds them (as PyJobShop's ortools ``Constraints``).

Why a list: each family is one function with one job, later families use the variables of
earlier ones, and a reader (or a test) sees the whole model in one place.
"""

from __future__ import annotations

from collections.abc import Callable

from ortools.sat.python import cp_model

from robosched.analysis.transport import job_moves
from robosched.formulations.cpsat.transport import constraints, robots
from robosched.formulations.cpsat.transport.variables import TransportCpModel, objective_signature
from robosched.formulations.deadline import Deadline, deadline_of, families
from robosched.problems.schedule import Schedule
from robosched.problems.transport import TransportProblem

Family = Callable[[TransportCpModel], None]

#: (name, function) of every constraint family, in the order :func:`build` adds them
FAMILIES: tuple[tuple[str, Family], ...] = families(
    constraints.operations,
    constraints.job_flow,
    constraints.moves,
    constraints.buffers,
    constraints.machine_no_overlap,
    robots.robot_assignment,
    robots.robot_travel,
    robots.robot_pairs,
    robots.zones,
    robots.move_conflicts,
    constraints.disruptions,
    constraints.makespan,
)


def schedule_visits(problem: TransportProblem, schedule: Schedule) -> frozenset[tuple[int, int, str]]:
    """The buffer visits ``schedule`` makes, as :func:`build`'s ``visits``: per move into a
    buffer, (job index, index of the job's first operation after it, buffer id)."""
    kinds = {s.id: s.kind for s in problem.stations}
    jidx = {j.id: i for i, j in enumerate(problem.jobs)}
    runs: dict[str, list[tuple[int, int]]] = {}
    for r in schedule.operations:
        runs.setdefault(r.job, []).append((r.start, r.operation))
    out = set()
    for mv in schedule.moves:
        if kinds.get(mv.destination) == "buffer":
            after = [op for start, op in runs.get(mv.job, []) if start >= mv.end]
            if after:
                out.add((jidx[mv.job], min(after), mv.destination))
    return frozenset(out)


def build(
    problem: TransportProblem,
    *,
    buffers: bool = False,
    robot_workload: bool = False,
    deadline: Deadline | float | None = None,
    visits: frozenset[tuple[int, int, str]] | None = None,
) -> TransportCpModel:
    """The CP-SAT model with makespan minimisation set; add constraints before solving.

    ``buffers``: let a job rest in one buffer between two consecutive operations (an
    optional pair of moves machine -> buffer -> machine instead of the direct move).
    The model is the constraint families of :data:`FAMILIES`, in that order;
    ``robot_workload=True`` adds the redundant :func:`~.robots.robot_workload` (off by
    default: see docs/studies/transport-exact.md).

    Parameters
    ----------
    problem
        The transport instance (a job shop, with or without robots).
    buffers
        Offer buffer visits between consecutive operations.
    robot_workload
        Add the redundant per-robot workload family.
    visits
        With ``buffers``: offer only these visits, (job index, index of the operation
        after the visit, buffer id), e.g. :func:`schedule_visits` of a hint, so that the
        model holds that schedule at little more than the buffer-free model's size;
        ``None``: every buffer between every two operations.
    deadline
        A ``time.perf_counter()`` time (or a
        :class:`~robosched.formulations.deadline.Deadline`) checked between the families
        and every few arcs of the robots' routes and pairs: past it the build raises
        :class:`~robosched.formulations.deadline.BuildTimeout` (a method's time limit
        counts the build). ``None``: the build runs to the end.

    Returns
    -------
    TransportCpModel
        The CP-SAT model and its operation, move and robot-route variables, for a user
        to extend before :func:`solve_model`.
    """
    cm = TransportCpModel(problem, cp_model.CpModel(), problem.horizon())
    cm.buffer_visits = buffers and problem.has_transport and bool(problem.buffers)
    cm.visits_only = visits
    cm.moves = job_moves(problem)
    dl = deadline_of(deadline)
    dl.total = len(FAMILIES)
    cm.deadline = dl
    dl.run(FAMILIES, cm)
    if robot_workload:
        dl.check()
        robots.robot_workload(cm)
    cm.deadline = Deadline(None)
    cm.built_objective = objective_signature(cm.model)
    cm.keep_as_built()
    return cm
