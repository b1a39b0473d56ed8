"""Gantt charts, simulate's chart and summary, and training curves say what they show:
axis labels, colours with a legend, deadlines on their task's row,
zero-duration and lost tasks drawn, no Python None in the summary, integer epoch ticks,
whole progress lines off a terminal."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

from matplotlib.colors import to_hex

from robosched import plotting
from robosched.cli.simulate import summary_line
from robosched.execution import Disturbances, RobotDown, simulate_run
from robosched.execution.plots import gantt_run, gantt_title, gantt_with_disturbances
from robosched.execution.simulate import RunRecord
from robosched.io import load_problem
from robosched.plotting import gantt_figure
from robosched.problems import Assignment, Schedule
from robosched.solve import solve

ROOT = Path(__file__).resolve().parents[1]
TEMPORAL = ROOT / "instances" / "temporal" / "schedulenet-00374.json"
COALITION = ROOT / "instances" / "coalition" / "failure-0000.json"


def _edf(problem):
    result = solve(problem, "edf", time_limit=2.0, threads=1)
    assert result.schedule is not None
    return result.schedule


def _legend(fig) -> set[str]:
    legend = fig.axes[0].get_legend()
    return set() if legend is None else {t.get_text() for t in legend.get_texts()}


def test_temporal_gantt_names_its_axis_and_colours_mean_deadline_or_not() -> None:
    problem = load_problem(TEMPORAL)
    fig = gantt_figure(problem, _edf(problem))
    ax = fig.axes[0]
    assert ax.get_ylabel() == "robot" and ax.get_xlabel() == "time"
    has_deadline = {t.id for t in problem.tasks if t.deadline is not None}
    for p in ax.patches:
        gid = p.get_gid() or ""
        if gid.startswith("task:"):
            palette = plotting._WARM if gid[5:] in has_deadline else plotting._COOL
            assert to_hex(p.get_facecolor()) in palette, gid
    assert {"task (no deadline)", "task with a deadline"} <= _legend(fig)
    width, _ = fig.get_size_inches() * plotting.DPI
    assert width <= 1600
    assert all(t.get_fontsize() >= plotting.FONT - 1 for t in ax.texts)


def test_deadline_is_drawn_on_its_tasks_row_with_the_task_id() -> None:
    problem = load_problem(TEMPORAL)
    sched = _edf(problem)
    fig = gantt_figure(problem, sched)
    ax = fig.axes[0]
    robots = list(problem.robots)
    deadline = {t.id: t.deadline for t in problem.tasks if t.deadline is not None}
    labels = {t.get_gid(): t for t in ax.texts if (t.get_gid() or "").startswith("deadline-label:")}
    for a in sched.assignments:
        if a.task not in deadline:
            continue
        row = robots.index(a.robots[0])
        (tick,) = [c for c in ax.collections if c.get_gid() == f"deadline:{a.task}"]
        (seg,) = tick.get_segments()
        low, high = sorted((seg[0][1], seg[1][1]))
        assert low < row < high and high - low <= 1.0  # across the task's own row, not between rows
        label = labels[f"deadline-label:{a.task}"]
        assert label.get_text() == a.task and abs(label.xy[1] - row) < 0.5


def test_a_zero_duration_task_is_drawn() -> None:
    problem = load_problem(TEMPORAL)
    sched = _edf(problem)
    first = sched.assignments[0]
    zero = Schedule((Assignment(first.task, first.robots, first.start, first.start), *sched.assignments[1:]))
    fig = gantt_figure(problem, zero)
    (marker,) = [line for line in fig.axes[0].get_lines() if line.get_gid() == f"task:{first.task}"]
    assert list(marker.get_xdata()) == [first.start] and marker.get_marker() == "D"
    assert "task of duration 0" in _legend(fig)


def test_lost_tasks_and_every_failure_are_hatched_in_the_simulated_chart(tmp_path: Path) -> None:
    problem = load_problem(COALITION)
    plan = solve(problem, "grp").schedule
    own = {f.robot for f in problem.failures}  # the instance's own failure (R1 at 10) happens too
    busy = next(a for a in plan.assignments if a.start < 9 < a.end and not own & set(a.robots))
    robot = busy.robots[0]  # fails at 9, while running ``busy``
    rec = simulate_run(problem, plan, Disturbances(failures=(RobotDown(robot, 9),)), run=0)
    assert not rec.completed
    assert any(t == busy.task and 9 in (end,) and robot in robots for t, robots, _s, end in rec.lost)
    gantt_with_disturbances(problem, rec, tmp_path / "gantt.png", runs=1)
    fig = gantt_figure(problem, rec.schedule, failures=[(f.robot, f.time) for f in rec.failures], lost=rec.lost)
    gids = {p.get_gid() for p in fig.axes[0].patches}
    assert f"lost:{busy.task}" in gids
    assert {f"failure:{f.robot}" for f in rec.failures} <= gids  # the instance's own failure and the simulated one
    assert len(rec.failures) >= 2
    assert "lost (its robot failed)" in _legend(fig)


def test_simulate_title_summary_and_choice_of_run() -> None:
    problem = load_problem(COALITION)
    unfinished = RunRecord(0, 1, "none", False, 32, Schedule(), None, broken="task T7 lost: robot R1 failed at 10")
    finished = RunRecord(3, 2, "cpsat", True, 41, Schedule(), True)
    assert gantt_run([unfinished, finished], ["none", "cpsat"]) is finished
    assert gantt_run([unfinished], ["none"]) is unfinished
    assert gantt_title(problem, finished, 30) == "failure-0000: run #3 of 30, re-planner cpsat: finished, makespan 41"
    title = gantt_title(problem, unfinished, 30)
    assert "did not finish (task T7 lost)" in title and "objective" not in title
    row = {"policy": "none", "completed": 0.0, "valid": 0.0, "makespan_mean": None, "makespan_p90": None,
           "planned_makespan": 37, "replans_mean": 0.0, "replan_latency_mean_s": None}
    line = summary_line(row)
    assert "None" not in line and "n/a" in line and " at " not in line
    done = summary_line({**row, "makespan_mean": 52.6, "makespan_p90": 55.2, "replans_mean": 2.3,
                         "replan_latency_mean_s": 0.0023})
    assert "makespan mean 52.6 (p90 55.2, planned 37), re-plans 2.3 at 0.0023 s" in done


def test_training_curve_has_integer_epoch_ticks_and_y_labels() -> None:
    from robosched.learning.training_curve import curve_figure

    history = [{"epoch": e, "loss": 10.0 / e, "val_solved": 0.5, "val_ratio": 1.1} for e in (1, 2, 3)]
    fig = curve_figure(history, [("loss", "loss")], [("val_solved", "solved share"), ("val_ratio", "makespan")])
    for ax in fig.axes:
        ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
        assert ticks and all(float(t).is_integer() for t in ticks), ticks
        assert ax.get_ylabel()


@pytest.mark.slow  # a fresh interpreter importing torch: about 10 s on 2 cores
def test_training_progress_off_a_terminal_is_whole_lines() -> None:
    code = (
        "import numpy as np, torch\n"
        "from robosched.learning.imitation import LoopSpec, fit\n"
        "w = torch.nn.Parameter(torch.zeros(1))\n"
        "spec = LoopSpec(step=lambda chunk: ((w - 1).pow(2).sum(), {'loss': 1.0}), validate=lambda: {},\n"
        "    describe=lambda row: f'epoch {row[\"epoch\"]}: ' + 'x' * 120 + ' end', better=lambda a, b: False,\n"
        "    save=lambda h: None)\n"
        "fit(list(range(4)), [w], spec, epochs=2, batch_size=2, lr=0.1, rng=np.random.default_rng(0))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = [line for line in out.stdout.splitlines() if line.strip()]
    assert lines == [f"epoch {e}: " + "x" * 120 + " end" for e in (1, 2)], out.stdout
