"""Identity of files (issue 32, item 20): results carry the fingerprint of their
instance's content, ``validate`` and ``--warm-start`` compare it, and a warm start with
ids the instance lacks (or of another kind) is refused instead of ignored."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosched.errors import InputError
from robosched.generators import generate
from robosched.identity import fingerprint
from robosched.io import load_problem, problem_from_dict, problem_to_dict, save_problem
from robosched.problems import Assignment, Schedule
from robosched.result import Result
from robosched.solve import solve
from tests.helpers.cli import run_cli

REPO = Path(__file__).resolve().parents[1]
FT06 = REPO / "instances" / "transport" / "ft06.json"


@pytest.fixture
def twins(tmp_path: Path) -> tuple[Path, Path]:
    """Two different instances with the same generated name (seeds 1 and 11)."""
    paths = []
    for seed in (1, 11):
        (p,) = generate("temporal", "small-r2", 1, seed=seed)
        path = tmp_path / f"seed{seed}" / "small-r2-0000.json"
        path.parent.mkdir()
        save_problem(p, path)
        paths.append(path)
    return paths[0], paths[1]


@pytest.mark.parametrize(("kind", "preset"), [("temporal", "small-r5"), ("coalition", "tiny"), ("transport", "tiny")])
def test_fingerprint_is_the_content_and_survives_a_save_and_load(kind: str, preset: str) -> None:
    a, b = generate(kind, preset, 2, seed=4)
    again = problem_from_dict(json.loads(json.dumps(problem_to_dict(a))))
    assert fingerprint(a) == fingerprint(again) != fingerprint(b)
    assert len(fingerprint(a)) == 16 and int(fingerprint(a), 16) >= 0


def test_every_result_carries_its_instance_fingerprint(twins: tuple[Path, Path]) -> None:
    p = load_problem(twins[0])
    r = solve(p, "edf", time_limit=5)
    assert r.instance_fingerprint == fingerprint(p)
    assert Result.from_dict(json.loads(json.dumps(r.to_dict()))).instance_fingerprint == fingerprint(p)


def test_a_result_for_a_same_named_other_instance_is_refused(
    twins: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    one, eleven = twins
    result = tmp_path / "r.json"
    assert run_cli(["solve", str(one), "-m", "edf", "-q", "-o", str(result)], capsys)[0] == 0
    assert run_cli(["validate", str(one), str(result)], capsys)[0] == 0
    theirs, ours = fingerprint(load_problem(one)), fingerprint(load_problem(eleven))
    for args in (["validate", str(eleven), str(result)],
                 ["solve", str(eleven), "-m", "cpsat", "-t", "1", "-q", "--warm-start", str(result)]):
        code, out, err = run_cli(args, capsys)
        assert code == 2 and out == "" and err.count("\n") == 1
        assert "instance_fingerprint" in err and theirs in err and ours in err and "small-r2-0000" in err


def test_an_older_result_without_a_fingerprint_gets_the_name_check(
    twins: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    one, eleven = twins
    data = solve(load_problem(one), "edf", time_limit=5).to_dict()
    del data["instance_fingerprint"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(data))
    assert run_cli(["validate", str(one), str(old)], capsys)[0] == 0
    assert run_cli(["validate", str(eleven), str(old)], capsys)[0] != 2  # same name: only the schedule is checked
    old.write_text(json.dumps({**data, "instance": "another"}))
    code, _, err = run_cli(["validate", str(one), str(old)], capsys)
    assert code == 2 and "this result is for instance another" in err


def test_a_warm_start_with_unknown_ids_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    inst = REPO / "instances" / "temporal" / "schedulenet-00374.json"
    p = load_problem(inst)
    good = solve(p, "edf", time_limit=5).schedule
    assert good is not None
    rows = list(good.assignments)
    rows[0] = Assignment("nosuchtask", rows[0].robots, rows[0].start, rows[0].end)
    rows[1] = Assignment(rows[1].task, ("nosuchrobot",), rows[1].start, rows[1].end)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(Schedule(tuple(rows)).to_dict()))
    code, out, err = run_cli(["solve", str(inst), "-m", "cpsat", "-t", "1", "-q", "--warm-start", str(bad)], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "bad.json: schedule: names ids the instance does not have" in err
    assert "tasks 'nosuchtask'" in err and "robots 'nosuchrobot'" in err
    with pytest.raises(InputError, match="nosuchtask"):
        solve(p, "cpsat", time_limit=1, warm_start=Schedule(tuple(rows)))
    partial = solve(p, "cpsat", time_limit=2, warm_start=Schedule(tuple(good.assignments[2:])))  # known ids: a hint
    assert partial.status.has_schedule


def test_a_schedule_of_another_kind_is_refused_as_a_warm_start(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    transport = solve(load_problem(FT06), "fifo", time_limit=5)
    assert transport.schedule is not None
    sched = tmp_path / "ft06.json"
    sched.write_text(json.dumps(transport.schedule.to_dict()))
    inst = REPO / "instances" / "temporal" / "schedulenet-00374.json"
    code, _, err = run_cli(["solve", str(inst), "-m", "cpsat", "-t", "1", "-q", "--warm-start", str(sched)], capsys)
    assert code == 2 and "operations or moves (a transport schedule), not a temporal schedule" in err
    with pytest.raises(InputError, match="a temporal or coalition schedule"):
        solve(load_problem(FT06), "cpsat", time_limit=1, warm_start=Schedule((Assignment("1", ("a",), 0, 1),)))


def _reference_canonical(value):
    """The fingerprint's canonical form, leaf by leaf (its first, slower definition)."""
    if isinstance(value, dict):
        return {str(k): _reference_canonical(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_reference_canonical(v) for v in value]
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def _text(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


_leaves = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20), st.text(max_size=3),
                    st.floats(allow_nan=False), st.sampled_from([0.0, -0.0, 2.0, 1e16, 0.5]))
_values = st.recursive(
    _leaves,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.lists(inner, max_size=4).map(tuple),
                            st.dictionaries(st.one_of(st.text(max_size=3), st.integers(0, 9)), inner, max_size=4)),
    max_leaves=20,
)


@settings(max_examples=200, deadline=None)
@given(_values)
def test_the_canonical_form_writes_as_the_leaf_by_leaf_one(value) -> None:
    from robosched.identity import _canonical

    assert _text(_canonical(value)) == _text(_reference_canonical(value))


@pytest.mark.parametrize(("kind", "preset"), [("temporal", "small"), ("coalition", "6r-18t"), ("transport", "ifac-random")])
def test_fingerprint_keeps_its_value(kind: str, preset: str) -> None:
    """The same digest as the leaf-by-leaf definition, so result files stay comparable."""
    import hashlib

    from robosched.identity import FINGERPRINT_CHARS, _content_fingerprint

    p = generate(kind, preset, 1, seed=5)[0]
    data = p.to_dict()
    data.pop("name", None)
    want = hashlib.sha256(_text(_reference_canonical(data)).encode("ascii")).hexdigest()[:FINGERPRINT_CHARS]
    assert _content_fingerprint(p) == want


def test_plain_containers_are_not_walked_leaf_by_leaf() -> None:
    """A 5000-task instance holds 250,000 durations; walking each in Python took most of the
    fingerprint's 0.6 s. Containers of plain leaves are kept as they are."""
    from robosched.identity import _canonical

    durations = {str(r): r + 1 for r in range(50)}
    robots = [str(r) for r in range(50)]
    assert _canonical(durations) is durations and _canonical(robots) is robots
    assert _canonical({"d": durations, "loc": [1.0, 2.5]}) == {"d": durations, "loc": [1, 2.5]}
