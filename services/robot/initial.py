"""The start pose: the MJCF's ``home`` keyframe and the seeded noise on its joint angles.

Every runtime (the in-process ``VecRuntime``, the bus sim) starts a robot this way, and the joint
noise is the first draw of the seed's stream, so the bus stack reproduces the in-process start.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from services.constants import N_JOINTS

if TYPE_CHECKING:  # the cpg, mid and high processes draw the noise without loading MuJoCo
    import mujoco

HOME_KEY = "home"
"""name of the start keyframe in hexapod.xml"""
JOINT_NOISE_RAD = 0.02
"""default half-width of the uniform noise on the initial joint angles [rad]"""


def reset_to_home(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Put ``data`` at the ``home`` keyframe of ``model``."""
    import mujoco

    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY))


def draw_joint_noise(rng: np.random.Generator, k: int, joint_noise_rad: float = JOINT_NOISE_RAD) -> np.ndarray:
    """Offsets (k, 18) [rad] added to the home joint angles of k robots, uniform in ±``joint_noise_rad``
    (zeros, and no draw, for 0)."""
    j = joint_noise_rad
    return rng.uniform(-j, j, size=(k, N_JOINTS)) if j > 0.0 else np.zeros((k, N_JOINTS))
