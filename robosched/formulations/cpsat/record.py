"""What the CP-SAT builds' family records share, whatever the kind.

Why: each kind's constraint families fill one record in order, and the later families
read the makespan variable that ``makespan`` made in the same way in every kind.
"""

from __future__ import annotations

from ortools.sat.python import cp_model


class MakespanRecord:
    """A mixin for a build's dataclass record that has a ``makespan`` field."""

    makespan: cp_model.IntVar | None

    @property
    def cmax(self) -> cp_model.IntVar:
        """The makespan variable (made by :func:`makespan`, which the later families follow)."""
        assert self.makespan is not None
        return self.makespan


__all__ = ["MakespanRecord"]
