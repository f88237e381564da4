"""Learned artifacts on disk (torch only): one safe save/load path for every
weights file (region proposer, attention, later the policy)."""

from __future__ import annotations

import io
import os
from typing import Any

import torch

from drake_objattn.atomic_io import atomic_write

_PLAIN = (str, int, float, bool, type(None))


def check_plain(value: Any, where: str = "extra") -> None:
    """Metadata must survive ``torch.load(weights_only=True)``: plain
    containers, scalars and tensors only (raises ``TypeError`` naming the key)."""
    if isinstance(value, _PLAIN) or isinstance(value, torch.Tensor):
        return
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            check_plain(v, f"{where}[{i}]")
        return
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(f"{where} has a non-string key {k!r}")
            check_plain(v, f"{where}[{k!r}]")
        return
    raise TypeError(f"{where} is a {type(value).__name__} ({value!r:.80}); only str/int/float/"
                    "bool/None, lists, dicts with str keys and tensors are allowed")


def save_payload(payload: dict, path) -> Any:
    """``torch.save`` of `payload` written atomically (temp file + rename).
    A payload with an ``extra`` dict gets ``extra["made_by"]``, the command
    of this run (provenance.made_by), replacing one it carried over."""
    from drake_objattn.provenance import made_by

    extra = payload.get("extra")
    if isinstance(extra, dict) and made_by() is not None:
        payload = {**payload, "extra": {**extra, "made_by": made_by()}}
    check_plain(payload.get("extra", {}), "extra")
    buf = io.BytesIO()
    torch.save(payload, buf)
    return atomic_write(path, buf.getvalue())


def torch_load(path, *, what: str) -> Any:
    """``torch.load(weights_only=True)`` with FileNotFoundError / ValueError
    messages naming ``path``."""
    path_s = os.fspath(path)
    if not os.path.exists(path_s):
        raise FileNotFoundError(f"{what} file not found: {path_s!r}")
    if not os.path.isfile(path_s):
        raise ValueError(f"{what} path {path_s!r} is not a regular file")
    try:
        return torch.load(path_s, map_location="cpu", weights_only=True)
    except Exception as exc:  # RuntimeError / UnpicklingError / EOFError / ...
        raise ValueError(f"{what} file {path_s!r} could not be read (truncated or corrupt?): "
                         f"{type(exc).__name__}: {exc}") from exc
