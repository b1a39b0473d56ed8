"""What a newcomer sees of the CLI: help listed from the registries,
--version and -h, one name per thing, required choices, outputs checked before solving."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import typer

from robosched import __version__, cli
from robosched.errors import InputError
from tests.helpers.cli import exit_code

TEMPORAL = "instances/temporal/small-r5-0001.json"


def command(*path: str) -> typer.core.TyperCommand:
    cmd = typer.main.get_command(cli.app)
    for name in path:
        cmd = cmd.commands[name]  # type: ignore[attr-defined]
    return cmd


def option_help(cmd: typer.core.TyperCommand, name: str) -> str:
    return next(p for p in cmd.params if p.name == name).help or ""


def test_version_and_short_help_flag(capsys: pytest.CaptureFixture[str]) -> None:
    assert exit_code(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"robosched {__version__}"
    for args in (["-h"], ["solve", "-h"], ["train", "-h"], ["train", "temporal", "-h"], ["simulate", "-h"]):
        assert exit_code(args) == 0, args
        assert "Usage" in capsys.readouterr().out


def test_generate_help_lists_every_registered_preset() -> None:
    from robosched.generators import PRESETS

    text = option_help(command("generate"), "preset")
    for kind, names in PRESETS.items():
        for name in names:
            assert name in text, (kind, name)
    assert "bilge-ulusoy-random" in text and "xxl-r20" in text


def test_simulate_help_lists_every_replanner() -> None:
    from robosched.adapt import REPLAN_METHODS as COALITION
    from robosched.execution.transport import REPLAN_METHODS as TRANSPORT

    text = option_help(command("simulate"), "replan")
    assert all(m in text for m in (*COALITION, *TRANSPORT)) and "dbgm+cpsat" in text


def test_command_summaries_are_whole_sentences() -> None:
    group = command()
    for name, cmd in {**group.commands, **command("train").commands}.items():  # type: ignore[attr-defined]
        short = cmd.get_short_help_str(limit=55)
        assert short and not short.endswith("..."), (name, short)


def test_train_commands_take_o_and_jobs_with_workers_as_hidden_alias() -> None:
    from robosched.cli.train import jobs_option

    for name in ("temporal", "coalition", "transport", "temporal-distill"):
        ctx = command("train", name).make_context(name, ["-o", "x.pt"])
        assert ctx.params["out"] == Path("x.pt"), name
    for name in ("temporal", "coalition"):
        cmd = command("train", name)
        assert cmd.make_context(name, ["-j", "3"]).params["jobs"] == 3
        assert cmd.make_context(name, ["--workers", "3"]).params["workers"] == 3
        workers = next(p for p in cmd.params if p.name == "workers")
        assert workers.hidden
    assert jobs_option(None, None) == 2 and jobs_option(3, None) == 3 and jobs_option(None, 4) == 4
    with pytest.raises(InputError, match="--workers"):
        jobs_option(1, 1)


def test_import_bilge_ulusoy_requires_an_instance(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "bu.json"
    assert exit_code(["import", "bilge-ulusoy", str(tmp_path / "any.txt"), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--instance" in err[0] and "EX11" in err[0] and "EX104" in err[0]
    assert not out.exists()


def test_an_out_of_range_bilge_ulusoy_name_is_not_read_as_another() -> None:
    from robosched.importers.bilge_ulusoy import parse_instance_name

    assert parse_instance_name("EX104") == (10, 4) and parse_instance_name("ex23") == (2, 3)
    for bad in ("EX999", "EX15", "EX110", "EX01"):
        with pytest.raises(InputError) as info:
            parse_instance_name(bad)
        assert bad in str(info.value) and "job set 99" not in str(info.value)


def test_a_figure_suffix_matplotlib_cannot_write_is_refused_before_solving(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.json"
    assert exit_code(["solve", TEMPORAL, "-m", "edf", "-o", str(out), "--gantt", str(tmp_path / "g.txt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("robosched: error: --gantt:") and "png" in err[0]
    assert not out.exists()  # nothing solved, nothing written
    assert exit_code(["solve", TEMPORAL, "-m", "edf", "--gantt", str(tmp_path / "g.svg")]) == 0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc is Linux's")
def test_an_unwritable_out_names_the_users_path_not_a_temporary_file() -> None:
    from robosched.io import write_json

    with pytest.raises(OSError) as info:
        write_json("/proc/robosched-x.json", {"a": 1})
    assert info.value.filename == "/proc/robosched-x.json"
    assert ".tmp" not in json.dumps(str(info.value))
