"""The dispatcher's weights beside its checkpoint, readable without torch.

Why: the dispatcher scores on numpy (:class:`~robosched.learning.temporal.dispatch_network.NumpyNet`),
but reading its torch checkpoint imports torch, 2.5-4 s of a fresh process on two shared
cores, more than the greedy rollout itself at 1,000-2,000 tasks. The training writes the
same weights (float32, base64) and the checkpoint's settings to ``NAME.weights.json``
beside ``NAME.pt``, with the SHA-256 of the ``.pt`` it was exported from; a reader takes
the side file only while that digest still matches, so a checkpoint replaced without its
side file is read through torch as before (never stale weights).
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "robosched-temporal-dispatch-weights"
SUFFIX = ".weights.json"


def side_file(checkpoint: str | os.PathLike[str]) -> Path:
    """The weights file beside ``checkpoint`` (``x.pt`` -> ``x.weights.json``)."""
    p = Path(checkpoint)
    return p.with_name(p.stem + SUFFIX)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def export(checkpoint: str | os.PathLike[str], data: dict[str, Any]) -> Path:
    """Write the side file of ``checkpoint`` from its loaded ``data`` (state_dict of tensors,
    settings, format, version); the path written."""
    weights = {}
    for name, value in data["state_dict"].items():
        a = np.ascontiguousarray(value.detach().cpu().numpy(), dtype=np.float32)
        weights[name] = {"shape": list(a.shape), "float32": base64.b64encode(a.tobytes()).decode("ascii")}
    info = {k: v for k, v in data.items() if k not in ("state_dict", "history")}
    out = side_file(checkpoint)
    body = {"format": FORMAT, "checkpoint_sha256": _digest(Path(checkpoint)), "info": info, "weights": weights}
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(json.dumps(body, sort_keys=True) + "\n", encoding="utf-8")
    os.replace(tmp, out)
    return out


def read(checkpoint: str | os.PathLike[str]) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
    """The state_dict (numpy float32) and settings of ``checkpoint``'s side file, or None where
    there is none, it is unreadable, or it was exported from another version of the file."""
    p = Path(checkpoint)
    side = side_file(p)
    if not side.is_file() or not p.is_file():
        return None
    try:
        body = json.loads(side.read_text(encoding="utf-8"))
        if body.get("format") != FORMAT or body.get("checkpoint_sha256") != _digest(p):
            return None
        state = {name: np.frombuffer(base64.b64decode(w["float32"]), dtype=np.float32).reshape(w["shape"])
                 for name, w in body["weights"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return state, dict(body["info"])
