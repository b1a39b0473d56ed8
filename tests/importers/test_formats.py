"""The three importers read every file in ../shared/benchmarks, and reject malformed input."""

from __future__ import annotations

from pathlib import Path

import pytest

from robosched.errors import InputError
from robosched.importers import FORMATS, read_bilge_ulusoy, read_jssp, read_schedulenet
from robosched.importers.bilge_ulusoy import instance_names, parse_instance_name
from robosched.io import problem_from_dict, problem_to_dict

BENCH = Path(__file__).resolve().parents[3] / "shared" / "benchmarks"
needs_bench = pytest.mark.skipif(not BENCH.is_dir(), reason=f"benchmarks folder {BENCH} absent (a user's clone has no ../shared)")

SCHEDULENET = BENCH / "schedulenet-r5t17-00374" / "00374"
BU_FILE = BENCH / "bilge-ulusoy" / "jobsets_and_layouts.txt"
JSSP_SIZES = {"ft06": (6, 6), "ft10": (10, 10), "ft20": (20, 5), "la01": (10, 5), "la02": (10, 5), "la03": (10, 5), "la04": (10, 5), "la05": (10, 5)}
BU_SETS = {1: (5, 13), 2: (6, 15), 3: (6, 16), 4: (5, 19), 5: (5, 13), 6: (6, 18), 7: (8, 19), 8: (6, 20), 9: (5, 17), 10: (6, 21)}


def test_formats_table() -> None:
    assert set(FORMATS) == {"schedulenet", "jssp", "bilge-ulusoy"}


@needs_bench
def test_schedulenet_00374() -> None:
    p = read_schedulenet(str(SCHEDULENET))
    assert p.name == "00374"
    assert p.robots == ("0", "1", "2", "3", "4")
    assert p.task_ids == tuple(str(i) for i in range(1, 18))
    assert dict(p.task("1").durations) == {"0": 8, "1": 7, "2": 9, "3": 8, "4": 8}
    assert dict(p.task("17").durations) == {"0": 3, "1": 2, "2": 2, "3": 3, "4": 2}
    assert {t.id: t.deadline for t in p.tasks if t.deadline is not None} == {"2": 24, "15": 26}
    # wait row "2 12 3": task 2 starts >= 3 after task 12 finishes
    assert (p.waits[0].first, p.waits[0].second, p.waits[0].wait) == ("12", "2", 3)
    assert len(p.waits) == 5
    assert p.task("1").location == (3.0, 2.0) and p.task("17").location == (3.0, 1.0)
    assert p.proximity is not None and p.proximity.threshold == 1 and p.proximity.metric == "manhattan"
    assert ("1", "2") in p.conflicting_pairs()  # same cell
    assert problem_from_dict(problem_to_dict(p)) == p


@needs_bench
@pytest.mark.parametrize("name", sorted(JSSP_SIZES))
def test_jssp_every_file(name: str) -> None:
    p = read_jssp(BENCH / "jssp" / f"{name}.txt")
    n, m = JSSP_SIZES[name]
    assert p.name == name and len(p.jobs) == n and len(p.stations) == m and not p.robots
    assert [j.id for j in p.jobs] == [f"J{i}" for i in range(1, n + 1)]
    for job in p.jobs:
        assert len(job.operations) == m
        assert sorted(o.machines[0] for o in job.operations) == sorted(f"M{k}" for k in range(m))
    assert problem_from_dict(problem_to_dict(p)) == p


@needs_bench
def test_jssp_ft06_values() -> None:
    p = read_jssp(BENCH / "jssp" / "ft06.txt")
    first = [(o.machines[0], o.processing) for o in p.jobs[0].operations]
    assert first == [("M2", 1), ("M0", 3), ("M1", 6), ("M3", 7), ("M5", 3), ("M4", 6)]
    assert sum(o.processing for j in p.jobs for o in j.operations) == 197


@needs_bench
def test_bilge_ulusoy_every_instance() -> None:
    names = instance_names(BU_FILE)
    assert len(names) == 40
    for name in names:
        p = read_bilge_ulusoy(BU_FILE, name)
        i, j = parse_instance_name(name)
        n_jobs, n_ops = BU_SETS[i]
        assert p.name == name
        assert len(p.jobs) == n_jobs and sum(len(job.operations) for job in p.jobs) == n_ops
        assert [s.id for s in p.stations] == ["L/U", "M1", "M2", "M3", "M4"]
        assert [(r.id, r.start) for r in p.robots] == [("V1", "L/U"), ("V2", "L/U")]
        assert p.loaded == p.empty and not p.blocking and not p.return_to_end
        assert all(job.start == "L/U" and job.end == "L/U" for job in p.jobs)
        assert p.loaded == read_bilge_ulusoy(BU_FILE, f"EX1{j}").loaded  # layout j, whatever the job set
        assert problem_from_dict(problem_to_dict(p)) == p


@needs_bench
def test_bilge_ulusoy_values() -> None:
    p = read_bilge_ulusoy(BU_FILE, "EX11")
    assert [(o.machines[0], o.processing) for o in p.jobs[0].operations] == [("M1", 8), ("M2", 16), ("M4", 12)]
    assert p.loaded[0] == (0, 6, 8, 10, 12) and p.loaded[4] == (6, 10, 8, 6, 0)
    q = read_bilge_ulusoy(BU_FILE, "EX104", return_to_end=True)
    assert q.name == "EX104-return" and q.return_to_end
    assert q.loaded[1] == (18, 0, 4, 6, 10)
    assert [(o.machines[0], o.processing) for o in q.jobs[5].operations] == [("M2", 19), ("M1", 21), ("M3", 11), ("M4", 15)]


@needs_bench
@pytest.mark.parametrize("bad", ["EX", "EX0", "ex", "EX115", "XX11"])
def test_bilge_ulusoy_bad_instance(bad: str) -> None:
    with pytest.raises(InputError) as err:
        read_bilge_ulusoy(BU_FILE, bad)
    assert err.value.field == "instance" and err.value.file == str(BU_FILE)


# ---------------------------------------------------------------- malformed input (tmp files)
def _write_schedulenet(tmp: Path, dur: str, ddl: str = "", wait: str = "", loc: str | None = None) -> str:
    prefix = tmp / "inst"
    (tmp / "inst_dur.txt").write_text(dur)
    (tmp / "inst_ddl.txt").write_text(ddl)
    (tmp / "inst_wait.txt").write_text(wait)
    if loc is not None:
        (tmp / "inst_loc.txt").write_text(loc)
    return str(prefix)


def test_schedulenet_minimal(tmp_path: Path) -> None:
    p = read_schedulenet(_write_schedulenet(tmp_path, "3 4\n2 2\n", "2 5\n", "2 1 1\n"))
    assert p.robots == ("0", "1") and p.task("2").deadline == 5
    assert p.waits[0].first == "1" and p.waits[0].second == "2"
    assert all(t.location is None for t in p.tasks)


@pytest.mark.parametrize(
    ("files", "suffix", "needle"),
    [
        ({"dur": "3 x\n"}, "dur", "line 1"),
        ({"dur": "3 4\n2\n"}, "dur", "line 2"),
        ({"dur": "3 -4\n"}, "dur", "negative"),
        ({"dur": ""}, "dur", "tasks"),
        ({"dur": "3 4\n", "ddl": "5 9\n"}, "ddl", "unknown task 5"),
        ({"dur": "3 4\n", "ddl": "1\n"}, "ddl", "line 1"),
        ({"dur": "3 4\n2 2\n", "wait": "1 3 2\n"}, "wait", "unknown task 3"),
        ({"dur": "3 4\n2 2\n", "loc": "1 1\n"}, "loc", "expected 2 rows"),
        ({"dur": "3 4\n", "ddl": "1 2\n"}, "dur", "deadline"),
        ({"dur": "3 4\n2 2\n", "wait": "1 2 0\n2 1 0\n"}, "dur", "cycle"),
    ],
)
def test_schedulenet_malformed(tmp_path: Path, files: dict[str, str], suffix: str, needle: str) -> None:
    prefix = _write_schedulenet(tmp_path, files["dur"], files.get("ddl", ""), files.get("wait", ""), files.get("loc"))
    with pytest.raises(InputError) as err:
        read_schedulenet(prefix)
    assert err.value.file is not None and err.value.file.endswith(f"inst_{suffix}.txt")
    assert needle in str(err.value)


def test_schedulenet_missing_files(tmp_path: Path) -> None:
    with pytest.raises(InputError) as err:
        read_schedulenet(str(tmp_path / "nothing"))
    assert "nothing_dur.txt" in str(err.value)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("", "jobs"),
        ("# only a comment\n", "jobs"),
        ("2\n", "line 1"),
        ("2 2\n0 1 1 2\n", "only 1 job lines"),
        ("1 2\n0 1 1 2\n0 1 1 1\n", "line 3"),
        ("1 2\n0 1 2 2\n", "out of range"),
        ("1 2\n0 1 1\n", "pairs"),
        ("1 2\n0 1 1 -2\n", "negative"),
        ("1 2\n0 a 1 2\n", "integers"),
    ],
)
def test_jssp_malformed(tmp_path: Path, text: str, needle: str) -> None:
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(InputError) as err:
        read_jssp(f)
    assert err.value.file == str(f) and needle in str(err.value)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("set 1: 1 jobs 1 ops\n  J1: M1(x)\nlayout 1:\n0 1 1 1 1\n", "M1(8)"),
        ("  J1: M1(3)\n", "outside"),
        ("set 1: 1 jobs 1 ops\n  J1: M7(3)\nlayout 1:\n" + "0 1 1 1 1\n" * 5, "unknown machine"),
        ("set 1: 1 jobs 1 ops\n  J1: M1(3)\nlayout 1:\n0 1 1\n", "line 4"),
        ("set 1: 1 jobs 1 ops\n  J1: M1(3)\nlayout 1:\n" + "0 1 1 1 1\n" * 3, "5x5"),
        ("set 2: 1 jobs 1 ops\n  J1: M1(3)\nlayout 1:\n" + "0 1 1 1 1\n" * 5, "job set 1"),
        ("nonsense\n", "unexpected line"),
    ],
)
def test_bilge_ulusoy_malformed(tmp_path: Path, text: str, needle: str) -> None:
    f = tmp_path / "bu.txt"
    f.write_text(text)
    with pytest.raises(InputError) as err:
        read_bilge_ulusoy(f, "EX11")
    assert err.value.file == str(f) and needle in str(err.value)
