"""The training curve of every learned kind: loss parts and validation figures per epoch.

Why apart from the loop: drawing needs matplotlib, which the loop imports only when the
curve is written, once, at the end of training.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any


def write_curve(
    path: str | os.PathLike[str],
    history: list[dict],
    loss_keys: Sequence[tuple[str, str]],
    val_keys: Sequence[tuple[str, str]],
    val_title: str = "validation rollouts",
) -> None:
    """Left: the loss parts per epoch (log scale); right: the validation figures."""
    fig = curve_figure(history, loss_keys, val_keys, val_title)
    from robosched.io import save_figure

    save_figure(fig, path, dpi=90)


def curve_figure(
    history: list[dict],
    loss_keys: Sequence[tuple[str, str]],
    val_keys: Sequence[tuple[str, str]],
    val_title: str = "validation rollouts",
) -> Any:
    """The figure :func:`write_curve` saves. Epochs are whole numbers, so the x ticks are
    too (not 1.2, 1.4, ... on a short run); both panels name their y axis."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    ep = [h["epoch"] for h in history]
    fig = Figure(figsize=(9, 3.5))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharex=True)
    for i, (key, label) in enumerate(loss_keys):
        axes[0].plot(ep, [h[key] for h in history], marker="o" if i == 0 else ".", label=label)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("loss (log scale)")
    axes[0].legend()
    axes[0].set_title("imitation loss")
    for i, (key, label) in enumerate(val_keys):
        axes[1].plot(ep, [h[key] for h in history], marker="os^v"[i % 4], label=label)
    axes[1].set_ylabel(" / ".join(label for _, label in val_keys))
    axes[1].legend()
    if not any(h.get(k) == h.get(k) and h.get(k) is not None for h in history for k, _ in val_keys):  # all NaN
        axes[1].text(0.5, 0.5, "no validation figures\n(no instances held out)", ha="center",
                     va="center", transform=axes[1].transAxes, color="0.35")
    axes[1].set_title(val_title)
    for ax in axes:
        ax.set_xlabel("epoch")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.tight_layout()
    return fig
