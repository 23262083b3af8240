"""When a robot counts as fallen: one definition for training, evaluation and the launcher.

The paper does not define a fall. A robot has fallen when its torso tilts more than 60° from
upright, or when the torso lies on its belly, i.e. its centre stays below 2 cm for ``LYING_S``.
The hold time matters: Table 1 allows a body height h of 2 cm, and with the legs out of phase the
torso centre dips below 2 cm for one mid step and walks on (docs/mid_training.md, "Falls end the episode").
"""

from __future__ import annotations

import numpy as np

FALL_UP_Z = 0.5  # torso up-axis z below this: tilted more than 60°
LYING_HEIGHT_M = 0.02  # torso centre below this: belly on the ground (torso half-thickness 1.5 cm)
LYING_S = 0.5  # [s] how long the torso must stay that low to count as a fall


class FallDetector:
    """Per-robot fall state over time; ``update`` with the sim time, torso up-axis z and height."""

    def __init__(self, n_robots: int) -> None:
        self.low_since_s = np.full(n_robots, np.nan)  # sim time the torso went low, NaN if not low
        self.fallen = np.zeros(n_robots, dtype=bool)  # at the last update

    def update(self, time_s: float | np.ndarray, up_z: np.ndarray, torso_z_m: np.ndarray) -> np.ndarray:
        """(N,) fallen now: tilted, or low for at least ``LYING_S``."""
        low = np.asarray(torso_z_m) < LYING_HEIGHT_M
        t = np.broadcast_to(np.asarray(time_s, dtype=float), low.shape)
        self.low_since_s = np.where(low, np.where(np.isnan(self.low_since_s), t, self.low_since_s), np.nan)
        lying = low & (t - np.nan_to_num(self.low_since_s, nan=np.inf) >= LYING_S - 1e-9)
        self.fallen = (np.asarray(up_z) < FALL_UP_Z) | lying
        return self.fallen

    def reset(self, mask: np.ndarray | None = None) -> None:
        idx: slice | np.ndarray = slice(None) if mask is None else np.asarray(mask, dtype=bool)
        self.low_since_s[idx] = np.nan
        self.fallen[idx] = False
