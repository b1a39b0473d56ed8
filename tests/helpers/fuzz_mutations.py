"""Mutations of valid instance files and an in-process CLI runner that classifies outcomes.

Shared by ``tests/cli/test_fuzz_inputs.py`` (hypothesis drives the choices, so failures shrink)
and ``benchmarks/fuzz_inputs.py`` (a seeded ``random.Random`` drives them, for counts).

A mutation is a pure function ``(data, choose) -> (new data, description)`` where
``choose(n)`` returns an int in ``range(n)``. Mutation classes (the issue's list):

* ``drop``: delete one key of one object, at any depth;
* ``rename``: misspell one key (swap, drop, double or change a letter; case change);
* ``retype``: replace one value (any depth, root excluded) by a value of another JSON
  type: str, int, float, list, dict, null, bool;
* ``duplicate``: copy one entry of one list (duplicate ids, repeated pairs ...);
* ``extreme``: one value becomes negative, 0, 10**12, -10**12, NaN, +-Infinity, 1e300,
  an empty list / object / string, or a huge string;
* ``magnitude``: one integer field (a time, a capacity, a count, a team size) becomes
  10**7, 10**9, 10**12, 10**19 or 10**30: robosched supports some of these and must
  refuse the rest at load (one line naming the field), never crash, hang or answer
  falsely in between.

The contract checked for every mutated file (see :func:`check_outcome`): exit 2 with
exactly one stderr line ``robosched: error: <file>: ...`` and nothing written; or exit 0
(``validate``: 0 or 1 with violations) with a result whose schedule passes the
independent validator against the loaded instance. A Python exception escaping
``cli.main`` (a traceback for the user) is always a failure.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robosched import cli
from robosched.generators import generate
from robosched.io import load_problem, problem_to_dict

Choose = Callable[[int], int]
JsonPath = tuple[str | int, ...]

REPO = Path(__file__).resolve().parents[2]
INSTANCES = REPO / "instances"

MUTATIONS = ("drop", "rename", "retype", "duplicate", "extreme", "magnitude")
MAGNITUDES = (10**7, 10**9, 10**12, 10**19, 10**30)

# Fast methods per kind: an exact one (cpsat, 1 thread) and the heuristics.
HEURISTICS = {
    "temporal": ("edf", "tercio", "priority"),
    "coalition": ("rand", "grp", "priority"),
    "transport": ("fifo", "priority"),
}
BASE_FILES = {
    "temporal": ("temporal/schedulenet-00374.json", "temporal/small-r5-0001.json"),
    "coalition": ("coalition/tiny-0000.json", "coalition/failure-0000.json"),
    "transport": ("transport/tiny-0000.json", "transport/ft06.json"),
}
GENERATED = {"temporal": ("small-r2", 1), "coalition": ("tiny", 2), "transport": ("tiny", 2)}


def base_instances(kind: str) -> list[tuple[str, dict[str, Any]]]:
    """(label, JSON dict) of the valid starting points of ``kind``: shipped files and
    small generated instances."""
    out = [(rel, json.loads((INSTANCES / rel).read_text())) for rel in BASE_FILES[kind]]
    preset, count = GENERATED[kind]
    for p in generate(kind, preset, count, seed=7):
        out.append((f"generated {kind} {p.name}", problem_to_dict(p)))
    return out


# ---------------------------------------------------------------------------- tree walking
def paths(data: Any, prefix: JsonPath = ()) -> list[JsonPath]:
    """Every path of ``data``'s tree, root first, in a deterministic order."""
    out: list[JsonPath] = [prefix]
    if isinstance(data, dict):
        for k in data:
            out += paths(data[k], (*prefix, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += paths(v, (*prefix, i))
    return out


def at(data: Any, path: JsonPath) -> Any:
    for p in path:
        data = data[p]
    return data


def _set(data: Any, path: JsonPath, value: Any) -> Any:
    if not path:
        return value
    at(data, path[:-1])[path[-1]] = value
    return data


def show(path: JsonPath) -> str:
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else str(p))
    return s or "(root)"


# ---------------------------------------------------------------------------- mutations
def _pick(items: list[Any], choose: Choose) -> Any:
    return items[choose(len(items))]


def pattern(path: JsonPath) -> str:
    """``tasks[3].location[0]`` -> ``tasks[*].location[*]``: the field, whatever the entry."""
    return "".join("[*]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".") or "(root)"


def _pick_path(candidates: list[JsonPath], choose: Choose) -> JsonPath:
    """A field first (uniformly over patterns), then one of its occurrences: rare fields
    (stn_edges, proximity, failures) are hit as often as the many task entries."""
    groups: dict[str, list[JsonPath]] = {}
    for p in candidates:
        groups.setdefault(pattern(p), []).append(p)
    return _pick(_pick(list(groups.values()), choose), choose)


def misspell(key: str, choose: Choose) -> str:
    """A near miss of ``key`` (never ``key`` itself)."""
    ops = ["swap", "drop", "double", "change", "upper"]
    for _ in range(8):
        op = _pick(ops, choose)
        if op == "swap" and len(key) >= 2:
            i = choose(len(key) - 1)
            cand = key[:i] + key[i + 1] + key[i] + key[i + 2 :]
        elif op == "drop" and len(key) >= 2:
            i = choose(len(key))
            cand = key[:i] + key[i + 1 :]
        elif op == "double" and key:
            i = choose(len(key))
            cand = key[: i + 1] + key[i:]
        elif op == "change" and key:
            i = choose(len(key))
            cand = key[:i] + _pick(list("aeiouxz_"), choose) + key[i + 1 :]
        else:
            cand = key.upper() if key.upper() != key else key + "_"
        if cand != key:
            return cand
    return key + "x"


def _type_name(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "bool"
    return {int: "int", float: "float", str: "str", list: "list", dict: "dict"}[type(v)]


RETYPE_VALUES: dict[str, list[Any]] = {
    "str": ["x", "3", "M1", "origin"],
    "int": [0, 1, 3, -1],
    "float": [0.5, 2.0, 3.7],
    "list": [[], [1], ["x"], [[1, 2]]],
    "dict": [{}, {"x": 1}],
    "null": [None],
    "bool": [True, False],
}
EXTREMES: list[Any] = [-1, -7, 0, 10**12, -(10**12), math.nan, math.inf, -math.inf, 1e300, [], {}, "", "x" * 300]


_COUNT_WORDS = ("capacity", "payload", "count", "size", "team")


def field_class(path: JsonPath) -> str:
    """What an integer field holds, for the magnitude counts: ``capacity``, ``count`` or
    ``time`` (everything else in the three formats is a time or a time bound)."""
    names = " ".join(str(p).lower() for p in path if isinstance(p, str))
    if "capacity" in names or "payload" in names:
        return "capacity"
    if any(w in names for w in _COUNT_WORDS):
        return "count"
    return "time"


def mutate(data: dict[str, Any], cls: str, choose: Choose) -> tuple[dict[str, Any], str]:
    """One mutation of class ``cls`` of a deep copy of ``data``; returns it and a
    description (``"rename tasks[2].deadline -> dedline"``). Falls back to ``retype`` when
    the tree has nothing of the kind asked (never happens on instance files)."""
    data = copy.deepcopy(data)
    every = paths(data)
    if cls in ("drop", "rename"):
        keyed = [p for p in every if p and isinstance(p[-1], str)]
        p = _pick_path(keyed, choose)
        parent = at(data, p[:-1])
        if cls == "drop":
            del parent[p[-1]]
            return data, f"drop {show(p)}"
        new = misspell(p[-1], choose)
        if new in parent:  # the misspelling hit another key of the object
            new = p[-1] + "_x"
        items = [(new if k == p[-1] else k, v) for k, v in parent.items()]  # keep the key order
        parent.clear()
        parent.update(items)
        return data, f"rename {show(p)} -> {new}"
    if cls == "duplicate":
        lists = [p for p in every if isinstance(at(data, p), list) and at(data, p)]
        if lists:
            p = _pick_path(lists, choose)
            lst = at(data, p)
            i = choose(len(lst))
            lst.insert(choose(len(lst) + 1), copy.deepcopy(lst[i]))
            return data, f"duplicate {show((*p, i))}"
        cls = "retype"
    if cls == "magnitude":
        ints = [p for p in every if p and isinstance(at(data, p), int) and not isinstance(at(data, p), bool)]
        if ints:
            p = _pick_path(ints, choose)
            value = _pick(list(MAGNITUDES), choose)
            _set(data, p, value)
            return data, f"magnitude {show(p)} = 10**{len(str(value)) - 1} ({field_class(p)})"
        cls = "retype"
    non_root = [p for p in every if p]
    p = _pick_path(non_root, choose)
    old = at(data, p)
    if cls == "extreme":
        value = _pick(EXTREMES, choose)
        _set(data, p, value)
        return data, f"extreme {show(p)} = {json.dumps(value)[:20]}"
    types = [t for t in RETYPE_VALUES if t != _type_name(old)]
    t = _pick(types, choose)
    value = _pick(RETYPE_VALUES[t], choose)
    _set(data, p, value)
    return data, f"retype {show(p)} ({_type_name(old)} -> {t} {json.dumps(value)})"


# ---------------------------------------------------------------------------- running the CLI
# Messages with which ``solve`` turns a method's bug into an ``unknown`` result: on a file
# that loads, they mean the method (or the validator) is wrong, not the input.
INTERNAL_ERROR_SIGNS = ("schedule rejected by the validator", "contract violation", "internal error")


@dataclass
class Ran:
    code: int
    stdout: str
    stderr: str
    exception: BaseException | None = None


def run_cli(*args: str) -> Ran:
    """``robosched ARGS`` in this process: exit code, stdout, stderr; an exception that
    escapes ``cli.main`` (what a user would see as a traceback) is returned, not raised."""
    out, err = io.StringIO(), io.StringIO()
    code, exc = 0, None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            cli.main(list(args))
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except Exception as e:  # the point: anything a user would see
            code, exc = 1, e
    return Ran(code, out.getvalue(), err.getvalue(), exc)


@dataclass
class Case:
    """One command on one mutated file, with the outcome class and any contract breach."""

    command: str
    outcome: str = ""
    problems: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def _error_ok(ran: Ran, named: Path | tuple[Path, ...], case: Case) -> None:
    lines = ran.stderr.strip().splitlines()
    if len(lines) != 1:
        case.problems.append(f"exit 2 with {len(lines)} stderr lines: {ran.stderr!r}")
        return
    if not lines[0].startswith("robosched: error:"):
        case.problems.append(f"exit 2 but stderr line is not 'robosched: error: ...': {lines[0]!r}")
    files = named if isinstance(named, tuple) else (named,)
    if not any(str(f) in lines[0] for f in files):
        case.problems.append(f"error line does not name the file {' or '.join(map(str, files))}: {lines[0]!r}")


def _common(ran: Ran, case: Case) -> bool:
    if ran.exception is not None:
        case.outcome = f"traceback:{type(ran.exception).__name__}"
        case.problems.append(f"exception escaped cli.main: {type(ran.exception).__name__}: {ran.exception}")
        return False
    if "Traceback" in ran.stderr + ran.stdout:
        case.problems.append("a traceback was printed")
    return True


def _stray(folder: Path, allowed: set[str]) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in allowed)


def check_solve(instance: Path, method: str, folder: Path, time_limit: float = 2) -> Case:
    out = folder / "out" / "result.json"
    args = ["solve", str(instance), "--method", method, "--time-limit", str(time_limit), "--out", str(out)]
    if method in ("cpsat", "milp"):
        args += ["--threads", "1"]
    case = Case(f"solve --method {method}")
    t0 = time.perf_counter()
    ran = run_cli(*args)
    case.wall_s = time.perf_counter() - t0
    if not _common(ran, case):
        return case
    written = sorted(p.name for p in out.parent.iterdir()) if out.parent.exists() else []
    if ran.code == 2:
        case.outcome = "exit2"
        _error_ok(ran, instance, case)
        if written:
            case.problems.append(f"exit 2 but {out.parent} holds {written}")
        return case
    if ran.code != 0:
        case.outcome = f"exit{ran.code}"
        case.problems.append(f"exit {ran.code}: stderr {ran.stderr!r}")
        return case
    if written != ["result.json"]:
        case.outcome = "exit0"
        case.problems.append(f"exit 0 but {out.parent} holds {written}")
        return case
    from robosched.io import load_schedule
    from robosched.validate import validate

    problem = load_problem(instance)  # it solved, so it must load
    sched, result = load_schedule(out)
    assert result is not None
    case.outcome = f"exit0:{result.status.value}"
    for sign in INTERNAL_ERROR_SIGNS:
        if sign in (result.message or ""):
            case.problems.append(f"exit 0 but the result reports an internal bug: {result.message}")
    if result.status.has_schedule:
        if sched is None:
            case.problems.append(f"status {result.status.value} without a schedule")
        else:
            violations = validate(problem, sched)
            if violations:
                case.problems.append(f"schedule fails the validator: {[str(v) for v in violations[:3]]}")
    return case


def check_info(instance: Path) -> Case:
    case = Case("info")
    ran = run_cli("info", str(instance))
    if not _common(ran, case):
        return case
    case.outcome = f"exit{ran.code}"
    if ran.code == 2:
        _error_ok(ran, instance, case)
    elif ran.code != 0:
        case.problems.append(f"exit {ran.code}: {ran.stderr!r}")
    return case


def check_validate(instance: Path, schedule: Path) -> Case:
    """``validate INSTANCE SCHEDULE``: an exit-2 line names one of the two files (a
    mismatch between them, e.g. a result for another instance, is about both). Exit 1 is
    fine when it lists violations or a result file's false claims (one per line)."""
    named = (instance, schedule)
    case = Case("validate")
    ran = run_cli("validate", str(instance), str(schedule))
    if not _common(ran, case):
        return case
    case.outcome = f"exit{ran.code}"
    if ran.code == 2:
        _error_ok(ran, named, case)
    elif ran.code == 1:
        err = ran.stderr.strip()
        listed = err.startswith("infeasible:") or err.endswith("false claim(s)") or ran.stdout.startswith("no schedule")
        if not listed:
            case.problems.append(f"exit 1 without a violation count: {ran.stdout!r} {ran.stderr!r}")
    elif ran.code != 0:
        case.problems.append(f"exit {ran.code}: {ran.stderr!r}")
    return case


def write_json(path: Path, data: Any) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))  # allow_nan: NaN / Infinity literals
    return path


def reference_schedule(kind: str, data: dict[str, Any], folder: Path) -> Path:
    """A valid schedule of the unmutated instance (a heuristic's result file)."""
    inst = write_json(folder / "orig.json", data)
    res = folder / "orig-result.json"
    ran = run_cli("solve", str(inst), "--method", HEURISTICS[kind][0], "--out", str(res))
    assert ran.code == 0 and ran.exception is None, ran
    return res


# ---------------------------------------------------------------------------- known bugs
# Contract breaches already reported (see the xfail regression tests in
# tests/cli/test_fuzz_inputs.py). The hypothesis tests count them as events instead of failing,
# so that they keep looking for new ones; the regression tests fail once they are fixed.
# Both found so far are fixed (mixed 2-D/3-D locations; a machine as a job's end station).
KNOWN_BUGS: dict[str, Callable[[Case], bool]] = {}


def known_bug(case: Case) -> str | None:
    return next((name for name, match in KNOWN_BUGS.items() if case.problems and match(case)), None)


# ---------------------------------------------------------------------------- time and claims
def past_limit(case: Case, time_limit: float, overhead_s: float = 1.0) -> bool:
    """Whether a solve ran past its limit plus the slack robosched promises (10% or 1 s,
    whichever is larger) plus ``overhead_s`` for loading, validating and writing (measured
    in-process, so no interpreter start-up)."""
    return case.wall_s > time_limit + max(0.1 * time_limit, 1.0) + overhead_s


def false_claims(instance: Path, result_file: Path, folder: Path) -> list[str]:
    """Claims of a solve's result that another method disproves.

    An ``infeasible`` answer is false when one of the kind's heuristics finds a schedule
    the validator accepts; an ``optimal`` objective is false when a heuristic's validated
    schedule is better. The objective and bound themselves are checked by ``validate``
    (which recomputes them), run here on the result file."""
    from robosched.io import load_schedule
    from robosched.validate import objective_value, validate

    _, result = load_schedule(result_file)
    if result is None or result.status.value not in ("infeasible", "optimal"):
        return []
    problem = load_problem(instance)
    found = []
    for method in HEURISTICS[problem.kind]:
        out = folder / f"claim-{method}.json"
        ran = run_cli("solve", str(instance), "--method", method, "--time-limit", "2", "--out", str(out))
        if ran.code != 0 or not out.exists():
            continue
        sched, other = load_schedule(out)
        if other is None or sched is None or not other.status.has_schedule or validate(problem, sched):
            continue
        value = objective_value(problem, sched)
        if result.status.value == "infeasible":
            found.append(f"claimed infeasible, but {method} found a valid schedule (objective {value:g})")
        elif result.objective is not None and value < result.objective - 1e-6 * max(1.0, abs(value)):
            found.append(f"claimed optimal {result.objective:g}, but {method} found {value:g}")
    checked = run_cli("validate", str(instance), str(result_file))
    if checked.code not in (0, 1) or checked.exception is not None:
        found.append(f"validate of the result exits {checked.code}: {checked.stderr.strip()[:200]}")
    elif checked.code == 1 and result.status.value == "optimal":
        found.append(f"validate rejects the claims of the result: {(checked.stdout + checked.stderr).strip()[:200]}")
    return found


# ---------------------------------------------------------------------------- output folders
def _victims(root: Path, names: list[str]) -> dict[str, Path]:
    """One file outside the output folder per output name, each with known content."""
    victims = {}
    for name in names:
        v = root / "victims" / f"victim-{name}"
        v.parent.mkdir(parents=True, exist_ok=True)
        v.write_text(f"the user's own {name}\n")
        victims[name] = v
    return victims


def _linked_folder(folder: Path, victims: dict[str, Path]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, victim in victims.items():
        link = folder / name
        link.parent.mkdir(parents=True, exist_ok=True)
        os.symlink(victim, link)


def _untouched(victims: dict[str, Path]) -> list[str]:
    return [
        f"{v} was written through the symlink {name}"
        for name, v in victims.items()
        if v.read_bytes() != f"the user's own {name}\n".encode()
    ]


def check_linked_outputs(kind: str, instance: Path, plan: Path, root: Path) -> list[Case]:
    """``solve``, ``report`` and ``simulate`` into output folders whose file names are
    symlinks to files elsewhere (``victim-*``), and a report into a folder holding the
    user's own PNGs that merely match the report's name patterns: nothing outside the
    folder may change, and nothing the user made may vanish."""
    cases = []
    solve_case = Case("solve into symlinks")
    victims = _victims(root / "solve", ["result.json", "gantt.png"])
    _linked_folder(root / "solve" / "out", victims)
    ran = run_cli("solve", str(instance), "--method", HEURISTICS[kind][0], "--time-limit", "2",
                  "--out", str(root / "solve" / "out" / "result.json"),
                  "--gantt", str(root / "solve" / "out" / "gantt.png"))
    if _common(ran, solve_case):
        solve_case.outcome = f"exit{ran.code}"
        solve_case.problems += _untouched(victims)
    cases.append(solve_case)

    report_case = Case("report into symlinks")
    out = root / "report" / "out"
    victims = _victims(root / "report", ["runs.csv", "report.md", f"solved_{kind}.png", f"gantt_{kind}.png"])
    _linked_folder(out, victims)
    own = {name: out / name for name in (f"gantt_{kind}_plan.png", f"solved_{kind}_notes.png")}
    for f in own.values():
        f.write_text("the user's own picture\n")
    ran = run_cli("report", "-i", str(instance), "-m", HEURISTICS[kind][0], "-t", "1", "-j", "0",
                  "--no-progress", "-o", str(out))
    if _common(ran, report_case):
        report_case.outcome = f"exit{ran.code}"
        report_case.problems += _untouched(victims)
        report_case.problems += [f"the report deleted the user's {n}" for n, f in own.items() if not f.exists()]
    cases.append(report_case)

    sim_case = Case("simulate into symlinks")
    out = root / "simulate" / "out"
    victims = _victims(root / "simulate", ["runs.csv", "summary.csv", "makespans.png", "summary.json"])
    _linked_folder(out, victims)
    ran = run_cli("simulate", str(instance), str(plan), "--noise", "0.1", "--runs", "2", "--out", str(out))
    if _common(ran, sim_case):
        sim_case.outcome = f"exit{ran.code}"
        sim_case.problems += _untouched(victims)
    cases.append(sim_case)
    return cases
