"""Start ``python -m robosched`` in a child process as a shell would start it.

Why: a test that interrupts robosched with SIGINT needs the child to handle SIGINT by
default and not block it. The test process may not be so (a blocked mask or an ignored
SIGINT passes through exec): once the child ran with SIGINT held back, finished its whole
sweep and exited 0 (the full suite under xdist; the test alone passed). Done in the
child's first lines, not in a ``preexec_fn`` (unsafe with threads in this process).
"""

from __future__ import annotations

import subprocess
import sys
from typing import Any

AS_FROM_A_TERMINAL = (
    "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT}); "
    "sys.argv = ['robosched', *sys.argv[1:]]; runpy.run_module('robosched', run_name='__main__', alter_sys=True)"
)


def start_robosched(args: list[str], **popen: Any) -> subprocess.Popen[str]:
    """``robosched ARGS`` in its own session (so that a test can signal its process
    group), SIGINT as from a terminal, stdout and stderr piped as text."""
    return subprocess.Popen(
        [sys.executable, "-c", AS_FROM_A_TERMINAL, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True, **popen,
    )
