"""Independent checker and metrics for coalition schedules (DBGM).

Checks every task once, team size, capabilities and payload of the team, durations,
releases (no task starts before it arrives), precedence, robots in one task at a time,
and failures.

robosched's own metrics: ``makespan``, ``resource_cost`` (excess payload of the teams
used), ``resource_cost_normalized`` (that excess over the payload used plus needed),
``idle_time`` (idle robot-time), ``idle_rate`` (share of available robot-time spent idle)
and ``weighted`` (makespan + ``resource_weight`` x resource_cost; ``resource_weight`` is
robosched's linear weight, not the paper's lambda, which weighs its imitation losses).

Beside them, the paper's definitions (DBGM, section IV-A, Table I and Eq. 7), under
``paper_*`` keys, to compare numbers with the paper's tables:

* ``paper_ms``: MS, the time all tasks are completed (the makespan);
* ``paper_ir``: IR, the count of idle robot-time steps: over the unit steps [s, s+1) of
  [0, MS), the robots neither working nor failed, summed. With unit tasks and one robot
  per task this is robots x MS - tasks, which is what Table I's IR column is;
* ``paper_rc``: RC, the excess payload summed over the assignments, team payload minus
  the task's required payload;
* ``paper_payload_ratio``: Eq. (7)'s second term, sum of (team payload - required) over
  sum of (team payload + required), between 0 and 1 (for a subteam the team's summed
  payload stands for the robot's; Eq. (8) has one robot per task);
* ``paper_objective``: Eq. (7), ``paper_ms + paper_payload_ratio`` (weight 1).
"""

from __future__ import annotations

from fractions import Fraction

from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule
from robosched.validate.violation import Violation, overlapping_pairs


def validate_coalition(problem: CoalitionProblem, schedule: Schedule) -> list[Violation]:
    out: list[Violation] = []
    tasks = {t.id: t for t in problem.tasks}
    robots = {r.id: r for r in problem.robots}
    rows: dict[str, tuple[tuple[str, ...], int, int]] = {}
    if schedule.operations or schedule.moves:
        out.append(Violation("structure", (), "coalition schedules have no operations or moves"))
    for a in schedule.assignments:
        if a.task not in tasks:
            out.append(Violation("unknown_task", (a.task,), f"task {a.task!r} is not in the instance"))
            continue
        if a.task in rows:
            out.append(Violation("duplicate_task", (a.task,), f"task {a.task!r} is scheduled more than once"))
            continue
        t = tasks[a.task]
        team = tuple(a.robots)
        unknown = [r for r in team if r not in robots]
        if unknown:
            out.append(
                Violation(
                    "unknown_robot", (a.task, *unknown), f"robots {unknown} of task {a.task!r} are not in the instance"
                )
            )
            continue
        if not team:
            out.append(Violation("team_size", (a.task,), f"task {a.task!r} has no robot"))
            continue
        if len(set(team)) != len(team):
            out.append(Violation("team_size", (a.task, *team), f"task {a.task!r} lists a robot twice"))
        if len(set(team)) > problem.max_team_size:
            out.append(
                Violation(
                    "team_size",
                    (a.task, *team),
                    f"task {a.task!r} has a team of {len(set(team))} > max_team_size {problem.max_team_size}",
                )
            )
        members = [robots[r] for r in dict.fromkeys(team)]
        caps: set[str] = set()
        for m in members:
            caps |= m.capabilities
        missing = sorted(set(t.capabilities) - caps)
        if missing:
            out.append(
                Violation(
                    "capability", (a.task, *team), f"team {list(team)} of task {a.task!r} lacks capabilities {missing}"
                )
            )
        payload = sum(m.payload for m in members)
        if payload < t.payload:
            out.append(
                Violation(
                    "payload", (a.task, *team), f"team {list(team)} of task {a.task!r} carries {payload} < {t.payload}"
                )
            )
        if a.end - a.start != t.duration:
            out.append(
                Violation(
                    "duration", (a.task,), f"task {a.task!r} lasts {a.end - a.start}, its duration is {t.duration}"
                )
            )
        if a.start < 0:
            out.append(Violation("start", (a.task,), f"task {a.task!r} starts at {a.start} < 0"))
        if a.start < t.release:
            out.append(
                Violation("release", (a.task,), f"task {a.task!r} starts at {a.start} before its release {t.release}")
            )
        rows[a.task] = (team, a.start, a.end)
    flagged = {v.ids[0] for v in out if v.ids}  # tasks with a violation of their own already
    for tid in tasks:
        if tid not in rows and tid not in flagged:
            out.append(Violation("missing_task", (tid,), f"task {tid!r} is not scheduled"))

    for before, after in problem.precedence:
        if before in rows and after in rows and rows[after][1] < rows[before][2]:
            out.append(
                Violation(
                    "precedence",
                    (before, after),
                    f"task {after!r} starts at {rows[after][1]} before its predecessor {before!r} ends at {rows[before][2]}",
                )
            )

    busy: dict[str, list[tuple[int, int, str]]] = {}
    for tid, (team, s, f) in rows.items():
        for r in dict.fromkeys(team):
            busy.setdefault(r, []).append((s, f, tid))
    for r, items in busy.items():
        for a, b in overlapping_pairs(items):
            out.append(
                Violation("robot_overlap", (r, a, b), f"robot {r!r} is in tasks {a!r} and {b!r} at the same time")
            )
    failed_at: dict[str, int] = {}
    for fl in problem.failures:
        failed_at[fl.robot] = min(fl.time, failed_at.get(fl.robot, fl.time))
    for r, t_fail in failed_at.items():
        for _start, f, tid in busy.get(r, []):
            if f > t_fail:
                out.append(
                    Violation("failure", (r, tid), f"robot {r!r} fails at {t_fail} but works on {tid!r} until {f}")
                )
    return out


def covered(intervals: list[tuple[int, int]], lo: int, hi: int) -> int:
    """Length of the union of the half-open ``intervals`` inside ``[lo, hi)``: the busy
    time of one robot, computed by merging sorted intervals (no per-time-step work)."""
    total = 0
    reach = lo  # everything before ``reach`` is counted already
    for start, end in sorted(intervals):
        start, end = max(start, reach), min(end, hi)
        if end > start:
            total += end - start
            reach = end
    return total


def coalition_metrics(problem: CoalitionProblem, schedule: Schedule) -> dict[str, float]:
    """robosched's metrics and the paper's (``paper_*``), as the module docstring defines them."""
    payload = {r.id: r.payload for r in problem.robots}
    need = {t.id: t.payload for t in problem.tasks}
    makespan = max((a.end for a in schedule.assignments), default=0)
    excess = 0
    used_plus_need = 0
    busy: dict[str, int] = dict.fromkeys(payload, 0)
    for a in schedule.assignments:
        team = list(dict.fromkeys(a.robots))
        cap = sum(payload.get(r, 0) for r in team)
        excess += cap - need.get(a.task, 0)
        used_plus_need += cap + need.get(a.task, 0)
        for r in team:
            if r in busy:
                busy[r] += a.end - a.start
    fail = {}
    for fl in problem.failures:
        fail[fl.robot] = min(fl.time, fail.get(fl.robot, fl.time))
    available = {r: min(makespan, fail.get(r, makespan)) for r in payload}
    total_available = sum(available.values())
    idle_time = sum(max(0, available[r] - busy[r]) for r in payload)
    # The paper's IR: robot r is idle in the unit step [s, s+1) when it has not failed by
    # s + 1 and works in no task overlapping that step. Times are integers, so the busy
    # steps before r's end of availability are the length of the union of its task
    # intervals clipped to [0, available[r]): merged, not enumerated, so the cost is
    # O(tasks log tasks) whatever the durations (a duration of 10^9 is one interval).
    worked: dict[str, list[tuple[int, int]]] = {r: [] for r in payload}
    for a in schedule.assignments:
        for r in dict.fromkeys(a.robots):
            if r in worked:
                worked[r].append((a.start, a.end))
    paper_ir = sum(max(0, available[r]) - covered(worked[r], 0, available[r]) for r in payload)
    ratio = excess / used_plus_need if used_plus_need else 0.0
    return {
        "makespan": makespan,
        "resource_cost": excess,
        "resource_cost_normalized": ratio,
        "idle_time": idle_time,
        "idle_rate": idle_time / total_available if total_available else 0.0,
        # exact (the weight's shortest decimal times the cost), then one rounding: 40 + 0.1 * 398
        # is 79.8, not the float product's 79.80000000000001
        "weighted": float(makespan + Fraction(repr(float(problem.resource_weight))) * excess),
        "paper_ms": makespan,
        "paper_ir": paper_ir,
        "paper_rc": excess,
        "paper_payload_ratio": ratio,
        "paper_objective": makespan + ratio,
    }
