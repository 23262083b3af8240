"""The high level's input and output, for the bus service and the in-process task environment alike.

Methods §3.4: the teacher η(a^h | s, s^e) sees the proprioception s and the environment information s^e
(height samples around the robot and the headings to the two target points) and acts with
a^h = [δm_p, z] ∈ R^7. This module is the one place both are laid out: ``services.high.node`` builds o
from bus messages, ``services.high.env.HighTaskEnv`` from the vectorised runtime, with the same function
(``high_observation_vector``), so a teacher trained in process acts the same on the bus.

High observation, layout v1 (``HIGH_OBS_LAYOUT``; a checkpoint of another layout is refused):

| index     | name           | size    | unit | source                                                      |
|-----------|----------------|---------|------|-------------------------------------------------------------|
| 0:34      | s              | 34      | SI   | as the mid level's s (``PROPRIO_LAYOUT``), clipped alike     |
| 34:34+n   | heights        | n=nx*ny | m    | terrain z − torso z on the yaw-frame grid, x-major           |
| 34+n:36+n | target_heading | 2       | rad  | eq. (13) as angles in the yaw frame, (-π, π], 0 ahead, + left |

n is fixed by the checkpoint (121 for the default 11 x 11 grid of ``scanner.HeightScanConfig``). Heights
are x-major: index i * ny + j is the sample i along x (rearmost first) and j along y (rightmost first), as
``PrivilegedTerrain.heights`` lays them out. Layout v1 carries no roof clearance (``HeightScanner.ceiling``):
a teacher does not see the roofs of alley levels 4–5 (a layout v2 would add them).

Action a^h (``HIGH_ACT_DIM`` = 7): [δm_p (5): δl, δh, δg_p, δg_c, δw_y, each clipped to [-1, 1] and applied
once by eq. (5); z (2): the skill, scaled back onto the unit disk when ‖z‖ > 1 (the actor's tanh gives a
square)]. ‖z‖ goes down the lateral pathway as well and sets ω_m = u(‖z‖) Ω.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from services.cpg.morphology import N_MORPH
from services.learning.checkpoint import PolicySpec
from services.mid.policy_io import clip_proprio
from services.mid.skills import Z_DIM
from services.runtime.observations import PROPRIO_DIM, PROPRIO_LAYOUT
from services.sim.targets import target_headings

if TYPE_CHECKING:  # the high process itself never scans (the sim does): no MuJoCo at its start
    from services.sim.scanner import HeightScanner

N_TARGETS = 2
"""target points whose headings the teacher sees (intermediate, final)"""
#: v1 high observation layout (field, size); heights' size (None) is nx * ny, fixed by the checkpoint.
HIGH_OBS_LAYOUT: tuple[tuple[str, int | None], ...] = (
    *((f.name, f.size) for f in PROPRIO_LAYOUT),
    ("heights", None),
    ("target_heading", N_TARGETS),
)
HIGH_ACT_DIM = N_MORPH + Z_DIM  # a^h = [δm_p (5), z (2)] ∈ R^7
#: What a high checkpoint must be: written and read against it (``save_policy``, ``load_policy``).
HIGH_SPEC = PolicySpec("high", HIGH_OBS_LAYOUT, HIGH_ACT_DIM)


def high_obs_dim(n_heights: int) -> int:
    """Size of o for a grid of ``n_heights`` samples: 34 + n + 2."""
    return PROPRIO_DIM + int(n_heights) + N_TARGETS


def high_observation_vector(s: np.ndarray, heights_m: np.ndarray, target_heading_rad: np.ndarray) -> np.ndarray:
    """o (..., 34 + n + 2) float32 of the v1 layout from s (..., 34) [SI, not yet clipped], heights (..., n) [m]
    x-major and target headings (..., 2) [rad]; s is clipped to the mid level's observation bounds."""
    s = np.asarray(s, dtype=np.float64)
    if s.shape[-1] != PROPRIO_DIM:
        raise ValueError(f"s has {s.shape[-1]} values, expected {PROPRIO_DIM}")
    h = np.asarray(heights_m, dtype=np.float64)
    d = np.asarray(target_heading_rad, dtype=np.float64)
    if d.shape[-1] != N_TARGETS:
        raise ValueError(f"target_heading has {d.shape[-1]} values, expected {N_TARGETS}")
    return np.concatenate([clip_proprio(s), h, d], axis=-1).astype(np.float32)


def privileged_terrain_arrays(
    scanner: HeightScanner, torso_xyz_m: np.ndarray, yaw_rad: np.ndarray, targets_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """s^e of N robots as the sim publishes it (``PrivilegedTerrain``): heights (N, nx * ny) [m], x-major, and
    the headings (N, 2) [rad] of eq. (13) to the two targets as atan2(left, forward) in the yaw frame."""
    xyz = np.atleast_2d(np.asarray(torso_xyz_m, dtype=np.float64))
    yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=np.float64), (xyz.shape[0],))
    scan = scanner.heights(xyz, yaw)  # (N, ny, nx): row along y, column along x
    heights = scan.transpose(0, 2, 1).reshape(xyz.shape[0], -1)  # x-major, as the message lays it out
    d = target_headings(xyz[:, :2], yaw, targets_m)  # (N, 2 targets, (forward, left))
    return heights, np.arctan2(d[..., 1], d[..., 0])


def split_action(action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """a^h (..., 7) -> (δm_p (..., 5), z (..., 2)), as given (not clipped)."""
    a = np.asarray(action, dtype=float)
    if a.shape[-1:] != (HIGH_ACT_DIM,):
        a = a.reshape(HIGH_ACT_DIM)
    return a[..., :N_MORPH], a[..., N_MORPH:]


REST_ACTION = np.zeros(HIGH_ACT_DIM, dtype=np.float32)
"""a^h sent with the rest flag of the lateral pathway at the goal (``LateralCommand.rest``: the cpg stands at its
home stance): δm_p = 0 (shape kept), z = 0 (no displacement, eq. (10)), ‖z‖ = 0 (docs/high.md, "Rest at the goal")"""


def decode_action(action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """a^h (..., 7) -> (δm_p clipped to [-1, 1] (..., 5), z on the unit disk (..., 2), ‖z‖ ∈ [0, 1] (...)).

    ValueError for a non-finite action: it must not reach the levels below.
    """
    delta, z = split_action(action)
    if not (np.all(np.isfinite(delta)) and np.all(np.isfinite(z))):
        raise ValueError(f"non-finite high-level command: delta_m_p {delta}, z {z}")
    d = np.clip(delta, -1.0, 1.0)
    norm = np.hypot(z[..., 0], z[..., 1])
    zz = z / np.maximum(norm, 1.0)[..., None]  # eq. (10): z lives in the unit disk
    return d, zz, np.minimum(norm, 1.0)
