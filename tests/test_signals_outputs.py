"""Signals, worker processes and the files robosched writes into output folders (issue 32, section 3).

Real signals go to a real ``robosched`` child process (started as a shell would, see
tests/shell_start.py), on small generated or bundled instances.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from shell_start import start_robosched

REPO = Path(__file__).resolve().parents[1]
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
    (instance,) = _generate(tmp_path, "temporal", "large-r5")
    out = tmp_path / "r.json"
    proc = start_robosched(["solve", str(instance), "-m", "cpsat", "-t", "60", "-o", str(out)], cwd=tmp_path, env=ENV)
    try:
        time.sleep(4.0)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGTERM)
        stdout, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, (stdout, err)
    assert "Traceback" not in err and "SIGTERM" in err
    data = json.loads(out.read_text())
    assert data["status"] in ("feasible", "unknown") and "SIGTERM" in data["message"]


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
    from robosched.report.command import interrupted_message

    empty = interrupted_message(tmp_path)
    assert "nothing was kept" in empty and "rows.jsonl" not in empty
    (tmp_path / "rows.jsonl").write_text('{"instance": "a", "method": "edf"}\n')
    kept = interrupted_message(tmp_path, "SIGTERM")
    assert kept.startswith("terminated (SIGTERM): 1 finished run(s) are kept in") and "rows.jsonl" in kept
