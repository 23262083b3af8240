"""The two targets of an episode, the headings to them (eq. (13)), and how an episode ends: success, fall, time-up.

Targets: an intermediate one just past the obstacle and a final one further on, drawn uniformly in the ranges
of ``TargetRange``. The teacher sees the headings of eq. (13) to both, in its yaw frame (``target_headings``).
An episode succeeds when the torso comes within ``SUCCESS_RADIUS_M`` of the final target before ``EPISODE_S``;
``progress`` measures how far a robot got (the curriculum of ``services.high.curriculum`` reads it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EPISODE_S = 60.0
"""episode length [s] (Fig. 4c: 60 s runs)"""
SUCCESS_RADIUS_M = 0.20
"""success: the torso centre within this horizontal distance of the final target [m]"""
FELL_IN_Z_M = -0.05
"""a torso centre below this height [m] is in a pit (or off the edge of the course)"""
TIPPED_UP_Z = 0.5
"""a torso whose up axis has a world z below this (tilted over 60°) has fallen (as VecRuntime.fallen)"""


@dataclass(frozen=True)
class TargetRange:
    """Where the two targets of an episode are drawn (uniformly), relative to the end of the obstacle."""

    intermediate_dx_m: tuple[float, float] = (0.25, 0.45)
    """intermediate target: x past the obstacle's end [m]"""
    intermediate_half_width_m: float | None = None
    """intermediate target: |y| at most this [m]; None: the terrain's ``target_half_width_m`` (0.20 m, alley 0.05 m)"""
    final_dx_m: tuple[float, float] = (0.90, 1.30)
    """final target: x past the obstacle's end [m]"""
    final_half_width_m: float = 0.40
    """final target: |y| at most this [m]"""


TARGETS = TargetRange()
"""the ranges of training and evaluation"""
ON_AXIS = TargetRange(intermediate_half_width_m=0.0, final_half_width_m=0.0)
"""both targets on the course axis y = 0: for the CPG alone, which cannot steer"""


def draw_targets(
    rng: np.random.Generator,
    obstacle_end_x_m: np.ndarray,
    intermediate_half_width_m: np.ndarray,
    lane_y_m: np.ndarray | float = 0.0,
    ranges: TargetRange = TARGETS,
) -> np.ndarray:
    """Targets (N, 2, 2) world xy [m]: [:, 0] intermediate, [:, 1] final, for N courses.

    ``obstacle_end_x_m`` (N,) and ``intermediate_half_width_m`` (N,) come from the courses, ``lane_y_m`` is
    the y of each course's axis. Draw order per call: intermediate dx, intermediate dy, final dx, final dy.
    """
    end = np.atleast_1d(np.asarray(obstacle_end_x_m, dtype=np.float64))
    n = end.shape[0]
    wi = np.broadcast_to(
        np.asarray(
            intermediate_half_width_m if ranges.intermediate_half_width_m is None else ranges.intermediate_half_width_m,
            dtype=np.float64,
        ),
        (n,),
    )
    y0 = np.broadcast_to(np.asarray(lane_y_m, dtype=np.float64), (n,))
    u = rng.uniform(size=(4, n))
    out = np.empty((n, 2, 2))
    out[:, 0, 0] = end + ranges.intermediate_dx_m[0] + u[0] * np.diff(ranges.intermediate_dx_m)[0]
    out[:, 0, 1] = y0 + (2.0 * u[1] - 1.0) * wi
    out[:, 1, 0] = end + ranges.final_dx_m[0] + u[2] * np.diff(ranges.final_dx_m)[0]
    out[:, 1, 1] = y0 + (2.0 * u[3] - 1.0) * ranges.final_half_width_m
    return out


def target_headings(xy_m: np.ndarray, yaw_rad: np.ndarray, targets_m: np.ndarray) -> np.ndarray:
    """Eq. (13) d = (g - x) / |g - x| to both targets, rotated into each robot's yaw frame: (N, 2, 2).

    ``xy_m`` (N, 2) torso positions and ``yaw_rad`` (N,) world yaws, ``targets_m`` (N, 2, 2) world xy.
    [n, k] = (forward, left) components of the unit vector to target k (0 intermediate, 1 final); a robot
    standing on a target gets (0, 0) for it.
    """
    xy = np.atleast_2d(np.asarray(xy_m, dtype=np.float64))
    g = np.asarray(targets_m, dtype=np.float64).reshape(xy.shape[0], 2, 2)
    d = g - xy[:, None, :]
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    d = np.where(norm > 1e-9, d / np.maximum(norm, 1e-9), 0.0)
    c, s = np.cos(yaw_rad)[:, None], np.sin(yaw_rad)[:, None]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def target_distances(xy_m: np.ndarray, targets_m: np.ndarray) -> np.ndarray:
    """Horizontal distances (N, 2) [m] from the torsos to the intermediate and the final target."""
    xy = np.atleast_2d(np.asarray(xy_m, dtype=np.float64))
    return np.linalg.norm(np.asarray(targets_m, dtype=np.float64).reshape(-1, 2, 2) - xy[:, None, :], axis=-1)


def progress(start_xy_m: np.ndarray, xy_m: np.ndarray, targets_m: np.ndarray) -> np.ndarray:
    """How far along the way to the final target (N,): 1 - d(now) / d(start), 0 at the start, 1 on the target.

    Negative when the robot is further from the final target than where it started.
    """
    d0 = target_distances(start_xy_m, targets_m)[:, 1]
    return 1.0 - target_distances(xy_m, targets_m)[:, 1] / np.maximum(d0, 1e-9)


def reached_final(xy_m: np.ndarray, targets_m: np.ndarray, radius_m: float = SUCCESS_RADIUS_M) -> np.ndarray:
    """(N,) the torso is within ``radius_m`` of the final target."""
    return target_distances(xy_m, targets_m)[:, 1] <= radius_m


def fallen(torso_xyz_m: np.ndarray, torso_quat_wxyz: np.ndarray) -> np.ndarray:
    """(N,) tipped over (up axis below ``TIPPED_UP_Z``) or in a pit (torso below ``FELL_IN_Z_M``)."""
    q = np.atleast_2d(np.asarray(torso_quat_wxyz, dtype=np.float64))
    x, y = q[:, 1], q[:, 2]
    up_z = 1.0 - 2.0 * (x * x + y * y)
    return (up_z < TIPPED_UP_Z) | (np.atleast_2d(torso_xyz_m)[:, 2] < FELL_IN_Z_M)


@dataclass(frozen=True)
class Outcome:
    """What ``episode_outcome`` decides for N robots at one instant."""

    done: np.ndarray
    """(N,) the episode is over: success, fall, or time up"""
    success: np.ndarray
    """(N,) reached the final target before ``EPISODE_S``"""
    fell: np.ndarray
    """(N,) tipped over or fell into a pit"""
    progress: np.ndarray
    """(N,) ``progress`` towards the final target"""


def episode_outcome(
    time_s: np.ndarray | float,
    start_xy_m: np.ndarray,
    torso_xyz_m: np.ndarray,
    torso_quat_wxyz: np.ndarray,
    targets_m: np.ndarray,
    episode_s: float = EPISODE_S,
) -> Outcome:
    """Success, fall, time-out and progress of N robots (vectorised)."""
    xyz = np.atleast_2d(np.asarray(torso_xyz_m, dtype=np.float64))
    t = np.broadcast_to(np.asarray(time_s, dtype=np.float64), (xyz.shape[0],))
    success = reached_final(xyz[:, :2], targets_m) & (t <= episode_s)
    fell = fallen(xyz, torso_quat_wxyz) & ~success
    done = success | fell | (t >= episode_s)
    return Outcome(done, success, fell, progress(start_xy_m, xyz[:, :2], targets_m))
