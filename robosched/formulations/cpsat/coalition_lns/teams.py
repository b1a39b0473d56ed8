"""The team choices a sub-model may make for one free task: offered, never enumerated.

Why offers: at 100 robots with teams of up to 4 one task has tens of thousands of minimal
teams, so a sub-model gets its task's current team (which keeps the incumbent a solution
of every sub-model) and the cheapest few teams whose robots all have room in its span.
Those come from one offer per requirement (capabilities, payload) among all robots,
searched once and kept (:func:`robosched.problems.coalition_offers.offer_teams`, bounded
by its own node budget): the :data:`OFFER_K` cheapest teams and one around each robot
they leave out, so every robot able to take part is in some choice. A round only filters
that list by the robots it may use, which costs microseconds where a fresh search costs
tens of milliseconds a task.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from robosched.problems.coalition import CoalitionProblem

Team = tuple[str, ...]
#: teams offered per free task in a sub-model (the current team comes on top)
SUB_TEAMS = 12
#: the cheapest teams searched once per requirement, and whether teams around the robots they
#: leave out come on top
OFFER_K = 32
AROUND = True


@dataclass
class Offers:
    """One offer per requirement among all robots, searched on first use and kept."""

    problem: CoalitionProblem
    cache: dict[tuple[int, int], tuple[Team, ...]] = field(default_factory=dict)
    #: the cheapest teams searched per requirement, and whether teams around the robots they leave out come on top
    k: int = OFFER_K
    around: bool = AROUND

    def of(self, task: str) -> tuple[Team, ...]:
        """The kept offer of ``task``'s requirement, cheapest first (excess, size, robot order)."""
        from robosched.problems.coalition_offers import offer_teams

        key = self.problem._requirement(task)
        if key not in self.cache:
            teams = offer_teams(self.problem, task, (r.id for r in self.problem.robots), k=self.k, around=self.around)
            need = self.problem.task(task).payload
            pay = {r.id: r.payload for r in self.problem.robots}
            self.cache[key] = tuple(sorted(teams, key=lambda t: (sum(pay[r] for r in t) - need, len(t))))
        return self.cache[key]

    def choices(self, task: str, current: Team, usable: Callable[[str], bool], k: int = SUB_TEAMS
                ) -> tuple[Team, ...]:
        """``current`` first, then up to ``k`` of the kept offers all of whose robots are ``usable``."""
        out = [current]
        seen = {frozenset(current)}
        for team in self.of(task):
            if len(out) > k:
                break
            members = frozenset(team)
            if members not in seen and all(usable(r) for r in team):
                seen.add(members)
                out.append(team)
        return tuple(out)


__all__ = ["OFFER_K", "SUB_TEAMS", "Offers", "Team"]
