"""Errors that robosched reports to users as one line.

Every problem of the *input* (a malformed file, an unknown id, a negative duration, a
precedence cycle, a requirement nobody can meet) raises :class:`InputError`, which names
the file (when known) and the field, so the CLI can print one line and exit with code 2.
An infeasible but well-formed instance is *not* an input error: it is a solver result.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input: names the field (and, once known, the file) that is wrong."""

    def __init__(self, field: str, message: str, file: str | None = None) -> None:
        self.field = field
        self.message = message
        self.file = file
        super().__init__(str(self))

    def with_file(self, file: str) -> InputError:
        """The same error, now naming the file it came from."""
        return InputError(self.field, self.message, file=file)

    def __str__(self) -> str:
        where = f"{self.file}: " if self.file else ""
        field = f"{self.field}: " if self.field else ""
        return f"{where}{field}{self.message}"


def closest(name: str, names: object) -> str:
    """``"; did you mean 'x'?"`` for the nearest of ``names`` (an iterable of str), or "".

    Why one helper: every method refuses an option it does not take, and a misspelt
    name is the usual reason, so each refusal names the nearest real one."""
    import difflib

    close = difflib.get_close_matches(str(name), [str(n) for n in names], n=1)  # type: ignore[attr-defined]
    return f"; did you mean {close[0]!r}?" if close else ""


def require(condition: bool, field: str, message: str) -> None:
    """Raise :class:`InputError` for ``field`` unless ``condition`` holds."""
    if not condition:
        raise InputError(field, message)


def share(value: object, field: str, *, zero_ok: bool = False) -> float:
    """``value`` as a share of a time limit: a number in (0, 1] (``zero_ok``: [0, 1]), else
    :class:`InputError` for ``field``. Why one check: the methods' ``*_share`` options
    (``gnn_share``, ``polish_share``, ``bound_share``, ``lns_share``) all take one, and a
    boolean (``True`` is an ``int``) must not pass as 1."""
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if not (number and (value >= 0 if zero_ok else value > 0) and value <= 1):  # type: ignore[operator]
        raise InputError(field, f"must be a number in {'[' if zero_ok else '('}0, 1], got {value!r}")
    return float(value)  # type: ignore[arg-type]
