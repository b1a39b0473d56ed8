"""Robot symmetry of the transport CP-SAT model: interchangeable robots, the row that
breaks their symmetry, and the relabelling that makes a hint satisfy it.

Why apart from the families: the row is valid for the instance, not for a model the user
has tied to robots, so :func:`build` leaves it out and :func:`~.method.solve` adds it.
"""

from __future__ import annotations

from dataclasses import replace

from robosched.formulations.cpsat.transport.variables import Slot, TransportCpModel
from robosched.problems.schedule import Schedule
from robosched.problems.transport import TransportProblem


def interchangeable_robots(problem: TransportProblem) -> list[list[int]]:
    """Groups (two or more, by index) of robots that no schedule can tell apart: the same
    start station and the same failure time (none, or equal). Swapping two of them in a
    valid schedule gives a valid schedule with the same makespan; robots are otherwise
    alike (one travel matrix; zones and move conflicts name stations, not robots)."""
    groups: dict[tuple[str, int | None], list[int]] = {}
    for i, r in enumerate(problem.robots):
        groups.setdefault((r.start, problem.failure_time(r.id)), []).append(i)
    return [g for g in groups.values() if len(g) > 1]


def anchor_slot(cm: TransportCpModel) -> Slot | None:
    """The move that symmetry breaking places: the first job's first move, never optional."""
    slot = next((sl for sl in cm.slots if sl.leg == 0), None)
    return slot if slot is not None and slot.key not in cm.present else None


def break_robot_symmetry(cm: TransportCpModel) -> bool:
    """Add: of each group of :func:`interchangeable_robots`, only the group's first robot
    may make the first job's first move. Valid for the instance (relabel two robots of a
    group in any schedule), not for a model the caller has tied to robots (a move pinned
    to a robot), which is why :func:`build` leaves it out and :func:`solve` adds it; a
    hint must be relabelled to match (:func:`canonical_robots`). Returns whether anything
    was added.

    Why: CP-SAT's own symmetry detection finds none in this model (its log on
    Bilge-Ulusoy: no generators), and two identical robots double the assignments a
    proof by exhaustion must close. This replaces a stronger form kept in :func:`build`
    before: "the first move goes to robot 0" whenever the robots shared a start, which
    ignored failures (EX12 with V1 failing at 0 was reported infeasible)."""
    anchor = anchor_slot(cm)
    groups = interchangeable_robots(cm.problem) if cm.problem.has_transport else []
    if anchor is None or not groups:
        return False
    for group in groups:
        for r in group[1:]:
            cm.model.add(cm.carrier[anchor.key][r] == 0)
    return True


def canonical_robots(cm: TransportCpModel, schedule: Schedule) -> Schedule:
    """``schedule`` with interchangeable robots relabelled so that it satisfies
    :func:`break_robot_symmetry` (the robot of the first job's first move, where it is
    not its group's first, swaps names with that one); otherwise ``schedule`` itself."""
    p = cm.problem
    anchor = anchor_slot(cm)
    if anchor is None or not schedule.moves:
        return schedule
    job_id = p.jobs[anchor.job].id
    first = min((mv for mv in schedule.moves if mv.job == job_id), key=lambda mv: (mv.start, mv.end), default=None)
    if first is None:
        return schedule
    r = next((i for i, robot in enumerate(p.robots) if robot.id == first.robot), None)  # None: unknown, add_hint says so
    for group in interchangeable_robots(p):
        if r in group[1:]:
            a, b = first.robot, p.robots[group[0]].id
            swap = {a: b, b: a}
            moves = tuple(replace(mv, robot=swap.get(mv.robot, mv.robot)) for mv in schedule.moves)
            return replace(schedule, moves=moves)
    return schedule
