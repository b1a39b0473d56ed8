"""The dispatcher's lazy deadlock test gives exactly the hops of the full one."""

from __future__ import annotations

import pytest

from robosched.generators import generate
from robosched.heuristics.transport_dispatch import Dispatcher
from robosched.heuristics.transport_priority import RULES


@pytest.mark.parametrize("preset", ["ifac-random", "tiny", "bilge-ulusoy-random"])
@pytest.mark.parametrize("scheme", ["active", "non-delay"])
def test_lazy_legal_hops_are_the_full_ones_in_order(preset: str, scheme: str) -> None:
    for p in generate("transport", preset, 4, seed=21):
        for buffers in (True, False):
            d = Dispatcher(p, buffers=buffers)
            st = d.start()
            while not d.done(st):
                lazy = d.legal_hops(st, scheme)
                assert lazy == d.legal_hops(st, scheme, d.all_hops(st))
                d.apply(st, min(lazy, key=lambda h: (*RULES["mwkr"](h), h.start, h.job_index, h.robot or "")))
