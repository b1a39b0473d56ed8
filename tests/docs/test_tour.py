"""The command-line tour (docs/tour.md) runs top to bottom on a fresh clone.

The tour block is read from docs/tour.md and run line by line with bash, in a temporary folder
that holds what a fresh clone holds (``instances/``, the README) and the venv (``.venv``,
linked), so that a command using a file the tour does not make or ship fails here. Each
line must exit 0, every file it reads must exist before it runs, and every file it writes
(``--out``/``-o``/``--gantt``) must exist after.

The default run uses smaller sizes (``SMALL``: literal substitutions, each of which must
still match the tour, so the mapping cannot rot silently); ``pytest -m slow`` runs the
tour exactly as written. Lines using ``../shared`` (the papers' files, absent from a clone)
run in their own test, skipped when that folder is absent, and nothing else in the tour
may depend on them.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import sys
from pathlib import Path

import pytest

from tests.helpers.processes import run_captured

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared"
needs_shared = pytest.mark.skipif(
    not (SHARED / "benchmarks").is_dir(), reason=f"{SHARED / 'benchmarks'} absent (a user's clone has no ../shared)"
)

# The small-size mapping of the default run: (literal in the tour, replacement).
SMALL: list[tuple[str, str]] = [
    ("--count 20", "--count 2"),
    ("--count 5", "--count 2"),
    ("--runs 30", "--runs 2"),
    ("--time-limit 10", "--time-limit 2"),
    ("--time-limit 5", "--time-limit 2"),
    ("temporal:small-r2:10 temporal:small-r5:10", "temporal:small-r2:1 temporal:small-r5:1"),
    ("--methods cpsat,edf,tercio,gnn", "--methods cpsat,edf --time-limit 1"),
    ("--instances 200 --epochs 30", "--instances 2 --epochs 1 --expert-time 0.5"),
]
OUTPUT_FLAGS = ("--out", "-o", "--gantt")
READ_SUFFIXES = (".json", ".pt", ".txt")


def tour() -> list[str]:
    """The commands of the tour block: one per line, an ``if ... fi`` block as one command
    (comment-only and blank lines left out)."""
    text = (ROOT / "docs" / "tour.md").read_text()
    block = re.search(r"```bash\n(.*?)```", text, flags=re.S)
    assert block is not None, "docs/tour.md has no bash block"
    commands: list[str] = []
    depth = 0
    for line in block.group(1).splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        words = _words(line)
        if depth:
            commands[-1] += "\n" + line
        else:
            commands.append(line)
        depth += sum(w == "if" for w in words) - sum(w in ("fi", "fi;") for w in words)
    assert depth == 0, "unbalanced if/fi in the tour"
    return commands


def _words(line: str) -> list[str]:
    return shlex.split(line, comments=True)


def _outputs(line: str) -> list[str]:
    words = _words(line)
    return [words[i + 1] for i, w in enumerate(words[:-1]) if w in OUTPUT_FLAGS]


def _inputs(line: str) -> list[str]:
    """Files the line reads: file-like arguments (a path, or a name with a file suffix, also
    after ``key=``) that are not outputs."""
    words = _words(line)
    found = []
    for i, w in enumerate(words):
        if w.startswith(("-", ">", "/dev/")) or (i > 0 and words[i - 1] in OUTPUT_FLAGS):
            continue
        value = w.split("=", 1)[1] if "=" in w else w
        if value.endswith(READ_SUFFIXES) or ("/" in value and ":" not in value):
            found.append(value)
    return found


def _fresh_clone(tmp: Path) -> Path:
    """What a fresh clone holds, for the tour: the bundled instances, the README, the venv."""
    repo = tmp / "main"
    repo.mkdir()
    shutil.copytree(ROOT / "instances", repo / "instances")
    shutil.copy(ROOT / "README.md", repo / "README.md")
    venv = ROOT / ".venv"
    if (venv / "bin" / "activate").is_file():
        (repo / ".venv").symlink_to(venv)
    else:  # a test run outside the venv (CI): an activate script putting this interpreter's bin on PATH
        bindir = Path(sys.executable).parent
        if not (bindir / "robosched").exists():
            pytest.skip(f"no .venv and no robosched beside {sys.executable}")
        (repo / ".venv" / "bin").mkdir(parents=True)
        (repo / ".venv" / "bin" / "activate").write_text(f'export PATH="{bindir}:$PATH"\n')
    return repo


def _run_lines(lines: list[str], repo: Path, timeout: float) -> None:
    """Run ``lines`` (the first activates the venv) in ``repo``; a ``../shared`` command whose
    folder is absent must be a no-op that exits 0."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    env["MPLBACKEND"] = "Agg"
    first, rest = lines[0], lines[1:]
    assert _words(first)[:2] == ["source", ".venv/bin/activate"], "the tour starts by naming the venv"
    for line in rest:
        no_shared = "../shared" in line and not (repo.parent / "shared").exists()
        for f in [] if no_shared else _inputs(line):
            path = repo / f  # a file, or the prefix of some (the ScheduleNet importer's 00374_*.txt)
            assert path.exists() or any(path.parent.glob(f"{path.name}*")), (
                f"the tour reads {f} before it exists: {line}"
            )
        run = run_captured(["bash", "-c", f"set -o pipefail; {first}\n{line}"], cwd=repo, env=env, timeout=timeout)
        assert run.returncode == 0, f"{line}\nexit {run.returncode}\n{run.stdout[-2000:]}\n{run.stderr[-2000:]}"
        assert "Traceback" not in run.stderr, line
        for f in _outputs(line):
            out = repo / f
            if no_shared:
                assert not out.exists(), f"{line} wrote {f} without ../shared"
                continue
            assert out.exists(), f"{line} did not write {f}"
            if "generate" in _words(line):
                assert any(out.glob("*.json")), f"{line} generated nothing in {f}"


def _split() -> tuple[list[str], list[str]]:
    lines = tour()
    shared = [line for line in lines if "../shared" in line]
    core = [line for line in lines if "../shared" not in line]
    return core, shared


def _small(lines: list[str]) -> list[str]:
    joined = "\n".join(lines)
    for old, _ in SMALL:
        assert old in joined, f"the small-size mapping's {old!r} no longer matches the tour in docs/tour.md"
    out = []
    for line in lines:
        for old, new in SMALL:
            line = line.replace(old, new)
        out.append(line)
    return out


def test_tour_shape() -> None:
    """The tour names the venv, makes what it uses, and marks cbc optional."""
    core, shared = _split()
    text = "\n".join(core)
    assert core[0].startswith("source .venv/bin/activate")
    made = {f for line in core for f in _outputs(line)}
    assert {"ft06-fifo.json", "plan.json", "model.pt"} <= made
    for line in core:  # nothing the core reads comes from ../shared or from outside the clone
        assert not any(f.startswith("..") for f in _inputs(line)), line
    (cbc,) = [line for line in core if "solver=cbc" in line]
    assert cbc.startswith("if command -v cbc") and "optional" in cbc
    assert "adapt" in text and "--warm-start ft06-fifo.json" in text
    (guarded,) = shared  # one block, guarded, of imports only
    assert guarded.startswith("if [ -d ../shared/benchmarks ]; then") and guarded.endswith("fi")
    assert [w for w in guarded.split("\n")[1:-1] if not w.strip().startswith("robosched import")] == []
    produced_by_shared = {f for line in shared for f in _outputs(line)}
    assert not produced_by_shared & {f for line in core for f in _inputs(line)}


def test_tour_runs_small(tmp_path: Path) -> None:
    """The whole tour, small, on a fresh clone without ../shared (its block is then a no-op)."""
    _run_lines(_small(tour()), _fresh_clone(tmp_path), timeout=300)


@needs_shared
def test_tour_imports_from_shared(tmp_path: Path) -> None:
    core, shared = _split()
    repo = _fresh_clone(tmp_path)
    (tmp_path / "shared").symlink_to(SHARED)
    _run_lines([core[0], *shared], repo, timeout=120)


@pytest.mark.slow
def test_tour_runs_as_written(tmp_path: Path) -> None:
    repo = _fresh_clone(tmp_path)
    if (SHARED / "benchmarks").is_dir():
        (tmp_path / "shared").symlink_to(SHARED)
    _run_lines(tour(), repo, timeout=3600)
