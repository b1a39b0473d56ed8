"""Transport execution: robot failures and machine breakdowns in the kind, the executor, re-planning."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosched.errors import InputError
from robosched.execution import Disturbances, MachineDown, RobotDown, simulate, simulate_run, summary
from robosched.execution.transport import REPLAN_METHODS, realised_problem, rows_of
from robosched.generators import generate
from robosched.heuristics.transport_dispatch import Dispatcher
from robosched.heuristics.transport_priority import RULES
from robosched.io import load_problem
from robosched.problems import TransportProblem
from robosched.problems.transport import Breakdown, RobotFailure
from robosched.solve import solve
from robosched.validate import makespan, validate
from tests.helpers.paths import DATA

IFAC = "instances/transport/ifac-fixed.json"
PRESETS = ("ifac-random", "bilge-ulusoy-random", "tiny")


def _instance(preset: str, seed: int) -> TransportProblem:
    return generate("transport", preset, 1, seed=seed)[0]


# ----------------------------------------------------------------------------- the kind
def test_failures_and_breakdowns_round_trip_and_bad_input_names_the_field() -> None:
    p = load_problem(IFAC)
    q = replace(p, failures=(RobotFailure("U1", 100),), breakdowns=(Breakdown("M2", 40, 90),))
    again = TransportProblem.from_dict(json.loads(json.dumps(q.to_dict())))
    assert again.failures == q.failures and again.breakdowns == q.breakdowns
    assert "failures" not in p.to_dict() and "breakdowns" not in p.to_dict()  # files without them stay as they were
    data = p.to_dict()
    for bad, field in (
        ({"breakdowns": [{"machine": "M2", "start": 50, "end": 50}]}, "breakdowns[0].end"),
        ({"breakdowns": [{"machine": "IN", "start": 5, "end": 9}]}, "breakdowns[0].machine"),
        ({"breakdowns": [{"machine": "M2", "start": 5, "ned": 9}]}, "breakdowns[0]"),
        ({"failures": [{"robot": "U9", "time": 5}]}, "failures[0].robot"),
        ({"failures": [{"robot": "U1", "time": -5}]}, "failures[0].time"),
        ({"failures": [{"robot": "U1", "time": 5}, {"robot": "U1", "time": 9}]}, "failures"),
    ):
        with pytest.raises(InputError) as err:
            TransportProblem.from_dict({**data, **bad})
        assert err.value.field.startswith(field), (bad, err.value.field)


def test_the_validator_checks_failures_and_breakdowns() -> None:
    p = load_problem(IFAC)
    plan = solve(p, "fifo").schedule
    first = min(plan.moves, key=lambda m: m.start)
    op = plan.operations[3]
    q = replace(p, failures=(RobotFailure(first.robot, first.start),),
                breakdowns=(Breakdown(op.machine, op.start + 1, op.start + 2),))
    kinds = {v.constraint for v in validate(q, plan)}
    assert {"failure", "breakdown"} <= kinds
    # a failure after the robot's last pick-up and a breakdown after everything: nothing to report
    last = max(m.start for m in plan.moves if m.robot == first.robot)
    end = makespan(p, plan)
    ok = replace(p, failures=(RobotFailure(first.robot, last + 1),), breakdowns=(Breakdown(op.machine, end, end + 5),))
    assert validate(ok, plan) == []


@pytest.mark.parametrize("method", ["fifo", "priority", "dqn", "hopnet", "cpsat", "milp"])
def test_every_method_plans_around_failures_and_breakdowns(method: str) -> None:
    p = load_problem(IFAC) if method != "milp" else _instance("tiny", 3)
    machine = p.machines[0].id
    q = replace(p, failures=(RobotFailure(p.robots[0].id, 30),), breakdowns=(Breakdown(machine, 10, 80),))
    if method == "milp":
        q = replace(q, failures=())  # the tiny cell has one robot
    r = solve(q, method, time_limit=5.0, threads=1)
    assert r.schedule is not None, r.message
    assert validate(q, r.schedule) == []


def test_cpsat_and_milp_agree_on_a_breakdown() -> None:
    for seed in range(3):
        p = _instance("tiny", seed)
        m = p.machines[0].id
        q = replace(p, breakdowns=(Breakdown(m, 5, 25),))
        a = solve(q, "cpsat", time_limit=10.0, threads=1)
        b = solve(q, "milp", time_limit=20.0, threads=1)
        # the tiny cell has buffers, which both models leave out (so "feasible", not "optimal"):
        # the same restricted model solved to its optimum by both
        assert a.schedule is not None and b.schedule is not None
        assert a.objective == b.objective
        assert a.objective >= solve(p, "cpsat", time_limit=10.0, threads=1).objective


def test_resuming_from_nothing_is_dispatching_from_the_start() -> None:
    p = load_problem(IFAC)
    core = Dispatcher(p)
    for rule in RULES.values():
        assert core.run(rule, state=core.resume([], [], 0)).schedule == core.run(rule).schedule


# ----------------------------------------------------------------------------- executing
@pytest.mark.parametrize("preset", PRESETS)
def test_without_disturbances_a_plan_runs_as_planned_or_earlier(preset: str) -> None:
    for seed in range(2):
        p = _instance(preset, seed)
        for method in ("fifo", "dqn", "cpsat"):
            if method == "dqn" and preset == "tiny":
                continue
            plan = solve(p, method, time_limit=2.0, threads=1).schedule
            rec = simulate_run(p, plan, Disturbances(), run=0, seed=seed)
            assert rec.completed and rec.valid, (preset, method, rec.broken, rec.violations)
            assert rec.makespan <= makespan(p, plan)
            planned = rows_of(plan)
            for rid, row in rows_of(rec.schedule).items():
                assert row.start <= planned[rid].start, (rid, row, planned[rid])


@settings(max_examples=10, deadline=None)
@given(preset=st.sampled_from(PRESETS), seed=st.integers(0, 300), noise=st.sampled_from([0.1, 0.3]),
       breakdowns=st.integers(0, 2), policy=st.sampled_from(["none", "fifo", "priority", "dqn", "hopnet"]))
def test_noisy_runs_with_breakdowns_are_valid_for_their_realised_cell(
    preset: str, seed: int, noise: float, breakdowns: int, policy: str,
) -> None:
    """Breakdowns delay work but never break a plan: every run finishes, re-planned or not,
    and its executed schedule passes the validator against the realised cell."""
    p = _instance(preset, seed % 7)
    plan = solve(p, "fifo").schedule
    rec = simulate_run(p, plan, Disturbances(noise, random_breakdowns=breakdowns), run=seed, seed=2, policy=policy,
                       budget=0.2)
    assert rec.completed and rec.valid, (rec.broken, rec.violations)
    assert len(rec.replans) == (0 if policy == "none" else breakdowns)


@pytest.mark.parametrize("policy", REPLAN_METHODS)
def test_a_robot_failure_breaks_the_plan_and_every_policy_recovers(policy: str) -> None:
    p = load_problem(IFAC)
    plan = solve(p, "dqn").schedule
    d = Disturbances(0.1, failures=(RobotDown("U1", 150),))
    kept = simulate_run(p, plan, d, run=0, seed=0)
    assert not kept.completed and "robot U1 failed" in kept.broken
    rec = simulate_run(p, plan, d, run=0, seed=0, policy=policy, budget=0.3)
    assert rec.completed and rec.valid, (rec.broken, rec.violations)
    assert all(m.start < 150 for m in rec.schedule.moves if m.robot == "U1")
    assert rec.replans and rec.replans[0].ok


def test_a_breakdown_catches_the_running_operation_which_restarts_after_the_repair() -> None:
    p = load_problem(IFAC)
    plan = solve(p, "fifo").schedule
    op = max(plan.operations, key=lambda o: o.end - o.start)
    d = Disturbances(breakdowns=(MachineDown(op.machine, op.start + 2, 30),))
    rec = simulate_run(p, plan, d, run=0, seed=0)
    assert rec.completed and rec.valid, rec.violations
    ran = next(o for o in rec.schedule.operations if (o.job, o.operation) == (op.job, op.operation))
    setup = p.station(op.machine).setup
    assert ran.start >= op.start + 2 + 30 + setup
    real = realised_problem(p, {}, (), d.breakdowns)
    assert real.breakdowns == (Breakdown(op.machine, op.start + 2, op.start + 32),)


def test_policies_meet_the_same_disturbances_and_cpsat_stays_within_budget(monkeypatch) -> None:
    """The same disturbances for every policy, and each re-plan's solver is given no more
    than what is left of the budget (checked on the time limit it receives, not on the
    wall clock: a loaded machine stretches that, and tests assert no timings)."""
    from robosched.execution import kinds

    limits: list[tuple[str, float]] = []
    real = kinds.replan

    def recording(problem, rows, seg, at, policy, time_limit, *args, **kw):
        limits.append((policy, time_limit))
        return real(problem, rows, seg, at, policy, time_limit, *args, **kw)

    monkeypatch.setattr(kinds, "replan", recording)
    p = load_problem(IFAC)
    plan = solve(p, "dqn").schedule
    recs = simulate(p, plan, Disturbances(0.1, random_breakdowns=1), runs=3, seed=5,
                    policies=("none", "priority", "cpsat"), budget=0.3)
    by = {}
    for r in recs:
        by.setdefault(r.run, set()).add(tuple(r.breakdowns))
    assert all(len(v) == 1 for v in by.values())
    assert all(r.completed and r.valid for r in recs)
    lat = [x.latency_s for r in recs if r.policy == "cpsat" for x in r.replans]
    cpsat_limits = [t for policy, t in limits if policy == "cpsat"]
    assert lat and len(cpsat_limits) == len(lat) and all(0 < t <= 0.3 for t in cpsat_limits)
    rows = {s["policy"]: s for s in summary(recs)}
    assert rows["cpsat"]["completed"] == 1.0


def test_simulate_command_on_the_ifac_cell(tmp_path) -> None:
    plan = tmp_path / "cell.json"
    run = [sys.executable, "-m", "robosched"]
    assert subprocess.run([*run, "solve", IFAC, "-m", "fifo", "-o", str(plan)], capture_output=True).returncode == 0
    out = tmp_path / "sim"
    r = subprocess.run([*run, "simulate", IFAC, str(plan), "--noise", "0.1", "--random-breakdowns", "1",
                        "--replan", "none,priority", "--runs", "3", "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert {"runs.csv", "summary.json", "gantt.png", "makespans.png"} <= {x.name for x in out.iterdir()}
    assert "breakdowns" in (out / "runs.csv").read_text().splitlines()[0]
    for bad in (["--breakdowns", "M9@3+4"], ["--breakdowns", "M1@3"], ["--random-arrivals", "1"], ["--replan", "edf"]):
        r = subprocess.run([*run, "simulate", IFAC, str(plan), *bad, "--out", str(tmp_path / "bad")],
                           capture_output=True, text=True)
        assert r.returncode == 2 and "Traceback" not in r.stderr and r.stderr.count("\n") == 1, (bad, r.stderr)
        assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize(("run", "policy"), [(7, "priority"), (10, "dqn"), (13, "cpsat")])
def test_failure_and_breakdown_together_are_recovered(run: int, policy: str) -> None:
    """Found by a stress run: after U1 fails, U2 holds a job at the door of a machine whose job
    only U2 could move. The re-plan redirects the held job to a free buffer, or, with no
    buffer free, finds nothing and is tried again when the cell next changes."""
    p = _instance("ifac-random", 0 if run != 13 else 2)
    plan = solve(p, "fifo").schedule
    rec = simulate_run(p, plan, Disturbances(0.2, random_failures=1, random_breakdowns=1), run=run, seed=0 if run != 13
                       else 2, policy=policy, budget=0.1)
    assert rec.completed and rec.valid, (rec.broken, rec.violations)


def test_failures_that_leave_a_job_no_robot_are_proven_infeasible_by_every_method() -> None:
    p = load_problem(IFAC)
    dead = replace(p, failures=tuple(RobotFailure(r.id, 0) for r in p.robots))
    for method in ("fifo", "priority", "dqn", "cpsat", "milp", "dqn+cpsat"):
        r = solve(dead, method, time_limit=2.0, threads=1)
        assert r.status.value == "infeasible" and "can never be picked up" in r.message, (method, r.status, r.message)
    late = replace(p, failures=(RobotFailure(p.robots[0].id, 0), RobotFailure(p.robots[1].id, 500)))
    assert solve(late, "fifo").status.value != "infeasible"  # one robot still works long enough


def test_a_move_held_at_a_full_station_during_a_replan_is_still_running() -> None:
    """Regression (found with a CP-SAT plan, whose handovers are tight): at a breakdown, a
    robot held J3 at the door of M5, which J4 occupied; the re-plan took J3's move as ended
    at its planned time, so the resumed state put both jobs on M5."""
    from robosched.io import load_schedule

    plan, _ = load_schedule(DATA / "execution" / "ifac-fixed-cpsat-plan.json")
    p = load_problem(IFAC)
    assert validate(p, plan) == []
    for policy in ("priority", "milp"):
        rec = simulate_run(p, plan, Disturbances(0.1, random_breakdowns=1), run=0, seed=0, policy=policy, budget=1.0)
        assert rec.completed and rec.valid, (policy, rec.violations)


def test_a_plan_that_hands_a_blocking_station_over_inside_a_zone_runs() -> None:
    """A plan CP-SAT found (838, 2 s on a loaded machine) for the ``ifac-random`` instance of
    :func:`_instance` (seed 0): at 474 robot U2 drops J4 at M2 (blocking) as robot U1,
    in the same zone, picks J3 up there. The drop waits for the pick-up (blocking) and
    the pick-up for the drop's move to end (the zone): a valid plan holds that pair only
    at one instant, and the executor once deadlocked on it at 502 (22 activities "waits
    for an activity that cannot start"). Kept so that it reproduces without a solver's
    timing."""
    from robosched.io import load_schedule

    data = DATA / "execution"
    p = load_problem(data / "transport-executor-deadlock-instance.json")
    plan, _ = load_schedule(data / "transport-executor-deadlock-plan.json")
    assert validate(p, plan) == []
    rec = simulate_run(p, plan, Disturbances(), run=0, seed=0)
    assert rec.completed and rec.valid, rec.broken
    assert rec.makespan <= makespan(p, plan)
    for seed in range(4):  # noisy runs keep the handover (each executed schedule checked)
        rec = simulate_run(p, plan, Disturbances(0.2), run=0, seed=seed)
        assert rec.completed and rec.valid, (seed, rec.broken, rec.violations)


def test_a_hopnet_replan_is_no_worse_than_either_of_its_greedy_rollouts() -> None:
    """The re-plan keeps the best of the buffered rollouts and the greedy rollout of the
    cell without buffers (where the executed prefix parks no job): never worse than either."""
    import time

    from robosched.execution.transport import _plan_rest
    from robosched.learning.transport.hop_policy import rollouts

    for seed in range(3):
        (p,) = generate("transport", "ifac-random", 1, seed=900 + seed)
        plan = Dispatcher(p, buffers=False).run(RULES["mwkr"], "active").schedule
        assert plan is not None
        t = makespan(p, plan) // 3
        ops = [r for r in plan.operations if r.end <= t]
        moves = [m for m in plan.moves if m.end <= t]
        sched, why, _ = _plan_rest(p, ops, moves, t, "hopnet", time.perf_counter() + 5.0, 0)
        assert sched is not None, why
        assert validate(p, sched) == []
        buffered, _ = rollouts(p, resume=(ops, moves, t), samples=3)
        plain, _ = rollouts(p, resume=(ops, moves, t), buffers=False)
        found = [e.makespan for e in (buffered, plain) if e.makespan is not None]
        assert makespan(p, sched) <= min(found)
