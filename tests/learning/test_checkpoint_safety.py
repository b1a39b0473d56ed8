"""A checkpoint is untrusted input: every bad file of every learned kind
gives one InputError naming the file, and its sizes are checked before a layer is built."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from robosched.errors import InputError
from robosched.io import load_problem
from robosched.solve import solve

CKPTS = Path("robosched/learning/checkpoints")
# method, instance, shipped checkpoint, a settings key whose huge value once allocated or hung
KINDS = {
    "gnn": ("instances/temporal/small-r5-0001.json", CKPTS / "temporal_gnn.pt"),
    "dbgm": ("instances/coalition/tiny-0000.json", CKPTS / "dbgm-coalition.pt"),
    "dqn": ("instances/transport/ft06.json", CKPTS / "transport_dqn.pt"),
}


def _shipped(method: str) -> dict:
    return torch.load(KINDS[method][1], map_location="cpu", weights_only=True)


def _bad_files(tmp_path: Path, method: str) -> dict[str, Path]:
    """Each kind of broken checkpoint, written into ``tmp_path``."""
    files = {name: tmp_path / f"{name}.pt" for name in ("garbage", "empty", "truncated", "json", "no_weights", "fifo")}
    files["garbage"].write_bytes(b"garbage\x00\x80\x02")
    files["empty"].write_bytes(b"")
    files["truncated"].write_bytes(KINDS[method][1].read_bytes()[:5000])
    files["json"].write_text('{"format": "robosched", "state_dict": {}}')
    data = _shipped(method)
    del data["state_dict"]
    torch.save(data, files["no_weights"])
    os.mkfifo(files["fifo"])
    return files


@pytest.mark.parametrize("method", sorted(KINDS))
def test_every_bad_file_is_one_error_naming_it(tmp_path: Path, method: str) -> None:
    problem = load_problem(KINDS[method][0])
    for name, path in _bad_files(tmp_path, method).items():
        with pytest.raises(InputError) as info:
            solve(problem, method, time_limit=5, checkpoint=str(path))
        text = str(info.value)
        assert path.name in text, (name, text)
        assert "weights_only" not in text and "\n" not in text, (name, text)


def _with_settings(tmp_path: Path, method: str, **settings: object) -> Path:
    data = _shipped(method)
    data["settings"] = {**data["settings"], **settings}
    path = tmp_path / f"{method}-{'-'.join(settings)}.pt"
    torch.save(data, path)
    return path


@pytest.mark.parametrize(
    ("method", "settings"),
    [
        ("gnn", {"layers": 100000}),
        ("gnn", {"hidden": 200000}),
        ("gnn", {"heads": 0}),
        ("gnn", {"layers": 4}),  # in range, but the weights have 3 layers
        ("dbgm", {"hidden": 200000}),
        ("dbgm", {"hidden": "32"}),
        ("dqn", {"hidden": 200000}),
        ("dqn", {"layers": 100000}),
        ("dqn", {"arch": "other"}),
    ],
)
def test_sizes_are_checked_before_building(tmp_path: Path, method: str, settings: dict) -> None:
    path = _with_settings(tmp_path, method, **settings)
    with pytest.raises(InputError, match=re.escape(f"{path.name}: checkpoint: ") + "(settings|state_dict)"):
        solve(load_problem(KINDS[method][0]), method, time_limit=5, checkpoint=str(path))


def test_a_missing_weight_is_an_input_error_not_a_key_error(tmp_path: Path) -> None:
    data = _shipped("gnn")
    del data["state_dict"]["layers.0.W.weight"]
    path = tmp_path / "partial.pt"
    torch.save(data, path)
    with pytest.raises(InputError, match=r"partial\.pt: checkpoint: state_dict"):
        solve(load_problem(KINDS["gnn"][0]), "gnn", time_limit=5, checkpoint=str(path))


@pytest.mark.parametrize("name", ["garbage", "fifo", "no_weights"])
def test_cli_prints_one_line_and_exits_2(tmp_path: Path, name: str) -> None:
    path = _bad_files(tmp_path, "dbgm")[name]
    run = subprocess.run(
        [sys.executable, "-m", "robosched", "solve", KINDS["dbgm"][0], "-m", "dbgm", "-O", f"checkpoint={path}"],
        capture_output=True, text=True, timeout=120,
    )
    assert run.returncode == 2, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("robosched: error: ") and path.name in lines[0], run.stderr
    assert "weights_only" not in run.stderr


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["train", "temporal", "--hidden", "8192", "--heads", "8"], "--hidden"),
        (["train", "temporal", "--layers", "100000"], "--layers"),
        (["train", "temporal-distill", "--heads", "128", "--hidden", "128"], "--heads"),
        (["train", "transport", "--hidden", "200000"], "--hidden"),
    ],
)
def test_train_refuses_networks_a_checkpoint_could_not_hold(
    args: list[str], option: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from robosched import cli

    with pytest.raises(SystemExit) as info:
        cli.main([*args, "-o", "never.pt"])
    assert info.value.code == 2
    assert capsys.readouterr().err.startswith(f"robosched: error: {option}: must be")
    assert not Path("never.pt").exists()
