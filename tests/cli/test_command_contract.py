"""The command line's contract: misspelt fields,
time limits, Ctrl-C, validate's instance check, --out naming a folder, rich markup in
user text, and the live status line."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from robosched import progress
from robosched.cli.common import STOP_GRACE_S
from robosched.cli.live import LiveStatus
from robosched.errors import InputError
from robosched.io import load_problem, load_schedule, problem_from_dict, problem_to_dict
from robosched.settings import SolveSettings
from tests.helpers.cli import run_cli
from tests.helpers.shell_start import AS_FROM_A_TERMINAL, start_robosched

REPO = Path(__file__).resolve().parents[2]
INSTANCES = REPO / "instances"
S374 = INSTANCES / "temporal" / "schedulenet-00374.json"
COALITION = INSTANCES / "coalition" / "6r-18t-0000.json"
TRANSPORT = INSTANCES / "transport" / "ifac-fixed.json"


def write(path: Path, data: Any) -> Path:
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


def renamed(data: Any, old: str, new: str) -> Any:
    """``data`` with every key ``old`` renamed ``new``, at any depth."""
    if isinstance(data, dict):
        return {(new if k == old else k): renamed(v, old, new) for k, v in data.items()}
    if isinstance(data, list):
        return [renamed(v, old, new) for v in data]
    return data


# ---------------------------------------------------------------------------- misspelt fields are refused
def test_misspelt_fields_are_refused_with_the_closest_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = json.loads(S374.read_text())
    bad = write(tmp_path / "bad.json", renamed(renamed(base, "deadline", "dedline"), "waits", "wiats"))
    code, out, err = run_cli(["solve", str(bad), "-t", "2"], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "did you mean" in err
    only_deadline = write(tmp_path / "bad2.json", renamed(base, "deadline", "dedline"))
    code, _, err = run_cli(["info", str(only_deadline)], capsys)
    first = next(i for i, t in enumerate(base["tasks"]) if "deadline" in t)
    assert code == 2
    assert f"tasks[{first}].dedline: unknown field (did you mean 'deadline'?)" in err


NESTED = [
    # (instance, path to an object in the file, a misspelt key, the name expected in the message)
    (S374, [], "robts", "robots"),
    (S374, ["tasks", 0], "releas", "release"),
    (S374, ["waits", 0], "wiat", "wait"),
    (S374, ["proximity"], "treshold", "threshold"),
    (COALITION, [], "max_teamsize", "max_team_size"),
    (COALITION, ["robots", 1], "paylod", "payload"),
    (COALITION, ["tasks", 2], "capabilites", "capabilities"),
    (TRANSPORT, [], "return_to_ends", "return_to_end"),
    (TRANSPORT, ["stations", 0], "setpu", "setup"),
    (TRANSPORT, ["jobs", 0], "strat", "start"),
    (TRANSPORT, ["jobs", 0, "operations", 0], "procesing", "processing"),
    (TRANSPORT, ["robots", 0], "starts", "start"),
]


@pytest.mark.parametrize(("path", "where", "key", "expected"), NESTED)
def test_unknown_field_at_every_level(path: Path, where: list[Any], key: str, expected: str) -> None:
    data = json.loads(path.read_text())
    node = data
    for step in where:
        node = node[step]
    node[key] = 1
    with pytest.raises(InputError) as info:
        problem_from_dict(data)
    prefix = "".join(f"[{s}]" if isinstance(s, int) else f".{s}" for s in where).lstrip(".")
    assert info.value.field == (f"{prefix}.{key}" if prefix else key)
    assert f"did you mean {expected!r}" in info.value.message


def test_stn_edges_failures_and_zones_are_checked_too() -> None:
    temporal = problem_to_dict(load_problem(S374))
    temporal["stn_edges"] = [{"source": "origin", "target": f"{temporal['tasks'][0]['id']}:start", "bund": 3}]
    with pytest.raises(InputError, match="did you mean 'bound'"):
        problem_from_dict(temporal)
    coalition = problem_to_dict(load_problem(INSTANCES / "coalition" / "failure-0000.json"))
    coalition["failures"] = [{"robot": coalition["robots"][0]["id"], "tme": 3}]
    with pytest.raises(InputError, match=r"failures\[0\]\.tme"):
        problem_from_dict(coalition)
    transport = problem_to_dict(load_problem(TRANSPORT))
    transport["zones"] = [{"id": "z", "stations": [transport["stations"][0]["id"]], "statons": []}]
    with pytest.raises(InputError, match=r"zones\[0\]\.statons"):
        problem_from_dict(transport)


def test_shipped_and_generated_instances_still_load_and_round_trip(tmp_path: Path) -> None:
    from robosched.generators import generate

    problems = [load_problem(p) for p in sorted(INSTANCES.rglob("*.json"))]
    for kind, preset in (("temporal", "small-r5"), ("coalition", "failure"), ("transport", "ifac-random")):
        problems += generate(kind, preset, 1, 3)
    for p in problems:
        again = problem_from_dict(json.loads(json.dumps(problem_to_dict(p))))
        assert problem_to_dict(again) == problem_to_dict(p)


def test_misspelt_schedule_fields_are_refused(tmp_path: Path) -> None:
    bare = write(tmp_path / "s.json", {"asignments": [{"task": "1", "robots": ["a"], "start": 0, "end": 2}]})
    with pytest.raises(InputError, match="did you mean 'assignments'"):
        load_schedule(bare)
    row = write(tmp_path / "r.json", {"assignments": [{"task": "1", "robot": ["a"], "start": 0, "end": 2}]})
    with pytest.raises(InputError, match=r"assignments\[0\]\.robot: unknown field \(did you mean 'robots'\?\)"):
        load_schedule(row)


# ---------------------------------------------------------------------------- bad time limits are refused everywhere
@pytest.mark.parametrize("value", ["-5", "0", "nan", "inf", "-inf"])
@pytest.mark.parametrize("command", ["solve", "adapt", "report"])
def test_bad_time_limits_are_refused_everywhere(
    value: str, command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if command == "solve":
        args = ["solve", str(S374), "--time-limit", value, "-o", str(tmp_path / "r.json")]
    elif command == "adapt":
        plan = write(tmp_path / "plan.json", {"assignments": []})
        args = ["adapt", str(COALITION), str(plan), "--robot", "R1", "--at", "3", "--time-limit", value]
    else:
        args = ["report", "-i", str(S374), "-m", "edf", "-o", str(tmp_path / "rep"), "--time-limit", value]
    code, out, err = run_cli(args, capsys)
    assert code == 2, (out, err)
    assert "--time-limit" in err and err.count("\n") == 1
    assert not (tmp_path / "r.json").exists() and not (tmp_path / "rep").exists()


def test_negative_threads_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["solve", str(S374), "--threads", "-2", "-o", str(tmp_path / "r.json")], capsys)
    assert code == 2 and "--threads" in err
    assert not (tmp_path / "r.json").exists()


# ---------------------------------------------------------------------------- validate refuses a result for another
def test_validate_refuses_a_result_for_another_instance_or_kind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    result = tmp_path / "r.json"
    code, _, _ = run_cli(["solve", str(S374), "-m", "edf", "-o", str(result)], capsys)
    assert code == 0
    other_temporal = INSTANCES / "temporal" / "small-r5-0000.json"
    code, _, err = run_cli(["validate", str(other_temporal), str(result)], capsys)
    assert code == 2 and "this result is for instance 00374 (temporal)" in err
    code, _, err = run_cli(["validate", str(COALITION), str(result)], capsys)
    assert code == 2 and "this result is for instance 00374 (temporal)" in err
    code, out, _ = run_cli(["validate", str(S374), str(result)], capsys)
    assert code == 0 and out.startswith("feasible")


def test_validate_refuses_an_instance_file_as_the_schedule(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(["validate", str(S374), str(S374)], capsys)
    assert code == 2 and out == ""
    assert "instance file, not a schedule or result file" in err


# ---------------------------------------------------------------------------- out naming a directory fails before
@pytest.mark.parametrize("option", ["--out", "--gantt"])
def test_out_naming_a_directory_fails_before_solving(
    option: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t0 = time.perf_counter()
    code, out, err = run_cli(["solve", str(S374), "-m", "cpsat", "-t", "30", option, str(tmp_path)], capsys)
    assert code == 2 and out == ""  # nothing solved, nothing printed on stdout
    assert err.count("\n") == 1 and f"{option}: {tmp_path} is a directory" in err
    assert time.perf_counter() - t0 < 10


def test_adapt_and_import_check_their_outputs_first(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = write(tmp_path / "plan.json", {"assignments": []})
    code, _, err = run_cli(["adapt", str(COALITION), str(plan), "--robot", "R1", "--at", "3", "-o", str(tmp_path)], capsys)
    assert code == 2 and "is a directory" in err
    code, _, err = run_cli(["import", "jssp", str(plan), "--out", str(tmp_path)], capsys)
    assert code == 2 and "is a directory" in err


# ---------------------------------------------------------------------------- info shows coalition capabilities and payloads
def test_info_shows_coalition_capabilities_and_payloads(capsys: pytest.CaptureFixture[str]) -> None:
    problem = load_problem(COALITION)
    code, out, _ = run_cli(["info", str(COALITION)], capsys)
    assert code == 0
    flat = " ".join(out.replace("│", " ").split())
    robot = problem.robots[0]
    assert f"{robot.id}[{'+'.join(sorted(robot.capabilities))}; {robot.payload}]" in flat


def test_user_text_with_markup_is_printed_verbatim(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = json.loads(S374.read_text())
    data["name"] = "[bold]x[/bold] [red]"
    path = write(tmp_path / "[weird].json", data)
    code, out, _ = run_cli(["info", str(path)], capsys)
    assert code == 0
    assert "[bold]x[/bold] [red]" in out and "[weird].json" in out


# ---------------------------------------------------------------------------- live status line shows incumbent bound
def test_live_status_line_shows_incumbent_bound_gap_and_notes() -> None:
    from rich.console import Console

    buf = io.StringIO()
    console = Console(file=buf, force_terminal=True, width=120)
    with LiveStatus(console, delay=0.0) as live, progress.listening(live):
        time.sleep(0.1)
        progress.emit(progress.Progress(0.5, 40.0, 30.0, "cpsat"))
        progress.emit(progress.Progress(0.6, None, None, "cpsat", "warm start accepted"))
        progress.emit(progress.Progress(0.7, None, None, "cpsat", "warm start accepted"))
        progress.emit(progress.Progress(0.8, None, 32.0, "cpsat"))
        assert "incumbent 40" in live.text() and "bound 32" in live.text() and "gap 20.00%" in live.text()
        time.sleep(0.4)
    text = buf.getvalue()
    assert text.count("warm start accepted") == 1
    assert "incumbent 40" in text


def test_no_status_line_off_a_terminal_and_quiet_accepted(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(["solve", str(S374), "-m", "edf", "--quiet"], capsys)
    assert code == 0 and err == "" and "status     feasible" in out
    code, out2, err = run_cli(["solve", str(S374), "-m", "edf"], capsys)
    assert code == 0 and err == ""
    assert [x for x in out.splitlines() if not x.startswith("runtime_s")] == [
        x for x in out2.splitlines() if not x.startswith("runtime_s")
    ]


# ---------------------------------------------------------------------------- ctrl c during a milp solve
def _interrupt_when(args: list[str], pattern: str, cwd: Path, wait: float = 90.0) -> tuple[int, str, str, float]:
    """Run ``robosched ARGS`` with stderr on a terminal (so the live status line shows)
    and send SIGINT to its process group once that line matches ``pattern``: the
    interrupt lands while the solver runs, however loaded the machine is. Returns
    (exit code, stdout, stderr, seconds from the interrupt to the exit)."""
    import pty
    import re
    import select

    master, slave = pty.openpty()
    env = {**os.environ, "PYTHONPATH": str(REPO), "COLUMNS": "200", "TERM": "xterm"}
    proc = subprocess.Popen(  # SIGINT as from a shell (tests/helpers/shell_start.py), stderr on the terminal
        [sys.executable, "-c", AS_FROM_A_TERMINAL, *args],
        cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=slave, start_new_session=True,
    )
    os.close(slave)
    seen = b""
    deadline = time.monotonic() + wait
    try:
        while not re.search(pattern.encode(), seen):
            assert time.monotonic() < deadline and proc.poll() is None, seen.decode(errors="replace")[-500:]
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                seen += os.read(master, 65536)
        t0 = time.perf_counter()
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
        elapsed = time.perf_counter() - t0
        with_rest = seen
        while select.select([master], [], [], 0.1)[0]:
            try:
                chunk = os.read(master, 65536)
            except OSError:
                break
            if not chunk:
                break
            with_rest += chunk
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    return proc.returncode, out.decode(), with_rest.decode(errors="replace"), elapsed


def _generated_file(tmp_path_factory: pytest.TempPathFactory, kind: str, preset: str) -> Path:
    """The first instance of ``preset`` (seed 0), saved in a folder of its own."""
    from robosched.generators import generate
    from robosched.io import save_problem

    (p,) = generate(kind, preset, 1, 0)
    path = tmp_path_factory.mktemp(kind) / f"{preset}.json"
    save_problem(p, path)
    return path


@pytest.fixture(scope="module")
def big_coalition(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _generated_file(tmp_path_factory, "coalition", "10r-100t")


@pytest.fixture(scope="module")
def medium_temporal(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _generated_file(tmp_path_factory, "temporal", "medium-r5")


def test_ctrl_c_during_a_milp_solve_keeps_the_bound(tmp_path: Path, medium_temporal: Path) -> None:
    out = tmp_path / "r.json"
    # HiGHS proves a bound after a few seconds and needs far longer for an incumbent;
    # the live status line (stderr is a terminal here) says when the bound is there
    code, stdout, err, elapsed = _interrupt_when(
        ["solve", str(medium_temporal), "-m", "milp", "-t", "120", "-o", str(out)], r"bound \d", tmp_path
    )
    assert code == 130, (stdout, err)
    assert "interrupted" in err and "Traceback" not in err
    assert elapsed < 5
    data = json.loads(out.read_text())
    assert data["bound"] is not None
    assert "interrupted" in data["message"] and "time limit" not in data["message"]
    assert "interrupted" in stdout  # the printed summary says so too


def test_ctrl_c_during_cpsat_keeps_the_best_result(tmp_path: Path, big_coalition: Path) -> None:
    out = tmp_path / "r.json"
    gantt = tmp_path / "g.png"
    code, stdout, err, elapsed = _interrupt_when(
        ["solve", str(big_coalition), "-m", "cpsat", "-t", "120", "-o", str(out), "--gantt", str(gantt)],
        r"incumbent \d",
        tmp_path,
    )
    assert code == 130, (stdout, err)
    assert "interrupted" in err and "Traceback" not in err
    assert elapsed < 5
    assert gantt.exists()
    data = json.loads(out.read_text())
    assert data["status"] == "feasible" and data["bound"] is not None and data["schedule"] is not None


def test_ctrl_c_before_the_solver_starts_still_writes_a_result(tmp_path: Path, big_coalition: Path) -> None:
    out = tmp_path / "r.json"
    # the live line appears 2 s into the solve, with no incumbent or bound yet, and the
    # MILP of 10r-100t takes longer than that to build: the Ctrl-C lands before HiGHS
    # runs, after start-up however slow the machine's imports (a fixed delay from the
    # process start once landed in the imports on a slow disk)
    code, stdout, err, elapsed = _interrupt_when(
        ["solve", str(big_coalition), "-m", "milp", "-t", "60", "-o", str(out)], r"incumbent -", tmp_path
    )
    assert code == 130, (stdout, err)
    assert "interrupted" in err and "Traceback" not in err
    assert elapsed < STOP_GRACE_S + 5  # the build is cut short after the grace
    data = json.loads(out.read_text())
    assert data["status"] == "unknown" and "interrupted" in data["message"]


def _interrupt_on_rows(args: list[str], rows: Path, cwd: Path, wait: float = 90.0) -> tuple[int, str, str, float]:
    """Run ``robosched ARGS`` and send SIGINT to its process group half a second after
    ``rows`` holds its first row: the interrupt lands while the sweep runs, however fast
    or loaded the machine is (a fixed delay once let a quick machine finish the sweep
    first). Returns (exit code, stdout, stderr, seconds from the interrupt to the exit)."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = start_robosched(args, cwd=cwd, env=env)  # SIGINT as from a shell (tests/helpers/shell_start.py)
    deadline = time.monotonic() + wait
    try:
        while not (rows.exists() and rows.read_text().strip()):
            assert time.monotonic() < deadline and proc.poll() is None, "the sweep ended or wrote no row in time"
            time.sleep(0.05)
        time.sleep(0.5)
        t0 = time.perf_counter()
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        return proc.returncode, out, err, time.perf_counter() - t0
    finally:
        if proc.poll() is None:
            proc.kill()


def test_ctrl_c_during_report_keeps_finished_rows_and_no_error_rows(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    # the MILP runs there take their whole limit (not proven in 8 s): the sweep is still on when interrupted
    args = ["report", "-i", "transport:bilge-ulusoy-random:4", "-m", "fifo,milp", "-t", "8", "-j", "2", "-o", str(out),
            "--no-progress"]
    code, stdout, err, elapsed = _interrupt_on_rows(args, out / "rows.jsonl", tmp_path)
    here = (signal.getsignal(signal.SIGINT), signal.pthread_sigmask(signal.SIG_BLOCK, set()))
    assert code == 130, (stdout, err, "this process's SIGINT handler and blocked signals:", here)
    assert "Traceback" not in err and "run the same command again" in err
    assert "bad_function_call" not in err
    assert elapsed < 12
    rows = [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines() if line.strip()]
    assert rows and all(r["status"] != "error" for r in rows)
    assert len(rows) < 8


def test_highs_solves_again_with_another_thread_count() -> None:
    """HiGHS sizes one process-wide scheduler on the first solve; a later solve with
    another --threads used to fail at once as highs:unknown (seen once solve() passed a
    default thread count and the README's solve_model did not)."""
    from robosched.formulations.milp import temporal as milp

    problem = load_problem(S374)
    for threads in (2, 1):
        result = milp.solve(problem, SolveSettings(time_limit=60, threads=threads))  # ends at the optimum; headroom for a loaded machine
        assert result.solver_status != "highs:unknown" and result.objective == 34
