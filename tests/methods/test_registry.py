"""The method registry: every method's declared options match what its function takes,
the declarations refuse bad names and values in one line, and the generated docs are current."""

from __future__ import annotations

import inspect

import pytest

from robosched.errors import InputError
from robosched.methods import docs
from robosched.methods.options import check
from robosched.methods.registry import SolveSettings, specs
from robosched.solve import METHODS
from tests.helpers.paths import REPO

COMMON = ("problem", "settings")
SETTINGS = {"time_limit", "warm_start", "seed", "threads", "log"}


def test_every_method_is_registered_once_with_a_doc() -> None:
    assert len(specs()) == len(METHODS) == 30
    for s in specs():
        assert s.doc and "\n" not in s.doc and ":" in s.target
        assert METHODS[(s.kind, s.name)] == s.target


@pytest.mark.parametrize("spec", specs(), ids=lambda s: f"{s.kind}-{s.name}")
def test_declared_options_match_the_signature(spec) -> None:
    """The function takes ``(problem, settings)``, then keyword-only options: a keyword it
    names is declared, with the same default where the declaration gives a concrete one;
    a function without ``**options`` takes every declared name."""
    try:
        fn = spec.load()
    except ModuleNotFoundError as exc:  # torch absent: the learned methods
        pytest.skip(f"{spec.target}: {exc.name} missing")
    params = inspect.signature(fn).parameters
    first = [p for p in params.values() if p.kind is p.POSITIONAL_OR_KEYWORD]
    assert tuple(p.name for p in first) == COMMON, spec.target  # the common five arrive in one SolveSettings
    assert not SETTINGS & set(params), f"{spec.target}: a setting taken apart from SolveSettings"
    own = {n: p for n, p in params.items() if n not in COMMON and p.kind is p.KEYWORD_ONLY}
    declared = {o.name: o for o in spec.options}
    assert set(own) <= set(declared), f"{spec.target}: undeclared {sorted(set(own) - set(declared))}"
    for name, p in own.items():
        d = declared[name].default
        if not isinstance(d, str) or declared[name].type == "str" or d == "auto":
            assert p.default == d, f"{spec.target}: {name} defaults to {p.default!r}, declared {d!r}"
    if not any(p.kind is p.VAR_KEYWORD for p in params.values()):
        assert set(declared) <= set(own), spec.target
        assert spec.passthrough is None


def _spec(kind: str, name: str):
    return next(s for s in specs(kind) if s.name == name)


@pytest.mark.parametrize(
    ("kind", "method", "options", "field", "text"),
    [
        ("temporal", "edf", {"kye": "finish"}, "option", "did you mean 'key'"),
        ("temporal", "edf", {"key": "nope"}, "key", "must be one of deadline, finish, got 'nope'"),
        ("temporal", "gnn", {"max_backtracks": -1}, "max_backtracks", "an integer >= 0"),
        ("temporal", "gnn", {"refresh": True}, "refresh", "got True"),
        ("temporal", "gnn+ls", {"handoff": "hint"}, "option", "has no option handoff"),
        ("temporal", "tercio", {"tolerance": "0"}, "tolerance", "a number >= 0"),
        ("coalition", "dbgm", {"samples": "many"}, "samples", "or 'auto'"),
        ("coalition", "dbgm", {"noise": 100}, "noise", "in (0, 100)"),
        ("transport", "fifo", {"scheme": "delayed"}, "scheme", "active, non-delay or null"),
        ("transport", "cpsat", {"buffers": "yes"}, "buffers", "true or false"),
    ],
)
def test_a_bad_option_is_one_line_naming_it(kind, method, options, field, text) -> None:
    with pytest.raises(InputError) as err:
        check(_spec(kind, method), options)
    assert err.value.field == field and text in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_good_options_and_passthrough_names_pass() -> None:
    check(_spec("coalition", "dbgm"), {"samples": "auto", "noise": 0.5, "checkpoint": None})
    check(_spec("transport", "fifo"), {"scheme": None})
    check(_spec("temporal", "cpsat"), {"horizon": 50, "num_workers": 2, "parameters": "linearization_level: 2"})
    check(_spec("temporal", "milp"), {"mip_rel_gap": 0.1, "solver": "cbc", "anything": 1})  # cbc's names are its own


def test_a_misspelt_cpsat_parameter_names_the_closest() -> None:
    with pytest.raises(InputError, match="did you mean 'relative_gap_limit'"):
        check(_spec("temporal", "cpsat"), {"relative_gap_limt": 0.1})
    with pytest.raises(InputError, match="did you mean 'lns_share'"):
        check(_spec("temporal", "cpsat"), {"lns_shar": 0.1})


def test_settings_are_checked_once() -> None:
    s = SolveSettings.checked(time_limit=2, threads=None)
    assert s.threads >= 1 and s.time_limit == 2 and s.deadline() == s.started + 2
    with pytest.raises(InputError, match="time_limit"):
        SolveSettings.checked(time_limit=-1)


def test_the_methods_page_is_generated_from_the_registry() -> None:
    """Regenerate with ``python -m robosched.methods.docs --write``."""
    page = (REPO / "docs" / "methods.md").read_text(encoding="utf-8")
    assert docs.render(page) == page, "docs/methods.md is stale: run python -m robosched.methods.docs --write"
