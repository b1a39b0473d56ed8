"""Import and generate cost what the file or the count holds, not what a header or a count
claims: unused jssp machines are not created, generate streams its instances and refuses
counts above MAX_GENERATE, and an --out that is a file gets a line saying what to do."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robosched import generators
from robosched.generators import MAX_GENERATE, iter_generate
from robosched.importers.jssp import read_jssp
from robosched.problems.common import MAX_COUNT
from tests.cli.test_bad_input import assert_one_line_error, call, write


def test_jssp_header_does_not_materialise_unused_machines(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = write(tmp_path / "big.txt", f"1 {MAX_COUNT}\n0 5\n")
    out = tmp_path / "big.json"
    assert call(capsys, "import", "jssp", str(src), "--out", str(out)).returncode == 0
    assert out.stat().st_size < 2000  # was 50 MB (a million stations)
    data = json.loads(out.read_text())
    assert [s["id"] for s in data["stations"]] == ["M0"]
    gaps = read_jssp(write(tmp_path / "gaps.txt", "2 9\n8 3 2 1\n2 4\n"))  # machine numbers are kept
    assert [s.id for s in gaps.stations] == ["M2", "M8"]


def test_jssp_header_above_the_count_limit_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = write(tmp_path / "huge.txt", f"1 {10**8}\n0 5\n")
    out = tmp_path / "huge.json"
    assert_one_line_error(call(capsys, "import", "jssp", str(src), "--out", str(out)), str(src), "line 1",
                          f"at most {MAX_COUNT}")
    assert not out.exists()


def test_generate_draws_one_instance_at_a_time(monkeypatch: pytest.MonkeyPatch) -> None:
    drawn: list[str] = []
    module = generators._MODULES["temporal"]
    real = module.generate_one

    def counting(preset: str, rng: object, name: str) -> object:
        drawn.append(name)
        return real(preset, rng, name)

    monkeypatch.setattr(module, "generate_one", counting)
    stream = iter_generate("temporal", "small-r2", MAX_GENERATE, 0)
    assert drawn == []
    first = next(stream)
    assert first.name == "small-r2-0000" and drawn == ["small-r2-0000"]


def test_generate_refuses_counts_above_the_limit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "gen"
    assert_one_line_error(call(capsys, "generate", "temporal", "--count", str(10**8), "--out", str(out)), "count",
                          f"at most {MAX_GENERATE}")
    assert not out.exists()


def test_generate_into_an_existing_file_says_what_to_do(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    existing = write(tmp_path / "data.json", "keep me")
    line = assert_one_line_error(call(capsys, "generate", "temporal", "--out", str(existing)), "--out", str(existing),
                                 "not a folder", "give a folder")
    assert "File exists" not in line
    assert_one_line_error(call(capsys, "generate", "temporal", "--out", str(existing / "sub")), str(existing), "is a file")
    assert existing.read_text() == "keep me"
