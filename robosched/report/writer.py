"""Writing ``report.md`` and ``report.html`` (and their PNGs) from the table of runs.

One section per problem kind, because objectives differ between kinds. Every number in
the report is computed from ``runs.csv``'s rows; nothing is typed in.
"""

from __future__ import annotations

import contextlib
import platform
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from robosched.errors import InputError
from robosched.io import problem_from_dict, read_json, write_bytes, write_json, write_text
from robosched.report import document as doc
from robosched.report import plots
from robosched.report import table as tb

KIND_ORDER = ["temporal", "coalition", "transport"]
OBJECTIVE_WORDS = {
    "temporal": "makespan",
    "transport": "makespan",
    "coalition": "the instance's objective (makespan, resource_cost, or weighted = makespan + w * resource_cost)",
}
MAX_RUN_ROWS = 300
MAX_MESSAGE = 400  # characters of a run's message under "Runs without a schedule"


def is_exact(method: str) -> bool:
    """Exact (anytime, bound-proving) methods: CP-SAT or MILP based, alone or warm-started."""
    return any(part in ("cpsat", "milp") for part in method.split("+"))


def _groups(d: pd.DataFrame) -> list[str]:
    """Size groups by mean number of tasks (of the preset, for ``preset/Nr`` groups), then robots."""
    stem = d["group"].astype(str).str.split("/").str[0]
    tasks = d.groupby(stem)["n_tasks"].mean()
    robots = d.groupby("group")["n_robots"].mean()
    return sorted(
        robots.index.astype(str),
        key=lambda x: (float(tasks.get(x.split("/")[0], 0) or 0), float(robots.get(x, 0) or 0), x),
    )


def _problem_for(instance: str, index: dict[str, dict[str, Any]], folder: Path) -> Any | None:
    """The entry's own instance: its file, or the copy of a generated one in
    ``instances/``, whichever holds the content the runs were for (its fingerprint). A
    copy an earlier report left under the same name is another problem, and not drawn."""
    from robosched.report.instances import fingerprint

    entry = index.get(instance)
    if entry is None:
        return None
    candidates = [Path(entry["path"])] if entry.get("path") else []
    candidates.append(folder / "instances" / f"{instance}.json")
    for path in candidates:
        try:
            data = read_json(path)
            if entry.get("fingerprint") in (None, fingerprint(data)):
                return problem_from_dict(data)
        except Exception:
            continue
    return None


def _gantt_choice(
    d: pd.DataFrame, methods: list[str], rows: dict[tuple[str, str], dict[str, Any]]
) -> tuple[str, str] | None:
    """(instance, method): the smallest instance with a schedule, shown with its best run."""
    solved = d[d["solved"] & d["objective"].notna()].copy()
    solved = solved[[rows.get((r.instance, r.method), {}).get("schedule") is not None for r in solved.itertuples()]]
    if solved.empty:
        return None
    solved["rank"] = solved["method"].map({m: i for i, m in enumerate(methods)})
    solved["opt"] = (solved["status"] != "optimal").astype(int)
    solved = solved.sort_values(["n_tasks", "instance", "objective", "opt", "rank"], kind="stable")
    first = solved.iloc[0]
    return str(first["instance"]), str(first["method"])


def _anytime_choice(d: pd.DataFrame, exact: list[str]) -> str | None:
    """The instance where the exact methods left the most trace points (the most telling curves)."""
    cand = d[d["method"].isin(exact) & d["trace"].map(plots.has_trace)].copy()
    if cand.empty:
        return None
    cand["points"] = cand["trace"].map(lambda t: len(tb.trace_points(t)))
    per = cand.groupby("instance").agg(points=("points", "sum"), n_tasks=("n_tasks", "max")).reset_index()
    per = per.sort_values(["points", "n_tasks", "instance"], ascending=[False, False, True], kind="stable")
    return str(per.iloc[0]["instance"])


def plural(n: int, word: str) -> str:
    """``1 instance``, ``2 instances``."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def clip(text: str, limit: int) -> str:
    """``text`` cut to at most ``limit`` characters at a word boundary, with an ellipsis, so
    that no entry ends mid-token ("deadline of 3 <")."""
    text = " ".join(text.split())
    if len(text) <= limit:
        return text
    cut = text[: limit - 2]
    space = cut.rfind(" ")
    if space > limit // 2:
        cut = cut[:space]
    return cut.rstrip(" ,;:(") + " …"


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and v != v):
        return ""
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def kind_section(
    kind: str,
    d: pd.DataFrame,
    method_order: list[str],
    rows: dict[tuple[str, str], dict[str, Any]],
    index: dict[str, dict[str, Any]],
    folder: Path,
    time_limit: float,
) -> list[doc.Block]:
    blocks: list[doc.Block] = [doc.Heading(f"{kind.capitalize()} problems", 2)]
    methods = tb.ordered(d["method"], method_order)
    groups = _groups(d)
    n_inst = d["instance"].nunique()
    blocks.append(
        doc.Para(
            f"{plural(n_inst, 'instance')} in {plural(len(groups), 'size group')} ({', '.join(groups)}); methods: "
            f"{', '.join(methods)}. Objective: {OBJECTIVE_WORDS.get(kind, 'objective')}."
        )
    )
    blocks.append(doc.Table(tb.status_table(d, methods), "Runs per final status"))

    blocks.append(doc.Heading("Proportion solved (RoboGNN Fig. 4)", 3))
    blocks.append(
        doc.Para(
            "Solved = a schedule that passed the independent validator (status optimal or feasible). "
            "Cells: proportion solved of all the group's instances, as in RoboGNN, so instances an exact method "
            "proved infeasible count as unsolved for everyone (header); mean ± std runtime over the solved runs."
        )
    )
    blocks.append(doc.Table(tb.solved_table(d, methods, groups)))
    stats = tb.solved_stats(d, methods, groups)
    name = f"solved_{kind}.png"
    plots.solved_plot(stats, groups, methods, folder / name, f"{kind}: proportion solved (labels: mean (std) s)")
    blocks.append(doc.Image(name, f"{kind} proportion solved"))

    nd = tb.with_normalised(d)
    blocks.append(doc.Heading("Normalised objective (RoboGNN Fig. 5)", 3))
    blocks.append(
        doc.Para(
            "Per instance, each solved run's objective is divided by the instance's reference: the proven "
            "optimum where any method proved optimality, otherwise the best objective any method found "
            "(best known), so no run scores below 1. Cells: mean ± std (number of solved runs); lower is better."
        )
    )
    blocks.append(doc.Table(tb.normalised_table(nd, methods, groups)))
    blocks.append(doc.Table(tb.reference_counts(nd, groups), "Instances per reference used"))
    name = f"normalised_{kind}.png"
    plots.normalised_plot(nd, groups, methods, folder / name, f"{kind}: objective / reference")
    blocks.append(doc.Image(name, f"{kind} normalised objective"))

    if kind == "coalition":
        blocks.append(doc.Heading("MS, IR and RC (DBGM Table I layout)", 3))
        blocks.append(
            doc.Para(
                "Methods as rows, scenarios (size groups) as column groups. MS = makespan, IR = idle rate, "
                "RC = resource cost (total payload beyond what tasks need), as computed by "
                "`robosched.validate.metrics`; means over each method's solved runs (solved/total shown). "
                "Smaller is better for all three."
            )
        )
        blocks.append(doc.Table(tb.dbgm_table(d, methods, groups)))

    exact = [m for m in methods if is_exact(m) and d.loc[d["method"] == m, "trace"].map(plots.has_trace).any()]
    blocks.append(doc.Heading("Anytime curves", 3))
    inst = _anytime_choice(d, exact)
    if inst is None:
        blocks.append(doc.Para("No exact method (CP-SAT or MILP based) recorded an anytime trace for this kind."))
    else:
        name = f"anytime_{kind}.png"
        plots.anytime_plot(
            nd[nd["method"].isin(exact)],
            exact,
            inst,
            time_limit,
            folder / name,
            f"{kind}: objective against time",
            palette=methods,
        )
        blocks.append(
            doc.Para(
                f"Exact methods with a trace: {', '.join(exact)}. Left: incumbent (solid) and bound (dashed) "
                f"on `{inst}`, the instance with the most trace points. Right: incumbent / reference averaged "
                "over the instances that have an incumbent at that time (dotted: the share that has one)."
            )
        )
        blocks.append(doc.Image(name, f"{kind} anytime curves"))

    blocks.append(doc.Heading("Gantt chart", 3))
    choice = _gantt_choice(d, methods, rows)
    problem = None if choice is None else _problem_for(choice[0], index, folder)
    if choice is None or problem is None:
        why = "no method produced a schedule" if choice is None else "the instance file could not be read"
        blocks.append(doc.Para(f"No Gantt chart: {why}."))
    else:
        from robosched.problems import Schedule

        inst, method = choice
        row = rows[(inst, method)]
        schedule = Schedule.from_dict(row["schedule"])
        name = f"gantt_{kind}.png"
        _gantt(problem, schedule, folder / name, f"{inst} - {method}, {row['status']}", row["objective"])
        blocks.append(
            doc.Para(
                f"`{inst}` (the smallest instance with a schedule), best run: {method}, {row['status']}, "
                f"objective {_fmt(row['objective'])}."
            )
        )
        blocks.append(doc.Image(name, f"{kind} Gantt chart"))

    blocks.append(doc.Heading("Consistency checks", 3))
    blocks.append(
        doc.Para(
            "Disagreements that point at a bug: a validated objective below another method's proven bound, "
            "different claimed optima, or an instance called infeasible that another method solved."
        )
    )
    blocks.append(doc.Bullets(tb.consistency(nd)))

    bad = d[~d["status"].isin(["optimal", "feasible", "infeasible"])]
    blocks.append(doc.Heading("Runs without a schedule", 3))
    blocks.append(
        doc.Bullets(
            [
                f"{r.instance} / {r.method}: {r.status} - {clip(str(r.message or r.solver_status or ''), MAX_MESSAGE)}"
                for r in bad.itertuples()
            ]
        )
    )
    return blocks


def _gantt(problem: Any, schedule: Any, path: Path, title: str, objective: float | None = None) -> None:
    """The same chart and title (with the objective) as ``robosched solve --gantt``."""
    from robosched.plotting import gantt

    gantt(problem, schedule, path, title=title, objective=objective)


def runs_table(d: pd.DataFrame) -> pd.DataFrame:
    cols = ["instance", "group", "method", "status", "objective", "bound", "gap", "runtime_s", "makespan"]
    t = d[cols].reset_index(drop=True).astype(object)
    t["gap"] = [f"{v:.3f}" if v == v and v is not None else "" for v in d["gap"]]
    t["runtime_s"] = [f"{v:.3g}" if v == v and v is not None else "" for v in d["runtime_s"]]
    return t


def build(
    rows: list[dict[str, Any]],
    df: pd.DataFrame,
    index: list[dict[str, Any]],
    folder: Path,
    config: dict[str, Any],
) -> list[doc.Block]:
    """All blocks of the report."""
    from robosched import __version__ as version  # type: ignore[attr-defined]

    row_map = {(r["instance"], r["method"]): r for r in rows}
    idx = {e["name"]: e for e in index}
    method_order = list(config.get("methods") or [])
    now = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    blocks: list[doc.Block] = [doc.Heading(config.get("title") or "robosched comparison report", 1)]
    blocks.append(
        doc.Para(
            f"Generated {now} by robosched {version} (Python {platform.python_version()}, "
            f"{platform.machine()}, {config.get('cpus', '?')} CPUs). Instances: "
            f"{', '.join('`' + s + '`' for s in config.get('instances', []))}; time limit "
            f"{config.get('time_limit')} s per run; seed {config.get('seed')}; {config.get('threads')} solver "
            f"thread(s) per run, {config.get('jobs')} runs in parallel."
        )
    )
    if config.get("command"):
        blocks.append(doc.Para(f"Regenerate with: `{config['command']}`"))
    blocks.append(
        doc.Para(
            "Every schedule was checked by the kind's independent validator; a rejected schedule counts as "
            "not solved (status unknown). Raw data: `runs.csv` (one row per instance and method, anytime "
            "trace as JSON) and `rows.jsonl` (the same rows with their schedules)."
        )
    )
    if df.empty:
        blocks.append(doc.Para("No runs."))
        return blocks
    kinds = tb.ordered(df["kind"], KIND_ORDER)
    for kind in kinds:
        blocks.extend(
            kind_section(
                kind,
                df[df["kind"] == kind].copy(),
                method_order,
                row_map,
                idx,
                folder,
                float(config.get("time_limit") or 1.0),
            )
        )
    blocks.extend(robustness_section(config.get("robustness") or [], folder))
    blocks.append(doc.Heading("All runs", 2))
    if len(df) <= MAX_RUN_ROWS:
        blocks.append(doc.Table(runs_table(df), index=False))
    else:
        blocks.append(doc.Para(f"{len(df)} runs: see `runs.csv`."))
    return blocks


MANIFEST = ".robosched-report.json"


def read_manifest(folder: Path) -> list[str]:
    """The file names (relative to ``folder``) the last report there says it wrote; a
    missing or unreadable manifest lists none, and names leaving the folder are dropped."""
    try:
        data = read_json(folder / MANIFEST)
    except Exception:
        return []
    names = data.get("files") if isinstance(data, dict) else None
    if not isinstance(names, list):
        return []
    return [n for n in names if isinstance(n, str) and n and Path(n).name == n and n not in (".", "..")]


def written_figures(folder: Path) -> list[Path]:
    """The figures the report in ``folder`` wrote (from its manifest)."""
    return [folder / n for n in read_manifest(folder) if n.endswith(".png") and (folder / n).is_file()]


def _clear_old_figures(folder: Path) -> None:
    """Remove the figures an earlier report here wrote (a kind may be gone now), as its
    manifest lists them. Nothing else: a user's ``gantt_plan.png`` beside the report stays
    (figures are written through :func:`robosched.io.save_figure`, which replaces a link
    at their path rather than writing through it)."""
    for name in read_manifest(folder):
        if name.endswith(".png"):
            with contextlib.suppress(FileNotFoundError, IsADirectoryError, PermissionError):
                (folder / name).unlink()


def write(
    rows: list[dict[str, Any]],
    df: pd.DataFrame,
    index: list[dict[str, Any]],
    folder: Path,
    config: dict[str, Any],
    also: list[Path] | None = None,
) -> tuple[Path, Path]:
    """Write report.md and report.html (and the PNGs they show) into ``folder``, and the
    manifest of what the report wrote: those, and ``also`` (the other files written)."""
    folder.mkdir(parents=True, exist_ok=True)
    _clear_old_figures(folder)
    blocks = build(rows, df, index, folder, config)
    md, html_path = folder / "report.md", folder / "report.html"
    write_text(md, doc.to_markdown(blocks))
    write_text(html_path, doc.to_html(blocks, folder, config.get("title") or "robosched report"))
    figures = [b.file for b in blocks if isinstance(b, doc.Image)]
    names = [p.name for p in [*(also or []), md, html_path] if p.parent == folder] + figures
    write_json(folder / MANIFEST, {"written_by": "robosched report", "files": list(dict.fromkeys(names))})
    return md, html_path


ROBUSTNESS_FIELDS = {
    "instance": str, "plan": str, "runs": int, "seed": int, "noise": (int, float), "distribution": str,
    "failures": str, "random_failures": int, "replan_budget_s": (int, float), "policies": list,
}


def check_robustness(sim: str | Path) -> Path:
    """``sim`` if it is a ``robosched simulate`` output folder whose summary.json holds what
    the robustness section shows, else :class:`InputError` naming the file and field (a
    malformed summary is refused before any run, not after all of them)."""
    sim = Path(sim)
    path = sim / "summary.json"
    if not path.is_file():
        raise InputError("--robustness", f"{sim} is not a `robosched simulate` output folder (no summary.json)")
    data = read_json(path)
    if not isinstance(data, dict):
        raise InputError("(top level)", "a simulate summary must hold a JSON object", file=str(path))
    for key, types in ROBUSTNESS_FIELDS.items():
        value = data.get(key)
        if not isinstance(value, types) or isinstance(value, bool):
            raise InputError(key, f"missing or not a {getattr(types, '__name__', 'number')}", file=str(path))
    for i, pol in enumerate(data["policies"]):
        if not isinstance(pol, dict) or not isinstance(pol.get("policy"), str):
            raise InputError(f"policies[{i}]", "must be an object with a policy name", file=str(path))
    return sim


def robustness_section(sims: list[str | Path], folder: Path) -> list[doc.Block]:
    """The optional robustness section: per ``robosched simulate`` output folder, its
    settings, its per-policy summary, its makespan distribution and one executed run's
    Gantt chart with its disturbances (both copied in)."""
    if not sims:
        return []
    blocks: list[doc.Block] = [doc.Heading("Robustness: plans executed under disturbances", 2)]
    blocks.append(doc.Para(
        "From `robosched simulate`: each plan executed many times under duration noise, robot failures, machine "
        "breakdowns or task arrivals, keeping the plan (`none`) or re-planning at each disruption; every finished "
        "run was checked against its realised instance. `completed`: every task finished; `valid`: and the "
        "validator accepted it."
    ))
    for i, sim in enumerate(sims):
        sim = check_robustness(sim)
        data = read_json(sim / "summary.json")
        blocks.append(doc.Heading(f"{Path(data['instance']).stem}: plan {Path(data['plan']).name}", 3))
        blocks.append(doc.Para(
            f"{data['runs']} runs per policy, seed {data['seed']}; noise {data['noise']} ({data['distribution']}); "
            f"failures {data['failures'] or 'none given'}, {data['random_failures']} random"
            + (f"; breakdowns {data.get('breakdowns') or 'none given'}, {data.get('random_breakdowns', 0)} random"
               if data.get("breakdowns") or data.get("random_breakdowns") else "")
            + (f"; {data['random_arrivals']} task arrivals" if data.get("random_arrivals") else "")
            + f"; re-plan budget {data['replan_budget_s']} s."
        ))
        cols = ["policy", "completed", "valid", "makespan_mean", "makespan_p90", "planned_makespan",
                "deadline_misses_mean", "replans_mean", "replan_latency_mean_s"]
        frame = pd.DataFrame(data["policies"])
        blocks.append(doc.Table(frame[[c for c in cols if c in frame.columns]], index=False))
        if (sim / "makespans.png").exists():
            name = f"robustness_{i}.png"
            write_bytes(folder / name, (sim / "makespans.png").read_bytes())
            blocks.append(doc.Image(name, "makespan distribution per policy"))
        if (sim / "gantt.png").exists():
            name = f"robustness_{i}_gantt.png"
            write_bytes(folder / name, (sim / "gantt.png").read_bytes())
            blocks.append(doc.Image(name, "one executed run (run 0 of the last policy), disturbances marked"))
    return blocks
