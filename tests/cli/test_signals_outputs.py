"""Signals, worker processes and the files robosched writes into output folders.

Real signals go to a real ``robosched`` child process (started as a shell would, see
tests/helpers/shell_start.py), on small generated or bundled instances.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers.processes import signal_after
from tests.helpers.shell_start import start_robosched

REPO = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}
S374 = REPO / "instances" / "temporal" / "schedulenet-00374.json"


def _robosched(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "robosched", *args], cwd=cwd, env=ENV, capture_output=True, text=True, timeout=300
    )


def _generate(tmp_path: Path, kind: str, preset: str, count: int = 1, seed: int = 1) -> list[Path]:
    res = _robosched("generate", kind, "--preset", preset, "--count", str(count), "--seed", str(seed),
                     "--out", str(tmp_path / "gen"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    return [Path(line) if Path(line).is_absolute() else tmp_path / line for line in res.stdout.split()]


def _children(pid: int) -> list[int]:
    """Pids whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            out.append(int(entry))
    return out


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie waiting to be reaped does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _is_worker(pid: int) -> bool:
    try:
        return b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


# ---------------------------------------------------------------------------- 14: SIGTERM is a stop
def test_sigterm_during_solve_writes_the_best_result(tmp_path: Path) -> None:
    # a 50-job robot cell: CP-SAT's search runs for a minute, so the signal lands in it (the
    # generated temporal instances, up to 500 tasks, are proven optimal within 4 s on a quiet machine)
    (instance,) = _generate(tmp_path, "transport", "cell-50j")
    out = tmp_path / "r.json"
    proc = start_robosched(["solve", str(instance), "-m", "cpsat", "-t", "60", "-o", str(out)], cwd=tmp_path, env=ENV)
    stdout, err = signal_after(proc, signal.SIGTERM, after=4.0, timeout=30)
    assert proc.returncode == 143, (stdout, err)
    assert "Traceback" not in err and "SIGTERM" in err
    data = json.loads(out.read_text())
    assert data["status"] in ("feasible", "unknown") and "SIGTERM" in data["message"]


@pytest.mark.slow
def test_sigterm_during_train_is_one_line_and_143(tmp_path: Path) -> None:
    """Outside a solve typer turns the KeyboardInterrupt into a silent exit 130; the
    entry point says which stop it was and exits as the shell expects."""
    proc = start_robosched(["train", "temporal", "--instances", "3", "--epochs", "100000", "-o", str(tmp_path / "m.pt"),
                            "--cache", str(tmp_path / "cache")], cwd=tmp_path, env=ENV)
    _, err = signal_after(proc, signal.SIGTERM, after=10.0, timeout=60)
    assert proc.returncode == 143 and err.rstrip().endswith("terminated (SIGTERM)") and "Traceback" not in err


# ---------------------------------------------------------------------------- 15: no orphan workers
def _report_with_workers(tmp_path: Path) -> tuple[subprocess.Popen[str], list[int]]:
    """A ``report -j 2`` child with its two pool workers up; (process, its children)."""
    args = ["report", "-i", "temporal:large-r5:2", "-m", "cpsat", "-t", "60", "-j", "2", "-o", str(tmp_path / "rep"),
            "--no-progress"]
    proc = start_robosched(args, cwd=tmp_path, env=ENV)
    deadline = time.monotonic() + 90
    while len([k for k in _children(proc.pid) if _is_worker(k)]) < 2:
        assert time.monotonic() < deadline and proc.poll() is None, "the report started no workers in time"
        time.sleep(0.1)
    time.sleep(1.0)  # the workers run their first jobs
    return proc, _children(proc.pid)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_report_workers_end_with_their_parent(tmp_path: Path, sig: signal.Signals) -> None:
    proc, kids = _report_with_workers(tmp_path)
    try:
        os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=30)
        deadline = time.monotonic() + 15  # the parent watch looks every second; slack for a loaded machine
        while any(_alive(k) for k in kids) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = [k for k in kids if _alive(k)]
    finally:
        for k in kids:
            if _alive(k):
                os.kill(k, signal.SIGKILL)
    assert not left, f"processes left after {sig.name} of the report: {left}"
    if sig == signal.SIGTERM:
        assert proc.returncode == 143 and "Traceback" not in err and "SIGTERM" in err
        assert "nothing was kept" in err  # no run finished within a second of a 60 s limit


def test_a_worker_whose_parent_is_gone_ends(tmp_path: Path) -> None:
    """The parent-pid watch, the fallback where no parent-death signal exists: a child
    (no prctl here) outlives its parent by about a second, not for good."""
    pid_file = tmp_path / "child.pid"
    code = (
        "import os, sys, time\n"
        "if os.fork() == 0:\n"
        "    sys.platform = 'elsewhere'  # no PR_SET_PDEATHSIG: only the watch thread\n"
        "    from robosched.executors import die_with_parent\n"
        "    die_with_parent(os.getppid())\n"
        f"    open({str(pid_file)!r}, 'w').write(str(os.getpid()))\n"
        "    time.sleep(60)\n"
        "    os._exit(0)\n"
        "time.sleep(1.0)\n"
    )
    subprocess.run([sys.executable, "-c", code], env=ENV, timeout=60, check=True)
    child = int(pid_file.read_text())
    deadline = time.monotonic() + 15
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.1)
    alive = _alive(child)
    if alive:
        os.kill(child, signal.SIGKILL)
    assert not alive


def test_an_interrupted_report_says_where_its_rows_are_only_if_there_are_any(tmp_path: Path) -> None:
    from robosched.cli.report import interrupted_message

    empty = interrupted_message(tmp_path)
    assert "nothing was kept" in empty and "rows.jsonl" not in empty
    (tmp_path / "rows.jsonl").write_text('{"instance": "a", "method": "edf"}\n')
    kept = interrupted_message(tmp_path, "SIGTERM")
    assert kept.startswith("terminated (SIGTERM): 1 finished run(s) are kept in") and "rows.jsonl" in kept


# ---------------------------------------------------------------------------- report folders (16, 17, 18, 20, 21)
def _report(out: Path, **kw: object) -> object:
    from robosched.report import make_report

    args = {"methods": ["grp"], "time_limit": 1.0, "jobs": 0, **kw}
    return make_report(["coalition:tiny:1"], out, **args)  # type: ignore[arg-type]


def _rows(out: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines() if line.strip()]


def test_report_outputs_replace_symlinks_and_never_append_through_one(tmp_path: Path) -> None:
    from robosched.errors import InputError

    victim = tmp_path / "victim.txt"
    victim.write_text("mine\n")
    out = tmp_path / "rep"
    out.mkdir()
    (out / "runs.csv").symlink_to(victim)
    (out / "solved_coalition.png").symlink_to(victim)
    _report(out)
    assert victim.read_text() == "mine\n"
    assert not (out / "runs.csv").is_symlink() and "instance" in (out / "runs.csv").read_text()
    assert not (out / "solved_coalition.png").is_symlink()

    other = tmp_path / "rep2"
    other.mkdir()
    (other / "rows.jsonl").symlink_to(victim)
    with pytest.raises(InputError, match="symbolic link"):
        _report(other)
    assert victim.read_text() == "mine\n"


def test_report_deletes_only_the_figures_its_manifest_lists(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    out.mkdir()
    mine = [out / "gantt_project_plan.png", out / "solved_puzzle.png"]
    for p in mine:
        p.write_bytes(b"user data")
    _report(out)
    manifest = json.loads((out / ".robosched-report.json").read_text())
    assert "report.md" in manifest["files"] and "solved_coalition.png" in manifest["files"]
    # an earlier report's figure of a kind that is gone now: listed, so removed
    (out / "anytime_transport.png").write_bytes(b"old figure")
    manifest["files"].append("anytime_transport.png")
    (out / ".robosched-report.json").write_text(json.dumps(manifest))
    outcome = _report(out)
    assert all(p.read_bytes() == b"user data" for p in mine)
    assert not (out / "anytime_transport.png").exists()
    assert not set(mine) & set(outcome.files)  # type: ignore[attr-defined]


def test_a_report_folder_in_use_is_refused_with_the_holder(tmp_path: Path) -> None:
    from robosched.errors import InputError
    from robosched.report.pipeline import folder_lock

    out = tmp_path / "rep"
    out.mkdir()
    with folder_lock(out), pytest.raises(InputError, match=rf"in use by another robosched report \(pid {os.getpid()}\)"):
        _report(out)
    assert not (out / "rows.jsonl").exists()
    _report(out)  # released: the next report runs


def test_a_resume_with_other_settings_does_not_reuse_rows(tmp_path: Path) -> None:
    from robosched.report.instances import collect
    from robosched.report.pipeline import _rows_of, plan
    from robosched.report.runner import is_done, read_rows

    out = tmp_path / "rep"
    _report(out)
    (row,) = read_rows(out / "rows.jsonl")
    inst = collect(["coalition:tiny:1"])
    (same,), _ = plan(inst, ["grp"], 1.0, 0, 1)
    (other_threads,), _ = plan(inst, ["grp"], 1.0, 0, 2)
    (other_options,), _ = plan(inst, ["grp"], 1.0, 0, 1, options={"rule": "x"})
    (other_limit,), _ = plan(inst, ["grp"], 0.5, 0, 1)
    assert is_done(row, same)
    assert not any(is_done(row, j) for j in (other_threads, other_options, other_limit))
    # rows another run wrote with other settings are not reported by this one
    assert _rows_of([other_limit], out / "rows.jsonl") == []
    again = _report(out, threads=2)
    assert again.summary.computed and not again.summary.skipped  # type: ignore[attr-defined]


def test_resume_recomputes_a_tampered_row(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from robosched.report.runner import row_digest

    out = tmp_path / "rep"
    _report(out)
    (row,) = _rows(out)
    true_objective = row["objective"]
    forged = {**row, "objective": 1, "bound": 1, "status": "optimal"}
    for edited in ({**forged, "digest": row["digest"]}, {**forged, "digest": row_digest(forged)}):
        (out / "rows.jsonl").write_text(json.dumps(edited) + "\n")
        outcome = _report(out)
        assert outcome.summary.computed and not outcome.summary.skipped  # type: ignore[attr-defined]
        assert "is recomputed" in capsys.readouterr().err
        assert _rows(out)[-1]["objective"] == true_objective
        assert list(pd.read_csv(out / "runs.csv")["objective"]) == [true_objective]


def test_invalid_utf8_in_rows_is_skipped_with_a_warning(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    _report(out)
    with open(out / "rows.jsonl", "ab") as f:
        f.write(b'{"instance": "\xff\xfe", "method": "grp"}\n')
    res = _robosched("report", "-i", "coalition:tiny:1", "-m", "grp", "-t", "1", "-j", "0", "-o", str(out),
                     "--no-progress", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "not UTF-8" in res.stderr and "1 already done" in res.stdout


def test_a_malformed_robustness_summary_is_one_line_before_any_run(tmp_path: Path) -> None:
    sim = tmp_path / "sim"
    sim.mkdir()
    (sim / "summary.json").write_text('{"instance": "x.json", "policies": 3}')
    res = _robosched("report", "-i", "coalition:tiny:1", "-m", "grp", "-t", "1", "-j", "0", "-o",
                     str(tmp_path / "rep"), "--robustness", str(sim), "--no-progress", cwd=tmp_path)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.count("\n") == 1 and "summary.json" in res.stderr
    assert not (tmp_path / "rep" / "rows.jsonl").exists()


def test_the_report_gantt_uses_the_entrys_own_instance(tmp_path: Path) -> None:
    from robosched.io import load_problem, problem_to_dict, save_problem, write_json
    from robosched.report.instances import collect
    from robosched.report.writer import _problem_for

    temporal = collect(["temporal:small-r2:1"])[0]
    coalition_file = tmp_path / "mix" / f"{temporal.name}.json"
    save_problem(load_problem(REPO / "instances" / "coalition" / "tiny-0000.json"), coalition_file)
    out = tmp_path / "rep"
    write_json(out / "instances" / f"{temporal.name}.json", temporal.data)  # an earlier report's copy
    (entry,) = [i.index_entry() for i in collect([str(coalition_file)])]
    problem = _problem_for(entry["name"], {entry["name"]: entry}, out)
    assert problem is not None and problem.kind == "coalition"
    assert problem_to_dict(problem)["kind"] == "coalition"



# ---------------------------------------------------------------------------- simulate output (16, 19)
COALITION = REPO / "instances" / "coalition" / "tiny-0000.json"


@pytest.fixture(scope="module")
def coalition_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    plan = tmp_path_factory.mktemp("plan") / "c0.json"
    res = _robosched("solve", str(COALITION), "-m", "grp", "-q", "-o", str(plan), cwd=plan.parent)
    assert res.returncode == 0, res.stderr
    return plan


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--noise", "50"], "--noise: must be at most"),
        (["--noise", "1000"], "--noise: must be at most"),
        (["--repair-time", "5"], "--repair-time: machine breakdowns are for transport instances, not coalition"),
        (["--breakdowns", "M1@3+4"], "--breakdowns: machine breakdowns are for transport instances, not coalition"),
        (["--runs", "0"], "--runs: must be >= 1"),
    ],
)
def test_simulate_refuses_bad_options_before_any_output(
    tmp_path: Path, coalition_plan: Path, args: list[str], words: str
) -> None:
    out = tmp_path / "sim"
    res = _robosched("simulate", str(COALITION), str(coalition_plan), "--runs", "3", *args, "--out", str(out),
                     cwd=tmp_path)
    assert res.returncode == 2 and words in res.stderr and res.stderr.count("\n") == 1, res.stderr
    assert not out.exists() and not list(tmp_path.glob(".sim.*"))


def test_simulate_breakdowns_on_temporal_are_refused_as_such(tmp_path: Path) -> None:
    plan = tmp_path / "t.json"
    assert _robosched("solve", str(S374), "-m", "edf", "-q", "-o", str(plan), cwd=tmp_path).returncode == 0
    res = _robosched("simulate", str(S374), str(plan), "--breakdowns", "M1@3+4", "--out", str(tmp_path / "s"),
                     cwd=tmp_path)
    assert res.returncode == 2 and "breakdowns are for transport instances, not temporal" in res.stderr


def test_simulate_rerun_replaces_links_and_stale_runs(tmp_path: Path, coalition_plan: Path) -> None:
    out = tmp_path / "sim"
    base = ["simulate", str(COALITION), str(coalition_plan), "--noise", "0.1", "--out", str(out)]
    assert _robosched(*base, "--runs", "5", "--replan", "none,greedy", cwd=tmp_path).returncode == 0
    assert len(list((out / "executed").iterdir())) == 10
    victim = tmp_path / "victim"
    victim.write_text("mine\n")
    for name in ("runs.csv", "summary.csv", "makespans.png"):
        (out / name).unlink()
        (out / name).symlink_to(victim)
    (out / "notes.txt").write_text("the user's")
    res = _robosched(*base, "--runs", "2", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert victim.read_text() == "mine\n"
    assert not any((out / n).is_symlink() for n in ("runs.csv", "summary.csv", "makespans.png"))
    assert sorted(p.name for p in (out / "executed").iterdir()) == ["none-run000.json", "none-run001.json"]
    assert (out / "notes.txt").read_text() == "the user's"
    assert not list(tmp_path.glob(".sim.*"))


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_simulation_keeps_its_finished_runs(
    tmp_path: Path, coalition_plan: Path, sig: signal.Signals
) -> None:
    out = tmp_path / "sim"
    proc = start_robosched(["simulate", str(COALITION), str(coalition_plan), "--noise", "0.1", "--runs", "100000",
                            "--out", str(out)], cwd=tmp_path, env=ENV)
    _, err = signal_after(proc, sig, after=8.0, timeout=120)
    assert proc.returncode == 128 + sig and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and 0 < summary["runs_finished"] < 100000
    assert f"{summary['runs_finished']} of 100000 runs finished; they are in {out}/" in err
    assert len(list((out / "executed").iterdir())) == summary["runs_finished"]
