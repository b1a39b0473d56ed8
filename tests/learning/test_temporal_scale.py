"""Temporal presets beyond ScheduleNet's sizes, and the rollout's speed options."""

from __future__ import annotations

from dataclasses import replace

import pytest

from robosched.errors import InputError
from robosched.generators import generate
from robosched.generators.temporal import presets
from robosched.solve import solve
from robosched.validate import validate


@pytest.mark.parametrize(("preset", "tasks", "robots", "side"), [("xl-r10", 200, 10, 10), ("xl-r20", 200, 20, 10),
                                                                  ("xxl-r10", 500, 10, 16), ("xxl-r20", 500, 20, 16)])
def test_scale_presets_grow_the_map_and_keep_deadlines_loose(preset: str, tasks: int, robots: int, side: int) -> None:
    assert preset in presets()
    p = generate("temporal", preset, 1, seed=3)[0]
    assert len(p.tasks) == tasks and len(p.robots) == robots
    cells = {t.location for t in p.tasks}
    assert max(c for xy in cells for c in xy) == side and min(c for xy in cells for c in xy) == 1
    deadlines = [t.deadline for t in p.tasks if t.deadline is not None]
    assert deadlines and min(deadlines) >= round(5 * tasks / robots)


def test_schedulenet_presets_are_unchanged_by_the_scale_presets() -> None:
    """The same seed gives the same ScheduleNet instance as before (experts are cached by it)."""
    p = generate("temporal", "medium-r5", 1, seed=11)[0]
    assert max(c for t in p.tasks for c in t.location) <= 3
    q = generate("temporal", "medium-r5", 1, seed=11)[0]
    assert p == q


def test_a_plain_scale_preset_draws_10_or_20_robots() -> None:
    assert {len(p.robots) for p in generate("temporal", "xl", 6, seed=0)} <= {10, 20}


def test_refresh_reuses_scores_and_still_gives_valid_schedules() -> None:
    p = generate("temporal", "medium-r5", 1, seed=5)[0]
    for refresh in (1, 2, 4):
        r = solve(p, "gnn", time_limit=30.0, threads=1, refresh=refresh)
        if r.schedule is not None:
            assert validate(p, r.schedule) == [] and r.metrics["refresh"] == refresh
    with pytest.raises(InputError):
        solve(p, "gnn", refresh=0)


def test_the_gnn_stage_of_gnn_cpsat_takes_at_most_its_share() -> None:
    p = generate("temporal", "small-r2", 1, seed=5)[0]
    r = solve(p, "gnn+cpsat", time_limit=2.0, threads=1, gnn_share=0.5)
    assert r.schedule is not None and validate(p, r.schedule) == []
    assert r.metrics["gnn_s"] <= 1.0 + 0.2
    for bad in (0, 1.5, True):
        with pytest.raises(InputError):
            solve(p, "gnn+cpsat", time_limit=1.0, gnn_share=bad)


def test_cold_cpsat_on_large_instances_stops_at_its_first_schedule_then_searches_with_lns(monkeypatch) -> None:
    """From ``LNS_FROM_TASKS`` tasks on one worker, a cold CP-SAT solve is two stages: the
    tree search to a first schedule, then the interleaved (LNS) search from it. The joined
    result is valid, never worse than the first stage alone, its trace runs forward on one
    clock, and it is ``optimal`` only at its bound. Two workers, or a caller's own search
    options, keep CP-SAT's single search."""
    from robosched.formulations.cpsat import temporal as cpsat_temporal

    p = generate("temporal", "medium-r5", 1, seed=21)[0]
    assert not cpsat_temporal.first_then_lns(p, 1, {})  # ScheduleNet's sizes: below the threshold
    monkeypatch.setattr(cpsat_temporal, "LNS_FROM_TASKS", len(p.tasks))
    assert cpsat_temporal.first_then_lns(p, 1, {})
    assert not cpsat_temporal.first_then_lns(p, 2, {})
    assert not cpsat_temporal.first_then_lns(p, 1, {"interleave_search": False})
    assert not cpsat_temporal.first_then_lns(p, 1, {}, time_limit=0.1)  # a re-planning budget: one search
    monkeypatch.setattr(cpsat_temporal, "LNS_MIN_LIMIT_S", 1.0)
    first = solve(p, "cpsat", time_limit=5, threads=1, stop_after_first_solution=True)
    staged = solve(p, "cpsat", time_limit=5, threads=1)
    assert staged.status.has_schedule and validate(p, staged.schedule) == []
    searches = ("first solution, then LNS alone", "first solution, then LNS alone, then interleaved")
    assert staged.metrics["cpsat_search"] in (*searches, "tree")
    if first.status.name == "FEASIBLE":
        assert staged.metrics["cpsat_search"] in searches
        assert 1 <= staged.metrics["lns_rounds"] <= cpsat_temporal.MAX_LNS_ROUNDS + 1
    assert staged.objective <= first.objective
    times = [tp.time for tp in staged.trace]
    assert times == sorted(times)
    assert staged.bound is None or staged.bound <= staged.objective
    if staged.status.name == "OPTIMAL":
        assert staged.bound == staged.objective
    two = solve(p, "cpsat", time_limit=2, threads=2)
    assert two.metrics["cpsat_search"] == "tree"
    # the caller's own interleaved search from a warm start, on two workers (cold, that
    # search may find nothing in seconds: LNS needs a schedule to start from)
    asked = solve(p, "cpsat", time_limit=3, threads=2, interleave_search=True, warm_start=first.schedule)
    assert asked.metrics["cpsat_search"] == "interleaved"
    assert asked.status.has_schedule and validate(p, asked.schedule) == []
    assert asked.objective <= first.objective
    assert asked.bound is None or asked.bound <= asked.objective


def test_lns_alone_is_an_option_checked_by_name_and_left_out_where_the_caller_picks_the_subsolvers() -> None:
    """``lns_share`` (the part of one worker's interleaved stage in which CP-SAT's LNS
    neighbourhoods run alone) must be a number in [0, 1]; a bad one is an input error naming
    it. Where the caller names CP-SAT's subsolvers, or more than one worker runs, the stage
    is left out; every way, the schedule is valid and no worse than the warm start."""
    p = generate("temporal", "medium-r5", 1, seed=21)[0]
    first = solve(p, "cpsat", time_limit=5, threads=1, stop_after_first_solution=True)
    assert first.status.has_schedule
    for bad in (-0.1, 1.5, "half", True):
        with pytest.raises(InputError, match="lns_share"):
            solve(p, "cpsat", time_limit=1, threads=1, interleave_search=True, warm_start=first.schedule, lns_share=bad)
    runs = {
        "default": solve(p, "cpsat", time_limit=2, threads=1, interleave_search=True, warm_start=first.schedule),
        "off": solve(p, "cpsat", time_limit=2, threads=1, interleave_search=True, warm_start=first.schedule,
                     lns_share=0),
        "caller": solve(p, "cpsat", time_limit=2, threads=1, interleave_search=True, warm_start=first.schedule,
                        ignore_subsolvers=["rnd_var_lns"]),
        "two workers": solve(p, "cpsat", time_limit=2, threads=2, interleave_search=True, warm_start=first.schedule),
    }
    partial = replace(first.schedule, assignments=first.schedule.assignments[:-1])
    runs["partial"] = solve(p, "cpsat", time_limit=2, threads=1, interleave_search=True, warm_start=partial)
    assert runs["default"].metrics["cpsat_search"] in ("LNS alone", "LNS alone, then interleaved")
    assert runs["partial"].metrics["cpsat_search"] == "interleaved"  # no schedule for LNS to start from
    for name in ("off", "caller", "two workers", "partial"):
        assert runs[name].metrics["cpsat_search"] == "interleaved", name
    for name, res in runs.items():
        assert res.status.has_schedule and validate(p, res.schedule) == [], name
        assert name == "partial" or res.objective <= first.objective, name
        assert res.bound is None or res.bound <= res.objective, name


def test_cpsat_skips_probing_from_its_threshold_unless_the_caller_sets_it(monkeypatch) -> None:
    """From ``NO_PROBING_FROM_TASKS`` tasks, or under a re-planning budget
    (``NO_PROBING_UP_TO_LIMIT_S``), CP-SAT runs with ``cp_model_probing_level=0`` (its
    log's parameters say so, and ``metrics`` records it); below both, and where the
    caller sets the level, CP-SAT's own default or the caller's value runs. Every way the
    schedule is valid and the same instance's optimum is reached."""
    from robosched.formulations.cpsat import temporal as cpsat_temporal

    p = generate("temporal", "medium-r5", 1, seed=21)[0]
    assert not cpsat_temporal.probing_costs_more(p)
    assert cpsat_temporal.probing_costs_more(p, time_limit=cpsat_temporal.NO_PROBING_UP_TO_LIMIT_S)  # a re-plan
    short = solve(p, "cpsat", time_limit=0.5, threads=1)
    assert short.metrics["cp_model_probing_level"] == 0
    assert not short.status.has_schedule or validate(p, short.schedule) == []

    def run(**options: object) -> tuple[object, str]:
        lines: list[str] = []
        res = solve(p, "cpsat", time_limit=10, threads=1, log=True, log_callback=lines.append, **options)
        params = next((line for line in "\n".join(lines).splitlines() if line.startswith("Parameters:")), "")
        return res, params

    below, params = run()
    assert "cp_model_probing_level" not in params and "cp_model_probing_level" not in below.metrics
    monkeypatch.setattr(cpsat_temporal, "NO_PROBING_FROM_TASKS", len(p.tasks))
    assert cpsat_temporal.probing_costs_more(p)
    off, params = run()
    assert "cp_model_probing_level: 0" in params and off.metrics["cp_model_probing_level"] == 0
    caller, params = run(cp_model_probing_level=1)
    assert "cp_model_probing_level: 1" in params and "cp_model_probing_level" not in caller.metrics
    for res in (below, off, caller):
        assert res.status.has_schedule and validate(p, res.schedule) == []
    if below.status.name == off.status.name == "OPTIMAL":
        assert off.objective == below.objective
