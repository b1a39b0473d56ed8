"""The report's figures (PNG, matplotlib object API, no display needed).

* ``solved``: proportion solved per size group and method, mean (std) time over the solved
  runs above each bar (RoboGNN Fig. 4);
* ``normalised``: mean objective / reference per group and method, std as error bars
  (RoboGNN Fig. 5);
* ``anytime``: incumbent (solid) and bound (dashed) against time for the exact methods on
  one instance, and the mean normalised incumbent over all instances of the kind.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from robosched.report.table import trace_points

PNG_META = {"Software": None}  # keep PNGs byte-stable across matplotlib versions
DPI = 100
#: every figure's text is at least this many points (at DPI 100, 10 pt is about 14 px)
FONT = 10
#: figures are at most this wide (inches; x DPI = 1000 px): readable at 100% on a laptop and
#: shown unscaled in report.html, whose body is 1200 px wide
MAX_WIDTH_IN = 10.0
_BAR_IN = 0.32  # room per bar: a rotated 10 pt label fits above it
_ROW_IN = 3.3  # height of one row of groups


def colour_of(method: str, methods: list[str]) -> Any:
    """The same colour for a method in every figure of a kind (its position in ``methods``)."""
    from matplotlib import colormaps

    return colormaps["tab10"](methods.index(method) % 10 if method in methods else 9)


def _save(fig: Figure, path: Path) -> Path:
    from robosched.io import save_figure

    return save_figure(fig, path, dpi=DPI, metadata=PNG_META)


def group_rows(n_groups: int, n_methods: int) -> list[range]:
    """Which groups go on which row of panels: as many per row as fit ``MAX_WIDTH_IN`` with
    ``_BAR_IN`` per bar, so many groups wrap onto several rows instead of one wide strip."""
    per_group = _BAR_IN * max(1, n_methods) + 0.4
    per_row = max(1, int((MAX_WIDTH_IN - 1.2) // per_group))
    n_rows = max(1, math.ceil(n_groups / per_row))
    per_row = max(1, math.ceil(n_groups / n_rows))  # balance the rows
    return [range(i, min(n_groups, i + per_row)) for i in range(0, max(1, n_groups), per_row)]


def _bar_figure(groups: list[str], methods: list[str]) -> tuple[Figure, list[tuple[Any, list[str]]]]:
    """A figure with one axes per row of groups (see :func:`group_rows`); [(axes, its groups)]."""
    rows = group_rows(len(groups), len(methods))
    per_row = max(len(r) for r in rows)
    width = min(MAX_WIDTH_IN, max(6.0, 1.2 + per_row * (_BAR_IN * max(1, len(methods)) + 0.4)))
    fig = Figure(figsize=(width, 0.9 + _ROW_IN * len(rows)), dpi=DPI, layout="constrained")
    axes = fig.subplots(len(rows), 1, squeeze=False)[:, 0]
    return fig, [(ax, [groups[i] for i in r]) for ax, r in zip(axes, rows, strict=True)]


def _bar_x(i: int, j: int, n_methods: int) -> float:
    width = 0.8 / max(1, n_methods)
    return i - 0.4 + width * (j + 0.5)


def _finish_bars(fig: Figure, panels: list[tuple[Any, list[str]]], methods: list[str], title: str) -> None:
    """Group ticks on every panel, one legend of the methods above them all, the title."""
    per_row = max(len(gs) for _, gs in panels)
    for ax, gs in panels:
        ax.set_xticks(range(len(gs)), gs, fontsize=FONT)
        ax.set_xlim(-0.55, per_row - 0.45)  # the same bar widths on every row
        ax.tick_params(labelsize=FONT)
    handles = [Patch(color=colour_of(m, methods), label=m) for m in methods]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(methods), 5), fontsize=FONT, frameon=False)
    fig.suptitle(title, fontsize=FONT + 1)


def solved_label(r: Any) -> str:
    """A bar's label: mean (std) seconds over the solved runs, or why there is no bar
    (``infeasible``: every instance of the group was proved infeasible; ``none solved``)."""
    if not math.isnan(r["mean_s"]):
        return f"{r['mean_s']:.2g} s ({r['std_s']:.2g})"
    return "infeasible" if r.get("infeasible", 0.0) >= 1.0 else "none solved"


def solved_figure(stats: pd.DataFrame, groups: list[str], methods: list[str], title: str) -> Figure:
    """Bars of the proportion solved; rotated labels give mean (std) seconds over solved runs."""
    fig, panels = _bar_figure(groups, methods)
    width = 0.8 / max(1, len(methods))
    for ax, gs in panels:
        for j, m in enumerate(methods):
            for i, g in enumerate(gs):
                sel = stats[(stats["group"] == g) & (stats["method"] == m)]
                if sel.empty:
                    continue
                r = sel.iloc[0]
                x = _bar_x(i, j, len(methods))
                ax.bar([x], [r["proportion"]], width=width, color=colour_of(m, methods))
                ax.text(x, r["proportion"] + 0.02, solved_label(r), ha="center", va="bottom", rotation=90,
                        fontsize=FONT, gid=f"label:{g}:{m}")
        ax.set_ylim(0, 1.75)
        ax.set_yticks([0, 0.25, 0.5, 0.75, 1.0])
        ax.set_ylabel("proportion solved", fontsize=FONT)
    _finish_bars(fig, panels, methods, title)
    return fig


def solved_plot(stats: pd.DataFrame, groups: list[str], methods: list[str], path: Path, title: str) -> Path:
    """:func:`solved_figure`, saved as a PNG."""
    return _save(solved_figure(stats, groups, methods, title), path)


def normalised_figure(d: pd.DataFrame, groups: list[str], methods: list[str], title: str) -> Figure:
    """Mean normalised objective per group and method (std as error bars); 1 = reference.
    A group without any solved run says so where its bars would be."""
    fig, panels = _bar_figure(groups, methods)
    width = 0.8 / max(1, len(methods))
    for ax, gs in panels:
        top = 1.0
        empty = []
        for i, g in enumerate(gs):
            drawn = False
            for j, m in enumerate(methods):
                v = d.loc[(d["group"] == g) & (d["method"] == m) & d["normalised"].notna(), "normalised"]
                if v.empty:
                    continue
                y, e = float(v.mean()), (float(v.std(ddof=0)) if len(v) > 1 else 0.0)
                ax.bar([_bar_x(i, j, len(methods))], [y], width=width, yerr=[e], capsize=2,
                       color=colour_of(m, methods))
                top, drawn = max(top, y + e), True
            if not drawn:
                empty.append(i)
        ax.axhline(1.0, color="black", linewidth=0.8, linestyle=":")
        ax.set_ylim(0, top * 1.15)
        for i in empty:
            ax.text(i, top * 0.55, "no solved run\n(nothing to normalise)", ha="center", va="center",
                    fontsize=FONT, color="0.35", gid=f"empty:{gs[i]}")
        ax.set_ylabel("objective / reference\n(lower is better)", fontsize=FONT)
    _finish_bars(fig, panels, methods, title)
    return fig


def normalised_plot(d: pd.DataFrame, groups: list[str], methods: list[str], path: Path, title: str) -> Path:
    """:func:`normalised_figure`, saved as a PNG."""
    return _save(normalised_figure(d, groups, methods, title), path)


def _steps(points: list[dict[str, Any]], key: str) -> tuple[list[float], list[float]]:
    xs, ys = [], []
    for p in sorted(points, key=lambda p: p.get("time") or 0.0):
        v = p.get(key)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            continue
        xs.append(max(float(p.get("time") or 0.0), 1e-3))
        ys.append(float(v))
    return xs, ys


def has_trace(row: Any) -> bool:
    return any(p.get("objective") is not None or p.get("bound") is not None for p in trace_points(row))


def anytime_plot(
    d: pd.DataFrame,
    methods: list[str],
    instance: str,
    time_limit: float,
    path: Path,
    title: str,
    palette: list[str] | None = None,
) -> Path:
    """:func:`anytime_figure`, saved as a PNG."""
    return _save(anytime_figure(d, methods, instance, time_limit, title, palette), path)


def anytime_figure(
    d: pd.DataFrame,
    methods: list[str],
    instance: str,
    time_limit: float,
    title: str,
    palette: list[str] | None = None,
) -> Figure:
    """Left: one instance's incumbent and bound per method. Right: mean normalised incumbent.

    ``palette`` is the kind's full method list, so colours match the other figures.
    """
    fig = Figure(figsize=(MAX_WIDTH_IN, 5.2), dpi=DPI, layout="constrained")
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    horizon = max(float(time_limit or 1.0), float(d["runtime_s"].max() or 0.0), 1e-2)
    grid = np.geomspace(1e-3, horizon, 200)
    share: Any = None
    first = horizon
    for m in methods:
        colour = colour_of(m, palette or methods)
        rows = d[(d["method"] == m) & (d["instance"] == instance)]
        if len(rows):
            pts = trace_points(rows.iloc[0]["trace"])
            for key, style in (("objective", "-"), ("bound", "--")):
                xs, ys = _steps(pts, key)
                if xs:
                    end = max(xs[-1], float(rows.iloc[0]["runtime_s"] or xs[-1]))
                    ax1.step(
                        [*xs, end],
                        [*ys, ys[-1]],
                        where="post",
                        linestyle=style,
                        color=colour,
                        label=f"{m} {'incumbent' if key == 'objective' else 'bound'}",
                    )
        # mean normalised incumbent over the kind's instances that have a reference
        curves = []
        runs = d[(d["method"] == m) & d["reference"].notna() & (d["reference"] > 0)]
        for r in runs.itertuples():
            xs, ys = _steps(trace_points(r.trace), "objective")
            if not xs:
                continue
            first = min(first, xs[0])
            idx = np.searchsorted(np.asarray(xs), grid, side="right") - 1
            vals = np.where(idx >= 0, np.asarray(ys)[np.clip(idx, 0, None)] / r.reference, np.nan)
            curves.append(vals)
        if curves:
            arr = np.vstack(curves)
            with np.errstate(all="ignore"):
                have = np.sum(~np.isnan(arr), axis=0)
                mean = np.where(have > 0, np.nansum(arr, axis=0) / np.maximum(have, 1), np.nan)
            ax2.step(grid, mean, where="post", color=colour, label=f"{m} (n={len(curves)})")
            if share is None:
                share = ax2.twinx()
                share.set_ylabel("share of instances with an incumbent (dotted)", fontsize=FONT)
                share.tick_params(labelsize=FONT)
                share.set_ylim(0, 1.05)
            share.step(grid, have / len(runs), where="post", color=colour, linestyle=":", linewidth=1)
    from matplotlib.ticker import NullFormatter

    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("time (s)", fontsize=FONT)
        ax.tick_params(labelsize=FONT)
        ax.grid(alpha=0.3)
    if first < horizon:
        ax2.set_xlim(first * 0.8, horizon * 1.1)
    ax1.set_ylabel("objective", fontsize=FONT)
    from robosched.textsafe import figure as safe

    ax1.set_title(safe(instance), fontsize=FONT)  # a name from a file: cut, as in the Gantt chart
    ax2.set_ylabel("mean incumbent / reference", fontsize=FONT)
    ax2.set_title("mean over the instances with an incumbent\nat that time", fontsize=FONT)
    for ax in (ax1, ax2):  # below the panel, off the curves and the dotted share lines
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=FONT, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    fig.suptitle(title, fontsize=FONT + 1)
    return fig
