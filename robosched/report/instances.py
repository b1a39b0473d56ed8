"""Turning ``--instances`` specs into named problems for the report.

A spec is a directory of instance JSON files, a single instance file, or a preset
``kind:preset:count`` (drawn with :func:`robosched.generators.generate`). Each instance
gets a unique name (the report's row key together with the method), a size ``group``
(the preset name, or a size label such as ``6r-18t`` for files) and a content fingerprint,
so a resumed run notices when "the same name" now means a different problem. A preset's
instances keep the names ``robosched generate`` gives them (``small-r2-0000``, the file
name it writes), so a report row and a generated file name the same problem.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from robosched.errors import InputError, require
from robosched.io import load_problem, problem_to_dict
from robosched.problems import KINDS, Problem


@dataclass(frozen=True)
class ReportInstance:
    """One problem of the report, carried as its dict (picklable, unlike the dataclasses)."""

    name: str
    kind: str
    group: str
    n_tasks: int
    n_robots: int
    data: dict[str, Any]
    source: str  # the spec it came from
    path: str | None = None  # the file it was read from; None for generated ones

    @property
    def fingerprint(self) -> str:
        return fingerprint(self.data)

    def index_entry(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind,
            "group": self.group,
            "n_tasks": self.n_tasks,
            "n_robots": self.n_robots,
            "source": self.source,
            "path": self.path,
            "fingerprint": self.fingerprint,
        }


def fingerprint(data: dict[str, Any]) -> str:
    """A short content hash of an instance dict (its name excluded)."""
    body = {k: v for k, v in data.items() if k != "name"}
    return hashlib.sha1(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()[:16]


def size(problem: Problem) -> tuple[int, int, str]:
    """(number of tasks, number of robots, a size label) of a problem.

    Transport counts operations as tasks and transport robots as robots; its label names
    jobs, machines and robots, since those are what its benchmarks are grouped by.
    """
    if problem.kind == "transport":
        n_ops = sum(len(j.operations) for j in problem.jobs)
        n_machines = len(problem.machines)
        return n_ops, len(problem.robots), f"{len(problem.jobs)}j-{n_machines}m-{len(problem.robots)}r"
    n_tasks, n_robots = len(problem.tasks), len(problem.robots)
    return n_tasks, n_robots, f"{n_robots}r-{n_tasks}t"


def _from_problem(problem: Problem, name: str, group: str | None, source: str, path: str | None) -> ReportInstance:
    n_tasks, n_robots, label = size(problem)
    return ReportInstance(
        name=name,
        kind=problem.kind,
        group=group or label,
        n_tasks=n_tasks,
        n_robots=n_robots,
        data=problem_to_dict(problem),
        source=source,
        path=path,
    )


def parse_preset(spec: str) -> tuple[str, str, int] | None:
    """``kind:preset:count`` -> its parts; None if ``spec`` does not look like a preset."""
    parts = spec.split(":")
    if len(parts) not in (2, 3) or parts[0] not in KINDS:
        return None
    kind, preset = parts[0], parts[1]
    count = 1
    if len(parts) == 3:
        require(parts[2].isdigit() and int(parts[2]) > 0, "instances", f"{spec!r}: count must be a positive integer")
        count = int(parts[2])
    require(preset != "", "instances", f"{spec!r}: empty preset name")
    return kind, preset, count


def _generate(kind: str, preset: str, count: int, seed: int) -> list[Problem]:
    try:
        from robosched.generators import generate
    except ImportError as exc:
        raise InputError(
            "instances", f"presets need robosched.generators.generate, which is not available: {exc}"
        ) from None
    return list(generate(kind, preset, count, seed))


def expand(spec: str, seed: int = 0) -> list[ReportInstance]:
    """The instances one spec stands for (an existing path wins over a preset reading)."""
    path = Path(spec)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix == ".json" and p.is_file())
        require(bool(files), "instances", f"{spec}: directory holds no instance .json files")
        out = []
        for f in files:
            problem = load_problem(f)
            out.append(_from_problem(problem, f.stem, None, spec, str(f)))
        return out
    if path.is_file():
        return [_from_problem(load_problem(path), path.stem, None, spec, str(path))]
    preset = parse_preset(spec)
    if preset is None:
        raise InputError(
            "instances", f"{spec!r} is neither an existing file or directory nor a preset 'kind:preset:count'"
        )
    kind, name, count = preset
    problems = _generate(kind, name, count, seed)
    require(len(problems) > 0, "instances", f"{spec!r}: the generator returned no instances")
    out = []
    for i, problem in enumerate(problems):
        require(problem.kind == kind, "instances", f"{spec!r}: generator returned a {problem.kind} problem")
        inst_name = problem.name or f"{name}-{i:04d}"  # generate's name, the same as its file's
        out.append(_from_problem(problem, inst_name, name, spec, None))
    if len({inst.n_robots for inst in out}) > 1:  # a preset mixing team sizes: group by both, like RoboGNN
        out = [replace(inst, group=f"{name}/{inst.n_robots}r") for inst in out]
    return out


def collect(specs: list[str], seed: int = 0) -> list[ReportInstance]:
    """All instances of all specs, with names made unique: a clash with another kind's
    instance gets the kind as a prefix (``coalition:tiny`` and ``transport:tiny`` both
    generate ``tiny-0000``), any other clash ``~2``, ``~3``..."""
    require(bool(specs), "instances", "give at least one directory, file or preset")
    seen: dict[str, int] = {}
    kinds: dict[str, str] = {}
    out: list[ReportInstance] = []
    for spec in specs:
        for inst in expand(spec, seed):
            if kinds.setdefault(inst.name, inst.kind) != inst.kind:
                inst = replace(inst, name=f"{inst.kind}-{inst.name}")
            name = inst.name
            if name in seen:
                seen[name] += 1
                name = f"{name}~{seen[inst.name]}"
            seen.setdefault(name, 1)
            out.append(inst if name == inst.name else replace(inst, name=name))
    return out


def load_index(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The instances index a report run wrote (``instances.json``)."""
    p = Path(path)
    if not p.exists():
        return []
    return list(json.loads(p.read_text(encoding="utf-8")))
