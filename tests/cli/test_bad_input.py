"""The CLI's contract: bad input -> one line naming file and field, exit 2, no traceback,
no output file; plus the happy paths of generate, import, info, validate, methods, solve."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from robosched import cli
from robosched.solve import METHODS
from tests.helpers.cli import exit_code

REPO = Path(__file__).resolve().parents[2]
BENCH = REPO.parent / "shared" / "benchmarks"
needs_bench = pytest.mark.skipif(not BENCH.is_dir(), reason=f"benchmarks folder {BENCH} absent (a user's clone has no ../shared)")

TEMPORAL = {
    "kind": "temporal",
    "robots": ["a", "b"],
    "tasks": [{"id": "1", "durations": {"a": 2, "b": 3}}, {"id": "2", "durations": {"a": 2, "b": 2}, "deadline": 9}],
    "waits": [{"first": "1", "second": "2", "wait": 1}],
}
COALITION = {
    "kind": "coalition",
    "capabilities": ["mobility"],
    "robots": [{"id": "R1", "capabilities": ["mobility"], "payload": 5}, {"id": "R2", "capabilities": ["mobility"], "payload": 4}],
    "tasks": [{"id": "T1", "duration": 2, "capabilities": ["mobility"], "payload": 3}, {"id": "T2", "duration": 1, "payload": 8}],
    "precedence": [["T1", "T2"]],
}
TRANSPORT = {
    "kind": "transport",
    "stations": [{"id": "M1"}, {"id": "M2"}],
    "jobs": [{"id": "J1", "operations": [{"machines": ["M1"], "processing": 3}, {"machines": ["M2"], "processing": 2}]}],
}


def edit(base: dict[str, Any], path: str, value: Any, delete: bool = False) -> dict[str, Any]:
    """A deep copy of ``base`` with ``path`` (dots, list indices as ints) set or deleted."""
    data = json.loads(json.dumps(base))
    *parents, last = [int(p) if p.isdigit() else p for p in path.split(".")]
    node = data
    for p in parents:
        node = node[p]
    if delete:
        del node[last]
    else:
        node[last] = value
    return data


BAD_CASES: dict[str, tuple[Any, str]] = {
    # name: (file content (str = raw text), field named in the message)
    "malformed-json": ('{"kind": "temporal", "robots": [', "malformed JSON at line 1"),
    "empty-file": ("", "empty file"),
    "blank-file": (" \n\t\n", "empty file"),
    "not-an-object": ("[1, 2]", "(top level)"),
    "unknown-kind": ({**TEMPORAL, "kind": "factory"}, "kind"),
    "missing-kind": ({k: v for k, v in TEMPORAL.items() if k != "kind"}, "missing field 'kind' (one of temporal"),
    "missing-field-temporal": (edit(TEMPORAL, "tasks", None, delete=True), "tasks"),
    "missing-field-task-id": (edit(TEMPORAL, "tasks.0.id", None, delete=True), "tasks[0].id"),
    "missing-field-coalition": (edit(COALITION, "robots.1.payload", None, delete=True), "robots[1].payload"),
    "missing-field-transport": (edit(TRANSPORT, "jobs.0.operations.1.processing", None, delete=True), "jobs[0].operations[1].processing"),
    "unknown-id-wait": (edit(TEMPORAL, "waits.0.first", "99"), "waits[0].first"),
    "unknown-id-stn-edge": ({**TEMPORAL, "stn_edges": [{"source": "1:finish", "target": "7:start", "bound": 3}]}, "stn_edges[0].target"),
    "unknown-id-precedence": (edit(COALITION, "precedence.0.1", "T9"), "precedence[0][1]"),
    "unknown-id-failure": ({**COALITION, "failures": [{"robot": "R7", "time": 3}]}, "failures[0].robot"),
    "unknown-id-machine": (edit(TRANSPORT, "jobs.0.operations.0.machines", ["M9"]), "jobs[0].operations[0].machines"),
    "unknown-robot-duration": (edit(TEMPORAL, "tasks.0.durations", {"zz": 2}), "tasks[0].durations"),
    "negative-duration-temporal": (edit(TEMPORAL, "tasks.0.durations.a", -2), "tasks[0].durations.a"),
    "negative-duration-coalition": (edit(COALITION, "tasks.0.duration", -1), "tasks[0].duration"),
    "negative-processing": (edit(TRANSPORT, "jobs.0.operations.0.processing", -3), "jobs[0].operations[0].processing"),
    "precedence-cycle-coalition": (edit(COALITION, "precedence", [["T1", "T2"], ["T2", "T1"]]), "precedence"),
    "precedence-cycle-temporal": (
        edit(TEMPORAL, "waits", [{"first": "1", "second": "2"}, {"first": "2", "second": "1"}]),
        "waits",
    ),
    "deadline-before-shortest-finish": (edit(TEMPORAL, "tasks.1.deadline", 1), "tasks[1].deadline"),
    "deadline-before-release-plus-duration": (edit(edit(TEMPORAL, "tasks.1.release", 8), "tasks.1.deadline", 9), "tasks[1].deadline"),
    "no-robot-can-do-temporal": (edit(TEMPORAL, "tasks.0.durations", {}), "tasks[0].durations"),
    "no-subteam-can-do": (edit(COALITION, "tasks.1.payload", 10), "tasks[1]"),
    "no-subteam-capability": (
        edit(edit(COALITION, "capabilities", ["mobility", "flying"]), "tasks.0.capabilities", ["flying"]),
        "tasks[0]",
    ),
    "empty-instance-temporal": (edit(TEMPORAL, "tasks", []), "tasks"),
    "empty-instance-robots": (edit(TEMPORAL, "robots", []), "robots"),
    "empty-instance-coalition": (edit(COALITION, "tasks", []), "tasks"),
    "empty-instance-transport": (edit(TRANSPORT, "jobs", []), "jobs"),
    "wrong-type": (edit(TEMPORAL, "tasks.0.durations.a", "two"), "tasks[0].durations.a"),
    # found by mutating the bundled instances (twelfth session): the temporal and transport
    # kinds rejected these, the coalition kind took the earlier failure, the zones took both
    "robot-fails-twice-coalition": (
        {**COALITION, "failures": [{"robot": "R1", "time": 3}, {"robot": "R1", "time": 5}]}, "failures[1].robot",
    ),
    "duplicate-zone-id": (
        {**TRANSPORT, "zones": [{"id": "z", "stations": ["M1"]}, {"id": "z", "stations": ["M2"]}]}, "zones",
    ),
}


# One case per kind of bad input the issue names; these run as real subprocesses (the rest
# in-process, same code path, to keep the suite fast on a shared machine).
SUBPROCESS_CASES = [
    "malformed-json",
    "missing-field-temporal",
    "unknown-id-wait",
    "negative-duration-coalition",
    "precedence-cycle-coalition",
    "deadline-before-shortest-finish",
    "no-subteam-can-do",
    "empty-instance-transport",
    "unknown-kind",
]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    """The CLI as a user runs it: a fresh interpreter, ``python -m robosched.cli``."""
    return subprocess.run([sys.executable, "-m", "robosched.cli", *args], capture_output=True, text=True, timeout=120, cwd=REPO)


class Ran:
    """What an in-process ``cli.main`` call left: exit code, stdout, stderr."""

    def __init__(self, returncode: int, stdout: str, stderr: str) -> None:
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def call(capsys: pytest.CaptureFixture[str], *args: str) -> Ran:
    """``cli.main(args)`` in this process (same code path as the console script)."""
    capsys.readouterr()
    try:
        cli.main(list(args))
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return Ran(code, captured.out, captured.err)


def write(path: Path, content: Any) -> Path:
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return path


def assert_one_line_error(proc: Any, *needles: str) -> str:
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr + proc.stdout
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("robosched: error: ")
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def _solve_bad(tmp_path: Path, case: str, runner: Any) -> None:
    content, field = BAD_CASES[case]
    bad = write(tmp_path / f"{case}.json", content)
    out, png = tmp_path / "result.json", tmp_path / "g.png"
    proc = runner("solve", str(bad), "--method", "cpsat", "--out", str(out), "--gantt", str(png))
    assert_one_line_error(proc, str(bad), field)
    assert proc.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == [bad.name]  # no output, not even a temp file


@pytest.mark.parametrize("case", SUBPROCESS_CASES)
def test_bad_instance_subprocess(case: str, tmp_path: Path) -> None:
    """``solve BAD --out R --gantt G``: exit 2, one line naming file and field, nothing written."""
    _solve_bad(tmp_path, case, run)


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_instance(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _solve_bad(tmp_path, case, lambda *a: call(capsys, *a))


@pytest.mark.parametrize("case", ["malformed-json", "unknown-id-wait", "no-subteam-can-do", "empty-instance-transport"])
def test_bad_instance_info_and_validate(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    content, field = BAD_CASES[case]
    bad = write(tmp_path / "bad.json", content)
    assert_one_line_error(call(capsys, "info", str(bad)), str(bad), field)
    sched = write(tmp_path / "s.json", {"assignments": []})
    assert_one_line_error(call(capsys, "validate", str(bad), str(sched)), str(bad), field)


def test_bad_schedule_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    inst = write(tmp_path / "i.json", TEMPORAL)
    sched = write(tmp_path / "s.json", {"assignments": [{"task": "1", "robots": ["a"], "start": "zero", "end": 2}]})
    assert_one_line_error(run("validate", str(inst), str(sched)), str(sched), "assignments[0].start")
    assert_one_line_error(call(capsys, "validate", str(inst), str(tmp_path / "missing.json")), "missing.json", "no such file")
    assert_one_line_error(call(capsys, "solve", str(inst), "--warm-start", str(sched)), str(sched), "assignments[0].start")


def test_bad_import(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = write(tmp_path / "bad.txt", "1 2\n0 1 1\n")
    out = tmp_path / "out.json"
    assert_one_line_error(run("import", "jssp", str(bad), "--out", str(out)), str(bad), "line 2")
    assert_one_line_error(call(capsys, "import", "orlib", str(bad), "--out", str(out)), "FORMAT", "jssp")
    assert_one_line_error(call(capsys, "import", "jssp", str(bad), "--out", str(out), "--instance", "EX11"), "--instance")
    assert not out.exists()


def test_bad_generate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "gen"
    assert_one_line_error(call(capsys, "generate", "temporal", "--preset", "huge", "--out", str(out)), "preset", "small-r5")
    assert_one_line_error(call(capsys, "generate", "factory", "--out", str(out)), "kind", "temporal")
    assert_one_line_error(call(capsys, "generate", "temporal", "--count", "0", "--out", str(out)), "count")
    assert not out.exists()


def test_unavailable_method(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """A registered method whose module is not written yet: one line, exit 2."""
    monkeypatch.setitem(METHODS, ("temporal", "ghost"), "robosched.not_written_yet:solve")
    inst = write(tmp_path / "i.json", TEMPORAL)
    out = tmp_path / "r.json"
    line = assert_one_line_error(call(capsys, "solve", str(inst), "--method", "ghost", "--out", str(out)), "--method")
    assert "not available" in line
    assert not out.exists()
    assert_one_line_error(call(capsys, "solve", str(inst), "--method", "nosuch"), "method", "cpsat")


# ---------------------------------------------------------------------------- happy paths
@pytest.mark.parametrize("command", ["generate", "import", "info", "validate", "solve", "methods"])
def test_help(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code([command, "--help"]) == 0
    text = capsys.readouterr().out
    assert "Usage" in text and len(text) > 200


def test_generate_writes_named_files(tmp_path: Path) -> None:
    proc = run("generate", "temporal", "--preset", "small-r5", "--count", "3", "--seed", "5", "--out", str(tmp_path / "a"))
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == ["small-r5-0000.json", "small-r5-0001.json", "small-r5-0002.json"]
    assert exit_code(["generate", "temporal", "--preset", "small-r5", "--count", "3", "--seed", "5", "--out", str(tmp_path / "b")]) == 0
    for n in names:
        assert (tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes()


def test_import_jssp(tmp_path: Path) -> None:
    src = write(tmp_path / "mini.txt", "# tiny\n2 2\n0 3 1 2\n1 4 0 1\n")
    out = tmp_path / "mini.json"
    assert exit_code(["import", "jssp", str(src), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["kind"] == "transport" and [j["id"] for j in data["jobs"]] == ["J1", "J2"]


@needs_bench
def test_import_benchmarks(tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    assert exit_code(["import", "schedulenet", str(BENCH / "schedulenet-r5t17-00374" / "00374"), "--out", str(out)]) == 0
    assert json.loads(out.read_text()) == json.loads((REPO / "instances/temporal/schedulenet-00374.json").read_text())
    bu = BENCH / "bilge-ulusoy" / "jobsets_and_layouts.txt"
    assert exit_code(["import", "bilge-ulusoy", str(bu), "--instance", "EX11", "--out", str(out)]) == 0
    assert json.loads(out.read_text()) == json.loads((REPO / "instances/transport/bilge-ulusoy-EX11.json").read_text())
    assert exit_code(["import", "bilge-ulusoy", str(bu), "--instance", "EX23", "--return-to-end", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["return_to_end"] is True


@pytest.mark.parametrize("path", sorted((REPO / "instances").glob("*/*.json")), ids=lambda p: p.name)
def test_info_bundled(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert path.parent.name in out and "horizon" in out


def test_validate_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    inst = write(tmp_path / "i.json", TEMPORAL)
    good = write(tmp_path / "good.json", {"assignments": [
        {"task": "1", "robots": ["a"], "start": 0, "end": 2},
        {"task": "2", "robots": ["b"], "start": 3, "end": 5},
    ]})
    proc = run("validate", str(inst), str(good))
    assert proc.returncode == 0 and "feasible" in proc.stdout and "makespan=5" in proc.stdout
    bad = write(tmp_path / "bad.json", {"assignments": [
        {"task": "1", "robots": ["a"], "start": 0, "end": 2},
        {"task": "2", "robots": ["a"], "start": 1, "end": 3},
    ]})
    proc = call(capsys, "validate", str(inst), str(bad))
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) >= 2  # the wait and the robot overlap, one per line
    assert any("wait" in line for line in lines)
    result = write(tmp_path / "r.json", {"instance": "temporal", "kind": "temporal", "method": "m", "status": "infeasible", "schedule": None})
    proc = call(capsys, "validate", str(inst), str(result))
    assert proc.returncode == 1 and "no schedule" in proc.stdout


def test_methods(capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code(["methods", "temporal"]) == 0
    out = capsys.readouterr().out
    assert "cpsat" in out and "fifo" not in out
    assert exit_code(["methods"]) == 0
    assert "fifo" in capsys.readouterr().out


@pytest.mark.skipif(
    not (REPO / "robosched" / "formulations" / "cpsat" / "temporal.py").exists(), reason="temporal CP-SAT not written yet"
)
def test_solve_cpsat_then_validate(tmp_path: Path) -> None:
    inst = REPO / "instances" / "temporal" / "schedulenet-00374.json"
    out, png = tmp_path / "r.json", tmp_path / "g.png"
    proc = run("solve", str(inst), "--method", "cpsat", "--time-limit", "5", "--threads", "1", "--out", str(out), "--gantt", str(png))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["status"] in ("optimal", "feasible") and data["method"] == "cpsat"
    assert f"status     {data['status']}" in proc.stdout
    assert png.stat().st_size > 1000
    check = run("validate", str(inst), str(out))
    assert check.returncode == 0, check.stdout


# ---------------------------------------------------------------------------- no tracebacks, ever
WEIRD = [None, -1, 1.5, "x", "", True, [], {}, [1], ["x", ["y"]], {"a": 1}, {"id": []}, 10**30]


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        out += _paths(v, (*prefix, k))
    return out


@pytest.mark.parametrize("base", [TEMPORAL, COALITION, TRANSPORT], ids=["temporal", "coalition", "transport"])
def test_every_field_mutated_gives_input_error_or_problem(base: dict[str, Any]) -> None:
    """Replacing any one field with a value of the wrong shape never raises anything but
    InputError (which the CLI turns into one line), so no input can produce a traceback."""
    from robosched.errors import InputError
    from robosched.io import problem_from_dict

    for path in _paths(base):
        for value in WEIRD:
            data = json.loads(json.dumps(base))
            node = data
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = value
            try:
                problem_from_dict(data)
            except InputError as exc:
                assert "\n" not in str(exc)
            except Exception as exc:  # pragma: no cover - the failure message is the point
                pytest.fail(f"{path} = {value!r}: {type(exc).__name__}: {exc}")
