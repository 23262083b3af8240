"""Policy checkpoints: save, load, the observation normaliser, random initialisation, and one clear line for every
file that cannot be loaded (docs/checkpoints.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from services.high.policy_io import HIGH_SPEC
from services.learning.checkpoint import (
    FORMAT_VERSION,
    OLDEST_VERSION,
    RANDOM_INIT_NOTE,
    CheckpointError,
    ObsNorm,
    invocation,
    load_policy,
    random_policy_checkpoint,
    save_policy,
)
from services.learning.networks import TanhGaussianActor
from services.mid.policy_io import MID_OBS_DIM, MID_OBS_LAYOUT, MID_SPEC

pytestmark = pytest.mark.maths


def _actor(seed: int = 0, obs_dim: int = MID_OBS_DIM, act_dim: int = 12) -> TanhGaussianActor:
    torch.manual_seed(seed)
    return TanhGaussianActor(obs_dim, act_dim, hidden=(64, 32))


def test_round_trip_gives_the_torch_module_outputs(tmp_path: Path) -> None:
    actor = _actor(1)
    path = save_policy(tmp_path / "mid.pt", actor, MID_SPEC, MID_OBS_LAYOUT, command="pytest", seed=1, notes="test")
    policy = load_policy(path, MID_SPEC)
    o = np.random.default_rng(0).normal(size=(5, MID_OBS_DIM)).astype(np.float32)
    expected = np.stack([actor.act(torch.from_numpy(row), deterministic=True).numpy() for row in o]).astype(float)
    assert np.array_equal(policy(o), expected)  # row by row: independent of the batch size
    assert np.array_equal(policy(o[2]), expected[2]) and np.array_equal(policy(o[1:3]), expected[1:3])
    fast = actor.act(torch.from_numpy(o)).numpy()  # one batched product: equal up to float32 rounding
    assert np.allclose(fast, expected, rtol=0, atol=1e-6)
    assert np.array_equal(expected[0], torch.tanh(actor(torch.from_numpy(o[0]))[0]).detach().numpy())
    assert policy.meta["command"] == "pytest" and policy.meta["seed"] == 1 and policy.meta["notes"] == "test"
    assert policy.obs_layout == MID_OBS_LAYOUT and policy.field("z") == slice(34, 36)
    assert np.all(np.abs(load_policy(path, MID_SPEC, deterministic=False)(o)) <= 1.0)


def test_obs_norm_round_trip(tmp_path: Path) -> None:
    actor = _actor(2)
    rng = np.random.default_rng(1)
    mean, std = rng.normal(size=MID_OBS_DIM), rng.uniform(0.5, 2.0, size=MID_OBS_DIM)
    path = save_policy(tmp_path / "n.pt", actor, MID_SPEC, MID_OBS_LAYOUT, obs_norm=ObsNorm(mean, std, clip=3.0))
    o = rng.normal(size=(4, MID_OBS_DIM)).astype(np.float32)
    x = (
        (torch.from_numpy(o) - torch.tensor(mean, dtype=torch.float32)) / torch.tensor(std, dtype=torch.float32)
    ).clamp(-3.0, 3.0)
    assert np.array_equal(load_policy(path, MID_SPEC)(o), np.stack([actor.act(r).numpy() for r in x]).astype(float))


def test_random_init_checkpoint(tmp_path: Path) -> None:
    a = load_policy(random_policy_checkpoint(tmp_path / "a.pt", MID_SPEC, seed=7), MID_SPEC)
    b = load_policy(random_policy_checkpoint(tmp_path / "b.pt", MID_SPEC, seed=7), MID_SPEC)
    c = load_policy(random_policy_checkpoint(tmp_path / "c.pt", MID_SPEC, seed=8), MID_SPEC)
    o = np.random.default_rng(2).normal(size=MID_OBS_DIM)
    assert a.meta["notes"] == RANDOM_INIT_NOTE and a.meta["seed"] == 7
    assert np.array_equal(a(o), b(o)) and not np.array_equal(a(o), c(o))
    high = load_policy(random_policy_checkpoint(tmp_path / "h.pt", HIGH_SPEC, seed=0, n_heights=6), HIGH_SPEC)
    assert high.obs_dim == 34 + 6 + 2 and high.act_dim == 7
    with pytest.raises(ValueError, match="n_heights"):
        random_policy_checkpoint(tmp_path / "h2.pt", HIGH_SPEC)


def test_save_refuses_what_load_would_refuse(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="obs layout does not match"):
        save_policy(tmp_path / "x.pt", _actor(), MID_SPEC, MID_OBS_LAYOUT[:-1])
    with pytest.raises(ValueError, match="needs 36 -> 12"):
        save_policy(tmp_path / "x.pt", _actor(act_dim=7), MID_SPEC, MID_OBS_LAYOUT)
    assert not (tmp_path / "x.pt").exists()


def _ckpt(tmp_path: Path, name: str = "ok.pt", **changes: Any) -> Path:
    """A valid random mid checkpoint, with entries of its dict replaced (None deletes)."""
    path = random_policy_checkpoint(tmp_path / name, MID_SPEC, seed=0, hidden=(16,))
    d = torch.load(path, weights_only=True)
    for k, v in changes.items():
        if v is None:
            del d[k]
        else:
            d[k] = v(d[k]) if callable(v) else v
    torch.save(d, path)
    return path


class _Foo:
    pass


def _nan_weights(sd: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    sd = dict(sd)
    sd["mean.bias"] = torch.full_like(sd["mean.bias"], float("nan"))
    return sd


def _bad_files(tmp: Path) -> dict[str, tuple[Path, str]]:
    """case -> (file, text the one-line message must contain)."""
    (tmp / "text.pt").write_text("not a checkpoint\n")
    (tmp / "empty.pt").write_bytes(b"")
    torch.save({"x": _Foo()}, tmp / "object.pt")
    torch.save([1, 2, 3], tmp / "list.pt")
    high = random_policy_checkpoint(tmp / "high.pt", HIGH_SPEC, seed=0, n_heights=4, hidden=(16,))
    layout = [list(r) for r in MID_OBS_LAYOUT]
    return {
        "missing": (tmp / "nope.pt", "no such checkpoint file"),
        "directory": (tmp, "not a regular file"),
        "text": (tmp / "text.pt", "not a torch checkpoint"),
        "empty": (tmp / "empty.pt", "empty file"),
        "object": (tmp / "object.pt", "other than tensors and plain types"),
        "list": (tmp / "list.pt", "holds a list"),
        "format": (_ckpt(tmp, "f.pt", format="sb3-policy"), "format is 'sb3-policy'"),
        "level": (high, "is a 'high' policy, expected a 'mid' policy"),
        "newer": (_ckpt(tmp, "v2.pt", version=FORMAT_VERSION + 1), "newer than this code reads"),
        "older": (_ckpt(tmp, "v0.pt", version=OLDEST_VERSION - 1), "older than this code reads"),
        "layout_field": (
            _ckpt(tmp, "l1.pt", obs_layout=[*layout[:5], ["omega_max", 1], layout[6]]),
            "field 5 is omega_max:1 in the checkpoint but omega_m:1 in the code",
        ),
        "layout_short": (
            _ckpt(tmp, "l2.pt", obs_layout=layout[:-1], obs_dim=34),
            "field 6 is nothing in the checkpoint but z:2 in the code",
        ),
        "layout_size": (_ckpt(tmp, "l3.pt", obs_layout=[["joint_pos", 12], *layout[1:]]), "joint_pos:12"),
        "obs_dim": (_ckpt(tmp, "d.pt", obs_dim=35), "obs_dim 35 differs"),
        "act_dim": (_ckpt(tmp, "a.pt", act_dim=6), "act_dim 6"),
        "missing_entry": (_ckpt(tmp, "m.pt", meta=None), "missing entries ['meta']"),
        "network": (_ckpt(tmp, "n.pt", network={"type": "Transformer"}), "network type 'Transformer' is unknown"),
        "weights": (
            _ckpt(tmp, "w.pt", state_dict=lambda sd: {k: v[:2] for k, v in sd.items()}),
            "network does not load",
        ),
        "nan_weights": (_ckpt(tmp, "nan.pt", state_dict=_nan_weights), "non-finite weights in mean.bias"),
        "obs_norm": (_ckpt(tmp, "o.pt", obs_norm={"mean": torch.zeros(3), "std": torch.ones(3)}), "obs_norm"),
    }


def test_every_checkpoint_error_is_one_clear_line(tmp_path: Path) -> None:
    for case, (path, needle) in _bad_files(tmp_path).items():
        with pytest.raises(CheckpointError) as info:
            load_policy(path, MID_SPEC)
        msg = str(info.value)
        assert "\n" not in msg and msg.startswith(f"{path}: "), (case, msg)
        assert needle in msg, (case, msg)


def test_recorded_command_drops_the_program_folder() -> None:
    argv = ["some/where/.venv/bin/cns", "train", "high", "--name", "a b"]
    assert invocation(argv) == "cns train high --name 'a b'"
