"""DBGM execution speed on one core (the DBGM paper's Fig. 4), with both readings of "Hz".

Why: the paper reports DBGM's "execution speed (Hz)" against the number of tasks (50 Hz
at 18 tasks, 10 Hz at 100, 2 Hz at 500; 6 robots) and against robots x subteam size
(over 100 Hz below 50 robots with subteams < 3, 14 Hz at 100 robots, about 0.5 Hz at 100
robots with subteams of 4). It does not say whether a "Hz" is one matching (a decision)
or one whole schedule, so both are reported here: **decisions/s** (matchings computed,
``metrics["decisions"]``, over the wall time of ``solve(p, "dbgm")``) and
**schedules/s** (1 / wall time), plus ms per decision and the policy's own share
(``metrics["policy_s"]``: scoring, masks, matching; the rest is the event core, team
enumeration, checkpoint load and validation of the result inside ``solve``).

How: instances from :func:`robosched.generators.coalition.scaling_instance` (Table I
distributions, unit tasks, 20% of tasks with a dependency; a ``heavy_share`` of the
tasks need payload U{21..10(k+1)}, which no single robot carries, so a subteam):

* (a) tasks 18, 50, 100, 200, 500 with 6 robots, subteams <= 2, heavy share 0.2;
* (b) robots 6, 10, 20, 50, 100 with 100 tasks, subteams <= 2, heavy share 0.2;
* (c) subteams <= 2, 3, 4 at 20 and at 100 robots, 100 tasks, heavy share 0.5.

Each point: ``--count`` instances (fresh problem objects: team enumeration is timed),
one core (OMP/MKL at 1 before numpy/torch are imported, ``torch.set_num_threads(1)``,
``threads=1``), the medians over instances; every schedule is checked with
``robosched.validate.validate``. A run is stopped after ``--cap`` s (SIGALRM, the
partial rollout is lost) and recorded as capped; a capped point is then profiled with
cProfile (one run, same cap) and its top functions are written to
``dbgm_speed_profile[_TAG].txt``; the slowest uncapped point is profiled too, so the
hotspot is named even when nothing is capped. After a capped point the larger points of
that panel get one instance each.

    .venv/bin/python benchmarks/dbgm_speed.py --quick     # 1 instance per point, cap 10 s: ~3 min
    .venv/bin/python benchmarks/dbgm_speed.py             # 3 per point, cap 60 s: ~11 min
    .venv/bin/python benchmarks/dbgm_speed.py --matching hungarian --tag hungarian

Writes ``benchmarks/results/dbgm_speed_runs[_TAG].csv`` (one row per run),
``dbgm_speed_points[_TAG].csv`` (medians per point), ``dbgm_speed_points[_TAG].png``
(three panels, log axes) and ``dbgm_speed_profile[_TAG].txt``. ``--tag`` defaults to
``quick`` with ``--quick``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import cProfile
import csv
import pstats
import signal
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from robosched.generators.coalition import scaling_instance
from robosched.problems.coalition import CoalitionProblem
from robosched.solve import solve
from robosched.validate import validate

RESULTS = Path(__file__).resolve().parent / "results"
# panel -> [(robots, tasks, max_team_size, heavy_share)], smallest first
PANELS: dict[str, list[tuple[int, int, int, float]]] = {
    "a": [(6, n, 2, 0.2) for n in (18, 50, 100, 200, 500)],
    "b": [(r, 100, 2, 0.2) for r in (6, 10, 20, 50, 100)],
    "c20": [(20, 100, k, 0.5) for k in (2, 3, 4)],
    "c100": [(100, 100, k, 0.5) for k in (2, 3, 4)],
}


class Capped(Exception):
    pass


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _alarm(signum, frame):
    raise Capped


def instance(robots: int, tasks: int, k: int, heavy: float, i: int, seed: int) -> dict:
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(robots, tasks, k, int(heavy * 100), i)))
    return scaling_instance(rng, robots, tasks, k, f"speed-{robots}r-{tasks}t-k{k}-h{heavy:g}-{i}", heavy).to_dict()


SAMPLES = 0  # extra sampled rollouts per schedule; 0: one greedy rollout (set by --samples)


def timed_run(data: dict, matching: str, cap: float, profile: cProfile.Profile | None = None) -> dict:
    """One ``solve(p, "dbgm")`` on a fresh problem, stopped after ``cap`` s."""
    p = CoalitionProblem.from_dict(data)
    signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, cap)
    t0, c0 = time.perf_counter(), time.process_time()
    res = None
    try:
        if profile is not None:
            profile.enable()
        res = solve(p, "dbgm", threads=1, seed=0, matching=matching, samples=SAMPLES)
    except Capped:
        pass
    finally:
        if profile is not None:
            profile.disable()
        signal.setitimer(signal.ITIMER_REAL, 0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    teams = [len(p.feasible_teams(t.id)) for t in p.tasks]  # after the run: enumeration was timed inside
    singles = sum(1 for t in p.tasks if any(len(tm) == 1 for tm in p.feasible_teams(t.id)))
    out = {
        "capped": res is None,
        "wall_s": wall,
        "cpu_s": cpu,
        "load_1min": os.getloadavg()[0],
        "teams_per_task_mean": statistics.fmean(teams),
        "teams_per_task_max": max(teams),
        "tasks_needing_subteam": len(teams) - singles,
    }
    if res is not None:
        m = res.metrics
        ok = res.schedule is not None and validate(p, res.schedule) == []
        out.update(
            status=str(res.status),
            valid=ok,
            decisions=m.get("decisions"),
            pairs_scored=m.get("pairs_scored"),
            policy_s=m.get("policy_s"),
            runtime_s=res.runtime_s,
            objective=res.objective,
        )
    return out


def profile_text(data: dict, matching: str, cap: float, label: str, top: int = 18) -> tuple[str, list[tuple]]:
    prof = cProfile.Profile()
    r = timed_run(data, matching, cap, prof)
    st = pstats.Stats(prof)
    total = r["wall_s"]  # shares of the wall time of the profiled run
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:top]
    cum = sorted(st.stats.items(), key=lambda kv: -kv[1][3])
    state = f"capped at {cap:g} s" if r["capped"] else "completed"
    lines = [
        f"== {label}: {state} under cProfile, wall {r['wall_s']:.1f} s (cProfile overhead included)",
        "-- by own time (tottime): share, seconds, calls, function",
    ]
    hot = []
    for (file, line, fn), (_cc, nc, tt, ct, _callers) in rows:
        where = f"{Path(file).name}:{line}({fn})"
        lines.append(f"{100 * tt / total:6.1f}%  {tt:8.2f}s  {nc:>10}  {where}  [cum {ct:.2f}s]")
        hot.append((where, tt / total, ct / total))
    lines.append("-- by cumulative time (robosched functions): share, seconds, function")
    n = 0
    for (file, line, fn), (_cc, _nc, _tt, ct, _callers) in cum:
        if "robosched" in file and n < top:
            lines.append(f"{100 * ct / total:6.1f}%  {ct:8.2f}s  {Path(file).name}:{line}({fn})")
            n += 1
    return "\n".join(lines) + "\n", hot


def median(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return statistics.median(vals) if vals else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 instance per point, cap 10 s")
    ap.add_argument("--count", type=int, default=None, help="instances per point (default 3, quick 1)")
    ap.add_argument("--cap", type=float, default=None, help="seconds per schedule before stopping (default 60)")
    ap.add_argument("--matching", default="greedy", choices=("greedy", "hungarian"))
    ap.add_argument("--panels", default=",".join(PANELS), help="comma-separated: a, b, c20, c100")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--tag", default=None)
    ap.add_argument("--replot", action="store_true", help="only redraw the PNG from the points CSV")
    ap.add_argument("--samples", default="0", help="dbgm's samples option: 0 (one rollout, default), N or auto")
    args = ap.parse_args()
    global SAMPLES
    SAMPLES = int(args.samples) if args.samples.isdigit() else args.samples
    count = args.count if args.count is not None else (1 if args.quick else 3)
    cap = args.cap if args.cap is not None else (10.0 if args.quick else 60.0)
    tag = args.tag if args.tag is not None else ("quick" if args.quick else "")
    suffix = f"_{tag}" if tag else ""
    if args.replot:
        with (RESULTS / f"dbgm_speed_points{suffix}.csv").open() as f:
            points = [{k: number(v) for k, v in row.items()} for row in csv.DictReader(f)]
        plot(points, RESULTS / f"dbgm_speed_points{suffix}.png", args.matching, cap)
        return
    torch.set_num_threads(1)
    panels = [s for s in args.panels.split(",") if s]

    timed_run(instance(6, 18, 2, 0.2, 99, args.seed), args.matching, cap)  # warm-up: imports, checkpoint

    runs: list[dict] = []
    points: list[dict] = []
    data_of: dict[tuple, dict] = {}
    done: dict[tuple, dict] = {}
    for panel in panels:
        slow = False
        for robots, tasks, k, heavy in PANELS[panel]:
            key = (robots, tasks, k, heavy)
            if key in done:  # shared by two panels (e.g. 6r-100t-k2): reuse
                points.append({**done[key], "panel": panel})
                continue
            rs = []
            for i in range(1 if slow else count):
                data = instance(robots, tasks, k, heavy, i, args.seed)
                data_of.setdefault(key, data)
                r = timed_run(data, args.matching, cap)
                r.update(panel=panel, robots=robots, tasks=tasks, max_team_size=k, heavy_share=heavy, index=i)
                runs.append(r)
                rs.append(r)
                say(
                    f"[{panel}] {robots}r {tasks}t k={k}: {r['wall_s']:.3f} s"
                    + (" CAPPED" if r["capped"] else f", {r['decisions']} decisions, valid {r['valid']}")
                )
                if r["capped"]:
                    slow = True
                    break
            ok = [r for r in rs if not r["capped"]]
            row = {
                "panel": panel,
                "robots": robots,
                "tasks": tasks,
                "max_team_size": k,
                "heavy_share": heavy,
                "instances": len(rs),
                "capped": sum(r["capped"] for r in rs),
                "all_valid": bool(ok) and all(r["valid"] for r in ok),
                "median_s_per_schedule": median([r["wall_s"] for r in ok]),
                "median_cpu_s_per_schedule": median([r["cpu_s"] for r in ok]),
                "schedules_per_s": median([1 / r["wall_s"] for r in ok]),
                "decisions_per_schedule": median([r["decisions"] for r in ok]),
                "decisions_per_s": median([r["decisions"] / r["wall_s"] for r in ok]),
                "ms_per_decision": median([1000 * r["wall_s"] / r["decisions"] for r in ok]),
                "cpu_decisions_per_s": median([r["decisions"] / r["cpu_s"] for r in ok if r["cpu_s"] > 0]),
                "policy_ms_per_decision": median([1000 * r["policy_s"] / r["decisions"] for r in ok]),
                "policy_share": median([r["policy_s"] / r["wall_s"] for r in ok]),
                "pairs_per_decision": median([r["pairs_scored"] / r["decisions"] for r in ok]),
                "teams_per_task_mean": median([r["teams_per_task_mean"] for r in rs]),
                "teams_per_task_max": max(r["teams_per_task_max"] for r in rs),
                "tasks_needing_subteam": median([r["tasks_needing_subteam"] for r in rs]),
                "capped_at_s": cap if any(r["capped"] for r in rs) else None,
                "median_load_1min": median([r["load_1min"] for r in rs]),
            }
            row = {kk: (round(v, 4) if isinstance(v, float) else v) for kk, v in row.items()}
            done[key] = row
            points.append(row)

    RESULTS.mkdir(exist_ok=True)
    write(RESULTS / f"dbgm_speed_runs{suffix}.csv", runs)
    write(RESULTS / f"dbgm_speed_points{suffix}.csv", points)
    print_table(points)
    plot(points, RESULTS / f"dbgm_speed_points{suffix}.png", args.matching, cap)

    if not args.no_profile:
        capped = [p for p in points if p["capped"]]
        targets = []
        seen = set()
        for p in capped:
            key = (p["robots"], p["tasks"], p["max_team_size"], p["heavy_share"])
            if key not in seen:
                seen.add(key)
                targets.append(key)
        uncapped = [p for p in points if not p["capped"] and p["median_s_per_schedule"]]
        if uncapped:
            p = max(uncapped, key=lambda p: p["median_s_per_schedule"])
            targets.append((p["robots"], p["tasks"], p["max_team_size"], p["heavy_share"]))
        texts = []
        for key in targets[:3] + targets[-1:] if len(targets) > 4 else targets:
            label = f"{key[0]}r {key[1]}t k={key[2]} heavy {key[3]:g}"
            say(f"profiling {label} ...")
            text, _hot = profile_text(data_of[key], args.matching, cap, label)
            texts.append(text)
            print(text)
        path = RESULTS / f"dbgm_speed_profile{suffix}.txt"
        path.write_text("\n".join(texts))
        say(f"wrote {path}")


def number(v: str) -> object:
    if v in ("", "None"):
        return None
    if v in ("True", "False"):
        return v == "True"
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return v


# the paper's Fig. 4 as stated in its text ("Hz"; unit ambiguous): (x, Hz) per panel
PAPER = {"a": [(18, 50), (100, 10), (500, 2)], "b": [(100, 14.09)], "c100": [(4, 0.5)]}


def write(path: Path, rows: list[dict]) -> None:
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    say(f"wrote {path}")


def print_table(points: list[dict]) -> None:
    print(
        "| panel | robots | tasks | k | heavy | n | capped | valid | s/schedule | schedules/s | decisions | "
        "decisions/s | ms/decision | policy share | pairs/decision | teams/task (mean/max) |"
    )
    print("|" + "---|" * 16)
    for p in points:
        print(
            f"| {p['panel']} | {p['robots']} | {p['tasks']} | {p['max_team_size']} | {p['heavy_share']} | "
            f"{p['instances']} | {p['capped']} | {p['all_valid']} | {p['median_s_per_schedule']} | "
            f"{p['schedules_per_s']} | {p['decisions_per_schedule']} | {p['decisions_per_s']} | "
            f"{p['ms_per_decision']} | {p['policy_share']} | {p['pairs_per_decision']} | "
            f"{p['teams_per_task_mean']} / {p['teams_per_task_max']} |"
        )


def plot(points: list[dict], path: Path, matching: str, cap: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    specs = [
        (axes[0], ["a"], "tasks", "(a) 6 robots, subteams <= 2"),
        (axes[1], ["b"], "robots", "(b) 100 tasks, subteams <= 2"),
        (axes[2], ["c20", "c100"], "max_team_size", "(c) 100 tasks, heavy share 0.5"),
    ]
    for ax, panels, x, title in specs:
        for panel in panels:
            rs = [p for p in points if p["panel"] == panel]
            ok = [p for p in rs if p["decisions_per_s"]]
            label = "" if len(panels) == 1 else f", {rs[0]['robots']} robots" if rs else ""
            if ok:
                xs = [p[x] for p in ok]
                ax.plot(xs, [p["decisions_per_s"] for p in ok], "o-", label=f"decisions/s{label}")
                ax.plot(xs, [p["schedules_per_s"] for p in ok], "s--", label=f"schedules/s{label}")
            for p in rs:
                if p["capped"]:
                    ax.plot([p[x]], [1 / cap], "rx", ms=10)
                    ax.annotate(f"capped {cap:g} s", (p[x], 1 / cap), fontsize=7, color="r")
        for panel in panels:
            if panel in PAPER:
                xs, hz = zip(*PAPER[panel], strict=True)
                ax.plot(xs, hz, "k*", ms=9, label="paper's text (Hz)" if panel != "c100" else "paper, 100 robots (Hz)")
        ax.set(xlabel=x.replace("_", " "), ylabel="per second (median)", yscale="log", title=title)
        if x != "max_team_size":
            ax.set_xscale("log")
            ticks = sorted({p[x] for p in points if p["panel"] in panels})
            ax.set_xticks(ticks, [str(t) for t in ticks])
            ax.minorticks_off()
        else:
            ax.set_xticks([2, 3, 4])
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"DBGM speed on one core ({matching} matching; cf. the paper's Fig. 4)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    say(f"wrote {path}")


if __name__ == "__main__":
    main()
