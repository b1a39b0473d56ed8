"""Executing plans under noise and robot failures, with and without re-planning."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosched.execution import Disturbances, RobotDown, parse_failures, simulate, simulate_run, summary
from robosched.execution.kinds import realised_problem
from robosched.generators import generate
from robosched.io import load_problem
from robosched.solve import solve
from robosched.validate import makespan, validate

CASES = [("temporal", "small-r5", "cpsat"), ("coalition", "6r-18t", "grp")]


def _plan(kind: str, preset: str, method: str, seed: int):
    """The first feasible instance from ``seed`` on (some generated temporal ones are infeasible)."""
    for s in range(seed, seed + 50):
        p = generate(kind, preset, 1, seed=s)[0]
        r = solve(p, method, time_limit=2.0, threads=1)
        if r.schedule is not None:
            return p, r.schedule
    raise AssertionError("no feasible instance")


@pytest.mark.parametrize(("kind", "preset", "method"), CASES)
def test_without_disturbances_the_plan_runs_as_planned_or_earlier(kind: str, preset: str, method: str) -> None:
    """Dispatching a valid plan with its own durations: every task finishes, no later than
    planned, and the executed schedule is valid for the instance itself."""
    for seed in range(3):
        p, plan = _plan(kind, preset, method, seed)
        rec = simulate_run(p, plan, Disturbances(), run=0, seed=seed)
        assert rec.completed and rec.valid, rec.broken
        planned = {a.task: a for a in plan.assignments}
        for a in rec.schedule.assignments:
            assert a.start <= planned[a.task].start and a.robots == planned[a.task].robots
        assert rec.makespan <= makespan(p, plan)
        assert validate(p, rec.schedule) == []


@settings(max_examples=8, deadline=None)
@given(case=st.sampled_from(CASES), seed=st.integers(0, 500), noise=st.sampled_from([0.1, 0.3]),
       dist=st.sampled_from(["lognormal", "normal", "uniform"]))
def test_noisy_runs_are_valid_for_their_realised_instance(case: tuple[str, str, str], seed: int, noise: float,
                                                           dist: str) -> None:
    kind, preset, method = case
    p, plan = _plan(kind, preset, method, seed % 5)
    rec = simulate_run(p, plan, Disturbances(noise, dist), run=seed, seed=1)
    if kind == "temporal":  # deadlines may break under noise: the only violation allowed
        assert rec.completed
        assert all(v.startswith("[deadline]") for v in rec.violations), rec.violations
    elif not p.failures:
        assert rec.completed and rec.valid, rec.broken


def test_a_failure_without_replanning_breaks_the_plan_with_a_reason() -> None:
    p, plan = _plan("temporal", "small-r5", "cpsat", 0)
    busy = max({a.robots[0] for a in plan.assignments}, key=lambda r: sum(a.robots[0] == r for a in plan.assignments))
    first = min(a.start for a in plan.assignments if a.robots[0] == busy)
    rec = simulate_run(p, plan, Disturbances(failures=(RobotDown(busy, first + 1),)), run=0)
    assert not rec.completed and rec.valid is None
    assert f"robot {busy} failed" in rec.broken
    assert all(a.robots[0] != busy or a.end <= first + 1 for a in rec.schedule.assignments)


@pytest.mark.parametrize(("kind", "preset", "method", "policy"), [
    ("temporal", "small-r5", "cpsat", "edf"), ("temporal", "small-r5", "cpsat", "cpsat"),
    ("coalition", "6r-18t", "grp", "greedy"), ("coalition", "6r-18t", "grp", "cpsat"),
])
def test_replanning_after_a_failure_finishes_and_the_failed_robot_stops(kind: str, preset: str, method: str,
                                                                        policy: str) -> None:
    p, plan = _plan(kind, preset, method, 1)
    robots = list(p.robots) if kind == "temporal" else [r.id for r in p.robots]
    at = makespan(p, plan) // 3
    d = Disturbances(0.1, failures=(RobotDown(robots[0], at),))
    recs = simulate(p, plan, d, runs=4, seed=3, policies=(policy,), budget=1.0)
    assert all(r.replans and r.replans[0].time == at for r in recs)
    assert all(len(r.replans) == 1 or not r.replans[0].ok for r in recs)  # more only as retries of a failed one
    done = [r for r in recs if r.completed]
    assert done, [r.broken for r in recs]
    for r in done:
        assert r.valid or all(v.startswith("[deadline]") for v in r.violations), r.violations
        assert all(robots[0] not in a.robots or a.end <= at for a in r.schedule.assignments)
    real = realised_problem(p, {}, d.failures)
    if kind == "coalition":
        assert real.failure_time(robots[0]) == at


def test_runs_are_reproducible_and_policies_share_seeds() -> None:
    p, plan = _plan("coalition", "6r-18t", "grp", 2)
    d = Disturbances(0.2, random_failures=1)
    a = simulate(p, plan, d, runs=3, seed=7, policies=("none", "greedy"))
    b = simulate(p, plan, d, runs=3, seed=7, policies=("none", "greedy"))
    assert [r.row() | {"replan_latency_s": 0} for r in a] == [r.row() | {"replan_latency_s": 0} for r in b]
    assert [r.failures for r in a[:3]] == [r.failures for r in a[3:]]  # the same disturbances per policy
    rows = summary(a)
    assert [s["policy"] for s in rows] == ["none", "greedy"] and all(s["runs"] == 3 for s in rows)


def test_failure_specs_are_checked() -> None:
    assert parse_failures("R1@4, R2@9", ["R1", "R2"]) == (RobotDown("R1", 4), RobotDown("R2", 9))
    from robosched.errors import InputError

    for bad in ("R9@4", "R1", "R1@x", "R1@4,R1@5"):
        with pytest.raises(InputError):
            parse_failures(bad, ["R1", "R2"])
    with pytest.raises(InputError):
        Disturbances(noise=-1)
    with pytest.raises(InputError):
        Disturbances(distribution="cauchy")


def _cli(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "robosched", *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_simulate_command_writes_its_outputs_and_refuses_bad_input(tmp_path) -> None:
    from robosched.io import save_result

    inst = "instances/coalition/failure-0000.json"
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    p = load_problem(root / inst)
    save_result(solve(p, "grp"), tmp_path / "plan.json")
    ok = _cli("simulate", str(root / inst), "plan.json", "--noise", "0.1", "--failures", "R5@9",
              "--replan", "none,greedy", "--runs", "3", "--out", "sim", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    for f in ("runs.csv", "summary.csv", "summary.json", "makespans.png", "gantt.png"):
        assert (tmp_path / "sim" / f).stat().st_size > 0
    assert len(list((tmp_path / "sim" / "executed").glob("*.json"))) == 6
    data = json.loads((tmp_path / "sim" / "summary.json").read_text())
    assert [s["policy"] for s in data["policies"]] == ["none", "greedy"]
    from robosched.report import document as doc
    from robosched.report.writer import robustness_section

    (tmp_path / "rep").mkdir()
    blocks = robustness_section([tmp_path / "sim"], tmp_path / "rep")  # the report's optional section
    tables = [b for b in blocks if isinstance(b, doc.Table)]
    assert tables and list(tables[0].df["policy"]) == ["none", "greedy"]
    assert (tmp_path / "rep" / "robustness_0.png").exists() and (tmp_path / "rep" / "robustness_0_gantt.png").exists()
    bad_report = _cli("report", "--instances", "coalition:tiny:1", "--methods", "grp", "--robustness", "nowhere",
                      "--out", "rep2", cwd=tmp_path)
    assert bad_report.returncode == 2 and "--robustness" in bad_report.stderr and not (tmp_path / "rep2").exists()
    for args, field in (
        (("--failures", "R9@9"), "--failures"), (("--replan", "magic"), "--replan"), (("--noise", "-1"), "--noise"),
    ):
        bad = _cli("simulate", str(root / inst), "plan.json", *args, "--out", "bad", cwd=tmp_path)
        assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and field in bad.stderr, bad.stderr
        assert not (tmp_path / "bad").exists()
    transport = _cli("simulate", str(root / "instances/transport/ft06.json"), "plan.json", "--out", "bad", cwd=tmp_path)
    assert transport.returncode == 2 and "transport" in transport.stderr and not (tmp_path / "bad").exists()


@pytest.mark.parametrize(("kind", "preset", "method", "policy"), [
    ("temporal", "small-r5", "cpsat", "cpsat"), ("coalition", "6r-18t", "grp", "greedy"),
])
def test_a_delay_over_the_threshold_triggers_a_replan(kind: str, preset: str, method: str, policy: str) -> None:
    """Noise is not a disruption unless a task ends later than its plan says by more than
    the threshold; then the rest is re-planned from that moment, and the run stays valid."""
    p, plan = _plan(kind, preset, method, 4)
    quiet = simulate(p, plan, Disturbances(0.3), runs=3, seed=5, policies=(policy,))
    assert all(not r.replans for r in quiet)  # no threshold: noise alone never re-plans
    recs = simulate(p, plan, Disturbances(0.3, delay_threshold=0.02), runs=3, seed=5, policies=(policy,))
    assert any(r.replans for r in recs)
    for r in recs:
        assert all("late" in x.cause for x in r.replans) and len(r.replans) <= 10
        assert r.completed
        assert r.valid or all(v.startswith("[deadline]") for v in r.violations), r.violations
    with pytest.raises(Exception, match="delay-threshold"):
        Disturbances(delay_threshold=0)


@pytest.mark.parametrize(("kind", "preset", "method", "policy"), [
    ("temporal", "small-r5", "cpsat", "cpsat"), ("coalition", "6r-18t", "grp", "greedy"),
])
def test_arrived_tasks_are_planned_by_a_policy_and_left_undone_without_one(kind: str, preset: str, method: str,
                                                                           policy: str) -> None:
    p, plan = _plan(kind, preset, method, 6)
    d = Disturbances(0.1, random_arrivals=2)
    kept = simulate(p, plan, d, runs=3, seed=2, policies=("none",))
    replanned = simulate(p, plan, d, runs=3, seed=2, policies=(policy,))
    for r in kept:
        assert not r.completed and "arrived" in r.broken and "never planned" in r.broken
    for r in replanned:
        assert len(r.arrivals) == 2 and sum("arrived" in x.cause for x in r.replans) == 2
        assert r.completed, r.broken
        rows = r.schedule.by_task()
        for a in r.arrivals:
            assert rows[a.id].start >= a.time  # known only from its arrival on
        assert r.valid or all(v.startswith("[deadline]") for v in r.violations), r.violations


def test_deadlines_a_failure_makes_impossible_are_missed_not_a_stop() -> None:
    """After a failure no re-plan can meet every deadline: the policy finishes the work late
    (the run completes, and the validator reports each miss) instead of giving up."""
    from robosched.problems import TemporalProblem
    from robosched.problems.temporal import TemporalTask

    tasks = (TemporalTask("A", {"r1": 10, "r2": 10}, deadline=20), TemporalTask("B", {"r1": 10, "r2": 10}, deadline=20),
             TemporalTask("C", {"r1": 10, "r2": 10}, deadline=20), TemporalTask("D", {"r1": 10, "r2": 10}, deadline=20))
    p = TemporalProblem(("r1", "r2"), tasks, proximity=None, name="tight")
    plan = solve(p, "cpsat", time_limit=5.0, threads=1).schedule
    for policy in ("cpsat", "edf"):
        rec = simulate_run(p, plan, Disturbances(failures=(RobotDown("r2", 5),)), run=0, seed=0, policy=policy)
        assert rec.completed, rec.broken
        assert rec.deadline_misses >= 1 and not rec.valid
        assert all(v.startswith("[deadline]") for v in rec.violations), rec.violations
        assert rec.makespan == 40  # r1 alone: the four tasks back to back (the one lost at 5 done again)


def test_an_arrived_coalition_task_is_released_at_its_arrival() -> None:
    from robosched.execution.disturbances import Arrival
    from robosched.execution.kinds import with_arrival

    p, plan = _plan("coalition", "6r-18t", "grp", 0)
    q = with_arrival(p, Arrival("new1", p.tasks[0].id, 17))
    assert q.task("new1").release == 17
    rec = simulate_run(p, plan, Disturbances(random_arrivals=2), run=1, seed=3, policy="cpsat", budget=1.0)
    assert rec.completed and rec.valid, (rec.broken, rec.violations)
    starts = {a.task: a.start for a in rec.schedule.assignments}
    assert all(starts[a.id] >= a.time for a in rec.arrivals)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_coalition_task_never_starts_before_its_release_under_noise(seed: int) -> None:
    """A task whose predecessors and robots are done early still waits for its release: the
    plan's every third task is released at its planned start, so shorter realised
    durations would start it earlier if the executor forgot its release."""
    from dataclasses import replace

    p, plan = _plan("coalition", "6r-18t", "grp", seed)
    start = {a.task: a.start for a in plan.assignments}
    tasks = tuple(replace(t, release=start[t.id]) if i % 3 == 0 else t for i, t in enumerate(p.tasks))
    p = replace(p, tasks=tasks)
    assert validate(p, plan) == []
    release = {t.id: t.release for t in p.tasks}
    for run in range(4):
        for policy in ("none", "greedy"):
            rec = simulate_run(p, plan, Disturbances(0.3, "uniform"), run=run, seed=seed, policy=policy)
            assert rec.completed and rec.valid, (rec.broken, rec.violations[:2])
            assert all(a.start >= release[a.task] for a in rec.schedule.assignments)
