"""The command line starts light and a Ctrl-C during its start-up is one line, exit 130.

Why: the CLI's imports once pulled in torch (a training module's default), which took
seconds on a slow disk; a Ctrl-C in that window came out as a traceback and a death by
signal instead of the one-line exit 130 the contract promises.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
HEAVY = ("torch", "ortools", "pyomo", "highspy", "matplotlib", "scipy", "pandas", "cvxpy", "dask", "simpy")


def _python(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)


def test_importing_the_command_line_loads_no_solver_or_learning_library() -> None:
    done = _python(f"import sys, robosched.cli; print([m for m in {HEAVY!r} if m in sys.modules])")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_the_package_root_loads_its_names_on_first_use() -> None:
    done = _python(
        "import sys, robosched; print('robosched.io' in sys.modules); "
        "from robosched import load_problem, Status; print(callable(load_problem), Status.__name__, "
        "'load_problem' in dir(robosched))"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "True", "Status", "True"]


def test_an_unknown_name_of_the_package_root_is_an_attribute_error() -> None:
    import robosched

    try:
        robosched.no_such_name  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:
        raise AssertionError("robosched.no_such_name did not raise")


def test_a_ctrl_c_while_the_command_line_imports_is_one_line_and_exit_130() -> None:
    # a finder that raises KeyboardInterrupt when robosched.cli is imported stands for a
    # Ctrl-C that lands in the imports: deterministic, where a timed signal is not
    code = (
        "import sys\n"
        "class Interrupting:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'robosched.cli':\n"
        "            raise KeyboardInterrupt\n"
        "sys.meta_path.insert(0, Interrupting())\n"
        "sys.argv = ['robosched', 'methods']\n"
        "from robosched.launch import main\n"
        "main()\n"
    )
    done = _python(code)
    assert done.returncode == 130, done.stderr
    assert done.stderr == "interrupted\n"
    assert done.stdout == ""


def test_python_dash_m_robosched_runs_the_same_entry_point() -> None:
    done = subprocess.run([sys.executable, "-m", "robosched", "--version"], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("robosched ")
