"""Gantt charts: one PNG per kind, written atomically, rows as documented."""

from __future__ import annotations

from pathlib import Path

from robosched.generators import generate
from robosched.plotting import _rows, gantt
from robosched.problems import Assignment, Move, OperationRun, Schedule


def test_temporal_and_coalition(tmp_path: Path) -> None:
    temporal = generate("temporal", "small-r2", 1, seed=0)[0]
    sched = Schedule((Assignment(temporal.tasks[0].id, ("0",), 0, 5), Assignment(temporal.tasks[1].id, ("1",), 2, 4)))
    rows, bars = _rows(temporal, sched)
    assert rows == ["0", "1"] and len(bars) == 2
    out = gantt(temporal, sched, tmp_path / "t.png", title="t")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    coalition = generate("coalition", "tiny", 1, seed=0)[0]
    team = Schedule((Assignment(coalition.tasks[0].id, ("R1", "R2"), 0, 3),))
    rows, bars = _rows(coalition, team)
    assert rows == ["R1", "R2", "R3"] and [b[0] for b in bars] == ["R1", "R2"]  # on every member's row
    gantt(coalition, team, tmp_path / "c.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.png", "t.png"]  # no temporary files left


def test_transport(tmp_path: Path) -> None:
    p = generate("transport", "ifac-fixed", 1, seed=0)[0]
    job = p.jobs[0]
    machine = job.operations[0].machines[0]
    sched = Schedule(
        operations=(OperationRun(job.id, 0, machine, 32, 60),),
        moves=(Move("U1", job.id, "IN", machine, 0, 12),),
    )
    rows, bars = _rows(p, sched)
    assert rows == ["M1", "M2", "M3", "M4", "M5", "U1", "U2"]
    assert (machine, 12, 32, "", job.id, True) in bars  # the set-up of 20, hatched, before processing
    gantt(p, sched, tmp_path / "sub" / "x.png")
    assert (tmp_path / "sub" / "x.png").stat().st_size > 1000
