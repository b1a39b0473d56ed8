"""Transport instance fields that the loader must refuse rather than let a model misread."""

from __future__ import annotations

import json

import pytest

from robosched.errors import InputError
from robosched.io import problem_from_dict
from tests.helpers.paths import REPO


def test_an_operation_listing_a_machine_twice_is_refused() -> None:
    """``machines: ["M2", "M2"]`` once made CP-SAT "prove" ft06 infeasible (one choice
    literal per listed machine, both forced): found by the fuzzer, which a heuristic's
    valid schedule of the same file contradicted. It is bad input now, naming the field."""
    doc = json.loads((REPO / "instances" / "transport" / "ft06.json").read_text())
    machines = doc["jobs"][0]["operations"][1]["machines"]
    doc["jobs"][0]["operations"][1]["machines"] = [machines[0], machines[0]]
    with pytest.raises(InputError, match=r"jobs\[0\]\.operations\[1\]\.machines: duplicate id"):
        problem_from_dict(doc)
