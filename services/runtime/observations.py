"""Observation layouts s (proprioception, policy input) and s^d (φ input), Methods §3.3.

Both are built here only, from a physics state and sensor readings, and imported by the runtime,
the Gymnasium environments, training and the services. Units are SI; frames are named per row.

Proprioception s, ``PROPRIO_LAYOUT`` (34 values):

| index | name       | size | unit   | frame / meaning                                   |
|-------|------------|------|--------|---------------------------------------------------|
| 0:18  | joint_pos  | 18   | rad    | encoders, actuator order LF..RH x coxa,femur,tibia |
| 18:22 | imu_quat   | 4    | -      | torso orientation w, x, y, z (world <- torso)     |
| 22:25 | imu_gyro   | 3    | rad/s  | angular velocity, IMU (torso) frame               |
| 25:28 | imu_accel  | 3    | m/s^2  | specific force, IMU (torso) frame                 |
| 28:33 | morphology | 5    | m, -   | l, h, g_p, g_c [m], w_y [-] (Table 1)             |
| 33    | omega_m    | 1    | rad/s  | maximum oscillation frequency u(‖z‖) Ω            |

State for the skill representation s^d, ``SD_LAYOUT`` (60 values). Phases are given as (sin, cos)
because θ and α grow without bound (design brief §7 pitfall); their rates are given as they are:

| index | name       | size | unit  | frame / meaning                           |
|-------|------------|------|-------|-------------------------------------------|
| 0:3   | xyz        | 3    | m     | torso position, world                     |
| 3:6   | rpy        | 3    | rad   | roll, pitch, yaw (ZYX), world <- torso    |
| 6:9   | lin_vel    | 3    | m/s   | torso linear velocity, world              |
| 9:12  | ang_vel    | 3    | rad/s | torso angular velocity, torso frame       |
| 12:18 | r          | 6    | -     | oscillator amplitude, legs LF..RH         |
| 18:24 | r_dot      | 6    | 1/s   | ṙ = v                                     |
| 24:30 | sin_theta  | 6    | -     | sin θ                                     |
| 30:36 | cos_theta  | 6    | -     | cos θ                                     |
| 36:42 | theta_dot  | 6    | rad/s | θ̇                                         |
| 42:48 | sin_alpha  | 6    | -     | sin α                                     |
| 48:54 | cos_alpha  | 6    | -     | cos α                                     |
| 54:60 | alpha_dot  | 6    | rad/s | α̇                                         |
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.constants import N_JOINTS, N_LEGS
from services.cpg.cpg import Cpg
from services.cpg.morphology import N_MORPH


@dataclass(frozen=True)
class Field:
    name: str
    size: int
    unit: str
    meaning: str


def _offsets(fields: tuple[Field, ...]) -> dict[str, slice]:
    out, k = {}, 0
    for f in fields:
        out[f.name] = slice(k, k + f.size)
        k += f.size
    return out


PROPRIO_LAYOUT: tuple[Field, ...] = (
    Field("joint_pos", N_JOINTS, "rad", "encoders, actuator order"),
    Field("imu_quat", 4, "-", "torso orientation w, x, y, z"),
    Field("imu_gyro", 3, "rad/s", "angular velocity, torso frame"),
    Field("imu_accel", 3, "m/s^2", "specific force, torso frame"),
    Field("morphology", N_MORPH, "m, -", "l, h, g_p, g_c, w_y"),
    Field("omega_m", 1, "rad/s", "maximum oscillation frequency"),
)
SD_LAYOUT: tuple[Field, ...] = (
    Field("xyz", 3, "m", "torso position, world"),
    Field("rpy", 3, "rad", "roll, pitch, yaw (ZYX)"),
    Field("lin_vel", 3, "m/s", "torso linear velocity, world"),
    Field("ang_vel", 3, "rad/s", "torso angular velocity, torso frame"),
    Field("r", N_LEGS, "-", "oscillator amplitude"),
    Field("r_dot", N_LEGS, "1/s", "amplitude rate"),
    Field("sin_theta", N_LEGS, "-", "sin of the adjustable phase"),
    Field("cos_theta", N_LEGS, "-", "cos of the adjustable phase"),
    Field("theta_dot", N_LEGS, "rad/s", "adjustable phase rate"),
    Field("sin_alpha", N_LEGS, "-", "sin of the tripod phase"),
    Field("cos_alpha", N_LEGS, "-", "cos of the tripod phase"),
    Field("alpha_dot", N_LEGS, "rad/s", "tripod phase rate"),
)
PROPRIO = _offsets(PROPRIO_LAYOUT)
SD = _offsets(SD_LAYOUT)
PROPRIO_DIM = sum(f.size for f in PROPRIO_LAYOUT)  # 34
SD_DIM = sum(f.size for f in SD_LAYOUT)  # 60


def quat_to_rpy(q: np.ndarray) -> np.ndarray:
    """(..., 4) w, x, y, z -> (..., 3) roll, pitch, yaw [rad], ZYX convention."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def up_z(q: np.ndarray) -> np.ndarray:
    """z component of the torso's up axis in the world (1 upright, 0 on its side)."""
    x, y = q[..., 1], q[..., 2]
    return 1.0 - 2.0 * (x * x + y * y)


def proprioception(
    joint_pos: np.ndarray, quat: np.ndarray, gyro: np.ndarray, accel: np.ndarray, cpg: Cpg
) -> np.ndarray:
    """s (N, 34) from sensor readings (N, 18), (N, 4), (N, 3), (N, 3) and the CPG's m_p, ω_m."""
    return np.concatenate([joint_pos, quat, gyro, accel, cpg.morphology, cpg.omega_m[:, None]], axis=1)


def skill_state(xyz: np.ndarray, quat: np.ndarray, lin_vel: np.ndarray, ang_vel: np.ndarray, cpg: Cpg) -> np.ndarray:
    """s^d (N, 60) from the torso pose and velocities and the oscillator state."""
    s = cpg.state
    r_dot, _, theta_dot, alpha_dot = cpg.derivatives()
    return np.concatenate(
        [
            xyz,
            quat_to_rpy(quat),
            lin_vel,
            ang_vel,
            s.r,
            r_dot,
            np.sin(s.theta),
            np.cos(s.theta),
            theta_dot,
            np.sin(s.alpha),
            np.cos(s.alpha),
            alpha_dot,
        ],
        axis=1,
    )
