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
from robosched.problems.common import check_fields
from robosched.result import Result

FORMAT_VERSION = 1


def read_json(path: str | os.PathLike[str]) -> Any:
    """The JSON in ``path``. UTF-8, with or without a byte-order mark (some Windows editors
    write one); an empty or blank file is named as such rather than as a JSON error."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError("", "no such file", file=str(p)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("", f"cannot read: {exc}", file=str(p)) from None
    if not text.strip():
        raise InputError("", "empty file: expected a JSON object", file=str(p))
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
    """Write ``text`` (UTF-8) atomically; a symbolic link at ``path`` is replaced, not followed."""
    write_bytes(path, text.encode("utf-8"))


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` atomically (temporary file, then rename): a symbolic link at
    ``path`` is replaced, never written through."""
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    except OSError as exc:  # name the user's path, not the internal temporary file
        raise OSError(exc.errno, exc.strerror, str(p)) from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; outputs are for everyone
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_figure(fig: Any, path: str | os.PathLike[str], *, dpi: int, metadata: dict[str, Any] | None = None) -> Path:
    """Save a matplotlib figure to ``path`` (format from the suffix, PNG without one)
    atomically, through :func:`write_bytes`: every output robosched writes replaces a
    symbolic link at its path instead of writing through it, figures included."""
    import io as _io

    p = Path(path)
    buffer = _io.BytesIO()
    fig.savefig(buffer, format=p.suffix.lstrip(".").lower() or "png", dpi=dpi, metadata=metadata)
    write_bytes(p, buffer.getvalue())
    return p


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
    if "kind" not in data:
        raise InputError("kind", f"missing field 'kind' (one of {', '.join(KINDS)})")
    kind = data["kind"]
    if not isinstance(kind, str) or kind not in KINDS:
        raise InputError("kind", f"unknown kind {kind!r} (one of {', '.join(KINDS)})")
    version = data.get("format_version", FORMAT_VERSION)
    if version != FORMAT_VERSION:
        raise InputError(
            "format_version", f"unsupported format_version {version!r} (this robosched reads {FORMAT_VERSION})"
        )
    return KINDS[kind].from_dict(data)


def load_problem(path: str | os.PathLike[str]) -> Problem:
    """Read and validate an instance file; every error names the file and the field.

    Parameters
    ----------
    path
        A JSON instance file of any kind (its ``kind`` field says which).

    Returns
    -------
    Problem
        The validated instance.

    Raises
    ------
    robosched.errors.InputError
        A missing or unreadable file, malformed JSON, an unknown kind or format
        version, or a field that breaks the kind's rules; the message names the file
        and the field.
    """
    data = read_json(path)
    try:
        return problem_from_dict(data)
    except InputError as exc:
        raise exc.with_file(str(path)) from None


def save_problem(problem: Problem, path: str | os.PathLike[str]) -> None:
    """Write ``problem`` as an instance file that :func:`load_problem` reads back.

    Parameters
    ----------
    problem
        The instance.
    path
        The file to write (atomically: a temporary file, then a rename).
    """
    write_json(path, problem_to_dict(problem))


# The fields of a schedule object and of its rows, as ``Schedule.to_dict`` writes them.
_SCHEDULE_FIELDS = {
    "": ("assignments", "operations", "moves", "metadata"),
    "assignments": ("task", "robots", "start", "end"),
    "operations": ("job", "operation", "machine", "start", "end"),
    "moves": ("robot", "job", "from", "to", "start", "end"),
}


def _check_schedule_fields(sched: Any, where: str) -> None:
    """Refuse misspelt keys in a schedule object (a typo would silently empty it)."""
    if not isinstance(sched, dict):
        return
    check_fields(sched, _SCHEDULE_FIELDS[""], where)
    for part in ("assignments", "operations", "moves"):
        rows = sched.get(part)
        for i, row in enumerate(rows if isinstance(rows, list) else []):
            check_fields(row, _SCHEDULE_FIELDS[part], f"{where}.{part}[{i}]" if where else f"{part}[{i}]")


def load_schedule(path: str | os.PathLike[str]) -> tuple[Schedule | None, Result | None]:
    """Read a schedule file or a result file; returns (schedule, result-or-None).

    An instance file given where a schedule is expected, and misspelt fields of the
    schedule object, are refused (an empty schedule would otherwise "validate").

    Parameters
    ----------
    path
        A schedule file, or a result file as :func:`save_result` writes it.

    Returns
    -------
    tuple of (Schedule or None, Result or None)
        The schedule (``None`` for a result without one) and, for a result file, the
        result itself.

    Raises
    ------
    robosched.errors.InputError
        A missing or unreadable file, an instance file, or a misspelt field.
    """
    data = read_json(path)
    try:
        if not isinstance(data, dict):
            raise InputError("(top level)", "a schedule or result file must hold a JSON object")
        if "status" in data and "method" in data:
            sched = data.get("schedule")
            _check_schedule_fields(sched, "schedule")
            result = Result.from_dict(data)
            return (None if sched is None else Schedule.from_dict(sched)), result
        if data.get("kind") in KINDS and "schedule" not in data:
            raise InputError(
                "(top level)", f"this is a {data['kind']} instance file, not a schedule or result file"
            )
        if "schedule" in data:
            _check_schedule_fields(data["schedule"], "schedule")
            return Schedule.from_dict(data["schedule"]), None
        _check_schedule_fields(data, "")
        return Schedule.from_dict(data), None
    except InputError as exc:
        raise exc.with_file(str(path)) from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError("", f"not a schedule or result: {exc}", file=str(path)) from None


def check_result_for(problem: Problem, result: Result | None, path: str | os.PathLike[str]) -> None:
    """Refuse a result file that names another instance or kind than ``problem``, or whose
    ``instance_fingerprint`` (its instance's content) differs from ``problem``'s: names
    repeat across generated sets. Files without a fingerprint get the name check only."""
    if result is None:
        return
    other_kind = bool(result.kind) and result.kind != problem.kind
    other_name = bool(result.instance) and result.instance != problem.name
    if other_kind or other_name:
        raise InputError(
            "instance",
            f"this result is for instance {result.instance or '?'} ({result.kind or '?'}), "
            f"not for {problem.name} ({problem.kind})",
            file=str(path),
        )
    from robosched.identity import fingerprint

    own = fingerprint(problem)
    if result.instance_fingerprint and result.instance_fingerprint != own:
        raise InputError(
            "instance_fingerprint",
            f"this result is for another instance of the same name {problem.name}: its instance's content "
            f"fingerprint is {result.instance_fingerprint[:40]!r}, this instance's is {own!r}",
            file=str(path),
        )


def check_writable(path: str | os.PathLike[str] | None, option: str = "--out", example: str = "result.json") -> None:
    """Refuse, before any work, an output path that cannot become a file (a directory,
    or below something that is not a directory)."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise InputError(option, f"{p} is a directory; give a file name (e.g. {p / example})")
    parent = next((a for a in p.parents if a.exists()), None)
    if parent is not None and not parent.is_dir():
        raise InputError(option, f"{parent} is not a directory, so {p} cannot be written")


def check_out_dir(path: str | os.PathLike[str], option: str = "--out") -> None:
    """Refuse, before any work, an output folder that is an existing file or lies below one
    (``mkdir`` would say only "File exists" or "Not a directory")."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(
            option, f"{p} is an existing file, not a folder; give a folder for the .json files (it is created if missing)"
        )
    parent = next((a for a in p.parents if a.exists()), None)
    if parent is not None and not parent.is_dir():
        raise InputError(option, f"{parent} is a file, so the folder {p} cannot be created; give another folder")


def save_result(result: Result, path: str | os.PathLike[str]) -> None:
    """Write ``result`` as a result file that :func:`load_schedule` reads back.

    Parameters
    ----------
    result
        A solve's result.
    path
        The file to write (atomically: a temporary file, then a rename).
    """
    write_json(path, result.to_dict())
