"""The policy checkpoint of cns: one ``torch.save`` of a dict of tensors and plain types, versioned.

Written by the trainers (``save_policy``), read by the services (``load_policy``); the format is
documented in docs/checkpoints.md. Reading uses ``torch.load(..., weights_only=True)``, so a
checkpoint can hold nothing but tensors, numbers, strings, lists and dicts, and loading one never
runs code.

    {
      "format": "cns-policy",          # FORMAT
      "version": 2,                    # FORMAT_VERSION; version 1 (no "baseline") is read, any other refused
      "level": "mid" | "high" | "student",
      "baseline": None | "noalpha" | "novpath" | "nolpath" | "cpgrl",   # v2: None = the proposed method
      "obs_layout": [[name, size], ...],   # must equal the layout of the current code
      "obs_dim": int, "act_dim": int,
      "network": {"type": "TanhGaussianActor", "hidden": [256, 256], "activation": "relu",
                  "log_std_min": -5.0, "log_std_max": 2.0},   # or "StudentNet" and its sizes (high/student.py)
      "obs_norm": None | {"mean": tensor (obs_dim,), "std": tensor (obs_dim,), "clip": float | None},
      "state_dict": {...},             # TanhGaussianActor weights
      "meta": {"command": str, "seed": int | None, "created": ISO 8601 UTC, "notes": str, ...},
    }

Every way a file can be unusable raises ``CheckpointError`` whose message is one line naming the
file and what is wrong with it (design brief §7, STYLE.md item 10).

The level that reads or writes a checkpoint passes its ``PolicySpec`` (its name, observation layout
and action size: ``services.mid.policy_io.MID_SPEC``, ``services.high.policy_io.HIGH_SPEC``), so this
library imports no level. ``python -m services.tools.checkpoint`` writes plumbing checkpoints and shows
what a file holds.
"""

from __future__ import annotations

import datetime as dt
import os
import pickle
import shlex
import sys
import warnings
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np
import torch

from services.learning.networks import TanhGaussianActor

FORMAT = "cns-policy"
#: Version of the checkpoint format. Bump it when the meaning of a stored field changes (a new
#: network type, a different normalisation, an action whose meaning changes without a layout change);
#: a checkpoint of another version is refused with a message, never reinterpreted.
#: 2 added ``baseline`` (which Fig. 4c baseline a policy belongs to; None = the proposed method).
FORMAT_VERSION = 2
#: Versions this code reads: a version 1 file has no ``baseline`` and is the proposed method's, as it was.
OLDEST_VERSION = 1
Level = Literal["mid", "high", "student"]
LEVELS: tuple[str, ...] = get_args(Level)
#: One row of an observation layout: field name and size (None in the code's layout = any size >= 1,
#: fixed by the checkpoint; the high level's terrain grid).
LayoutRow = tuple[str, int | None]
RANDOM_INIT_NOTE = "random init, not trained"
_REQUIRED = ("level", "obs_layout", "obs_dim", "act_dim", "network", "state_dict", "meta")


class CheckpointError(Exception):
    """A checkpoint file that cannot be used; ``str(e)`` is one line: ``<path>: <what is wrong>``."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = Path(path)
        self.reason = " ".join(str(reason).split())  # one line, whatever the cause said
        super().__init__(f"{self.path}: {self.reason}")


@dataclass(frozen=True)
class PolicySpec:
    """What a level's policy is, as the level's code defines it; checkpoints are written and read against it."""

    level: Level
    """the level's name, stored in the checkpoint's ``level``"""
    obs_layout: tuple[LayoutRow, ...]
    """the observation layout the level's code builds (a None size: any >= 1, fixed by the checkpoint)"""
    act_dim: int
    """action size (12 for mid: a = [μ, ω]; 7 for high: a^h = [δm_p, z])"""
    baseline: str | None = None
    """the Fig. 4c baseline the policy belongs to (docs/baselines.md), None for the proposed method; a checkpoint
    of another baseline is refused, so a policy never drives a CPG or an action layout it was not trained for"""

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise ValueError(f"unknown level {self.level!r}; expected one of {LEVELS}")

    def describe(self) -> str:
        """``'high' policy`` or ``'nolpath' baseline 'high' policy``, for messages."""
        return (
            f"{self.level!r} policy" if self.baseline is None else f"{self.baseline!r} baseline {self.level!r} policy"
        )


@dataclass(frozen=True)
class ObsNorm:
    """Observation normalisation applied before the network: clip((o − mean) / std, ±clip)."""

    mean: np.ndarray
    """(obs_dim,) mean of the observation, in its units"""
    std: np.ndarray
    """(obs_dim,) standard deviation, > 0"""
    clip: float | None = None
    """bound of the normalised observation [-]; None = no clipping"""


def format_layout(layout: Sequence[Sequence[Any]]) -> str:
    """``joint_pos:18 imu_quat:4 ...`` (``?`` for a free size)."""
    return " ".join(f"{n}:{'?' if s is None else s}" for n, s in layout)


def layout_mismatch(stored: Sequence[Sequence[Any]], code: Sequence[LayoutRow]) -> str | None:
    """None if a stored layout fits the code's, else the first difference (one line)."""
    rows = [tuple(r) for r in stored]
    if not all(len(r) == 2 and isinstance(r[0], str) and isinstance(r[1], int) and r[1] >= 1 for r in rows):
        return f"obs_layout is not a list of [name, size >= 1] pairs: {stored!r}"
    for k in range(max(len(rows), len(code))):
        got = rows[k] if k < len(rows) else None
        want = code[k] if k < len(code) else None
        fits = got is not None and want is not None and got[0] == want[0] and (want[1] is None or got[1] == want[1])
        if not fits:
            g = "nothing" if got is None else f"{got[0]}:{got[1]}"
            w = "nothing" if want is None else f"{want[0]}:{'?' if want[1] is None else want[1]}"
            return (
                f"obs layout does not match the code: field {k} is {g} in the checkpoint but {w} in the code "
                f"(checkpoint [{format_layout(rows)}], code [{format_layout(code)}])"
            )
    return None


class Policy:
    """A loaded policy: ``policy(obs)`` maps (obs_dim,) or (N, obs_dim) to (act_dim,) or (N, act_dim).

    The network runs in float32 (as trained); the returned action is float64, each component in
    [-1, 1]. Deterministic (tanh(mean)) unless built with ``deterministic=False``.

    ``batch_invariant`` (default): a batch is evaluated row by row, so a robot's action does not
    depend on how many robots are evaluated with it (float32 matrix products of different batch
    sizes differ in the last bits). The in-process runtime with N robots and a service with one
    robot then give bitwise equal actions (parity test). Trainers that need speed call ``actor``.
    """

    def __init__(
        self,
        actor: TanhGaussianActor,
        level: Level,
        obs_layout: tuple[tuple[str, int], ...],
        obs_norm: ObsNorm | None = None,
        meta: Mapping[str, Any] | None = None,
        path: Path | None = None,
        deterministic: bool = True,
        batch_invariant: bool = True,
    ) -> None:
        self.actor = actor.eval()
        self.batch_invariant = batch_invariant
        self.level = level
        self.baseline: str | None = None
        """the Fig. 4c baseline of the checkpoint (``PolicySpec.baseline``), None for the proposed method"""
        self.obs_layout = obs_layout
        self.obs_dim = actor.obs_dim
        self.act_dim = actor.act_dim
        self.obs_norm = obs_norm
        self.meta: dict[str, Any] = dict(meta or {})
        self.path = path
        self.deterministic = deterministic
        self._mean = None if obs_norm is None else torch.as_tensor(obs_norm.mean, dtype=torch.float32)
        self._std = None if obs_norm is None else torch.as_tensor(obs_norm.std, dtype=torch.float32)

    def field(self, name: str) -> slice:
        """Where a field of ``obs_layout`` sits in the observation vector."""
        k = 0
        for n, size in self.obs_layout:
            if n == name:
                return slice(k, k + size)
            k += size
        raise KeyError(f"no field {name!r} in the obs layout [{format_layout(self.obs_layout)}]")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32)
        if x.shape[-1:] != (self.obs_dim,):
            raise ValueError(f"{self.level} policy expects observations of size {self.obs_dim}, got shape {x.shape}")
        t = torch.from_numpy(np.ascontiguousarray(x))
        if self._mean is not None and self._std is not None:
            t = (t - self._mean) / self._std
            if self.obs_norm is not None and self.obs_norm.clip is not None:
                t = t.clamp(-self.obs_norm.clip, self.obs_norm.clip)
        with torch.inference_mode():
            if t.ndim == 1 or not self.batch_invariant:
                a = self.actor.act(t, deterministic=self.deterministic)
            else:  # one row at a time: float32 GEMM results depend on the batch size (last bits)
                rows = t.reshape(-1, self.obs_dim)
                a = torch.stack([self.actor.act(r, deterministic=self.deterministic) for r in rows])
                a = a.reshape(*t.shape[:-1], self.act_dim)
        return a.numpy().astype(np.float64)


def invocation(argv: Sequence[str] | None = None) -> str:
    """The command line as typed, with the program's folder dropped (``cns train ...``, not ``<folder>/.venv/bin/cns
    train ...``): checkpoints travel, and the path of the machine that made them is noise there."""
    argv = sys.argv if argv is None else argv
    return shlex.join([Path(argv[0]).name, *argv[1:]]) if argv else ""


def _plain_meta(path: Path, meta: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in meta.items():
        if not isinstance(k, str) or not (v is None or isinstance(v, str | int | float | bool | list | dict)):
            raise ValueError(f"{path}: meta[{k!r}] = {v!r} is not a plain type (str, int, float, bool, list, dict)")
        out[k] = v
    return out


def save_policy(
    path: str | Path,
    actor: TanhGaussianActor,
    spec: PolicySpec,
    obs_layout: Sequence[tuple[str, int]],
    *,
    obs_norm: ObsNorm | None = None,
    command: str | None = None,
    seed: int | None = None,
    notes: str = "",
    extra_meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``actor`` as a checkpoint of the level of ``spec`` (atomically: a temporary file, then a rename).

    ``obs_layout`` (the concrete layout, every size filled in) must fit ``spec.obs_layout`` and ``actor``
    its sizes, so that no checkpoint is written that ``load_policy`` would refuse. ``command`` defaults
    to this process's command line.
    """
    path = Path(path)
    why = layout_mismatch([[str(n), int(s)] for n, s in obs_layout], spec.obs_layout)
    if why is not None:
        raise ValueError(f"{path}: {why}")
    obs_dim = sum(int(s) for _, s in obs_layout)
    if (actor.obs_dim, actor.act_dim) != (obs_dim, spec.act_dim):
        raise ValueError(
            f"{path}: actor is {actor.obs_dim} -> {actor.act_dim}, the {spec.level} level needs "
            f"{obs_dim} -> {spec.act_dim}"
        )
    norm = None
    if obs_norm is not None:
        mean = torch.as_tensor(np.asarray(obs_norm.mean, dtype=np.float32).reshape(obs_dim))
        std = torch.as_tensor(np.asarray(obs_norm.std, dtype=np.float32).reshape(obs_dim))
        if not bool(torch.all(std > 0)):
            raise ValueError(f"{path}: obs_norm.std must be > 0")
        norm = {"mean": mean, "std": std, "clip": None if obs_norm.clip is None else float(obs_norm.clip)}
    return write_checkpoint(
        path,
        spec,
        obs_layout,
        actor.network_config(),
        actor.state_dict(),
        obs_norm=norm,
        command=command,
        seed=seed,
        notes=notes,
        extra_meta=extra_meta,
    )


def write_checkpoint(
    path: str | Path,
    spec: PolicySpec,
    obs_layout: Sequence[tuple[str, int]],
    network: Mapping[str, Any],
    state_dict: Mapping[str, torch.Tensor],
    *,
    obs_norm: Mapping[str, Any] | None = None,
    command: str | None = None,
    seed: int | None = None,
    notes: str = "",
    extra_meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write any network of a level as a checkpoint of this format (``network``: its ``type`` and sizes, plain
    types; ``state_dict``: its tensors), atomically. ``obs_layout`` must fit ``spec.obs_layout``."""
    path = Path(path)
    layout: list[list[Any]] = [[str(n), int(s)] for n, s in obs_layout]  # [name, size] rows, as stored
    why = layout_mismatch(layout, spec.obs_layout)
    if why is not None:
        raise ValueError(f"{path}: {why}")
    meta = {
        "command": invocation() if command is None else command,
        "seed": None if seed is None else int(seed),
        "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "notes": notes,
        **_plain_meta(path, extra_meta or {}),
    }
    ckpt = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "level": spec.level,
        "baseline": spec.baseline,
        "obs_layout": layout,
        "obs_dim": sum(s for _, s in layout),
        "act_dim": spec.act_dim,
        "network": dict(network),
        "obs_norm": None if obs_norm is None else dict(obs_norm),
        "state_dict": {k: v.detach().cpu().clone() for k, v in state_dict.items()},
        "meta": meta,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(ckpt, tmp)
    os.replace(tmp, path)
    return path


def _unpickler_detail(message: str) -> str:
    """The cause in torch's long weights-only error text (``WeightsUnpickler error: <cause>``)."""
    _, sep, rest = message.partition("WeightsUnpickler error:")
    text = rest if sep else message
    first = next((line.strip() for line in text.splitlines() if line.strip()), "")
    return first.split(" was not an allowed global")[0] or "unreadable pickle"


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The raw dict of a checkpoint, after the checks that do not depend on the level: the file
    exists, is a torch pickle of plain types, has ``format`` FORMAT and a ``version`` from OLDEST_VERSION to
    FORMAT_VERSION. A version 1 file gets ``baseline`` None (it predates the baselines)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "no such checkpoint file" if not path.exists() else "not a regular file")
    if path.stat().st_size == 0:
        raise CheckpointError(path, "empty file, not a torch checkpoint")
    try:
        with warnings.catch_warnings():  # torch warns about foreign pickle protocols; the error says enough
            warnings.simplefilter("ignore")
            ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        detail = _unpickler_detail(str(e))
        if "global" in detail.lower():
            raise CheckpointError(path, f"holds objects other than tensors and plain types ({detail})") from e
        raise CheckpointError(path, f"not a torch checkpoint file (unpickling failed: {detail})") from e
    except (RuntimeError, EOFError, OSError, ValueError, zipfile.BadZipFile, AttributeError, ImportError) as e:
        first = str(e).splitlines()[0].split(". ")[0] if str(e) else type(e).__name__
        raise CheckpointError(path, f"not a torch checkpoint file ({first})") from e
    if not isinstance(ckpt, dict):
        raise CheckpointError(path, f"holds a {type(ckpt).__name__}, not a cns policy checkpoint dict")
    if ckpt.get("format") != FORMAT:
        raise CheckpointError(path, f"format is {ckpt.get('format')!r}, expected {FORMAT!r} (not a cns policy)")
    version = ckpt.get("version")
    if not (isinstance(version, int) and OLDEST_VERSION <= version <= FORMAT_VERSION):
        if isinstance(version, int) and version > FORMAT_VERSION:
            why = f"format version {version} is newer than this code reads ({FORMAT_VERSION}); update cns"
        elif isinstance(version, int):
            why = f"format version {version} is older than this code reads ({OLDEST_VERSION}); retrain or re-export it"
        else:
            why = f"format version {version!r} is not an integer (this code reads version {FORMAT_VERSION})"
        raise CheckpointError(path, why)
    if version == 1:
        ckpt.setdefault("baseline", None)
    missing = [k for k in (*_REQUIRED, "baseline") if k not in ckpt]
    if missing:
        raise CheckpointError(path, f"missing entries {missing}")
    if not (ckpt["baseline"] is None or isinstance(ckpt["baseline"], str)):
        raise CheckpointError(path, f"baseline {ckpt['baseline']!r} is neither None nor a name")
    return ckpt


def load_policy(path: str | Path, spec: PolicySpec, deterministic: bool = True) -> Policy:
    """The policy of a checkpoint for the level of ``spec``; CheckpointError (one line) if it cannot serve it."""
    level = spec.level
    path = Path(path)
    ckpt = read_checkpoint(path)
    if ckpt["level"] != level:
        raise CheckpointError(path, f"is a {ckpt['level']!r} policy, expected a {level!r} policy")
    if ckpt["baseline"] != spec.baseline:
        stored = PolicySpec(level, spec.obs_layout, spec.act_dim, ckpt["baseline"]).describe()
        what = "the proposed method's" if ckpt["baseline"] is None else "a"
        raise CheckpointError(path, f"is {what} {stored}, expected a {spec.describe()} (docs/baselines.md)")
    why = layout_mismatch(ckpt["obs_layout"], spec.obs_layout)
    if why is not None:
        raise CheckpointError(path, why)
    layout = tuple((str(n), int(s)) for n, s in ckpt["obs_layout"])
    obs_dim = sum(s for _, s in layout)
    if ckpt["obs_dim"] != obs_dim:
        raise CheckpointError(path, f"obs_dim {ckpt['obs_dim']} differs from the sum of obs_layout sizes {obs_dim}")
    if ckpt["act_dim"] != spec.act_dim:
        raise CheckpointError(path, f"act_dim {ckpt['act_dim']}, the {level} level acts with {spec.act_dim}")
    net = ckpt["network"]
    if not isinstance(net, dict) or net.get("type") != TanhGaussianActor.__name__:
        raise CheckpointError(path, f"network type {net.get('type') if isinstance(net, dict) else net!r} is unknown")
    try:
        actor = TanhGaussianActor(
            obs_dim,
            ckpt["act_dim"],
            hidden=tuple(net["hidden"]),
            act=net["activation"],
            log_std_min=net["log_std_min"],
            log_std_max=net["log_std_max"],
        )
        actor.load_state_dict(ckpt["state_dict"], strict=True)
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise CheckpointError(path, f"network does not load: {first}") from e
    bad = [k for k, v in actor.state_dict().items() if not bool(torch.isfinite(v).all())]
    if bad:
        raise CheckpointError(path, f"non-finite weights in {', '.join(bad)}")
    norm = None
    if ckpt.get("obs_norm") is not None:
        n = ckpt["obs_norm"]
        try:
            mean, std = np.asarray(n["mean"], dtype=np.float32), np.asarray(n["std"], dtype=np.float32)
        except (KeyError, TypeError) as e:
            raise CheckpointError(path, f"obs_norm is malformed ({e})") from e
        if mean.shape != (obs_dim,) or std.shape != (obs_dim,) or not np.all(std > 0):
            raise CheckpointError(path, f"obs_norm needs mean and std > 0 of shape ({obs_dim},)")
        norm = ObsNorm(mean, std, n.get("clip"))
    policy = Policy(actor, level, layout, norm, ckpt["meta"], path, deterministic)
    policy.baseline = ckpt["baseline"]
    return policy


def random_policy_checkpoint(
    path: str | Path,
    spec: PolicySpec,
    seed: int = 0,
    *,
    n_heights: int | None = None,
    hidden: Sequence[int] = (256, 256),
) -> Path:
    """Write a randomly initialised (untrained) actor of the level of ``spec``, for plumbing tests and demos.

    ``n_heights``: size of the terrain grid (nx * ny) of a high policy; required for ``high``.
    The meta notes say ``RANDOM_INIT_NOTE``.
    """
    layout = [(n, s) for n, s in spec.obs_layout]
    if any(s is None for _, s in layout):
        if n_heights is None or n_heights < 1:
            raise ValueError(f"a {spec.level} checkpoint needs n_heights >= 1 (nx * ny of the terrain grid)")
        layout = [(n, n_heights if s is None else s) for n, s in layout]
    concrete = [(n, int(s)) for n, s in layout if s is not None]
    gen_state = torch.random.get_rng_state()
    try:
        torch.manual_seed(seed)
        actor = TanhGaussianActor(sum(s for _, s in concrete), spec.act_dim, hidden=hidden)
    finally:
        torch.random.set_rng_state(gen_state)
    return save_policy(path, actor, spec, concrete, seed=seed, notes=RANDOM_INIT_NOTE)
