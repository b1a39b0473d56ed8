"""The dispatcher's weights beside its checkpoint: the same network as the torch checkpoint,
read without torch, and never used once the checkpoint changed."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from robosched.learning.temporal import dispatch_policy, dispatch_weights
from robosched.learning.temporal.dispatch_features import N_FEATURES
from robosched.learning.temporal.dispatch_train import load_checkpoint, model_from_checkpoint


def _scores(net) -> np.ndarray:
    x = np.random.default_rng(0).normal(size=(30, N_FEATURES)).astype(np.float32)
    return net.scores(x, np.repeat(np.arange(6), 5), np.tile(np.arange(5), 6))


def test_the_shipped_side_file_matches_the_checkpoint() -> None:
    got = dispatch_weights.read(dispatch_policy.CHECKPOINT)
    assert got is not None, "the shipped checkpoint's side file is missing or stale: export it"
    data = load_checkpoint(dispatch_policy.CHECKPOINT)
    net, info = dispatch_policy.load_model()
    assert np.array_equal(_scores(net), _scores(model_from_checkpoint(data)))
    assert info == {k: v for k, v in data.items() if k not in ("state_dict", "history")}


def test_a_changed_checkpoint_is_read_through_torch(tmp_path: Path) -> None:
    ck = tmp_path / "mine.pt"
    shutil.copy(dispatch_policy.CHECKPOINT, ck)
    dispatch_weights.export(ck, load_checkpoint(ck))
    assert dispatch_weights.read(ck) is not None
    ck.write_bytes(ck.read_bytes() + b"\0")  # another file now: its side file no longer matches
    assert dispatch_weights.read(ck) is None
    dispatch_weights.side_file(ck).write_text("{not json", encoding="utf-8")
    assert dispatch_weights.read(ck) is None


def test_a_fresh_process_solves_without_importing_torch_numba_or_scipy() -> None:
    """Below the kernels' size (``compiled_pays``) neither torch nor numba is imported: each
    costs about as much as the whole rollout at 1,000 tasks in a fresh process; nor is
    scipy, which only the dense STN core's distances need (0.2-0.3 s of an import)."""
    code = ("import sys; from robosched.generators import generate; from robosched.solve import solve; "
            "r = solve(generate('temporal', 'small', 1, seed=3)[0], 'dispatch', time_limit=20.0); "
            "print(r.objective is not None, 'torch' in sys.modules, 'numba' in sys.modules, 'scipy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.split() == ["True", "False", "False", "False"]
