"""Gantt charts say what they mean: neighbouring tasks differ in colour,
a subteam shares colour and label, transport is coloured by job, failures, deadlines and the
makespan are drawn, labels that do not fit are dropped, and the title carries the objective."""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import pytest
from matplotlib.colors import to_hex

from robosched import solve
from robosched.adapt import with_failure
from robosched.generators import generate
from robosched.io import load_problem
from robosched.plotting import gantt, gantt_figure, gantt_title
from robosched.problems import Assignment, RobotFailure, Schedule

ROOT = Path(__file__).resolve().parents[1]
INSTANCES = ROOT / "instances"


def _bars(fig: Any, prefix: str) -> list[Any]:
    """Patches whose gid starts with ``prefix`` (e.g. "task:", "job:")."""
    return [p for p in fig.axes[0].patches if (p.get_gid() or "").startswith(prefix)]


def _bars_of(fig: Any, gid: str) -> list[Any]:
    return [p for p in fig.axes[0].patches if p.get_gid() == gid]


def _row(p: Any) -> int:
    return round(p.get_y() + p.get_height() / 2)


def _colour(p: Any) -> str:
    return to_hex(p.get_facecolor())


def _labels(fig: Any) -> list[Any]:
    return [t for t in fig.axes[0].texts if (t.get_gid() or "").startswith("label:")]


def _neighbour_pairs(bars: list[Any]) -> list[tuple[Any, Any]]:
    """Bars next to each other on a row, and bars of different tasks overlapping in time."""
    pairs = []
    by_row: dict[int, list[Any]] = {}
    for p in bars:
        by_row.setdefault(_row(p), []).append(p)
    for row in by_row.values():
        row.sort(key=lambda p: p.get_x())
        pairs += list(pairwise(row))
    for a in bars:
        for b in bars:
            if _row(a) < _row(b) and a.get_x() < b.get_x() + b.get_width() and b.get_x() < a.get_x() + a.get_width():
                pairs.append((a, b))
    return [(a, b) for a, b in pairs if a.get_gid() != b.get_gid()]


def test_temporal_neighbouring_tasks_differ_in_colour_and_are_labelled() -> None:
    problem = load_problem(INSTANCES / "temporal" / "schedulenet-00374.json")
    result = solve.solve(problem, "cpsat", time_limit=10, threads=1)
    assert result.schedule is not None
    fig = gantt_figure(problem, result.schedule, title="t", objective=result.objective)
    bars = _bars(fig, "task:")
    assert len(bars) == len(problem.tasks)
    pairs = _neighbour_pairs(bars)
    assert len(pairs) > 10
    clashes = [(a.get_gid(), b.get_gid()) for a, b in pairs if _colour(a) == _colour(b)]
    assert clashes == []
    # every bar wide enough carries its task id, centred on the bar
    labels = {t.get_gid()[len("label:") :]: t for t in _labels(fig)}
    assert len(labels) >= len(problem.tasks) // 2
    for p in bars:
        task = p.get_gid()[len("task:") :]
        if task in labels:
            assert labels[task].get_text() == task
            assert labels[task].get_position()[0] == pytest.approx(p.get_x() + p.get_width() / 2)


def test_tasks_1_and_3_no_longer_share_a_colour_when_neighbours() -> None:
    """The reported case: tasks "1" and "3" side by side (and "10" between them in the old
    sorted-key palette) were both blue."""
    problem = generate("temporal", "small-r2", 1, seed=0)[0]
    ids = [t.id for t in problem.tasks]
    assert {"1", "3"} <= set(ids)
    robot = problem.robots[0]
    sched = Schedule((Assignment("1", (robot,), 0, 5), Assignment("3", (robot,), 5, 9)))
    fig = gantt_figure(problem, sched)
    one, three = _bars_of(fig, "task:1"), _bars_of(fig, "task:3")
    assert _colour(one[0]) != _colour(three[0])


def test_subteam_has_one_colour_and_one_label_on_every_members_row() -> None:
    problem = load_problem(INSTANCES / "coalition" / "failure-0000.json")
    result = solve.solve(problem, "cpsat", time_limit=10, threads=1)
    assert result.schedule is not None
    teams = [a for a in result.schedule.assignments if len(a.robots) > 1]
    assert teams, "the instance needs subteams for this test"
    fig = gantt_figure(problem, result.schedule)
    rows = {r.id: i for i, r in enumerate(problem.robots)}
    labels = _labels(fig)
    for a in teams:
        bars = _bars_of(fig, f"task:{a.task}")
        assert sorted(_row(p) for p in bars) == sorted(rows[r] for r in a.robots)
        assert len({_colour(p) for p in bars}) == 1
        mine = [t for t in labels if t.get_gid() == f"label:{a.task}"]
        assert all(t.get_text() == a.task for t in mine)
        if a.end - a.start >= 3:  # wide enough for its id at this scale
            assert sorted(round(t.get_position()[1]) for t in mine) == sorted(rows[r] for r in a.robots)
    clashes = [(a.get_gid(), b.get_gid()) for a, b in _neighbour_pairs(_bars(fig, "task:")) if _colour(a) == _colour(b)]
    assert clashes == []


def test_transport_is_coloured_by_job_on_machines_and_robots() -> None:
    problem = load_problem(INSTANCES / "transport" / "ifac-fixed.json")
    result = solve.solve(problem, "priority")
    assert result.schedule is not None and result.schedule.moves
    fig = gantt_figure(problem, result.schedule)
    n_machines = len(problem.machines)
    by_job: dict[str, set[str]] = {}
    rows_of: dict[str, set[str]] = {}
    for p in _bars(fig, "job:"):
        job = p.get_gid()[len("job:") :]
        by_job.setdefault(job, set()).add(_colour(p))
        rows_of.setdefault(job, set()).add("robot" if _row(p) >= n_machines else "machine")
    assert set(by_job) == {j.id for j in problem.jobs}
    assert all(len(c) == 1 for c in by_job.values())  # one colour per job, everywhere
    assert any(rows == {"robot", "machine"} for rows in rows_of.values())
    assert len({next(iter(c)) for c in by_job.values()}) == len(by_job)  # different jobs, different colours
    for p in _bars(fig, "setup:"):  # set-ups are outlined in their job's colour
        assert to_hex(p.get_edgecolor()) == next(iter(by_job[p.get_gid()[len("setup:") :]]))
    legend = fig.axes[0].get_legend()
    assert legend is not None and {t.get_text() for t in legend.get_texts()} >= {j.id for j in problem.jobs}


def test_failure_deadline_and_makespan_are_marked() -> None:
    base = load_problem(INSTANCES / "coalition" / "failure-0000.json")
    problem = with_failure(base, RobotFailure("R5", 9))
    sched = Schedule((Assignment(base.tasks[0].id, ("R1", "R2"), 0, 3), Assignment(base.tasks[1].id, ("R5",), 2, 7)))
    fig = gantt_figure(problem, sched)
    ax = fig.axes[0]
    rows = [r.id for r in problem.robots]
    for f in problem.failures:
        (hatch,) = [p for p in ax.patches if p.get_gid() == f"failure:{f.robot}"]
        assert hatch.get_x() == f.time and _row(hatch) == rows.index(f.robot) and hatch.get_hatch()
        assert hatch.get_x() + hatch.get_width() >= ax.get_xlim()[1] - 1e-9  # from the failure on
        (marker,) = [line for line in ax.get_lines() if line.get_gid() == f"failure-marker:{f.robot}"]
        assert list(marker.get_xdata()) == [f.time]
    (line,) = [line for line in ax.get_lines() if line.get_gid() == "makespan"]
    assert list(line.get_xdata()) == [7, 7]
    assert any(t.get_text() == "makespan 7" for t in ax.texts)

    temporal = load_problem(INSTANCES / "temporal" / "schedulenet-00374.json")
    with_deadline = {t.id: t.deadline for t in temporal.tasks if t.deadline is not None}
    assert with_deadline
    result = solve.solve(temporal, "cpsat", time_limit=10, threads=1)
    assert result.schedule is not None
    fig = gantt_figure(temporal, result.schedule)
    ticks = {c.get_gid(): c for c in fig.axes[0].collections if (c.get_gid() or "").startswith("deadline:")}
    assert set(ticks) == {f"deadline:{t}" for t in with_deadline}
    robots = list(temporal.robots)
    for a in result.schedule.assignments:
        if a.task in with_deadline:
            (seg,) = ticks[f"deadline:{a.task}"].get_segments()
            assert seg[0][0] == seg[1][0] == with_deadline[a.task]
            assert abs(seg[0][1] - robots.index(a.robots[0])) < 0.5  # on the task's row
    assert any(t.get_text() == f"makespan {result.objective:g}" for t in fig.axes[0].texts)


def test_labels_that_do_not_fit_are_dropped_at_100_tasks(tmp_path: Path) -> None:
    problem = generate("temporal", "large-r5", 1, seed=0)[0]
    assert len(problem.tasks) >= 80
    # a dense (not necessarily feasible) schedule: round robin, back to back
    free = dict.fromkeys(problem.robots, 0)
    rows = []
    for i, t in enumerate(problem.tasks):
        r = problem.robots[i % len(problem.robots)]
        d = t.durations.get(r) or min(t.durations.values())
        d = 1 if i % 7 == 0 else d  # some one-unit bars
        rows.append(Assignment(t.id, (r,), free[r], free[r] + d))
        free[r] += d
    sched = Schedule(tuple(rows))
    fig = gantt_figure(problem, sched)
    renderer = fig.canvas.get_renderer()
    bars = {p.get_gid()[len("task:") :]: p for p in _bars(fig, "task:")}
    labels = _labels(fig)
    assert 0 < len(labels) < len(bars)  # some kept, some dropped
    for t in labels:  # every label kept lies inside its bar
        box = t.get_window_extent(renderer)
        bar = bars[t.get_gid()[len("label:") :]].get_window_extent(renderer)
        assert bar.x0 <= box.x0 and box.x1 <= bar.x1
    one_unit = {a.task for a in rows if a.end - a.start == 1}
    assert one_unit and not one_unit & {t.get_gid()[len("label:") :] for t in labels}
    out = gantt(problem, sched, tmp_path / "large.png", title="large")
    assert out.stat().st_size > 1000


def test_title_carries_the_objective(tmp_path: Path) -> None:
    assert gantt_title("x: cpsat, optimal", 34.0) == "x: cpsat, optimal, objective 34"
    assert gantt_title("x", 8.7) == "x, objective 8.7"
    assert gantt_title("x", None) == "x"
    problem = load_problem(INSTANCES / "temporal" / "schedulenet-00374.json")
    sched = Schedule((Assignment(problem.tasks[0].id, (problem.robots[0],), 0, 5),))
    fig = gantt_figure(problem, sched, title="00374: cpsat, optimal", objective=34)
    assert fig.axes[0].get_title() == "00374: cpsat, optimal, objective 34"


def test_solve_gantt_title_has_the_objective(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``robosched solve --gantt`` passes the objective to the chart."""
    from typer.testing import CliRunner

    import robosched.plotting as plotting
    from robosched.cli import app

    titles: list[str] = []
    draw = plotting.gantt_figure

    def spy(*args: Any, **kwargs: Any) -> Any:
        fig = draw(*args, **kwargs)
        titles.append(fig.axes[0].get_title())
        return fig

    monkeypatch.setattr(plotting, "gantt_figure", spy)
    png = tmp_path / "g.png"
    instance = INSTANCES / "temporal" / "schedulenet-00374.json"
    res = CliRunner().invoke(
        app, ["solve", str(instance), "-m", "cpsat", "-t", "10", "--threads", "1", "--gantt", str(png)]
    )
    assert res.exit_code == 0, res.output
    assert png.stat().st_size > 1000
    assert titles and "objective 34" in titles[0] and "cpsat" in titles[0]
