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

from robosched.report.table import trace_points

PNG_META = {"Software": None}  # keep PNGs byte-stable across matplotlib versions


def colour_of(method: str, methods: list[str]) -> Any:
    """The same colour for a method in every figure of a kind (its position in ``methods``)."""
    from matplotlib import colormaps

    return colormaps["tab10"](methods.index(method) % 10 if method in methods else 9)


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, format="png", metadata=PNG_META)
    return path


def _grouped_bars(stats: pd.DataFrame, groups: list[str], methods: list[str]) -> dict[str, Any]:
    """Bar width and x position of each (group, method) present in ``stats``."""
    width = 0.8 / max(1, len(methods))
    pos = {}
    for j, m in enumerate(methods):
        for i, g in enumerate(groups):
            sel = stats[(stats["group"] == g) & (stats["method"] == m)]
            if sel.empty:
                continue
            x = i - 0.4 + width * (j + 0.5)
            pos[(g, m)] = (x, sel.iloc[0])
    return {"width": width, "pos": pos}


def solved_plot(stats: pd.DataFrame, groups: list[str], methods: list[str], path: Path, title: str) -> Path:
    """Bars of the proportion solved; labels give mean (std) seconds over solved runs."""
    fig = Figure(figsize=(max(6.0, 1.6 * len(groups) * max(1, len(methods)) / 2), 4.2), dpi=100)
    ax = fig.add_subplot()
    layout = _grouped_bars(stats, groups, methods)
    for m in methods:
        xs, ys, labels = [], [], []
        for g in groups:
            if (g, m) in layout["pos"]:
                x, r = layout["pos"][(g, m)]
                xs.append(x)
                ys.append(r["proportion"])
                labels.append("0" if math.isnan(r["mean_s"]) else f"{r['mean_s']:.2g}\n({r['std_s']:.2g})")
        ax.bar(xs, ys, width=layout["width"], color=colour_of(m, methods), label=m)
        for x, yv, lab in zip(xs, ys, labels):
            ax.text(x, yv + 0.01, lab, ha="center", va="bottom", fontsize=6)
    ax.set_xticks(range(len(groups)), groups)
    ax.set_ylim(0, 1.25)
    ax.set_ylabel("proportion solved")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, ncol=min(len(methods), 5), loc="upper center")
    return _save(fig, path)


def normalised_plot(d: pd.DataFrame, groups: list[str], methods: list[str], path: Path, title: str) -> Path:
    """Mean normalised objective per group and method (std as error bars); 1 = reference."""
    fig = Figure(figsize=(max(6.0, 1.6 * len(groups) * max(1, len(methods)) / 2), 4.2), dpi=100)
    ax = fig.add_subplot()
    width = 0.8 / max(1, len(methods))
    top = 1.0
    for j, m in enumerate(methods):
        xs, ys, es = [], [], []
        for i, g in enumerate(groups):
            v = d.loc[(d["group"] == g) & (d["method"] == m) & d["normalised"].notna(), "normalised"]
            if v.empty:
                continue
            xs.append(i - 0.4 + width * (j + 0.5))
            ys.append(float(v.mean()))
            es.append(float(v.std(ddof=0)) if len(v) > 1 else 0.0)
        if xs:
            ax.bar(xs, ys, width=width, yerr=es, capsize=2, color=colour_of(m, methods), label=m)
            top = max(top, max(y + e for y, e in zip(ys, es)))
    ax.axhline(1.0, color="black", linewidth=0.8, linestyle=":")
    ax.set_xticks(range(len(groups)), groups)
    ax.set_ylim(0, top * 1.15)
    ax.set_ylabel("objective / reference (lower is better)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, ncol=min(len(methods), 5), loc="upper center")
    return _save(fig, path)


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
    """Left: one instance's incumbent and bound per method. Right: mean normalised incumbent.

    ``palette`` is the kind's full method list, so colours match the other figures.
    """
    fig = Figure(figsize=(11, 4.2), dpi=100)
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
                share.set_ylabel("share of instances with an incumbent (dotted)")
                share.set_ylim(0, 1.05)
            share.step(grid, have / len(runs), where="post", color=colour, linestyle=":", linewidth=1)
    from matplotlib.ticker import NullFormatter

    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    if first < horizon:
        ax2.set_xlim(first * 0.8, horizon * 1.1)
    ax1.set_ylabel("objective")
    ax1.set_title(f"{instance}", fontsize=9)
    ax2.set_ylabel("mean incumbent / reference")
    ax2.set_title("mean over the instances with an incumbent at that time", fontsize=9)
    if ax1.get_legend_handles_labels()[0]:
        ax1.legend(fontsize=7)
    if ax2.get_legend_handles_labels()[0]:
        ax2.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)
