"""The depth-image student of the high level (Methods, second stage; eq. (19)–(20)).

The student sees what a robot without privileged information has: the head camera's noisy depth image and the
proprioception s. From them it predicts the teacher's privileged inputs — the height samples ĥ near the robot
and the headings d̂ to the two targets, as unit vectors so that eq. (19)'s ‖d − d̂‖ < 0.6 compares vectors — and
the action â^h = [δm_p, z] from s, ĥ and the headings.

Input, ``StudentNet.forward``:

| name  | shape          | unit | what                                                                   |
|-------|----------------|------|------------------------------------------------------------------------|
| depth | (N, H, W)      | m    | z-depth of the head camera (``CameraConfig``: 64 x 64, 0.05–3 m), noisy |
| s     | (N, 34)        | SI   | proprioception (``PROPRIO_LAYOUT``: joints, IMU, m_p, ω_m), clipped      |
| memory | (N, 5)        | -    | ``HeadingMemory``: the last decision's d̂ in today's yaw frame, a flag   |

Output ``StudentOut``: ĥ (N, n) [m] in the teacher's x-major grid order, d̂ (N, 2, 2) unit vectors (forward,
left) in the yaw frame, â^h (N, 7) in [-1, 1].

Network (the paper's Supplementary, with its sizes, is not available; chosen for a 2-core CPU): a 4-layer
strided CNN (64 → 4 px) gives a 128-d image code; with the normalised s an MLP trunk (256, 256) gives the
features that two linear heads read (ĥ, d̂); the action head is an MLP (256, 256) over [s, ĥ, d_mix] with a
tanh output, so the action sees the predictions the teacher would have seen as observations.

Heading memory (``StudentNetConfig.heading_memory``; docs/student.md, "Heading memory"): a target out of the
camera's 60° — beside the robot on the final approach, or behind it after a near miss — cannot be seen, and a
student that reads only the image of now loses it (measured on student-v6, docs/student.md). The trunk also reads
the student's own d̂ of the previous decision, turned by the yaw change since (the IMU quaternion of s), and a flag
that is 0 at an episode's first decision; ``StudentPilot`` keeps it per robot for evaluation and the service alike.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from services.high.policy_io import HIGH_ACT_DIM
from services.learning import runs
from services.learning.checkpoint import (
    CheckpointError,
    PolicySpec,
    layout_mismatch,
    read_checkpoint,
    write_checkpoint,
)
from services.learning.networks import mlp
from services.robot.frames import yaw_from_quat
from services.runtime.observations import PROPRIO, PROPRIO_LAYOUT

HEADING_TOLERANCE = 0.6
"""eq. (19): the student's own heading d̂ replaces the true d in its action input where ‖d − d̂‖ < 0.6"""
N_TARGETS = 2
"""targets whose headings are predicted (intermediate, final)"""
MEMORY_DIM = 2 * N_TARGETS + 1
"""``HeadingMemory.inputs``: the last d̂ (2 unit vectors) in the current yaw frame and a valid flag"""


@dataclass(frozen=True)
class StudentNetConfig:
    """Sizes of the student's network."""

    image_hw: tuple[int, int] = (64, 64)
    """depth image height, width [px] (the camera's)"""
    max_range_m: float = 3.0
    """the camera's far range [m]: depth d enters the CNN as 1 − d / max_range (near = 1, nothing = 0)"""
    n_heights: int = 121
    """height samples to predict (the teachers' 11 x 11 grid)"""
    proprio_dim: int = 34
    """size of s"""
    act_dim: int = 7
    """size of a^h"""
    channels: tuple[int, ...] = (16, 32, 32, 32)
    """output channels of the strided convolutions (stride 2 each)"""
    image_code: int = 128
    """size of the image code"""
    trunk: tuple[int, ...] = (256, 256)
    """hidden sizes of the trunk over [image code, s]"""
    actor: tuple[int, ...] = (256, 256)
    """hidden sizes of the action head over [s, ĥ, d_mix]"""
    heading_memory: bool = False
    """the trunk also reads ``HeadingMemory.inputs`` (module docstring; tried in student-v7); checkpoints from
    before it have none"""

    def __post_init__(self) -> None:
        h, w = self.image_hw
        k = 2 ** len(self.channels)
        if h % k or w % k:
            raise ValueError(f"image {h} x {w} must be divisible by 2^{len(self.channels)} = {k}")
        if self.max_range_m <= 0.0:
            raise ValueError(f"max_range_m must be > 0, got {self.max_range_m}")


@dataclass(frozen=True)
class StudentOut:
    """What the student predicts for N robots (tensors)."""

    heights_m: torch.Tensor
    """ĥ (N, n) [m]"""
    headings: torch.Tensor
    """d̂ (N, 2, 2) unit vectors (forward, left), yaw frame"""
    action: torch.Tensor
    """â^h (N, 7) in [-1, 1]"""


def headings_to_vectors(angle_rad: np.ndarray | torch.Tensor) -> torch.Tensor:
    """Heading angles (..., 2) [rad] (atan2(left, forward), the teacher's observation) -> unit vectors (..., 2, 2)."""
    a = torch.as_tensor(angle_rad, dtype=torch.float32)
    return torch.stack([torch.cos(a), torch.sin(a)], dim=-1)


def vectors_to_headings(d: torch.Tensor) -> torch.Tensor:
    """Unit vectors (..., 2, 2) -> heading angles (..., 2) [rad] in (-π, π]."""
    return torch.atan2(d[..., 1], d[..., 0])


def mix_headings(d_true: torch.Tensor, d_hat: torch.Tensor, tol: float = HEADING_TOLERANCE) -> torch.Tensor:
    """eq. (19): per target, the student's d̂ where ‖d − d̂‖ < tol, else the true d; both (..., 2, 2)."""
    close = torch.linalg.vector_norm(d_true - d_hat, dim=-1, keepdim=True) < tol
    return torch.where(close, d_hat, d_true)


class StudentNet(nn.Module):
    """Depth image + s -> (ĥ, d̂, â^h); see the module docstring."""

    def __init__(self, cfg: StudentNetConfig = StudentNetConfig()) -> None:
        super().__init__()
        self.cfg = cfg
        layers: list[nn.Module] = []
        c_in = 1
        for c in cfg.channels:
            layers += [nn.Conv2d(c_in, c, kernel_size=3, stride=2, padding=1), nn.ELU()]
            c_in = c
        h, w = cfg.image_hw
        k = 2 ** len(cfg.channels)
        layers += [nn.Flatten(), nn.Linear(c_in * (h // k) * (w // k), cfg.image_code), nn.ELU()]
        self.encoder = nn.Sequential(*layers)
        n_in = cfg.image_code + cfg.proprio_dim + (MEMORY_DIM if cfg.heading_memory else 0)
        self.trunk = mlp(n_in, cfg.trunk[-1], cfg.trunk[:-1], act="elu", output_act="elu")
        self.height_head = nn.Linear(cfg.trunk[-1], cfg.n_heights)
        self.heading_head = nn.Linear(cfg.trunk[-1], 2 * N_TARGETS)
        self.actor = mlp(cfg.proprio_dim + cfg.n_heights + 2 * N_TARGETS, cfg.act_dim, cfg.actor, act="elu")
        # normalisation of s, set from data by the trainer (``set_proprio_norm``) and saved with the weights
        self.s_mean: torch.Tensor
        self.s_std: torch.Tensor
        self.register_buffer("s_mean", torch.zeros(cfg.proprio_dim))
        self.register_buffer("s_std", torch.ones(cfg.proprio_dim))

    def set_proprio_norm(self, mean: np.ndarray, std: np.ndarray) -> None:
        """Fix the normalisation of s: (s − mean) / std, std floored at 1e-3."""
        self.s_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.s_std.copy_(torch.as_tensor(np.maximum(std, 1e-3), dtype=torch.float32))

    def features(
        self, depth_m: torch.Tensor, s: torch.Tensor, memory: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(features, normalised s, d̂) of a batch; d̂ as unit vectors (N, 2, 2); ``memory`` (N, 5) is required
        with ``heading_memory`` and refused without."""
        if (memory is None) == self.cfg.heading_memory:
            raise ValueError("this student reads a heading memory" if memory is None else "this student has no memory")
        x = (1.0 - depth_m / self.cfg.max_range_m).clamp(0.0, 1.0).unsqueeze(1)
        s_n = self.normalise(s)
        parts = [self.encoder(x), s_n] if memory is None else [self.encoder(x), s_n, memory]
        f = self.trunk(torch.cat(parts, dim=-1))
        d = self.heading_head(f).reshape(-1, N_TARGETS, 2)
        d = d / torch.linalg.vector_norm(d, dim=-1, keepdim=True).clamp_min(1e-6)
        return f, s_n, d

    def normalise(self, s: torch.Tensor) -> torch.Tensor:
        """(s − mean) / std, clipped to ±10."""
        return ((s - self.s_mean) / self.s_std).clamp(-10.0, 10.0)

    def act(self, s_n: torch.Tensor, heights_m: torch.Tensor, d: torch.Tensor) -> torch.Tensor:
        """â^h (N, 7) in [-1, 1] of the action head from normalised s, heights (N, n) [m] and headings (N, 2, 2)."""
        return torch.tanh(self.actor(torch.cat([s_n, heights_m, d.reshape(-1, 2 * N_TARGETS)], dim=-1)))

    def forward(
        self,
        depth_m: torch.Tensor,
        s: torch.Tensor,
        d_true: torch.Tensor | None = None,
        detach_heights: bool = False,
        memory: torch.Tensor | None = None,
    ) -> StudentOut:
        """ĥ, d̂ and â^h; with ``d_true`` (N, 2, 2) the action reads eq. (19)'s mix (training, DAgger rollouts),
        without it the student's own d̂ (deployment: no privileged heading). ``detach_heights``: the action head
        reads ĥ without passing its gradient back, so that only the height term trains ĥ (training only; the
        output is the same). ``memory``: ``HeadingMemory.inputs`` (N, 5), for a student with ``heading_memory``."""
        f, s_n, d_hat = self.features(depth_m, s, memory)
        heights = self.height_head(f)
        d_in = d_hat.detach() if d_true is None else mix_headings(d_true, d_hat.detach())
        return StudentOut(heights, d_hat, self.act(s_n, heights.detach() if detach_heights else heights, d_in))


@dataclass(frozen=True)
class LossWeights:
    """Weights of the terms of the student's loss."""

    action: float = 1.0
    """‖â − a_teacher‖² of eq. (20)"""
    heading: float = 1.0
    """‖d̂ − d‖² of eq. (20)"""
    heights: float = 1.0
    """mean squared error of ĥ [m²] (the text's height prediction; not in eq. (20), documented)"""


def student_loss(
    out: StudentOut, a_teacher: torch.Tensor, d_true: torch.Tensor, heights_m: torch.Tensor, w: LossWeights
) -> tuple[torch.Tensor, dict[str, float]]:
    """eq. (20) + the height term: batch means; returns (loss, terms as floats)."""
    la = ((out.action - a_teacher) ** 2).sum(-1).mean()
    ld = ((out.headings - d_true) ** 2).sum((-1, -2)).mean()
    lh = ((out.heights_m - heights_m) ** 2).mean()
    loss = w.action * la + w.heading * ld + w.heights * lh
    return loss, {
        "loss_action": la.detach().item(),
        "loss_heading": ld.detach().item(),
        "loss_heights": lh.detach().item(),
    }


def heading_miss_rate(d_hat: torch.Tensor, d_true: torch.Tensor, tol: float = HEADING_TOLERANCE) -> float:
    """Share of (robot, target) pairs whose d̂ (..., 2, 2) is outside eq. (19)'s tolerance of d."""
    return float((torch.linalg.vector_norm(d_hat - d_true, dim=-1) >= tol).float().mean())


def student_action(
    net: StudentNet,
    depth_m: np.ndarray,
    s: np.ndarray,
    d_true_rad: np.ndarray | None = None,
    memory: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """â^h (N, 7) float64 and d̂ (N, 2) [rad] of N robots, no gradient; ``d_true_rad`` (N, 2) mixes by eq. (19);
    ``memory`` (N, 5): ``HeadingMemory.inputs`` for a student with one (``StudentPilot`` keeps it)."""
    with torch.inference_mode():
        d = None if d_true_rad is None else headings_to_vectors(d_true_rad)
        mem = None if memory is None else torch.as_tensor(memory, dtype=torch.float32)
        out = net(torch.as_tensor(depth_m, dtype=torch.float32), torch.as_tensor(s, dtype=torch.float32), d, memory=mem)
    return out.action.numpy().astype(np.float64), vectors_to_headings(out.headings).numpy().astype(np.float64)


def _yaw_rad(s: np.ndarray) -> np.ndarray:
    """Yaw [rad] of the IMU quaternion of s (N, 34)."""
    return yaw_from_quat(np.asarray(s[:, PROPRIO["imu_quat"]], np.float64))


def _rotate(v: np.ndarray, angle_rad: np.ndarray) -> np.ndarray:
    """Vectors v (N, K, 2) turned by angle (N,) [rad], counter-clockwise."""
    c, s = np.cos(angle_rad)[:, None], np.sin(angle_rad)[:, None]
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


class HeadingMemory:
    """Each robot's last d̂, kept in the world frame (turned by the yaw of its decision, from the IMU quaternion of
    s) and handed back in the yaw frame of now: what the student saw a decision ago, with no privileged input."""

    def __init__(self, n_robots: int) -> None:
        self.world = np.zeros((n_robots, N_TARGETS, 2), np.float64)
        self.valid = np.zeros(n_robots, dtype=bool)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the robots of ``mask`` (N,) bool (all without): a new episode."""
        m = slice(None) if mask is None else mask
        self.world[m] = 0.0
        self.valid[m] = False

    def inputs(self, s: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(len(rows), 5) float32: the last d̂ of robots ``rows`` turned into the yaw frame of their s (len(rows), 34)
        now (zeros where there is none), and 1 where there is one."""
        valid = self.valid[rows]
        d = _rotate(self.world[rows], -_yaw_rad(s)) * valid[:, None, None]
        return np.concatenate([d.reshape(len(rows), -1), valid[:, None]], axis=1).astype(np.float32)

    def update(self, s: np.ndarray, d_hat_rad: np.ndarray, rows: np.ndarray) -> None:
        """Remember d̂ (len(rows), 2) [rad] of robots ``rows``, decided with s (len(rows), 34)."""
        self.world[rows] = _rotate(np.stack([np.cos(d_hat_rad), np.sin(d_hat_rad)], axis=-1), _yaw_rad(s))
        self.valid[rows] = True


class StudentPilot:
    """A student and the state it keeps across decisions (``HeadingMemory``) for N robots: what evaluation, the
    unknown worlds and the high service call every decision."""

    def __init__(self, net: StudentNet, n_robots: int) -> None:
        self.net = net
        self.memory = HeadingMemory(n_robots) if net.cfg.heading_memory else None

    def reset(self, mask: np.ndarray | None = None) -> None:
        """New episodes for the robots of ``mask`` (all without)."""
        if self.memory is not None:
            self.memory.reset(mask)

    def __call__(
        self, depth_m: np.ndarray, s: np.ndarray, rows: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """â^h (len(rows), 7) and d̂ (len(rows), 2) [rad] of robots ``rows`` (all without) from their images and s;
        their memory moves on."""
        rows = np.arange(len(s)) if rows is None else np.asarray(rows)
        mem = None if self.memory is None else self.memory.inputs(s, rows)
        action, d_hat = student_action(self.net, depth_m, s, memory=mem)
        if self.memory is not None:
            self.memory.update(s, d_hat, rows)
        return action, d_hat


def parameter_count(modules: Sequence[nn.Module]) -> int:
    """Number of parameters of the modules together."""
    return sum(p.numel() for m in modules for p in m.parameters())


# -- checkpoint ---------------------------------------------------------------------------------------------------
def student_spec(image_hw: tuple[int, int]) -> PolicySpec:
    """The student's ``PolicySpec``: level "student", inputs [depth (H·W), s (34)], action a^h (7)."""
    layout = (("depth", image_hw[0] * image_hw[1]), *((f.name, f.size) for f in PROPRIO_LAYOUT))
    return PolicySpec("student", layout, HIGH_ACT_DIM)


def save_student(
    path: str | Path,
    net: StudentNet,
    *,
    command: str | None = None,
    seed: int | None = None,
    notes: str = "",
    extra_meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write the student in the versioned checkpoint format (network type "StudentNet" with its sizes)."""
    spec = student_spec(net.cfg.image_hw)
    layout = [(n, int(s)) for n, s in spec.obs_layout if s is not None]
    network = {"type": StudentNet.__name__, **runs.config_to_dict(net.cfg)}
    return write_checkpoint(
        path, spec, layout, network, net.state_dict(), command=command, seed=seed, notes=notes, extra_meta=extra_meta
    )


def to_channels_last(net: StudentNet) -> StudentNet:
    """``net`` with its convolutions' weights in channels-last memory (``StudentAlgoConfig.channels_last``)."""
    # torch's stubs of Module.to lack memory_format, which it takes (and applies to the 4-d tensors only)
    return net.to(memory_format=torch.channels_last)  # type: ignore[call-overload]


def load_student(path: str | Path) -> tuple[StudentNet, dict[str, Any]]:
    """The student network (eval mode) and the meta of a checkpoint; CheckpointError (one line) if it cannot serve."""
    path = Path(path)
    ckpt = read_checkpoint(path)
    if ckpt["level"] != "student":
        raise CheckpointError(path, f"is a {ckpt['level']!r} policy, expected a 'student' policy")
    net_cfg = ckpt["network"]
    if not isinstance(net_cfg, dict) or net_cfg.get("type") != StudentNet.__name__:
        raise CheckpointError(path, f"network type {net_cfg.get('type') if isinstance(net_cfg, dict) else net_cfg!r}")
    try:
        cfg = runs.build_config(StudentNetConfig, {k: v for k, v in net_cfg.items() if k != "type"}, {})
        why = layout_mismatch(ckpt["obs_layout"], student_spec(cfg.image_hw).obs_layout)
        if why is not None:
            raise CheckpointError(path, why)
        net = StudentNet(cfg)
        net.load_state_dict(ckpt["state_dict"], strict=True)
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise CheckpointError(path, f"network does not load: {first}") from e
    return net.eval(), dict(ckpt["meta"])
