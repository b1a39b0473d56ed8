"""Names and ids from files cannot drive the terminal, turn into Markdown links, or make a
figure's title take minutes to lay out."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from robosched.io import load_problem
from robosched.report import document as doc
from robosched.textsafe import figure, markdown, markdown_code, short, terminal
from tests.helpers.cli import exit_code

ESCAPES = "\x1b]0;pwned\x07\x1b[2J\x1b[31m"
LINK = "[f](javascript:alert(2))"


def test_terminal_shows_every_control_character() -> None:
    shown = terminal(f"a{ESCAPES}\x9b2J\u202eb\n")
    assert shown == "a\\x1b]0;pwned\\x07\\x1b[2J\\x1b[31m\\x9b2J\\u202eb\\x0a"
    assert terminal("Rob\u00f6t R-1") == "Rob\u00f6t R-1"  # ordinary text is untouched


def _evil_instance(tmp_path: Path) -> Path:
    data = json.loads(Path("instances/temporal/small-r5-0001.json").read_text())
    data["name"] = "evil" + ESCAPES
    old, new = data["robots"][0], "R" + ESCAPES
    data["robots"][0] = new
    for task in data["tasks"]:
        if old in task["durations"]:
            task["durations"][new] = task["durations"].pop(old)
    path = tmp_path / "evil.json"
    path.write_text(json.dumps(data))
    return path


def test_info_solve_validate_and_errors_print_no_raw_escape(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    instance, result = _evil_instance(tmp_path), tmp_path / "r.json"
    assert exit_code(["info", str(instance)]) == 0
    assert exit_code(["solve", str(instance), "-m", "edf", "-q", "-o", str(result)]) == 0
    assert exit_code(["validate", str(instance), str(result)]) == 0
    coalition = "instances/coalition/tiny-0000.json"
    plan = tmp_path / "plan.json"
    assert exit_code(["solve", coalition, "-m", "grp", "-q", "-o", str(plan)]) == 0
    assert exit_code(["adapt", coalition, str(plan), "--robot", "R" + ESCAPES, "--at", "3"]) == 2  # names the id
    out = capsys.readouterr()
    assert "\x1b" not in out.out + out.err and "\x07" not in out.out + out.err
    assert "evil\\x1b]0;pwned\\x07" in out.out and "R\\x1b]0;pwned" in out.err


def test_markdown_keeps_names_as_text() -> None:
    assert "](" not in markdown(LINK).replace("\\](", "") and markdown("a|b<i>") == "a\\|b\\<i\\>"
    assert markdown("small_r2-0000 1.5") == "small_r2-0000 1.5"  # readable where nothing needs escaping
    assert markdown_code("a`b") == "``a`b``" and markdown_code("x") == "`x`"
    table = pd.DataFrame({"instance": [LINK], "status": ["optimal"]})
    text = doc.to_markdown([
        doc.Heading(f"{LINK}: plan p.json", 3),
        doc.Para(f"`{LINK}` (the smallest instance), best run {LINK}."),
        doc.Table(table, index=False),
        doc.Bullets([f"{LINK} / cpsat: unknown - <script>x</script>"]),
    ])
    assert "`[f](javascript:alert(2))`" in text  # inside its code span it is shown as it is
    outside = text.replace("`[f](javascript:alert(2))`", "")
    assert "[f](javascript" not in outside and "<script>" not in outside


def test_long_names_are_cut_in_titles_and_labels() -> None:
    from robosched.plotting import gantt_figure, gantt_title
    from robosched.solve import solve

    problem = load_problem("instances/temporal/small-r5-0001.json")
    schedule = solve(problem, "edf", time_limit=5).schedule
    from dataclasses import replace

    long = replace(problem, name="N" * 1_000_000)
    fig = gantt_figure(long, schedule, title=f"{long.name}: edf, feasible", objective=39)
    title = fig.axes[0].get_title()
    assert len(title) <= 140 and title.endswith("objective 39") and "\u2026" in title
    assert len(gantt_title("$x" + "y" * 500)) <= 122 and "\\$x" in gantt_title("$x$")
    assert short("abc", 2) == "a\u2026" and figure("a$b") == "a\\$b"
