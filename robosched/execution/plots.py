"""Figures of simulation runs: the makespan distribution per policy, one executed Gantt chart.

Why figures: a robustness question ("how often does this plan finish, and how late?")
is answered by a distribution, which a table of means hides.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from robosched.execution.simulate import RunRecord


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
        ax.legend(fontsize=7)
    labels = []
    for p in policies:
        rs = [r for r in records if r.policy == p]
        done = sum(r.completed for r in rs)
        labels.append(f"{p}\n{done}/{len(rs)} finished")
    ax.set_xticks(range(1, len(policies) + 1), labels, fontsize=8)
    ax.set_ylabel("executed / planned makespan" if relative else "executed makespan")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def gantt_with_disturbances(problem: Any, record: RunRecord, path: Path) -> Path:
    """The executed schedule of ``record`` as a Gantt chart, each failure a red line, each
    machine breakdown an orange band on its row (down to repaired) and each re-plan a
    dotted line."""
    import matplotlib

    matplotlib.use("Agg")
    from robosched.plotting import gantt_figure

    title = f"{problem.name}: run {record.run} ({record.policy})" + ("" if record.completed else ", did not finish")
    fig = gantt_figure(problem, record.schedule, title=title, objective=record.makespan)
    ax = fig.axes[0]
    for i, f in enumerate(record.failures):
        ax.axvline(f.time, color="red", lw=1.2)
        ax.annotate(f"{f.robot} fails at {f.time}", (f.time, 1.0 + 0.05 * (i % 3)), xycoords=("data", "axes fraction"),
                    color="red", fontsize=7, ha="left", va="bottom", annotation_clip=False)
    rows = {t.get_text(): y for t, y in zip(ax.get_yticklabels(), ax.get_yticks(), strict=False)}
    for i, b in enumerate(record.breakdowns):
        if b.machine in rows:  # a band on the broken machine's row only
            from matplotlib.patches import Rectangle

            ax.add_patch(Rectangle((b.time, rows[b.machine] - 0.45), b.repair, 0.9, color="tab:orange", alpha=0.3,
                                   lw=0, zorder=0))
        else:
            ax.axvspan(b.time, b.time + b.repair, color="tab:orange", alpha=0.18, lw=0)
        ax.annotate(f"{b.machine} down {b.time}-{b.time + b.repair}", (b.time, 1.0 + 0.05 * ((i + len(record.failures)) % 3)),
                    xycoords=("data", "axes fraction"), color="tab:orange", fontsize=7, ha="left", va="bottom",
                    annotation_clip=False)
    for rp in record.replans:
        ax.axvline(rp.time, color="black", lw=0.8, ls=":")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path
