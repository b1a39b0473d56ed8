"""Figures of simulation runs: the makespan distribution per policy, one executed Gantt chart.

Why figures: a robustness question ("how often does this plan finish, and how late?")
is answered by a distribution, which a table of means hides.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from robosched.execution.simulate import RunRecord
from robosched.io import save_figure


def makespan_plot(records: list[RunRecord], path: Path, title: str = "", relative: bool = False) -> Path:
    """Box plot plus every run's makespan per policy (``relative``: divided by its plan's,
    for runs of several plans); the share of runs that did not finish is written under
    each box (they have no makespan)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    policies = list(dict.fromkeys(r.policy for r in records))
    def value(r: RunRecord) -> float:
        return r.makespan / max(1, r.planned_makespan) if relative else r.makespan  # type: ignore[operator]

    data = [[value(r) for r in records if r.policy == p and r.completed and r.makespan is not None] for p in policies]
    fig, ax = plt.subplots(figsize=(1.6 + 1.4 * len(policies), 3.6))
    shown = [d if d else [np.nan] for d in data]
    ax.boxplot(shown, widths=0.5, showfliers=False)
    rng = np.random.default_rng(0)
    for i, d in enumerate(data, start=1):
        if d:
            ax.plot(i + rng.uniform(-0.12, 0.12, len(d)), d, ".", alpha=0.5, color="tab:blue")
    planned = (1 if relative else records[0].planned_makespan) if records else None
    if planned:
        ax.axhline(planned, color="grey", ls="--", lw=0.8, label=f"planned {planned}")
        ax.legend(fontsize=9)
    labels = []
    for p in policies:
        rs = [r for r in records if r.policy == p]
        done = sum(r.completed for r in rs)
        labels.append(f"{p}\n{done}/{len(rs)} finished")
    ax.set_xticks(range(1, len(policies) + 1), labels, fontsize=9)
    ax.set_ylabel("executed / planned makespan" if relative else "executed makespan")
    from robosched.textsafe import figure as safe

    ax.set_title(safe(title, 120), fontsize=10)  # the instance's name is in it: cut, as in the Gantt chart
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def gantt_run(records: list[RunRecord], policies: list[str]) -> RunRecord:
    """The run ``gantt.png`` shows: the first finished run of the last policy, else the first
    finished run of the policy nearest the end, else run 0 of the last policy (none finished)."""
    for p in reversed(policies):
        done = [r for r in records if r.policy == p and r.completed]
        if done:
            return done[0]
    return next(r for r in records if r.policy == policies[-1])


def gantt_title(problem: Any, record: RunRecord, runs: int | None = None) -> str:
    """Which run is drawn and how it ended, in words: "…: run #4 of 30, re-planner cpsat:
    finished, makespan 41" or "…: did not finish (task T7 lost), last task ended at 32"
    (``#4``: the number in runs.csv and in ``executed/POLICY-run004.json``)."""
    of = f" of {runs}" if runs else ""
    policy = "no re-planning" if record.policy == "none" else f"re-planner {record.policy}"
    head = f"{problem.name}: run #{record.run}{of}, {policy}: "
    if record.completed:
        return head + f"finished, makespan {record.makespan}"
    why = record.broken.split(":")[0] if record.broken else ""
    last = f", last task ended at {record.makespan}" if record.makespan is not None else ""
    return head + "did not finish" + (f" ({why})" if why else "") + last


def gantt_with_disturbances(problem: Any, record: RunRecord, path: Path, runs: int | None = None) -> Path:
    """The executed schedule of ``record`` as a Gantt chart: each failed robot's row hatched
    from its failure on (the instance's failures and the simulated ones alike), the tasks a
    failure cut short hatched where they ran, each machine breakdown an orange band on its
    row (down to repaired) and each re-plan a dotted line, all in the legend; the title says
    which run this is of ``runs`` and how it ended."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    from robosched.plotting import FONT, gantt_figure

    extra: list[Any] = []
    if record.breakdowns:
        extra.append(Patch(color="tab:orange", alpha=0.3, label="machine down (until repaired)"))
    if record.replans:
        extra.append(Line2D([], [], color="black", lw=0.8, ls=":", label="re-plan"))
    fig = gantt_figure(problem, record.schedule, title=gantt_title(problem, record, runs),
                       failures=[(f.robot, f.time) for f in record.failures], lost=record.lost, legend=extra)
    ax = fig.axes[0]
    rows = {t.get_text(): y for t, y in zip(ax.get_yticklabels(), ax.get_yticks(), strict=False)}
    for b in record.breakdowns:
        if b.machine in rows:  # a band on the broken machine's row only, its times inside it
            y = rows[b.machine]
            ax.add_patch(Rectangle((b.time, y - 0.45), b.repair, 0.9, color="tab:orange", alpha=0.3, lw=0, zorder=0))
            ax.annotate(f"down {b.time}-{b.time + b.repair}", (b.time, y + 0.45), xytext=(2, 2),
                        textcoords="offset points", color="tab:orange", fontsize=FONT - 1, ha="left", va="bottom",
                        zorder=6, bbox={"boxstyle": "square,pad=0.05", "facecolor": "white", "edgecolor": "none",
                                        "alpha": 0.85})
        else:
            ax.axvspan(b.time, b.time + b.repair, color="tab:orange", alpha=0.18, lw=0)
    for rp in record.replans:
        ax.axvline(rp.time, color="black", lw=0.8, ls=":", gid="replan")
    save_figure(fig, path, dpi=110)
    return path
