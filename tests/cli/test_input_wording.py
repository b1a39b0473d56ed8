"""How ordinary file mistakes are worded, and what robosched accepts (README "The three
problem kinds"): an empty file is called empty, a missing kind is named as a missing
field, a UTF-8 byte-order mark is accepted, and a duration of 0 is an instantaneous task."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robosched.errors import InputError
from robosched.importers.jssp import read_jssp
from robosched.io import load_problem, load_schedule
from robosched.solve import solve
from robosched.validate import validate
from tests.cli.test_bad_input import COALITION, TEMPORAL, TRANSPORT, assert_one_line_error, call, edit, write


@pytest.mark.parametrize("content", ["", "\n  \n"])
def test_empty_file_is_called_empty(content: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    inst = write(tmp_path / "e.json", content)
    line = assert_one_line_error(call(capsys, "info", str(inst)), str(inst), "empty file")
    assert "Expecting value" not in line
    with pytest.raises(InputError, match="empty file"):
        load_schedule(inst)


def test_missing_kind_is_a_missing_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    inst = write(tmp_path / "k.json", {k: v for k, v in TEMPORAL.items() if k != "kind"})
    line = assert_one_line_error(call(capsys, "info", str(inst)), "kind: missing field 'kind' (one of temporal, coalition, transport)")
    assert "None" not in line
    inst = write(tmp_path / "k.json", {**TEMPORAL, "kind": None})
    assert_one_line_error(call(capsys, "info", str(inst)), "kind: unknown kind None (one of temporal")


@pytest.mark.parametrize("base", [TEMPORAL, COALITION, TRANSPORT], ids=lambda b: b["kind"])
def test_utf8_byte_order_mark_is_accepted(base: dict, tmp_path: Path) -> None:
    inst = tmp_path / "bom.json"
    inst.write_bytes(b"\xef\xbb\xbf" + json.dumps(base).encode())
    assert load_problem(inst).kind == base["kind"]


def test_byte_order_mark_in_result_and_jssp_files(tmp_path: Path) -> None:
    problem = load_problem(write(tmp_path / "t.json", TEMPORAL))
    result = solve(problem, "cpsat", time_limit=5, threads=1)
    res = tmp_path / "r.json"
    res.write_bytes(b"\xef\xbb\xbf" + json.dumps(result.to_dict()).encode())
    schedule, _ = load_schedule(res)
    assert schedule is not None and not validate(problem, schedule)
    jssp = tmp_path / "mini.txt"
    jssp.write_bytes(b"\xef\xbb\xbf2 2\n0 3 1 2\n1 4 0 1\n")
    assert len(read_jssp(jssp).jobs) == 2


@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_zero_duration_is_an_instantaneous_task(method: str, tmp_path: Path) -> None:
    """Allowed and solved: the zero-length task still needs its robot free at its instant."""
    data = edit(edit(TEMPORAL, "tasks.0.durations", {"a": 0, "b": 0}), "waits", [])
    problem = load_problem(write(tmp_path / "t.json", data))
    result = solve(problem, method, time_limit=5, threads=1)
    assert result.status.value == "optimal" and result.objective == 2
    coalition = load_problem(write(tmp_path / "c.json", edit(COALITION, "tasks.0.duration", 0)))
    result = solve(coalition, method, time_limit=5, threads=1)
    assert result.status.value == "optimal" and result.schedule is not None
    assert [a.end - a.start for a in result.schedule.assignments if a.task == "T1"] == [0]
