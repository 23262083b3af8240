"""Analytic inverse and forward kinematics of the 3-DOF legs (coxa yaw, femur pitch, tibia pitch).

Positions are foot-centre positions in torso axes relative to each leg's coxa mount [m], shape
(..., 6, 3); joint angles are (..., 6, 3) [rad] in (coxa, femur, tibia) order, the convention of
services/robot/assets/hexapod.xml:
- coxa q0 rotates about torso z, 0 along the mount direction ψ_k (positive counter-clockwise);
- femur q1 and tibia q2 pitch in the leg's vertical plane, positive = up; q2 is relative to the
  femur, and the knee-up branch (q2 <= 0) is the one taken.

Unreachable targets are clamped: onto the reachable annulus |l2 - l3| <= d <= l2 + l3 (scaled
along the femur-to-target ray) and then to the joint ranges. ``ik`` also returns which targets
were reachable.
"""

from __future__ import annotations

import numpy as np

from services.robot.geometry import LegGeometry

_REACH_MARGIN = 1e-6  # [m] keeps acos away from ±1


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def fk(q: np.ndarray, geo: LegGeometry) -> np.ndarray:
    """Foot positions relative to the coxa mounts, torso axes [m], from joint angles (..., 6, 3)."""
    q0, q1, q2 = q[..., 0], q[..., 1], q[..., 2]
    radial = geo.femur_m * np.cos(q1) + geo.tibia_m * np.cos(q1 + q2)
    up = geo.femur_m * np.sin(q1) + geo.tibia_m * np.sin(q1 + q2)
    rho = geo.coxa_m + radial
    yaw = geo.mount_yaw_rad + q0
    return np.stack([rho * np.cos(yaw), rho * np.sin(yaw), up], axis=-1)


def ik(p: np.ndarray, geo: LegGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (..., 6, 3) for foot targets p (..., 6, 3), and a reachable mask (..., 6)."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    q0 = _wrap(np.arctan2(y, x) - geo.mount_yaw_rad)
    u = np.hypot(x, y) - geo.coxa_m  # horizontal distance femur joint -> foot
    d = np.hypot(u, z)
    d_min = abs(geo.femur_m - geo.tibia_m) + _REACH_MARGIN
    d_max = geo.femur_m + geo.tibia_m - _REACH_MARGIN
    d_safe = np.where(d > 0.0, d, 1.0)
    d_clamped = np.clip(d, d_min, d_max)
    reachable = (d >= d_min) & (d <= d_max)
    u = np.where(d > 0.0, u * d_clamped / d_safe, d_min)
    z = np.where(d > 0.0, z * d_clamped / d_safe, 0.0)
    l2, l3 = geo.femur_m, geo.tibia_m
    cos_q2 = (d_clamped**2 - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)
    q2 = -np.arccos(np.clip(cos_q2, -1.0, 1.0))  # knee-up branch
    q1 = np.arctan2(z, u) - np.arctan2(l3 * np.sin(q2), l2 + l3 * np.cos(q2))
    q = np.stack([q0, q1, q2], axis=-1)
    q_clamped = np.clip(q, geo.joint_low_rad, geo.joint_high_rad)
    reachable = reachable & np.all(q_clamped == q, axis=-1)
    return q_clamped, reachable
