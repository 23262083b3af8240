"""Leg damage (Fig. 5): a broken leg's joint commands and encoder feedback are fixed at constants.

One place for both runtimes: the in-process runtime applies it to each block's joint targets and to
the proprioception it builds; the sim service applies it to the targets it receives and to the
Proprioception it publishes, switched by ``LegDamage`` messages on ``cns/<robot>/sim/leg_damage``.

By default a broken leg is held folded up, clear of the ground (coxa 0, femur +1.2 rad, tibia
-1.2 rad: the foot 0.07 m above the torso's centre, 0.12 m above the standing feet): the robot has to walk on
five legs, as in the paper's damage experiment. (Until 2026-12-24 the tibia was held at -2.4 rad, which folds
the foot back down to the standing feet's height: the "broken" leg dragged on the ground; docs/broken_leg.md.)
"""

from __future__ import annotations

import numpy as np

from services.constants import JOINTS_PER_LEG, LEG_NAMES, N_JOINTS, N_LEGS

FOLDED_RAD = np.array([0.0, 1.2, -1.2])  # coxa, femur, tibia of a broken leg [rad]


def leg_index(leg: str | int) -> int:
    """0..5 from a leg name (LF, LM, LH, RF, RM, RH) or index; ValueError with the choices otherwise."""
    if isinstance(leg, int) or (isinstance(leg, str) and leg.isdigit()):
        k = int(leg)
        if 0 <= k < N_LEGS:
            return k
    elif leg.upper() in LEG_NAMES:
        return LEG_NAMES.index(leg.upper())
    raise ValueError(f"unknown leg {leg!r}; choose one of {', '.join(LEG_NAMES)}")


class LegDamage:
    """Which legs of N robots are broken and where their joints are held."""

    def __init__(self, n_robots: int) -> None:
        self.broken = np.zeros((n_robots, N_LEGS), dtype=bool)
        self.fixed_rad = np.tile(FOLDED_RAD, (n_robots, N_LEGS, 1))  # (N, 6, 3)

    def set(self, leg: str | int, broken: bool = True, fixed_rad: np.ndarray | None = None, robots=slice(None)) -> None:
        k = leg_index(leg)
        self.broken[robots, k] = broken
        if fixed_rad is not None:
            self.fixed_rad[robots, k] = np.asarray(fixed_rad, dtype=float).reshape(len(JOINTS_PER_LEG))

    @property
    def any(self) -> bool:
        return bool(self.broken.any())

    def _mask(self) -> np.ndarray:
        return np.repeat(self.broken, len(JOINTS_PER_LEG), axis=1)  # (N, 18)

    def targets(self, q_rad: np.ndarray) -> np.ndarray:
        """Joint targets (N, 18) or (N, T, 18) with the broken legs' joints fixed."""
        if not self.any:
            return q_rad
        mask, fixed = self._mask(), self.fixed_rad.reshape(-1, N_JOINTS)
        if q_rad.ndim == 3:
            return np.where(mask[:, None, :], fixed[:, None, :], q_rad)
        return np.where(mask, fixed, q_rad)

    def feedback(self, joint_pos_rad: np.ndarray) -> np.ndarray:
        """Encoder readings (N, 18) with the broken legs' joints reading the fixed constants."""
        return self.targets(joint_pos_rad)
