"""Fuzzing the CLI with mutated instance files.

Every example takes a valid instance (shipped in ``instances/`` or freshly generated),
applies one or two mutations (drop / rename / retype / duplicate / extreme value, at any
depth; see ``tests/helpers/fuzz_mutations.py``) and runs the real CLI in this process:
``solve FILE --method M --time-limit 2 --out OUT`` (cpsat with one thread, or a
heuristic), ``info FILE`` and ``validate FILE SCHEDULE``. The contract: exit 2 with
exactly one line ``robosched: error: FILE: ...`` and nothing written, or exit 0 with a
result whose schedule passes the validator against the loaded instance. Never a
traceback, never a partial file. Outcomes are recorded with ``hypothesis.event`` (see
them with ``pytest --hypothesis-show-statistics``); ``benchmarks/fuzz_inputs.py`` prints
the counts per mutation class and outcome.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from tests.helpers.fuzz_mutations import (
    HEURISTICS,
    MUTATIONS,
    base_instances,
    check_info,
    check_linked_outputs,
    check_solve,
    check_validate,
    false_claims,
    known_bug,
    mutate,
    reference_schedule,
    run_cli,
    write_json,
)

KINDS = ("temporal", "coalition", "transport")
FAST_HEURISTICS = {k: tuple(m for m in v if m != "tercio") for k, v in HEURISTICS.items()}  # tercio: ~1-2 s (HiGHS)

_BASES: dict[str, list[tuple[str, dict[str, Any]]]] = {}
_REFERENCE: dict[tuple[str, int], Path] = {}
_TMP = tempfile.TemporaryDirectory(prefix="robosched-fuzz-")


def bases(kind: str) -> list[tuple[str, dict[str, Any]]]:
    if kind not in _BASES:
        _BASES[kind] = base_instances(kind)
    return _BASES[kind]


def reference(kind: str, index: int) -> Path:
    """A heuristic's result file for the unmutated base instance (computed once)."""
    key = (kind, index)
    if key not in _REFERENCE:
        _REFERENCE[key] = reference_schedule(kind, bases(kind)[index][1], Path(_TMP.name) / f"{kind}-{index}")
    return _REFERENCE[key]


def draw_mutated(data: st.DataObject, kind: str) -> tuple[int, dict[str, Any], list[str]]:
    index = data.draw(st.integers(0, len(bases(kind)) - 1), label="base")
    doc = bases(kind)[index][1]
    applied = []
    for _ in range(data.draw(st.integers(1, 2), label="mutations")):
        cls = data.draw(st.sampled_from(MUTATIONS), label="class")
        doc, what = mutate(doc, cls, lambda n: data.draw(st.integers(0, n - 1)))
        applied.append(what)
    event(f"mutation class: {'+'.join(a.split()[0] for a in applied)}")
    return index, doc, applied


def assert_contract(cases: list[Any], applied: list[str]) -> None:
    for c in cases:
        event(f"{c.command}: {c.outcome}")
        bug = known_bug(c)
        if bug:
            event(f"known bug: {bug}")
    bad = [f"{c.command}: {c.outcome}: {'; '.join(c.problems)}" for c in cases if c.problems and not known_bug(c)]
    assert not bad, f"after {applied}:\n" + "\n".join(bad)


def fuzz_instance(data: st.DataObject, kind: str, methods: tuple[str, ...]) -> None:
    index, doc, applied = draw_mutated(data, kind)
    method = data.draw(st.sampled_from(methods), label="method")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        inst = write_json(folder / "mutated.json", doc)
        cases = [
            check_solve(inst, method, folder),
            check_info(inst),
            check_validate(inst, reference(kind, index)),
        ]
        assert_contract(cases, applied)
        assert sorted(p.name for p in folder.iterdir()) in (["mutated.json"], ["mutated.json", "out"])


FAST = settings(
    max_examples=50, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow], database=None
)
HEAVY = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("kind", KINDS)
@FAST
@given(data=st.data())
def test_mutated_instance(kind: str, data: st.DataObject) -> None:
    fuzz_instance(data, kind, ("cpsat", *FAST_HEURISTICS[kind]))


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
@HEAVY
@given(data=st.data())
def test_mutated_instance_heavy(kind: str, data: st.DataObject) -> None:
    fuzz_instance(data, kind, ("cpsat", "milp", *HEURISTICS[kind]))


@pytest.mark.parametrize("kind", KINDS)
@settings(max_examples=25, deadline=None, derandomize=True, database=None)
@given(data=st.data())
def test_mutated_result_file(kind: str, data: st.DataObject) -> None:
    """``validate GOOD_INSTANCE MUTATED_RESULT``: exit 0/1 (violations) or one line, exit 2."""
    index = data.draw(st.integers(0, len(bases(kind)) - 1), label="base")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        inst = write_json(folder / "instance.json", bases(kind)[index][1])
        doc = json.loads(reference(kind, index).read_text())
        cls = data.draw(st.sampled_from(MUTATIONS), label="class")
        doc, what = mutate(doc, cls, lambda n: data.draw(st.integers(0, n - 1)))
        event(f"mutation class: {cls}")
        sched = write_json(folder / "result.json", doc)
        assert_contract([check_validate(inst, sched)], [what])


@pytest.mark.parametrize("kind", KINDS)
@settings(max_examples=12, deadline=None, derandomize=True, database=None)
@given(data=st.data())
def test_magnitudes_are_refused_or_answered_truly(kind: str, data: st.DataObject) -> None:
    """One integer field (a time, capacity, count or team size) at 10**7 ... 10**30: one
    line and exit 2 where robosched's supported magnitudes end, else an answer whose
    ``infeasible`` or ``optimal`` no heuristic disproves and whose claims ``validate``
    accepts (a 10**19 duration once made the MILP "prove" a feasible instance infeasible)."""
    index = data.draw(st.integers(0, len(bases(kind)) - 1), label="base")
    doc, what = mutate(bases(kind)[index][1], "magnitude", lambda n: data.draw(st.integers(0, n - 1)))
    method = data.draw(st.sampled_from(("cpsat", "milp", *FAST_HEURISTICS[kind])), label="method")
    event(f"{what.split(' = ')[1]}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        inst = write_json(folder / "mutated.json", doc)
        case = check_solve(inst, method, folder, time_limit=1)
        event(f"{method}: {case.outcome}")
        result = folder / "out" / "result.json"
        if case.outcome.startswith("exit0") and result.exists():
            case.problems += false_claims(inst, result, folder)
        assert not case.problems, f"{what}, {method}: {case.problems}"


@pytest.mark.parametrize("kind", KINDS)
def test_outputs_never_written_through_symlinks(kind: str, tmp_path: Path) -> None:
    """``solve``, ``report`` and ``simulate`` into folders whose output names are symlinks
    to the user's files elsewhere replace the links and leave those files alone; a report
    keeps the user's own PNGs that only match its name patterns (``gantt_*``, ``solved_*``).
    Each of these wrote through the links, or deleted the PNGs, before."""
    inst = write_json(tmp_path / "instance.json", bases(kind)[0][1])
    cases = check_linked_outputs(kind, inst, reference(kind, 0), tmp_path / "links")
    bad = [f"{c.command}: {c.outcome}: {'; '.join(c.problems)}" for c in cases if c.problems]
    assert not bad, "\n".join(bad)
    # a report refuses to append to a linked rows.jsonl (exit 2, one line); the rest replace the links
    assert all(c.outcome in ("exit0", "exit2") for c in cases), [(c.command, c.outcome) for c in cases]


def test_unmutated_bases_solve(tmp_path: Path) -> None:
    """The starting points are valid: every base file solves with exit 0 and a valid schedule."""
    for kind in KINDS:
        for i, (label, doc) in enumerate(bases(kind)):
            inst = write_json(tmp_path / f"{kind}-{i}.json", doc)
            case = check_solve(inst, FAST_HEURISTICS[kind][0], tmp_path / f"{kind}-{i}")
            assert case.outcome.startswith("exit0") and not case.problems, (label, case)


def test_runner_reports_tracebacks(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """The harness itself: an exception escaping cli.main is caught and counted as a failure."""
    import robosched.io

    def boom(path: Any) -> Any:
        raise KeyError("boom")

    monkeypatch.setattr(robosched.io, "load_problem", boom)
    inst = write_json(tmp_path / "i.json", bases("temporal")[0][1])
    assert run_cli("info", str(inst)).exception is not None
    case = check_info(inst)
    assert case.outcome == "traceback:KeyError" and case.problems


# ---------------------------------------------------------------------------- bugs the fuzzer found
def _edited(rel: str, edit: Any, tmp_path: Path) -> Path:
    doc = json.loads((Path(__file__).resolve().parents[2] / "instances" / rel).read_text())
    edit(doc)
    return write_json(tmp_path / "bad.json", doc)


@pytest.mark.parametrize("command", ["info", "solve-edf", "validate"])
def test_mixed_location_dimensions_is_input_error(command: str, tmp_path: Path) -> None:
    """``tasks[6].location`` = [x, y, y] beside 2-D locations (found by the fuzzer: a
    ``zip(strict=True)`` traceback from ``Proximity.distance``) is bad input: exit 2, one
    line naming ``tasks[6].location``."""
    inst = _edited("temporal/schedulenet-00374.json", lambda d: d["tasks"][6]["location"].append(1.0), tmp_path)
    if command == "info":
        case = check_info(inst)
    elif command == "validate":
        case = check_validate(inst, reference("temporal", 0))
    else:
        case = check_solve(inst, "edf", tmp_path)
    assert case.outcome.startswith("exit2") and not case.problems, case


def _end_station_is_machine(d: dict[str, Any]) -> None:
    del d["stations"][4]["kind"]  # the OUT tray becomes a machine (the default kind)


@pytest.mark.parametrize("method", ["fifo", "priority"])
def test_end_station_machine_heuristics(method: str, tmp_path: Path) -> None:
    """instances/transport/tiny-0000.json with ``stations[4].kind`` dropped (OUT, every
    job's end station with return_to_end, becomes a machine). Found by the fuzzer: fifo
    and priority died with an IndexError. A job's start or end station must be a tray or a
    buffer, so it is bad input now: exit 2, one line naming the job's ``end``."""
    inst = _edited("transport/tiny-0000.json", _end_station_is_machine, tmp_path)
    case = check_solve(inst, method, tmp_path)
    assert not case.problems, case


def test_end_station_machine_cpsat(tmp_path: Path) -> None:
    """Same instance: CP-SAT used to return a schedule the validator rejected (the model and
    the validator disagreed on a return move ending at a machine). Bad input now: exit 2."""
    inst = _edited("transport/tiny-0000.json", _end_station_is_machine, tmp_path)
    case = check_solve(inst, "cpsat", tmp_path)
    assert not case.problems, case
