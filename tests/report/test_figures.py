"""The report's figures and tables read well: size, font size, labels, one header row, names."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text
from PIL import Image

from robosched.report import document as doc
from robosched.report import plots
from robosched.report import table as tb
from robosched.report.instances import collect
from robosched.report.writer import clip, plural

METHODS = ["cpsat", "gnn+cpsat", "milp", "gnn+milp", "edf", "tercio", "gnn", "gnn+ls"]
GROUPS = [f"{r}r-{t}t" for r in (2, 5, 10) for t in (20, 50, 100, 200)]  # 12 groups


def _stats(infeasible_group: str = GROUPS[-1]) -> pd.DataFrame:
    recs = []
    for g in GROUPS:
        for m in METHODS:
            none = g == infeasible_group
            recs.append(
                {
                    "group": g,
                    "method": m,
                    "proportion": 0.0 if none else 0.9,
                    "optimal": 0.0,
                    "mean_s": math.nan if none else 1.25,
                    "std_s": math.nan if none else 0.5,
                    "infeasible": 1.0 if none else 0.0,
                }
            )
    return pd.DataFrame(recs)


def _texts(fig) -> list[Text]:
    return [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]


def _assert_readable(fig, path: Path) -> None:
    """At most 1600 px wide as saved, every visible text at least 10 pt."""
    plots._save(fig, path)
    width, height = Image.open(path).size
    assert width <= 1600 and height <= 2400, (width, height)
    small = [(t.get_text(), t.get_fontsize()) for t in _texts(fig) if t.get_fontsize() < plots.FONT]
    assert small == []


def test_solved_figure_wraps_many_groups_and_is_readable(tmp_path: Path) -> None:
    fig = plots.solved_figure(_stats(), GROUPS, METHODS, "temporal: proportion solved")
    _assert_readable(fig, tmp_path / "solved.png")
    assert len(fig.axes) >= 3  # 12 groups x 8 methods: several rows, not one 7000 px strip


def test_solved_labels_say_infeasible_not_zero() -> None:
    fig = plots.solved_figure(_stats(), GROUPS, METHODS, "t")
    labels = {t.get_gid(): t.get_text() for t in fig.findobj(Text) if (t.get_gid() or "").startswith("label:")}
    last = [v for k, v in labels.items() if k.startswith(f"label:{GROUPS[-1]}:")]
    assert last and set(last) == {"infeasible"}
    assert labels[f"label:{GROUPS[0]}:cpsat"] == "1.2 s (0.5)"
    assert "0" not in labels.values()
    unsolved = _stats().assign(infeasible=0.0)
    fig = plots.solved_figure(unsolved, GROUPS, METHODS, "t")
    assert "none solved" in {t.get_text() for t in fig.findobj(Text)}


def test_normalised_figure_notes_an_empty_group(tmp_path: Path) -> None:
    d = pd.DataFrame(
        [{"group": g, "method": m, "normalised": 1.1} for g in GROUPS[:-1] for m in METHODS]
        + [{"group": GROUPS[-1], "method": m, "normalised": math.nan} for m in METHODS]
    )
    fig = plots.normalised_figure(d, GROUPS, METHODS, "temporal: objective / reference")
    _assert_readable(fig, tmp_path / "normalised.png")
    notes = [t.get_text() for t in fig.findobj(Text) if t.get_gid() == f"empty:{GROUPS[-1]}"]
    assert notes and "no solved run" in notes[0]


def test_anytime_legends_sit_outside_the_panels(tmp_path: Path) -> None:
    trace = json.dumps([{"time": 0.1, "objective": 60, "bound": 40}, {"time": 1.0, "objective": 50, "bound": 45}])
    d = pd.DataFrame(
        [
            {"method": m, "instance": f"i{k}", "trace": trace, "runtime_s": 2.0, "reference": 50.0}
            for m in ("cpsat", "milp")
            for k in range(3)
        ]
    )
    path = plots.anytime_plot(d, ["cpsat", "milp"], "i0", 2.0, tmp_path / "anytime.png", "anytime")
    assert Image.open(path).size[0] <= 1600
    fig = plots.anytime_figure(d, ["cpsat", "milp"], "i0", 2.0, "anytime")
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        box, area = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
        assert box.y1 <= area.y0 + 1  # below its panel, off the curves and the dotted share lines
    assert all(t.get_fontsize() >= plots.FONT for t in _texts(fig))


def test_html_tables_have_one_header_row() -> None:
    df = pd.DataFrame({"method": ["cpsat", "edf", "edf"], "status": ["optimal", "feasible", "unknown"]})
    t = tb.status_table(df, ["cpsat", "edf"])
    assert t.columns.name == "status" and t.index.name == "method"  # what gave pandas its second row
    html = doc.html_table(t)
    head = html.split("<thead>")[1].split("</thead>")[0]
    assert head.count("<tr") == 1 and "<th>method</th>" in head and "status" not in head
    blocks = [doc.Table(t), doc.Table(tb.reference_counts(pd.DataFrame(
        {"instance": ["a"], "group": ["g"], "reference_kind": [tb.REF_BEST]}), ["g"]))]
    page = doc.to_html(blocks, Path("."), "t")
    assert all(h.split("</thead>")[0].count("<tr") == 1 for h in page.split("<thead>")[1:])


def test_messages_are_cut_at_word_boundaries() -> None:
    text = "no remaining task (3) can be appended (best attempt fails on: deadline of 3 <= 9; duration of 3 >= 8)"
    short = clip(text, 60)
    assert len(short) <= 60 and short.endswith(" …")
    assert text.startswith(short[:-2]) and text[len(short) - 2] == " "  # the cut falls on a space
    assert clip("short message", 60) == "short message"
    assert plural(1, "instance") == "1 instance" and plural(2, "size group") == "2 size groups"


def test_preset_instances_keep_generate_names() -> None:
    from robosched.generators import generate

    names = [i.name for i in collect(["temporal:small-r2:2"])]
    assert names == [p.name for p in generate("temporal", "small-r2", 2, 0)] == ["small-r2-0000", "small-r2-0001"]
    both = [i.name for i in collect(["coalition:tiny:1", "transport:tiny:1"])]
    assert both == ["tiny-0000", "transport-tiny-0000"]
