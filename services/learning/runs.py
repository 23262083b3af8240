"""Config dataclasses as plain dicts, and safe saving, for the trainers' run folders (``learning/run_dir.py``).

Typed, frozen config dataclasses (STYLE.md item 5) go to and come from plain dicts (config.json, the train
state, a policy's meta) with ``config_to_dict`` / ``build_config``, where an unknown key is an error; a resumed
run compares its config with the stored one field by field (``config_diff``); ``atomic_torch_save`` writes a
file that is either old or new, never half-written (a run killed during a checkpoint keeps its previous one).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A config dataclass as plain types only (tuples as lists), for JSON and ``torch.load(weights_only=True)``."""

    def plain(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [plain(x) for x in v]
        return v

    return plain(asdict(cfg))


def build_config(cls: type, d: Mapping[str, Any], nested: Mapping[str, type]) -> Any:
    """Inverse of ``config_to_dict``: ``cls(**d)`` with lists back to tuples and the fields named in ``nested``
    (field name -> dataclass, at any depth) built recursively; ValueError for a key ``cls`` does not have."""
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} keys {unknown}")
    kw: dict[str, Any] = {}
    for k, v in d.items():
        if k in nested and isinstance(v, Mapping):
            v = build_config(nested[k], v, nested)
        elif isinstance(v, list):
            v = tuple(v)
        kw[k] = v
    return cls(**kw)


def config_diff(given: Any, stored: Any, prefix: str = "") -> list[str]:
    """Dotted names of the fields where two config dataclasses differ, with both values."""
    out = []
    for f in fields(given):
        x, y = getattr(given, f.name), getattr(stored, f.name)
        if dataclasses.is_dataclass(x) and dataclasses.is_dataclass(y):
            out += config_diff(x, y, f"{prefix}{f.name}.")
        elif x != y:
            out.append(f"{prefix}{f.name} ({y!r} stored, {x!r} given)")
    return out


def atomic_torch_save(obj: object, path: Path) -> None:
    """``torch.save`` to a temporary file beside ``path``, then rename it over ``path``."""
    import torch

    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)
