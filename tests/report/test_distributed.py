"""Reports on a Dask cluster: the same rows as the process pool, faults, resume, CLI.

Each cluster here is real: worker processes on this machine behind Dask's TCP scheduler
(``LocalCluster(processes=True)``), as the README's two-machine set-up, only local.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

pytest.importorskip("distributed", reason="dask.distributed not installed (pip install 'robosched[distributed]')")

from distributed import Client, LocalCluster

from robosched.errors import InputError
from robosched.executors import ClusterSpec, parse_cluster, start_local_cluster
from robosched.io import write_json
from robosched.report import ERROR, make_report, read_rows, run_jobs
from robosched.report.instances import collect
from robosched.report.pipeline import plan
from tests.helpers.shell_start import start_robosched

REPO = Path(__file__).resolve().parents[2]
# cpsat proves these within well under a second (the run ends before its limit), and the
# heuristics are deterministic: the rows must be equal wherever they run
METHODS = ["cpsat", "edf", "grp", "fifo"]
TIME_LIMIT = 10.0
COMPARED = ("status", "objective", "bound", "solver_status", "makespan", "source")


def _cluster(n: int = 2) -> LocalCluster:
    return start_local_cluster(n)


@pytest.fixture(scope="module")
def cluster() -> str:
    with _cluster(2) as c:
        yield c.scheduler_address


@pytest.fixture(scope="module")
def specs(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    """Two temporal instances CP-SAT proves fast, plus tiny coalition and transport presets."""
    folder = tmp_path_factory.mktemp("instances")
    temporal = collect(["temporal:small-r2:3"], 0)[1:]  # 000 takes CP-SAT seconds; 001 and 002 do not
    for inst in temporal:
        write_json(folder / f"{inst.name}.json", inst.data)
    return [str(folder), "coalition:tiny:2", "transport:tiny:2"]


def _table(rows: list[dict]) -> dict[tuple[str, str], tuple]:
    return {(r["instance"], r["method"]): tuple(r[k] for k in COMPARED) for r in rows}


@pytest.fixture(scope="module")
def pool_rows(specs: list[str], tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], tuple]:
    out = tmp_path_factory.mktemp("pool")
    make_report(specs, out, methods=METHODS, time_limit=TIME_LIMIT, jobs=2, seed=0, threads=1)
    return _table(read_rows(out / "rows.jsonl"))


def _raw_keys(rows_path: Path) -> Counter:
    keys: Counter = Counter()
    for line in rows_path.read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            keys[(r["instance"], r["method"])] += 1
    return keys


def test_parse_cluster() -> None:
    assert parse_cluster(None) is None and parse_cluster("") is None
    assert parse_cluster("local:3") == ClusterSpec(local_workers=3)
    assert parse_cluster("tcp://10.0.0.5:8786") == ClusterSpec(address="tcp://10.0.0.5:8786")
    assert parse_cluster("sched.lan:8786") == ClusterSpec(address="tcp://sched.lan:8786")
    for bad in ("local:0", "local:x", "http://h:1", "tcp://h", "tcp://h:99999", "nonsense"):
        with pytest.raises(InputError, match="cluster"):
            parse_cluster(bad)


def test_cluster_rows_equal_the_pool_rows(cluster: str, specs: list[str], pool_rows: dict, tmp_path: Path) -> None:
    out = tmp_path / "dask"
    outcome = make_report(specs, out, methods=METHODS, time_limit=TIME_LIMIT, seed=0, threads=1, cluster=cluster)
    assert outcome.summary.errors == []
    rows = read_rows(out / "rows.jsonl")
    assert {r["kind"] for r in rows} == {"temporal", "coalition", "transport"}
    assert len(rows) == len(pool_rows) >= 10
    assert _table(rows) == pool_rows
    assert all(r["status"] in ("optimal", "feasible") for r in rows)
    assert max(r["runtime_s"] for r in rows) < TIME_LIMIT  # every run ended before its limit
    assert (out / "report.html").exists() and (out / "runs.csv").exists()


def test_resume_across_pool_and_cluster(cluster: str, specs: list[str], pool_rows: dict, tmp_path: Path) -> None:
    # half the pairs locally (an "interrupted" run), the rest on the cluster, then nothing left
    first = make_report(specs, tmp_path, methods=METHODS[:2], time_limit=TIME_LIMIT, jobs=2, threads=1)
    before = {(r["instance"], r["method"]): r["finished_at"] for r in read_rows(tmp_path / "rows.jsonl")}
    full = make_report(specs, tmp_path, methods=METHODS, time_limit=TIME_LIMIT, threads=1, cluster=cluster)
    assert sorted(full.summary.skipped) == sorted(first.summary.computed)
    assert set(full.summary.computed).isdisjoint(before)
    rows = read_rows(tmp_path / "rows.jsonl")
    assert _table(rows) == pool_rows
    assert all(before[k] == r["finished_at"] for r in rows if (k := (r["instance"], r["method"])) in before)
    assert max(_raw_keys(tmp_path / "rows.jsonl").values()) == 1
    again = make_report(specs, tmp_path, methods=METHODS, time_limit=TIME_LIMIT, jobs=0, threads=1)
    assert again.summary.computed == [] and len(again.summary.skipped) == len(pool_rows)


def test_a_worker_killed_mid_run_loses_and_duplicates_no_row(tmp_path: Path) -> None:
    # every cpsat run takes its whole 1.5 s limit: a kill always lands mid-run
    insts = collect(["coalition:6r-100t:3"], 0)
    jobs, _ = plan(insts, ["cpsat", "grp"], time_limit=1.5, seed=0, threads=1)
    rows_path = tmp_path / "rows.jsonl"
    killed: list[int] = []
    with _cluster(2) as lc, Client(lc, set_as_default=False) as client:
        pids = client.run(os.getpid)

        def kill_one_busy_worker() -> None:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and not killed:
                busy = [w for w, keys in client.processing().items() if keys and w in pids]
                if busy and rows_path.exists():  # a row is in: the workers are warm and running
                    time.sleep(0.3)
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed.append(pids[busy[0]])
                    return
                time.sleep(0.05)

        killer = threading.Thread(target=kill_one_busy_worker, daemon=True)
        killer.start()
        summary = run_jobs(jobs, rows_path, cluster=lc.scheduler_address)
        killer.join(5)
    assert killed, "no worker was killed: the run ended before the kill"
    counts = _raw_keys(rows_path)
    assert set(counts) == {j.key for j in jobs}  # none lost
    assert max(counts.values()) == 1  # none duplicated
    errors = [r for r in read_rows(rows_path) if r["status"] == ERROR]
    # Dask re-runs the killed worker's job elsewhere; were it given up, it is one error row
    assert len(summary.computed) == len(jobs) and len(errors) == len(summary.errors) <= 1
    assert not errors, errors


def test_the_hard_limit_holds_on_the_cluster(cluster: str, tmp_path: Path) -> None:
    """Worker threads cannot arm SIGALRM: the driver cancels the job and restarts its worker."""
    from dataclasses import replace

    insts = collect(["coalition:6r-100t:1", "coalition:tiny:1"], 0)
    jobs, _ = plan(insts, ["cpsat"], time_limit=5.0, seed=0, threads=1)
    jobs = [replace(jobs[0], hard_limit=1.0), jobs[1]]
    t0 = time.perf_counter()
    summary = run_jobs(jobs, tmp_path / "rows.jsonl", cluster=cluster)
    elapsed = time.perf_counter() - t0
    rows = {r["instance"]: r for r in read_rows(tmp_path / "rows.jsonl")}
    assert summary.errors == [jobs[0].key]
    assert "hard limit of 1 s" in rows[jobs[0].instance.name]["message"]
    assert rows[jobs[1].instance.name]["status"] == "optimal"
    assert elapsed < 5.0 + 15  # not the solver's own 5 s after a hung wait
    with Client(cluster, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=30)  # the restarted worker is back


def test_cli_report_with_a_local_cluster(specs: list[str], pool_rows: dict, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    args = ["report", "-i", *specs, "-m", ",".join(METHODS), "-t", str(TIME_LIMIT), "--threads", "1"]
    args += ["-o", str(out), "--cluster", "local:2", "--no-progress"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-m", "robosched", *args], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"{len(pool_rows)} runs computed, 0 already done, 0 errors" in proc.stdout
    assert _table(read_rows(out / "rows.jsonl")) == pool_rows
    assert "local:2 (Dask cluster" in (out / "report.md").read_text()


def test_cli_refuses_a_bad_cluster(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from robosched import cli, executors

    monkeypatch.setattr(executors, "CONNECT_TIMEOUT_S", 2.0)
    for value, expect in (("local:0", "local:N"), ("tcp://127.0.0.1:1", "cannot reach")):
        with pytest.raises(SystemExit) as exc:
            cli.main(["report", "-i", "coalition:tiny:1", "-m", "grp", "-o", str(tmp_path / "r"), "--cluster", value])
        assert exc.value.code == 2, value
        err = capsys.readouterr().err
        assert "cluster" in err and expect in err and "Traceback" not in err, err


@pytest.mark.slow
def test_ctrl_c_on_a_local_cluster_keeps_rows_and_closes_it(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    args = ["report", "-i", "coalition:6r-100t:4", "-m", "cpsat,grp", "-t", "3", "-o", str(out)]
    args += ["--cluster", "local:2", "--no-progress"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = start_robosched(args, env=env)  # SIGINT as from a shell (tests/helpers/shell_start.py)
    deadline = time.monotonic() + 90
    while not (out / "rows.jsonl").exists():
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.1)
    time.sleep(0.5)
    t0 = time.perf_counter()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "run the same command again" in err and "Traceback" not in err
    assert time.perf_counter() - t0 < 15
    rows = [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines() if line.strip()]
    assert rows and all(r["status"] != ERROR for r in rows) and len(rows) < 8


def test_experts_on_the_cluster_equal_the_local_ones(cluster: str, tmp_path: Path) -> None:
    from robosched.learning.temporal.experts import expert_dataset

    local = expert_dataset(3, seed=5, cache_dir=tmp_path / "local", time_limit=0.5, workers=1)
    remote = expert_dataset(3, seed=5, cache_dir=tmp_path / "dask", time_limit=0.5, cluster=cluster)
    assert len(local) == len(remote) >= 1
    files = sorted((tmp_path / "local").rglob("*.json"))
    assert [p.name for p in files] == [p.name for p in sorted((tmp_path / "dask").rglob("*.json"))]
    for p in files:  # the cache files, written by the driver, are the same bytes
        assert p.read_bytes() == (tmp_path / "dask" / p.relative_to(tmp_path / "local")).read_bytes()


@pytest.mark.parametrize("value", ["inf", "nan", "0", "-1"])
def test_train_refuses_an_expert_time_that_is_not_a_finite_positive_number(
    value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from robosched import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["train", "temporal", "--instances", "1", "--expert-time", value, "--out", str(tmp_path / "m.pt")])
    assert exc.value.code == 2
    assert "--expert-time" in capsys.readouterr().err
    assert not (tmp_path / "m.pt").exists()


@pytest.mark.parametrize("value", [float("inf"), float("nan")])
def test_make_report_refuses_an_infinite_time_limit(value: float, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="time-limit"):
        make_report(["coalition:tiny:1"], tmp_path, methods=["grp"], time_limit=value)
