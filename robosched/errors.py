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


def require(condition: bool, field: str, message: str) -> None:
    """Raise :class:`InputError` for ``field`` unless ``condition`` holds."""
    if not condition:
        raise InputError(field, message)
