"""Kinematic constants of the six legs (coxa yaw, femur pitch, tibia pitch), read from the MJCF by
``services.robot.model.leg_geometry``; the IK of ``services.cpg.ik`` and eq. (4)'s L use them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LegGeometry:
    """Kinematic constants of the six legs, read from the MJCF by ``services.robot.model``."""

    coxa_m: float  # l_1, coxa joint to femur joint
    femur_m: float  # l_2, femur joint to tibia joint
    tibia_m: float  # l_3, tibia joint to foot centre
    mount_xyz_m: np.ndarray  # (6, 3) coxa joint positions in the torso frame
    mount_yaw_rad: np.ndarray  # (6,) ψ_k, direction of each coxa at q0 = 0
    joint_low_rad: np.ndarray  # (6, 3)
    joint_high_rad: np.ndarray  # (6, 3)

    @property
    def femur_reach_m(self) -> float:
        """L = l_1 + l_2 of eq. (4)."""
        return self.coxa_m + self.femur_m
