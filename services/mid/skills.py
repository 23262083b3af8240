"""The mid level's own maths (Methods §3.3): the skill z of eq. (10), the weight of eq. (7)'s vertical-velocity
penalty and the bounds of the policy input o = [s, z].

The Gymnasium adapter (``gym_env``), the trainer (``lsd``) and the service's input (``policy_io``) read them
here, so the mid service does not import gymnasium.
"""

from __future__ import annotations

import numpy as np

from services.cpg.morphology import MORPH_MAX, MORPH_MIN
from services.cpg.oscillator import omega_max_from_z_norm
from services.runtime.observations import PROPRIO, PROPRIO_DIM

Z_DIM = 2
"""size of the skill z, a command direction in the unit disk (eq. (10))"""
W_VZ = 0.1  # w_z of eq. (7), weight of the v_z^2 penalty [s^2/m]
GYRO_BOUND_RAD_S = 50.0
"""clip bound of s's gyro [rad/s]"""
ACCEL_BOUND_M_S2 = 500.0
"""clip bound of s's accelerometer [m/s^2]"""


def _observation_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds (36,) of o = [s, z]: joints ±π, quaternion ±1, gyro, accelerometer, Table 1,
    ω_m in [u(0) Ω, Ω] and z in [-1, 1]^2 (the table of ``gym_env``)."""
    n = PROPRIO_DIM + Z_DIM
    low, high = np.empty(n), np.empty(n)
    for name, bound in (("joint_pos", np.pi), ("imu_quat", 1.0), ("imu_gyro", GYRO_BOUND_RAD_S)):
        low[PROPRIO[name]], high[PROPRIO[name]] = -bound, bound
    low[PROPRIO["imu_accel"]], high[PROPRIO["imu_accel"]] = -ACCEL_BOUND_M_S2, ACCEL_BOUND_M_S2
    low[PROPRIO["morphology"]], high[PROPRIO["morphology"]] = MORPH_MIN, MORPH_MAX
    low[PROPRIO["omega_m"]], high[PROPRIO["omega_m"]] = omega_max_from_z_norm(0.0), omega_max_from_z_norm(1.0)
    low[PROPRIO_DIM:], high[PROPRIO_DIM:] = -1.0, 1.0
    return low, high


OBS_LOW, OBS_HIGH = _observation_bounds()


def sample_z(rng: np.random.Generator, n: int) -> np.ndarray:
    """Eq. (10): n commands uniform on the unit disk, z = √R (cos β, sin β), shape (n, 2)."""
    radius = np.sqrt(rng.uniform(0.0, 1.0, size=n))
    beta_rad = rng.uniform(0.0, 2.0 * np.pi, size=n)
    return np.stack([radius * np.cos(beta_rad), radius * np.sin(beta_rad)], axis=1)
