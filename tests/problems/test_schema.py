"""The instance files' JSON Schemas agree with the loaders: every bundled and generated
instance validates, and malformed files are refused by both the schema and the loader."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from robosched import cli
from robosched.errors import InputError
from robosched.io import problem_from_dict, problem_to_dict
from robosched.problems.common import MAX_COUNT, MAX_TIME
from robosched.problems.schema import SCHEMAS, schema

jsonschema = pytest.importorskip("jsonschema")

ROOT = Path(__file__).resolve().parents[2]
BUNDLED = sorted((ROOT / "instances").glob("*/*.json"))


def validator(kind: str) -> Any:
    return jsonschema.Draft202012Validator(schema(kind))


def schema_errors(data: dict[str, Any]) -> list[str]:
    return [e.message for e in validator(data["kind"]).iter_errors(data)]


def bundled(kind: str) -> dict[str, Any]:
    path = next(p for p in BUNDLED if p.parent.name == kind)
    return json.loads(path.read_text(encoding="utf-8"))


@pytest.mark.parametrize("kind", list(SCHEMAS))
def test_each_schema_is_a_valid_draft_2020_12_schema(kind: str) -> None:
    s = schema(kind)
    jsonschema.Draft202012Validator.check_schema(s)
    assert s["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert s["properties"]["kind"] == {"const": kind, "description": "The problem kind."}
    assert s["additionalProperties"] is False


def test_every_kind_has_bundled_instances() -> None:
    assert {p.parent.name for p in BUNDLED} == set(SCHEMAS)


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_bundled_instance_validates_against_its_kind(path: Path) -> None:
    data = json.loads(path.read_text(encoding="utf-8"))
    assert data["kind"] == path.parent.name
    assert schema_errors(data) == []


def test_every_generator_preset_validates() -> None:
    from robosched.generators import PRESETS, generate

    for kind, names in PRESETS.items():
        for name in names:
            for problem in generate(kind, name, 1, seed=3):
                assert schema_errors(problem_to_dict(problem)) == [], (kind, name)


def _set(data: dict[str, Any], path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    out = copy.deepcopy(data)
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


def _drop(data: dict[str, Any], path: tuple[Any, ...]) -> dict[str, Any]:
    out = copy.deepcopy(data)
    node = out
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]
    return out


# (kind, how the file is broken, the field the loader names)
MALFORMED = [
    ("temporal", lambda d: _drop(d, ("robots",)), "robots"),
    ("temporal", lambda d: _drop(d, ("tasks", 0, "durations")), "tasks[0].durations"),
    ("temporal", lambda d: _set(d, ("tasks", 0, "deadline"), "soon"), "tasks[0].deadline"),
    ("temporal", lambda d: _set(d, ("tasks", 0, "dedline"), 10), "tasks[0].dedline"),
    ("temporal", lambda d: _set(d, ("robot",), ["R1"]), "robot"),
    ("temporal", lambda d: _set(d, ("tasks",), []), "tasks"),
    ("temporal", lambda d: _set(d, ("stn_edges",), [{"source": "origin", "target": "x", "bound": 1}]),
     "stn_edges[0].target"),
    ("coalition", lambda d: _drop(d, ("capabilities",)), "capabilities"),
    ("coalition", lambda d: _drop(d, ("robots", 0, "payload")), "robots[0].payload"),
    ("coalition", lambda d: _set(d, ("tasks", 0, "duration"), "5"), "tasks[0].duration"),
    ("coalition", lambda d: _set(d, ("tasks", 0, "weight"), 1), "tasks[0].weight"),
    ("coalition", lambda d: _set(d, ("objective",), "fastest"), "objective"),
    ("coalition", lambda d: _set(d, ("max_team_size",), 0), "max_team_size"),
    ("coalition", lambda d: _set(d, ("robots", 0, "payload"), MAX_COUNT + 1), "robots[0].payload"),
    ("transport", lambda d: _drop(d, ("jobs", 0, "operations")), "jobs[0].operations"),
    ("transport", lambda d: _set(d, ("blocking",), "yes"), "blocking"),
    ("transport", lambda d: _set(d, ("stations", 0, "speed"), 2), "stations[0].speed"),
    ("transport", lambda d: _set(d, ("stations", 0, "kind"), "conveyor"), "stations[0].kind"),
    ("transport", lambda d: _set(d, ("jobs", 0, "operations", 0, "processing"), MAX_TIME + 1),
     "jobs[0].operations[0].processing"),
    ("transport", lambda d: _set(d, ("jobs", 0, "operations", 0, "processing"), -1),
     "jobs[0].operations[0].processing"),
    ("transport", lambda d: _set(d, ("format_version",), 2), "format_version"),
]


@pytest.mark.parametrize(("kind", "breaks", "field"), MALFORMED, ids=[f"{k}-{f}" for k, _, f in MALFORMED])
def test_malformed_files_are_refused_by_the_schema_and_the_loader(kind: str, breaks: Any, field: str) -> None:
    data = breaks(bundled(kind))
    assert schema_errors(data), "the schema accepted it"
    with pytest.raises(InputError) as exc:
        problem_from_dict(data)
    assert exc.value.field == field


def test_the_supported_magnitudes_are_the_schema_bounds() -> None:
    data = bundled("transport")
    assert schema_errors(_set(data, ("jobs", 0, "operations", 0, "processing"), MAX_TIME)) == []
    temporal = bundled("temporal")
    for deadline, ok in ((MAX_TIME, True), (MAX_TIME + 1, False)):
        assert (schema_errors(_set(temporal, ("tasks", 0, "deadline"), deadline)) == []) is ok


def test_schema_command_prints_the_schema(capsys: pytest.CaptureFixture[str]) -> None:
    for kind in SCHEMAS:
        with pytest.raises(SystemExit) as exc:
            cli.main(["schema", kind])
        assert exc.value.code in (0, None)
        assert json.loads(capsys.readouterr().out) == schema(kind)


def test_schema_command_refuses_an_unknown_kind(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main(["schema", "scheduling"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("robosched: error: KIND: unknown kind 'scheduling'") and err.count("\n") == 1
