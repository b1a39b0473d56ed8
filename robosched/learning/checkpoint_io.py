"""Checkpoint files of every learned kind: written atomically, read back with checks.

Why one place: a checkpoint is input like any other file, so every kind reads it the
same safe way. It is a plain dict with ``format``, ``version``, ``robosched_version``,
``state_dict``, ``settings`` and ``history``, written with ``torch.save`` through a
temporary file and read back with ``torch.load(weights_only=True)`` (nothing executable
is ever unpickled); its sizes and layout are checked before a layer is built.
"""

from __future__ import annotations

import functools
import importlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from robosched.learning.settings import MAX_HEADS, MAX_HIDDEN, MAX_LAYERS

__all__ = [
    "MAX_CHECKPOINT_BYTES", "MAX_HEADS", "MAX_HIDDEN", "MAX_LAYERS", "atomic_save", "build_checked",
    "cached_model", "checked_setting", "checkpoint_payload", "keep_best", "load_checkpoint", "load_model",
    "save_checkpoint", "weight_shape",
]


def checkpoint_payload(
    fmt: str, version: int, state_dict: dict[str, Any], settings: dict[str, Any], history: list[dict]
) -> dict[str, Any]:
    from robosched import __version__

    return {
        "format": fmt,
        "version": version,
        "robosched_version": __version__,
        "state_dict": {k: v.detach().clone() for k, v in state_dict.items()},
        "settings": settings,
        "history": history,
    }


def atomic_save(payload: dict[str, Any], path: str | os.PathLike[str]) -> None:
    """``torch.save`` to a temporary file, then rename: never a half-written checkpoint."""
    import torch

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp")
    torch.save(payload, tmp)
    os.replace(tmp, p)


def keep_best(path: str | os.PathLike[str], fmt: str, what: str, model: Any, history: list[dict]) -> None:
    """After a training loop: load the best epoch's weights (the file at ``path`` holds
    them) into ``model``, and rewrite the file with the full ``history``."""
    best = load_checkpoint(path, fmt, what)
    model.load_state_dict(best["state_dict"])
    best["history"] = history
    atomic_save(best, path)


def save_checkpoint(
    path: str | os.PathLike[str], fmt: str, version: int, state_dict: dict[str, Any], settings: dict[str, Any],
    history: list[dict],
) -> None:
    atomic_save(checkpoint_payload(fmt, version, state_dict, settings, history), path)


# A checkpoint file over 1 GiB is refused before torch reads it (the network size bounds
# live in robosched.learning.settings).
MAX_CHECKPOINT_BYTES = 1 << 30
_NOT_A_CHECKPOINT = "not a readable torch checkpoint (corrupt, truncated or another format)"


def _open_regular(path: str | os.PathLike[str]) -> Any:
    """``path`` opened for reading, refused unless it is a regular file of a sane size.
    Why non-blocking: opening a FIFO blocks until a writer comes, ignoring every time
    limit; with ``O_NONBLOCK`` the open returns and ``fstat`` tells what it is."""
    import stat

    from robosched.errors import InputError

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise InputError("checkpoint", exc.strerror or "cannot be opened", file=str(path)) from None
    info = os.fstat(fd)
    problem = (
        "not a regular file" if not stat.S_ISREG(info.st_mode)
        else "empty file" if info.st_size == 0
        else f"larger than {MAX_CHECKPOINT_BYTES >> 20} MiB" if info.st_size > MAX_CHECKPOINT_BYTES
        else None
    )
    if problem:
        os.close(fd)
        raise InputError("checkpoint", problem, file=str(path))
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def load_checkpoint(path: str | os.PathLike[str], fmt: str, what: str) -> dict[str, Any]:
    """Read a checkpoint safely (``weights_only=True``) and check its ``format`` and
    layout. Every failure is one :class:`~robosched.errors.InputError` naming the file;
    torch's own text is dropped, since it suggests ``weights_only=False``."""
    import torch

    from robosched.errors import InputError

    with _open_regular(path) as fh:
        try:
            data = torch.load(fh, map_location="cpu", weights_only=True)
        except Exception:  # UnpicklingError, EOFError, RuntimeError (zip), ...: all the same to the user
            raise InputError("checkpoint", _NOT_A_CHECKPOINT, file=str(path)) from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise InputError("checkpoint", f"not a robosched {what} checkpoint", file=str(path))
    weights = data.get("state_dict")
    if not isinstance(weights, dict) or not weights or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in weights.items()
    ):
        raise InputError("checkpoint", "state_dict: missing or not a dict of tensors", file=str(path))
    if not isinstance(data.get("settings"), dict):
        raise InputError("checkpoint", "settings: missing or not a dict", file=str(path))
    return data


def checked_setting(data: dict[str, Any], name: str, default: int | None, high: int, low: int = 1) -> int:
    """Integer network setting ``name`` of a checkpoint (``default`` when absent), in
    ``[low, high]``; anything else is an :class:`~robosched.errors.InputError`."""
    from robosched.errors import InputError

    value = data["settings"].get(name, default)
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise InputError("checkpoint", f"settings.{name} must be an integer in [{low}, {high}], got {value!r}")
    return value


def weight_shape(data: dict[str, Any], key: str, dims: int = 2) -> tuple[int, ...]:
    """The shape of weight ``key`` of a checkpoint; missing or of another rank is an
    :class:`~robosched.errors.InputError` (not a ``KeyError``)."""
    from robosched.errors import InputError

    tensor = data["state_dict"].get(key)
    if tensor is None or tensor.dim() != dims:
        raise InputError("checkpoint", f"state_dict: no {dims}-d weight {key!r}")
    return tuple(tensor.shape)


# In-place initialisers a layer may call on its fresh parameters (``torch.nn.init`` and
# the tensor methods behind it). On a meta tensor they have nothing to fill.
_INIT_OPS = frozenset({
    "normal_", "uniform_", "xavier_uniform_", "xavier_normal_", "kaiming_uniform_", "kaiming_normal_",
    "trunc_normal_", "orthogonal_", "sparse_", "constant_", "zeros_", "ones_", "eye_", "dirac_",
    "fill_", "zero_", "copy_",
})


def _meta_probe(factory: Callable[[], Any]) -> Any:
    """``factory()`` built on torch's ``meta`` device with its initialisers skipped.

    Why skip them: a meta tensor holds no data, and some of torch's meta kernels (that of
    ``normal_``, which the coalition GAT uses) are Python functions wrapped so that their
    first call imports ``torch._dynamo`` and sympy: 1.5-6.5 s on two shared cores, which
    made a 1 s dbgm limit end before the rollout began. The shapes are all the probe is for."""
    import torch
    from torch.overrides import TorchFunctionMode

    class SkipInit(TorchFunctionMode):
        def __torch_function__(self, func: Any, types: Any, args: tuple = (), kwargs: dict | None = None) -> Any:
            kwargs = kwargs or {}
            target = args[0] if args else kwargs.get("tensor", kwargs.get("self"))
            if getattr(func, "__name__", "") in _INIT_OPS and isinstance(target, torch.Tensor) and target.is_meta:
                return target
            return func(*args, **kwargs)

    with torch.device("meta"), SkipInit():
        return factory()


def build_checked(factory: Callable[[], Any], state_dict: dict[str, Any]) -> Any:
    """``factory()``'s network with ``state_dict`` loaded, in eval mode. The network is
    first built on torch's ``meta`` device (no memory, no initialisation:
    :func:`_meta_probe`) and its parameter names and shapes compared with the file's, so
    settings that disagree with the weights fail in microseconds with a message instead of
    allocating first."""
    from robosched.errors import InputError

    probe = _meta_probe(factory)
    want = {k: tuple(v.shape) for k, v in probe.state_dict().items()}
    got = {k: tuple(v.shape) for k, v in state_dict.items()}
    if want != got:
        wrong = sorted(set(want) ^ set(got)) or sorted(k for k in want if want[k] != got[k])
        raise InputError(
            "checkpoint", f"state_dict does not match its settings (first difference: {wrong[0]!r})"
        )
    model = factory()
    model.load_state_dict(state_dict)
    model.eval()
    return model


@functools.lru_cache(maxsize=8)
def cached_model(train_module: str, path: str, mtime: float) -> tuple[Any, dict[str, Any]]:
    """The network of the checkpoint at ``path`` (and its settings), read through
    ``train_module``'s ``load_checkpoint`` / ``model_from_checkpoint``; cached per file
    version (``mtime``), so a rollout does not reload torch weights each call."""
    from robosched.errors import InputError

    module = importlib.import_module(train_module)
    data = module.load_checkpoint(path)
    info = {k: v for k, v in data.items() if k not in ("state_dict", "history")}
    try:
        return module.model_from_checkpoint(data), info
    except InputError as exc:  # settings or weights that do not fit: name the file
        raise exc if exc.file else exc.with_file(path) from None


def load_model(
    path: str | os.PathLike[str] | None, default: Path, train_module: str, train_command: str
) -> tuple[Any, dict[str, Any]]:
    """A policy's network from ``path`` (default: its shipped checkpoint ``default``)."""
    from robosched.errors import InputError

    p = Path(path) if path is not None else default
    if not p.exists():
        raise InputError("checkpoint", f"no checkpoint at {p} (train one with `{train_command}`)")
    return cached_model(train_module, str(p.resolve()), p.stat().st_mtime)
