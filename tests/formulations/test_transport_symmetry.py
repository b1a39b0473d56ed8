"""Robot symmetry in the transport CP-SAT model: identical robots are told apart only where
no schedule can tell them apart, a hint is relabelled to match, and a model the user ties
to one robot keeps every schedule (the symmetry is added by ``solve``, not ``build``)."""

from __future__ import annotations

import dataclasses

import pytest

from robosched.analysis.transport import serial_schedule
from robosched.formulations.cpsat import transport as cp
from robosched.generators import generate
from robosched.problems.schedule import Schedule
from robosched.problems.transport import RobotFailure, TransportProblem, TransportRobot
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import makespan, validate


def two_agvs(seed: int) -> TransportProblem:
    """A Bilge-Ulusoy-like cell (two AGVs starting at L/U) cut to three jobs: proven in a second."""
    p = generate("transport", "bilge-ulusoy-random", count=1, seed=seed)[0]
    return dataclasses.replace(p, jobs=p.jobs[:3], name=f"bu-random-{seed}-3jobs")


def swapped(schedule: Schedule) -> Schedule:
    """The same schedule with robots V1 and V2 exchanged."""
    names = {"V1": "V2", "V2": "V1"}
    return dataclasses.replace(
        schedule, moves=tuple(dataclasses.replace(m, robot=names.get(m.robot, m.robot)) for m in schedule.moves)
    )


def first_robot(p: TransportProblem, schedule: Schedule) -> str:
    return min((m for m in schedule.moves if m.job == p.jobs[0].id), key=lambda m: m.start).robot


@pytest.mark.parametrize("failing", ["V1", "V2"])
def test_a_robot_failing_at_once_leaves_the_other_to_do_everything(failing: str) -> None:
    # the model used to put the first move on robot 0 whenever the robots shared a start,
    # and so called an instance whose robot 0 fails at time 0 infeasible
    p = two_agvs(1)
    q = dataclasses.replace(p, failures=(RobotFailure(failing, 0),))
    res = solve(q, "cpsat", time_limit=20, threads=1)
    assert res.status is Status.OPTIMAL, res.message
    assert {m.robot for m in res.schedule.moves} == ({"V1", "V2"} - {failing})
    assert res.metrics["robot_symmetry"] == "none"  # a failing robot is not like the other


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_breaking_the_symmetry_keeps_the_optimum(seed: int) -> None:
    p = two_agvs(seed)
    on = solve(p, "cpsat", time_limit=20, threads=1)
    off = solve(p, "cpsat", time_limit=20, threads=1, robot_symmetry=False)
    assert on.status is Status.OPTIMAL and off.status is Status.OPTIMAL
    assert on.objective == off.objective
    assert on.metrics["robot_symmetry"] == "broken" and off.metrics["robot_symmetry"] == "off"
    assert first_robot(p, on.schedule) == "V1"


def test_which_robots_are_interchangeable() -> None:
    p = two_agvs(1)
    assert cp.interchangeable_robots(p) == [[0, 1]]
    apart = dataclasses.replace(p, robots=(TransportRobot("V1", "L/U"), TransportRobot("V2", p.stations[1].id)))
    assert cp.interchangeable_robots(apart) == []
    one_fails = dataclasses.replace(p, failures=(RobotFailure("V2", 30),))
    assert cp.interchangeable_robots(one_fails) == []
    both_fail = dataclasses.replace(p, failures=(RobotFailure("V1", 30), RobotFailure("V2", 30)))
    assert cp.interchangeable_robots(both_fail) == [[0, 1]]


def test_a_warm_start_on_the_other_robot_is_relabelled_and_still_a_complete_hint() -> None:
    p = two_agvs(2)
    cm = cp.build(p)
    plan = swapped(serial_schedule(p))
    assert first_robot(p, plan) == "V2" and not validate(p, plan)
    canonical = cp.canonical_robots(cm, plan)
    assert first_robot(p, canonical) == "V1"
    assert not validate(p, canonical) and makespan(p, canonical) == makespan(p, plan)
    assert cp.break_robot_symmetry(cm)
    assert cp.add_hint(cm, canonical) == ""
    res = solve(p, "cpsat", time_limit=20, threads=1, warm_start=plan)
    assert res.status is Status.OPTIMAL and "not usable" not in res.message


def test_a_model_tied_to_the_second_robot_by_the_user_keeps_its_optimum() -> None:
    p = two_agvs(3)
    cm = cp.build(p)
    anchor = next(sl for sl in cm.slots if sl.leg == 0)
    cm.model.add(cm.carrier[anchor.key][1] == 1)  # the first job's first move on V2
    tied = cp.solve_model(cm, time_limit=20, threads=1)
    free = solve(p, "cpsat", time_limit=20, threads=1)
    assert tied.status is Status.OPTIMAL, tied.message
    assert first_robot(p, tied.schedule) == "V2"
    assert tied.objective == free.objective  # the robots are alike: nothing is lost
