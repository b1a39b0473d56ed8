"""Reading and writing instance, schedule and result files.

Instance files are JSON with ``"kind"`` and ``"format_version"``. Every reading error is
re-raised as :class:`InputError` naming the file. Writes are atomic (temporary file, then
rename) so a failed command never leaves a half-written output.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from robosched.errors import InputError
from robosched.problems import KINDS, Problem, Schedule
from robosched.result import Result

FORMAT_VERSION = 1


def read_json(path: str | os.PathLike[str]) -> Any:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("", "no such file", file=str(p)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("", f"cannot read: {exc}", file=str(p)) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(
            "", f"malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}", file=str(p)
        ) from None


def write_json(path: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as JSON atomically."""
    write_text(path, json.dumps(data, indent=1) + "\n")


def write_text(path: str | os.PathLike[str], text: str) -> None:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs are for everyone
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def problem_to_dict(problem: Problem) -> dict[str, Any]:
    d = problem.to_dict()
    return {"kind": d.pop("kind"), "format_version": FORMAT_VERSION, **d}


def problem_from_dict(data: Any) -> Problem:
    if not isinstance(data, dict):
        raise InputError("(top level)", "an instance file must hold a JSON object")
    kind = data.get("kind")
    if not isinstance(kind, str) or kind not in KINDS:
        raise InputError("kind", f"unknown or missing kind {kind!r} (one of {', '.join(KINDS)})")
    version = data.get("format_version", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise InputError(
            "format_version", f"unsupported format_version {version!r} (this robosched reads {FORMAT_VERSION})"
        )
    return KINDS[kind].from_dict(data)


def load_problem(path: str | os.PathLike[str]) -> Problem:
    """Read and validate an instance file; every error names the file and the field."""
    data = read_json(path)
    try:
        return problem_from_dict(data)
    except InputError as exc:
        raise exc.with_file(str(path)) from None


def save_problem(problem: Problem, path: str | os.PathLike[str]) -> None:
    write_json(path, problem_to_dict(problem))


def load_schedule(path: str | os.PathLike[str]) -> tuple[Schedule | None, Result | None]:
    """Read a schedule file or a result file; returns (schedule, result-or-None)."""
    data = read_json(path)
    try:
        if not isinstance(data, dict):
            raise InputError("(top level)", "a schedule or result file must hold a JSON object")
        if "status" in data and "method" in data:
            sched = data.get("schedule")
            result = Result.from_dict(data)
            return (None if sched is None else Schedule.from_dict(sched)), result
        return Schedule.from_dict(data.get("schedule", data)), None
    except InputError as exc:
        raise exc.with_file(str(path)) from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError("", f"not a schedule or result: {exc}", file=str(path)) from None


def save_result(result: Result, path: str | os.PathLike[str]) -> None:
    write_json(path, result.to_dict())
