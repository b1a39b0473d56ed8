"""The comparison report: tables, figures, resumability, error rows, CLI and bad input."""

from __future__ import annotations

import importlib.util
import json
import math
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosched.errors import InputError
from robosched.report import ERROR, available_methods, make_report, read_rows, run_job, run_jobs
from robosched.report import document as doc
from robosched.report import table as tb
from robosched.report.instances import collect
from robosched.report.pipeline import plan
from robosched.report.runner import ROW_FIELDS
from robosched.solve import METHODS

SPECS = ["temporal:small-r2:2", "coalition:tiny:2", "transport:tiny:2"]
SLOW_METHODS = {"milp", "tercio", "gnn", "gnn+cpsat", "gnn+milp"}  # kept out to stay within the test budget
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def fast_methods() -> list[str]:
    """cpsat and the heuristics that exist now, for every kind."""
    out: list[str] = []
    for kind in ("temporal", "coalition", "transport"):
        out += [m for m in available_methods(kind) if m not in SLOW_METHODS and m not in out]
    return out


def assert_png(path: Path) -> None:
    import matplotlib.image

    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    img = matplotlib.image.imread(path)
    assert img.ndim == 3 and img.shape[0] > 50 and img.shape[1] > 50, path


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str]]:
    out = tmp_path_factory.mktemp("report")
    methods = fast_methods()
    assert "cpsat" in methods
    make_report(SPECS, out, methods=methods, time_limit=1.0, jobs=2, seed=0)
    return out, methods


def test_csv_has_one_row_per_instance_and_method(report: tuple[Path, list[str]]) -> None:
    out, methods = report
    df = pd.read_csv(out / "runs.csv")
    expected = {(inst.name, m) for inst in collect(SPECS) for m in methods if (inst.kind, m) in METHODS}
    got = list(zip(df["instance"], df["method"]))
    assert len(got) == len(set(got)) == len(expected)
    assert set(got) == expected
    # every field a result row declares is a column, and so is the trace; the names the rest of
    # this test (and every reader of runs.csv) relies on are spelled out so that dropping one from
    # the declaration fails here too
    assert set(ROW_FIELDS) | {"trace"} <= set(df.columns), set(ROW_FIELDS) - set(df.columns)
    relied_on = "instance kind group n_tasks n_robots method status objective bound gap runtime_s makespan"
    relied_on += " resource_cost idle_rate trace"
    assert set(relied_on.split()) <= set(df.columns), set(relied_on.split()) - set(df.columns)
    assert set(df["kind"]) == {"temporal", "coalition", "transport"}
    assert set(df["status"]) <= {"optimal", "feasible", "infeasible", "unknown", ERROR}
    # solved rows carry the validator's makespan; coalition rows its resource metrics
    solved = df[df["status"].isin(["optimal", "feasible"])]
    assert len(solved) > 0 and solved["makespan"].notna().all()
    coal = solved[solved["kind"] == "coalition"]
    assert len(coal) > 0 and coal["resource_cost"].notna().all() and coal["idle_rate"].notna().all()
    # the anytime trace survives the CSV as JSON
    cp = df[(df["method"] == "cpsat") & df["status"].isin(["optimal", "feasible"])]
    assert len(cp) > 0
    for trace in cp["trace"]:
        points = json.loads(trace)
        assert points and all("time" in p and "objective" in p for p in points)
    if importlib.util.find_spec("pyarrow") is None:  # Parquet is the optional extra robosched[parquet]
        assert not (out / "runs.parquet").exists()
    else:
        parquet = pd.read_parquet(out / "runs.parquet")
        assert list(zip(parquet["instance"], parquet["method"])) == list(zip(df["instance"], df["method"]))


def test_markdown_and_html_have_the_sections_and_images(report: tuple[Path, list[str]]) -> None:
    out, _ = report
    md = (out / "report.md").read_text()
    for kind in ("Temporal", "Coalition", "Transport"):
        assert f"## {kind} problems" in md
    for section in (
        "Proportion solved (RoboGNN Fig. 4)",
        "Normalised objective (RoboGNN Fig. 5)",
        "Anytime curves",
        "Gantt chart",
        "Consistency checks",
    ):
        assert md.count(f"### {section}") == 3, section
    assert md.count("### MS, IR and RC (DBGM Table I layout)") == 1
    assert "| tiny MS | tiny IR | tiny RC |" in md
    images = [line[line.index("](") + 2 : -1] for line in md.splitlines() if line.startswith("![")]
    for kind in ("temporal", "coalition", "transport"):
        for fig in ("solved", "normalised", "anytime", "gantt"):
            assert f"{fig}_{kind}.png" in images, (fig, kind)
    for name in images:
        assert_png(out / name)
    html = (out / "report.html").read_text()
    assert html.count('src="data:image/png;base64,') == len(images)
    assert "<script" not in html and "http://" not in html and "https://" not in html
    assert "<table" in html


def test_normalisation_uses_proven_optimum_or_best_known(report: tuple[Path, list[str]]) -> None:
    out, _ = report
    d = tb.with_normalised(tb.frame(read_rows(out / "rows.jsonl")))
    for inst, g in d.groupby("instance"):
        solved = g[g["solved"]]
        if solved.empty:
            assert (g["reference_kind"] == "none").all()
            continue
        ref = g["reference"].iloc[0]
        if (solved["status"] == "optimal").any():
            assert g["reference_kind"].iloc[0] == tb.REF_OPTIMAL
            assert ref == solved.loc[solved["status"] == "optimal", "objective"].min()
        else:
            assert g["reference_kind"].iloc[0] == tb.REF_BEST
            assert ref == solved["objective"].min()
            assert math.isclose(solved["normalised"].min(), 1.0)
        assert (solved["normalised"] >= 1.0 - 1e-9).all(), inst


def test_methods_agree_on_generated_instances(report: tuple[Path, list[str]]) -> None:
    """No validated objective below a proven bound, no conflicting optima (cross-checks colleagues)."""
    out, _ = report
    assert tb.consistency(tb.with_normalised(tb.frame(read_rows(out / "rows.jsonl")))) == []


def test_resume_skips_finished_rows(tmp_path: Path) -> None:
    methods = [m for m in ("grp", "rand", "priority") if m in available_methods("coalition")]
    assert len(methods) >= 2
    first = make_report(["coalition:tiny:1"], tmp_path, methods=methods[:1], time_limit=2.0, jobs=0)
    assert first.summary.computed == [("tiny-0000", methods[0])]
    before = {(r["instance"], r["method"]): r["finished_at"] for r in read_rows(tmp_path / "rows.jsonl")}
    with open(tmp_path / "rows.jsonl", "a") as f:  # a run killed while writing its last line
        f.write('{"instance": "tiny-0001", "meth')

    full = make_report(["coalition:tiny:2"], tmp_path, methods=methods, time_limit=2.0, jobs=2)
    assert full.summary.skipped == [("tiny-0000", methods[0])]
    expected_new = {(f"tiny-000{i}", m) for i in range(2) for m in methods} - set(before)
    assert set(full.summary.computed) == expected_new
    after = {(r["instance"], r["method"]): r["finished_at"] for r in read_rows(tmp_path / "rows.jsonl")}
    assert after[("tiny-0000", methods[0])] == before[("tiny-0000", methods[0])]
    assert len(pd.read_csv(tmp_path / "runs.csv")) == 2 * len(methods)

    again = make_report(["coalition:tiny:2"], tmp_path, methods=methods, time_limit=2.0, jobs=0)
    assert again.summary.computed == [] and len(again.summary.skipped) == 2 * len(methods)
    # a different time limit is a different experiment: recomputed
    other = make_report(["coalition:tiny:1"], tmp_path, methods=methods[:1], time_limit=3.0, jobs=0)
    assert other.summary.computed == [("tiny-0000", methods[0])]


def test_worker_exception_becomes_an_error_row_and_is_retried(tmp_path: Path) -> None:
    inst = collect(["coalition:tiny:1"])[0]
    method = available_methods("coalition")[0]
    jobs, _ = plan([inst], [method], time_limit=2.0, seed=0, threads=1)
    broken = replace(jobs[0], instance=replace(inst, name="broken", data={**inst.data, "tasks": "not a list"}))
    row = run_job(broken)
    assert row["status"] == ERROR and "tasks" in row["message"]

    rows_path = tmp_path / "rows.jsonl"
    summary = run_jobs([broken, jobs[0]], rows_path, workers=1)
    assert summary.errors == [("broken", method)]
    rows = {r["instance"]: r for r in read_rows(rows_path)}
    assert rows["broken"]["status"] == ERROR
    assert rows[inst.name]["status"] in ("optimal", "feasible")
    retry = run_jobs([broken, jobs[0]], rows_path, workers=0)
    assert retry.computed == [("broken", method)] and retry.skipped == [(inst.name, method)]


def test_methods_of_other_kinds_are_skipped(tmp_path: Path) -> None:
    insts = collect(["coalition:tiny:1", "transport:tiny:1"])
    jobs, skipped = plan(insts, ["grp", "cpsat"], time_limit=1.0, seed=0, threads=1)
    assert {j.key for j in jobs} == {
        ("tiny-0000", "grp"),
        ("tiny-0000", "cpsat"),
        ("transport-tiny-0000", "cpsat"),
    }
    assert skipped == [("transport-tiny-0000", "grp")]


@pytest.mark.parametrize(
    ("specs", "methods", "field"),
    [
        (["coalition:tiny:2"], ["nosuchmethod"], "methods"),
        (["coalition:nosuchpreset:2"], None, "preset"),
        (["coalition:tiny:x"], None, "instances"),
        (["no/such/dir"], None, "instances"),
        (["transport:tiny:1"], ["grp"], "methods"),  # nothing to run
    ],
)
def test_bad_input_names_the_field(tmp_path: Path, specs: list[str], methods: list[str] | None, field: str) -> None:
    with pytest.raises(InputError) as exc:
        make_report(specs, tmp_path / "out", methods=methods, time_limit=1.0, jobs=1)
    assert exc.value.field == field


def test_directory_of_instance_files(tmp_path: Path) -> None:
    from robosched.generators import generate
    from robosched.io import save_problem

    folder = tmp_path / "inst"
    for p in generate("coalition", "tiny", 2, seed=3):
        save_problem(p, folder / f"{p.name}.json")
    insts = collect([str(folder)])
    assert [i.name for i in insts] == ["tiny-0000", "tiny-0001"]
    assert all(i.group == f"{i.n_robots}r-{i.n_tasks}t" and i.path for i in insts)
    # the same directory twice: names made unique, not merged
    assert [i.name for i in collect([str(folder), str(folder)])][2:] == ["tiny-0000~2", "tiny-0001~2"]


def test_cli_report_command(tmp_path: Path) -> None:
    import typer
    from typer.testing import CliRunner

    from robosched.cli.report import register

    app = typer.Typer()
    register(app)

    @app.command("noop")
    def _noop() -> None:  # a second command, so typer keeps "report" as a subcommand
        pass

    out = tmp_path / "cli"
    res = CliRunner().invoke(
        app,
        [
            "report",
            "--instances",
            "coalition:tiny:1",
            "--methods",
            "grp,cpsat",
            "-t",
            "2",
            "-j",
            "0",
            "--out",
            str(out),
            "--no-progress",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "2 runs computed" in res.output
    assert (out / "report.html").exists() and len(pd.read_csv(out / "runs.csv")) == 2


def test_markdown_table_escapes_and_flattens_multiindex() -> None:
    df = pd.DataFrame([["a|b", 1.5]], columns=pd.MultiIndex.from_tuples([("g", "MS"), ("g", "IR")]), index=["m"])
    df.index.name = "method"
    text = doc.md_table(df)
    assert text.splitlines()[0] == "| method | g MS | g IR |"
    assert "a\\|b" in text


def temporal_row(instance: str, method: str, status: str, objective: float | None, **extra: object) -> dict[str, object]:
    """A result row of a one-robot temporal instance in group ``g``, as the runner writes it."""
    row = {"instance": instance, "kind": "temporal", "group": "g", "n_tasks": 3, "n_robots": 1}
    return row | {"method": method, "status": status, "objective": objective} | extra


def test_consistency_flags_disagreements() -> None:
    rows = [
        temporal_row("i", "a", "optimal", 10.0, bound=10.0),
        temporal_row("i", "b", "feasible", 9.0, bound=None),
        temporal_row("j", "a", "infeasible", None, bound=None),
        temporal_row("j", "b", "feasible", 4.0, bound=None),
    ]
    d = tb.with_normalised(tb.frame(rows))
    issues = tb.consistency(d)
    assert any("i: b objective 9 is below a's proven bound 10" in s for s in issues)
    assert any(s.startswith("j: a say infeasible") for s in issues)
    ref = d.drop_duplicates("instance").set_index("instance")
    assert ref.loc["i", "reference_kind"] == tb.REF_OPTIMAL and ref.loc["i", "reference"] == 10.0
    assert ref.loc["j", "reference_kind"] == tb.REF_BEST and ref.loc["j", "reference"] == 4.0


@given(
    st.lists(
        st.tuples(
            st.sampled_from(["i1", "i2", "i3"]),
            st.sampled_from(["a", "b", "c", "d"]),
            st.sampled_from(["optimal", "feasible", "unknown", "error"]),
            st.integers(1, 50),
        ),
        min_size=1,
        max_size=12,
        unique_by=lambda t: (t[0], t[1]),
    )
)
@settings(max_examples=40, deadline=None)
def test_normalised_is_at_least_one_and_best_is_one(runs: list[tuple[str, str, str, int]]) -> None:
    """With consistent data (every optimum equal to the best value), no run beats its reference."""
    best = {}
    for inst, _, status, obj in runs:
        if status in ("optimal", "feasible"):
            best[inst] = min(best.get(inst, obj), obj)
    rows = []
    for inst, method, status, obj in runs:
        solved = status in ("optimal", "feasible")
        value = best[inst] if status == "optimal" else obj  # a claimed optimum is the best value
        rows.append(temporal_row(inst, method, status, value if solved else None, n_tasks=1))
    d = tb.with_normalised(tb.frame(rows))
    for inst, g in d.groupby("instance"):
        norm = g["normalised"].dropna()
        if inst in best:
            assert (norm >= 1.0 - 1e-12).all() and math.isclose(norm.min(), 1.0)
        else:
            assert norm.empty and (g["reference_kind"] == "none").all()
