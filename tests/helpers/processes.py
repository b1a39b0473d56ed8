"""Child processes as the tests run them: a command whose text output is read back, and a
running ``robosched`` stopped by a signal.

Why a helper: a test reads a child's exit code and output itself, so the run never raises
on a non-zero exit; and a child a test signals must not outlive the test when an assertion
fails first (it is killed in ``finally``)."""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from pathlib import Path


def run_captured(
    argv: Sequence[str], *, timeout: float, cwd: Path | None = None, env: Mapping[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """Run ``argv`` to its end (at most ``timeout`` seconds); its exit code, stdout and
    stderr as text, whatever the code."""
    return subprocess.run(list(argv), cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)


def signal_after(
    proc: subprocess.Popen[str], sig: signal.Signals, after: float, timeout: float
) -> tuple[str, str]:
    """Send ``sig`` to ``proc`` once it has run ``after`` seconds (it must still be running
    then) and wait up to ``timeout`` seconds for it to end; its (stdout, stderr). A child
    still running when this returns or raises is killed."""
    try:
        time.sleep(after)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(sig)
        return proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
