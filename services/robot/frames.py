"""Frames of the robot's torso: the yaw of a free-joint orientation."""

from __future__ import annotations

import numpy as np


def yaw_from_quat(quat_wxyz: np.ndarray) -> np.ndarray:
    """Yaw [rad] (ZYX convention) of orientations (..., 4) given as w, x, y, z (MuJoCo's free-joint order)."""
    w, x, y, z = (quat_wxyz[..., k] for k in range(4))
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
