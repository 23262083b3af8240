"""Config dataclasses as plain dicts, and safe saving, for the trainers' run folders (``learning/run_dir.py``).

Typed, frozen config dataclasses (STYLE.md item 5) go to and come from plain dicts (config.json, the train
state, a policy's meta) with ``config_to_dict`` / ``build_config``, where an unknown key is an error; a resumed
run compares its config with the stored one field by field (``config_diff``); ``set_dotted`` sets a nested
field (``"lsd.sac.hidden"``); ``atomic_torch_save`` writes a file that is either old or new, never
half-written (a run killed during a checkpoint keeps its previous one); ``check_budget`` holds the checks of a
run's budget and bookkeeping fields that every trainer config shares.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from dataclasses import asdict, fields, replace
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


def set_dotted(cfg: Any, dotted: str, value: Any) -> Any:
    """A copy of ``cfg`` with the nested field ``dotted`` (``"a.b.c"``) set to ``value`` (``dataclasses.replace``)."""
    head, _, rest = dotted.partition(".")
    if not rest:
        return replace(cfg, **{head: value})
    return replace(cfg, **{head: set_dotted(getattr(cfg, head), rest, value)})


def atomic_torch_save(obj: object, path: Path) -> None:
    """``torch.save`` to a temporary file beside ``path``, then rename it over ``path``."""
    import torch

    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def check_budget(cfg: Any, budget: str, log_every: str) -> None:
    """ValueError unless the fields named ``budget`` (transitions) and ``log_every`` and ``stats_window_episodes``
    are >= 1, ``torch_threads`` >= 1, ``checkpoint_every_s`` > 0, ``max_wall_s`` >= 0, and a ``resume`` has a
    ``name``: the bookkeeping checks every trainer's run config shares."""
    if getattr(cfg, budget) < 1 or getattr(cfg, log_every) < 1 or cfg.stats_window_episodes < 1:
        raise ValueError(f"{budget}, {log_every} and stats_window_episodes must be >= 1")
    if cfg.torch_threads < 1 or cfg.checkpoint_every_s <= 0 or cfg.max_wall_s < 0:
        raise ValueError("torch_threads >= 1, checkpoint_every_s > 0 and max_wall_s >= 0 required")
    if cfg.resume and not cfg.name:
        raise ValueError("--resume needs the --name of the run to continue")
