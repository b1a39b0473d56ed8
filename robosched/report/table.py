"""The table of runs and the summaries the report shows.

One row per (instance, method). ``solved`` means the method returned a schedule that
passed the validator (status optimal or feasible) and that its own search found
(``source == "solver"``, not a warm start or fallback plan handed back). The per-instance *reference* for
normalisation is the objective of a run that proved optimality (the best proven value);
where no run did, it is the best objective any method found (best known), and the table
says which it used.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from robosched.report.runner import ROW_FIELDS

SOLVED = ("optimal", "feasible")
REF_OPTIMAL = "proven optimum"
REF_BEST = "best known"
EPS = 1e-6


def frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Rows -> DataFrame with the report's columns (trace kept as a JSON string)."""
    records = []
    for r in rows:
        rec = {k: r.get(k) for k in ROW_FIELDS}
        rec["trace"] = json.dumps(r.get("trace") or [])
        records.append(rec)
    df = pd.DataFrame.from_records(records, columns=list(ROW_FIELDS))
    for col in (
        "objective",
        "bound",
        "gap",
        "runtime_s",
        "makespan",
        "resource_cost",
        "resource_cost_normalized",
        "idle_rate",
        "weighted",
        "time_limit",
    ):
        df[col] = pd.to_numeric(df[col], errors="coerce")
    for col in ("n_tasks", "n_robots"):
        df[col] = pd.to_numeric(df[col], errors="coerce").astype("Int64")
    # a schedule the solver did not find (the user's warm start or a fallback plan it
    # returned when it found nothing in time) is not counted as solved by that method
    source = df["source"].fillna("solver") if "source" in df else pd.Series("solver", index=df.index)
    df["solved"] = df["status"].isin(SOLVED) & (source == "solver")
    return df.sort_values(["kind", "group", "instance", "method"], kind="stable").reset_index(drop=True)


def save(df: pd.DataFrame, out_dir: Path) -> list[Path]:
    """Write ``runs.csv`` (and ``runs.parquet`` where pyarrow is importable), atomically
    (a symbolic link there is replaced, not written through)."""
    import io

    from robosched.io import write_bytes, write_text

    out_dir.mkdir(parents=True, exist_ok=True)
    written = [out_dir / "runs.csv"]
    write_text(written[0], df.to_csv(index=False))
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return written
    pq = out_dir / "runs.parquet"
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    write_bytes(pq, buf.getvalue())
    written.append(pq)
    return written


def ordered(values: Any, preferred: list[str]) -> list[str]:
    """Unique values in ``preferred`` order first, then the rest sorted."""
    vals = list(dict.fromkeys(str(v) for v in values))
    return [v for v in preferred if v in vals] + sorted(v for v in vals if v not in preferred)


def references(df: pd.DataFrame) -> pd.DataFrame:
    """Per instance: the reference objective and which kind of reference it is."""
    out = []
    for inst, g in df.groupby("instance", sort=True):
        solved = g[g["solved"] & g["objective"].notna()]
        opt = solved[solved["status"] == "optimal"]
        if len(opt):
            ref, how = float(opt["objective"].min()), REF_OPTIMAL
        elif len(solved):
            ref, how = float(solved["objective"].min()), REF_BEST
        else:
            ref, how = math.nan, "none"
        out.append({"instance": inst, "reference": ref, "reference_kind": how})
    return pd.DataFrame(out, columns=["instance", "reference", "reference_kind"])


def with_normalised(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` plus ``reference``, ``reference_kind`` and ``normalised`` = objective / reference."""
    refs = references(df)
    d = df.merge(refs, on="instance", how="left")
    ok = d["solved"] & d["objective"].notna() & (d["reference"] > 0)
    d["normalised"] = (d["objective"] / d["reference"]).where(ok)
    zero = d["solved"] & (d["reference"] == 0) & (d["objective"] == 0)
    d.loc[zero, "normalised"] = 1.0
    return d


def _fmt_time(values: pd.Series) -> str:
    if len(values) == 0:
        return "-"
    std = float(values.std(ddof=0)) if len(values) > 1 else 0.0
    return f"{values.mean():.3g} ± {std:.2g} s"


def solved_table(df: pd.DataFrame, methods: list[str], groups: list[str]) -> pd.DataFrame:
    """Methods x groups: proportion solved, and mean ± std time over the solved ones."""
    table: dict[str, dict[str, str]] = {}
    for g in groups:
        col = {}
        dg = df[df["group"] == g]
        n = dg["instance"].nunique()
        for m in methods:
            dm = dg[dg["method"] == m]
            if dm.empty:
                col[m] = "-"
                continue
            k = int(dm["solved"].sum())
            col[m] = f"{k / len(dm):.2f} ({_fmt_time(dm.loc[dm['solved'], 'runtime_s'])})"
        infeasible = dg.loc[dg["status"] == "infeasible", "instance"].nunique()
        table[f"{g} (n={n}, {infeasible} proven infeasible)" if infeasible else f"{g} (n={n})"] = col
    t = pd.DataFrame(table, index=methods)
    t.index.name = "method"
    return t


def solved_stats(df: pd.DataFrame, methods: list[str], groups: list[str]) -> pd.DataFrame:
    """Long form of :func:`solved_table` for plotting: group, method, proportion, mean, std,
    and ``infeasible``: the share of the method's runs on instances some method proved infeasible."""
    recs = []
    proven = set(df.loc[df["status"] == "infeasible", "instance"])
    for g in groups:
        for m in methods:
            dm = df[(df["group"] == g) & (df["method"] == m)]
            if dm.empty:
                continue
            t = dm.loc[dm["solved"], "runtime_s"]
            recs.append(
                {
                    "group": g,
                    "method": m,
                    "proportion": float(dm["solved"].mean()),
                    "optimal": float((dm["status"] == "optimal").mean()),
                    "mean_s": float(t.mean()) if len(t) else math.nan,
                    "std_s": float(t.std(ddof=0)) if len(t) > 1 else (0.0 if len(t) else math.nan),
                    "infeasible": float(dm["instance"].isin(proven).mean()),
                }
            )
    return pd.DataFrame(recs, columns=["group", "method", "proportion", "optimal", "mean_s", "std_s", "infeasible"])


def status_table(df: pd.DataFrame, methods: list[str]) -> pd.DataFrame:
    """Methods x status: how many runs ended in each status."""
    statuses = ordered(df["status"], ["optimal", "feasible", "infeasible", "unknown", "error"])
    t = pd.crosstab(df["method"], df["status"]).reindex(index=methods, columns=statuses, fill_value=0)
    t.index.name = "method"
    return t


def normalised_table(d: pd.DataFrame, methods: list[str], groups: list[str]) -> pd.DataFrame:
    """Methods x groups: mean ± std of objective / reference over each method's solved runs."""
    table: dict[str, dict[str, str]] = {}
    for g in groups:
        dg = d[d["group"] == g]
        col = {}
        for m in methods:
            v = dg.loc[(dg["method"] == m) & dg["normalised"].notna(), "normalised"]
            if v.empty:
                col[m] = "-"
            else:
                std = float(v.std(ddof=0)) if len(v) > 1 else 0.0
                col[m] = f"{v.mean():.3f} ± {std:.3f} ({len(v)})"
        table[g] = col
    t = pd.DataFrame(table, index=methods)
    t.index.name = "method"
    return t


def reference_counts(d: pd.DataFrame, groups: list[str]) -> pd.DataFrame:
    """Groups x reference kind: how many instances were normalised by which reference."""
    per_inst = d.drop_duplicates("instance")
    t = pd.crosstab(per_inst["group"], per_inst["reference_kind"]).reindex(index=groups, fill_value=0)
    for col in (REF_OPTIMAL, REF_BEST, "none"):
        if col not in t.columns:
            t[col] = 0
    t = t[[REF_OPTIMAL, REF_BEST, "none"]]
    t.index.name = "group"
    return t


def dbgm_table(df: pd.DataFrame, methods: list[str], groups: list[str]) -> pd.DataFrame:
    """DBGM Table I layout: methods as rows, scenarios as column groups of MS, IR, RC.

    Means over each method's solved runs (MS = makespan, IR = idle rate, RC = resource cost).
    """
    cols = pd.MultiIndex.from_product([groups, ["MS", "IR", "RC", "solved"]])
    t = pd.DataFrame(index=methods, columns=cols, dtype=object)
    for g in groups:
        for m in methods:
            dm = df[(df["group"] == g) & (df["method"] == m)]
            s = dm[dm["solved"]]
            for label, col in (("MS", "makespan"), ("IR", "idle_rate"), ("RC", "resource_cost")):
                v = s[col].dropna()
                t.loc[m, (g, label)] = f"{v.mean():.2f}" if len(v) else "-"
            t.loc[m, (g, "solved")] = f"{len(s)}/{len(dm)}" if len(dm) else "-"
    t.index.name = "method"
    return t


def consistency(d: pd.DataFrame) -> list[str]:
    """Disagreements between methods that point at a bug in one of them.

    A solved objective below another run's proven bound; two different "optimal" values;
    an instance called infeasible by one method and solved by another.
    """
    issues = []
    for inst, g in d.groupby("instance", sort=True):
        solved = g[g["solved"] & g["objective"].notna()]
        opt = solved[solved["status"] == "optimal"]
        if opt["objective"].nunique() > 1:
            vals = ", ".join(f"{r.method}={r.objective:g}" for r in opt.itertuples())
            issues.append(f"{inst}: methods claim different optima ({vals})")
        bounds = g[g["bound"].notna() & g["status"].isin(["optimal", "feasible"])]
        if len(bounds) and len(solved):
            best_bound = bounds.loc[bounds["bound"].idxmax()]
            below = solved[solved["objective"] < best_bound["bound"] - EPS]
            for r in below.itertuples():
                issues.append(
                    f"{inst}: {r.method} objective {r.objective:g} is below {best_bound['method']}'s "
                    f"proven bound {best_bound['bound']:g}"
                )
        infeasible = g[g["status"] == "infeasible"]
        if len(infeasible) and len(solved):
            issues.append(
                f"{inst}: {', '.join(infeasible['method'])} say infeasible but "
                f"{', '.join(solved['method'])} found a validated schedule"
            )
    return issues


def trace_points(row: Any) -> list[dict[str, Any]]:
    """A row's anytime trace as a list of dicts (from the JSON column or the raw row)."""
    raw = row.get("trace") if isinstance(row, dict) else row
    if isinstance(raw, str):
        try:
            raw = json.loads(raw)
        except json.JSONDecodeError:
            return []
    return list(raw or [])
