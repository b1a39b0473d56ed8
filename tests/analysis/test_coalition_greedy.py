"""The coalition greedy start (big-M, MIP start, adaptation hint) searches teams, lists none.

Where every minimal team can be listed, searching each candidate start for a team
(:func:`robosched.analysis.coalition._earliest_team`) must give what scanning the list
gave: ``greedy`` with ``choices`` set to every minimal team is that scan.
"""

from __future__ import annotations

import numpy as np

from robosched.analysis.coalition import greedy
from robosched.generators import generate
from robosched.generators.coalition import scaling_instance


def test_greedy_searches_the_same_teams_the_list_gave() -> None:
    problems = [
        *generate("coalition", "6r-18t", 3, seed=1), *generate("coalition", "failure", 2),
        *generate("coalition", "tiny", 3, seed=2), scaling_instance(np.random.default_rng(4), 9, 30, 4, "g"),
    ]
    for p in problems:
        every = {t.id: p.feasible_teams(t.id) for t in p.tasks}
        assert greedy(p) == greedy(p, choices=every), p.name
        assert greedy(p, release=3) == greedy(p, release=3, choices=every), p.name
