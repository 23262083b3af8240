"""Loading the MJCF and reading names, sensor layout and leg geometry from it by name.

The MJCF files in ``assets/`` are the single source of every physical parameter; this module
reads them back (never hard-codes an index), so changing the XML changes the IK and the runtimes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from services.constants import JOINT_NAMES, JOINTS_PER_LEG, LEG_NAMES, N_JOINTS, N_LEGS
from services.robot.geometry import LegGeometry

ASSETS_DIR = Path(__file__).resolve().parent / "assets"
SCENES: dict[str, str] = {"flat": "scene_flat.xml"}
#: The state spec of ``mj_getState``/``mj_setState`` that every runtime saves and restores.
FULL_PHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)


def scene_path(scene: str = "flat") -> Path:
    if scene not in SCENES:
        raise ValueError(f"unknown scene {scene!r}; known scenes: {', '.join(SCENES)}")
    return ASSETS_DIR / SCENES[scene]


def load_model(scene: str = "flat") -> mujoco.MjModel:
    """A fresh MjModel of a scene that includes the hexapod."""
    return mujoco.MjModel.from_xml_path(str(scene_path(scene)))


@lru_cache(maxsize=4)
def _cached_model(scene: str) -> mujoco.MjModel:
    return load_model(scene)


def _id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise KeyError(f"MJCF has no {obj.name[6:].lower()} named {name!r}")
    return i


FOOT_CONTACT_SLOTS = 3
"""contacts per foot in the ``*_foot_contacts`` sensors (the strongest; ground, a wall and a step edge at once)"""


@dataclass(frozen=True)
class SensorLayout:
    """Where each sensor sits in ``MjData.sensordata`` (start index into the flat array)."""

    quat: slice  # (4,) torso orientation w, x, y, z
    gyro: slice  # (3,) [rad/s], IMU frame
    accel: slice  # (3,) [m/s^2], IMU frame
    joint_pos: slice  # (18,) [rad], actuator order
    foot_contact: slice  # (6 * 4,) per foot: found, fx, fy, fz [N] world frame
    foot_contacts: slice  # (6 * FOOT_CONTACT_SLOTS * 10,): found, f (contact frame), normal, tangent


def sensor_layout(model: mujoco.MjModel) -> SensorLayout:
    def span(names: list[str]) -> slice:
        ids = [_id(model, mujoco.mjtObj.mjOBJ_SENSOR, n) for n in names]
        start = int(model.sensor_adr[ids[0]])
        stop = int(model.sensor_adr[ids[-1]] + model.sensor_dim[ids[-1]])
        expected = sum(int(model.sensor_dim[i]) for i in ids)
        if stop - start != expected:
            raise ValueError(f"sensors {names[0]}..{names[-1]} are not contiguous in the MJCF")
        return slice(start, stop)

    return SensorLayout(
        quat=span(["imu_quat"]),
        gyro=span(["imu_gyro"]),
        accel=span(["imu_accel"]),
        joint_pos=span([f"{j}_pos" for j in JOINT_NAMES]),
        foot_contact=span([f"{leg}_foot_contact" for leg in LEG_NAMES]),
        foot_contacts=span([f"{leg}_foot_contacts" for leg in LEG_NAMES]),
    )


@dataclass(frozen=True)
class ModelIndex:
    """Indices into qpos/qvel/ctrl of the free joint and the 18 servos, looked up by name."""

    root_qpos: slice  # (7,) x, y, z, qw, qx, qy, qz
    root_qvel: slice  # (6,) world linear velocity, body angular velocity
    joint_qpos: np.ndarray  # (18,)
    joint_qvel: np.ndarray  # (18,)
    actuator: np.ndarray  # (18,)
    torso_body: int
    foot_geoms: np.ndarray  # (6,)


def model_index(model: mujoco.MjModel) -> ModelIndex:
    root = _id(model, mujoco.mjtObj.mjOBJ_JOINT, "root")
    jids = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
    aids = [_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in JOINT_NAMES]
    if model.nu != N_JOINTS:
        raise ValueError(f"expected {N_JOINTS} actuators, the model has {model.nu}")
    qa, va = int(model.jnt_qposadr[root]), int(model.jnt_dofadr[root])
    return ModelIndex(
        root_qpos=slice(qa, qa + 7),
        root_qvel=slice(va, va + 6),
        joint_qpos=np.array([model.jnt_qposadr[j] for j in jids]),
        joint_qvel=np.array([model.jnt_dofadr[j] for j in jids]),
        actuator=np.array(aids),
        torso_body=_id(model, mujoco.mjtObj.mjOBJ_BODY, "torso"),
        foot_geoms=np.array([_id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot") for leg in LEG_NAMES]),
    )


def leg_geometry(model: mujoco.MjModel) -> LegGeometry:
    """Link lengths, mounts and joint ranges of the six legs, read from the model."""
    mount_xyz = np.zeros((N_LEGS, 3))
    mount_yaw = np.zeros(N_LEGS)
    low = np.zeros((N_LEGS, 3))
    high = np.zeros((N_LEGS, 3))
    lengths = []
    for k, leg in enumerate(LEG_NAMES):
        coxa = _id(model, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_coxa")
        femur = _id(model, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_femur")
        tibia = _id(model, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_tibia")
        foot = _id(model, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot")
        mount_xyz[k] = model.body_pos[coxa]
        w, x, y, z = model.body_quat[coxa]
        mount_yaw[k] = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        lengths.append((model.body_pos[femur][0], model.body_pos[tibia][0], model.site_pos[foot][0]))
        for j, joint in enumerate(JOINTS_PER_LEG):
            jid = _id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{leg}_{joint}")
            low[k, j], high[k, j] = model.jnt_range[jid]
    lengths_arr = np.array(lengths)
    if not np.allclose(lengths_arr, lengths_arr[0]):
        raise ValueError("the six legs of the MJCF differ in link lengths; the IK assumes equal legs")
    l1, l2, l3 = (float(v) for v in lengths_arr[0])
    return LegGeometry(l1, l2, l3, mount_xyz, mount_yaw, low, high)


def default_leg_geometry() -> LegGeometry:
    """Leg geometry of the shipped hexapod (cached model)."""
    return leg_geometry(_cached_model("flat"))


def foot_radius_m(model: mujoco.MjModel) -> float:
    return float(model.geom_size[_id(model, mujoco.mjtObj.mjOBJ_GEOM, "LF_foot")][0])


class FeetInTorsoFrame:
    """The six foot centres in the torso frame [m] (x forward, y left, z up) of qpos rows, by MuJoCo's forward
    kinematics on a data of its own (figures of recorded or traced runs: Fig. 2d, Fig. 5c)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.sites = [_id(model, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot") for leg in LEG_NAMES]
        self.torso = _id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")

    def __call__(self, qpos: np.ndarray) -> np.ndarray:
        """qpos (ticks, nq) -> (ticks, 6, 3)."""
        rows = np.atleast_2d(qpos)
        out = np.empty((len(rows), N_LEGS, 3))
        d, t = self.data, self.torso
        for k, q in enumerate(rows):
            d.qpos[:] = q
            mujoco.mj_kinematics(self.model, d)
            out[k] = (d.site_xpos[self.sites] - d.xpos[t]) @ d.xmat[t].reshape(3, 3)  # world -> torso
        return out
