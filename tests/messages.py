"""Messages for tests that play a service's neighbours: the robot standing in its home keyframe."""

from __future__ import annotations

import math

import numpy as np

from schemas.clock_pb2 import Clock, ClockMode
from schemas.cpg_state_pb2 import CpgState
from schemas.proprioception_pb2 import Proprioception
from services.bus.node import stamp
from services.cpg.morphology import MORPH_DEFAULT
from services.cpg.oscillator import omega_max_from_z_norm
from services.robot.model import load_model, model_index


def home_joint_pos_rad() -> np.ndarray:
    model = load_model()
    return np.asarray(model.key("home").qpos)[model_index(model).joint_qpos]


def home_proprioception(tick: int, gyro: tuple[float, float, float] = (0.01, -0.02, 0.03)) -> Proprioception:
    """Proprioception of the robot standing in its home keyframe (unit quaternion, gravity on z)."""
    msg = Proprioception(
        joint_pos=home_joint_pos_rad().tolist(),
        imu_quat=[1.0, 0.0, 0.0, 0.0],
        imu_gyro=list(gyro),
        imu_accel=[0.05, -0.03, 9.81],
        foot_contact=[True] * 6,
        foot_force=[0.0, 0.0, 2.5] * 6,
    )
    return stamp(msg, tick)


def cpg_state_message(tick: int, morphology: np.ndarray = MORPH_DEFAULT, z_norm: float = 0.7) -> CpgState:
    msg = CpgState(
        morphology=list(morphology),
        omega_m=float(omega_max_from_z_norm(z_norm)),
        mu=[-0.5] * 6,
        omega=[-1.0] * 6,
        r=[1.75] * 6,
        r_dot=[0.0] * 6,
        theta=[0.0] * 6,
        alpha=[0.0, math.pi] * 3,
        phase=[0.0, math.pi] * 3,
    )
    return stamp(msg, tick)


def lockstep_clock(tick: int) -> Clock:
    """The Clock a lockstep sim publishes at ``tick`` (header left to the Output's put)."""
    return Clock(sim_time_s=0.005 * tick, mode=ClockMode.CLOCK_MODE_LOCKSTEP, dt_s=0.005)
