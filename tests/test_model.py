"""The MJCF: counts, names, the home keyframe and the contact sensors."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from services.constants import JOINT_NAMES, LEG_NAMES
from services.cpg.cpg import Cpg
from services.robot.model import foot_radius_m, leg_geometry, load_model, model_index, sensor_layout

pytestmark = pytest.mark.maths


def test_counts_and_names() -> None:
    m = load_model()
    assert m.nu == 18
    assert m.njnt == 19  # free joint + 18 hinges
    for leg in LEG_NAMES:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot") >= 0
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot") >= 0
    assert [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)] == list(JOINT_NAMES)
    layout = sensor_layout(m)
    assert layout.foot_contact.stop - layout.foot_contact.start == 6 * 4
    assert layout.joint_pos.stop - layout.joint_pos.start == 18
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home") >= 0


def test_actuators_are_torque_limited_servos() -> None:
    m = load_model()
    assert np.all(m.actuator_forcelimited == 1)
    assert np.all(m.actuator_forcerange[:, 1] > 0)
    assert np.all(m.actuator_gainprm[:, 0] > 0)  # kp
    assert np.all(m.dof_armature[6:] > 0) and np.all(m.dof_damping[6:] > 0)


def test_home_keyframe_is_the_cpg_neutral_stance() -> None:
    m = load_model()
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    cpg = Cpg(1, leg_geometry(m))
    q = cpg.joint_targets()[0]
    assert np.allclose(m.key_qpos[key][7:], q, atol=1e-4)
    assert np.allclose(m.key_ctrl[key], q, atol=1e-4)
    h = cpg.morphology[0, 1]
    assert np.isclose(m.key_qpos[key][2], h + foot_radius_m(m), atol=1e-6)


def test_standing_feet_carry_the_weight() -> None:
    m = load_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
    for _ in range(400):
        mujoco.mj_step(m, d)
    contact = d.sensordata[sensor_layout(m).foot_contact].reshape(6, 4)
    assert np.all(contact[:, 0] >= 1)  # every foot found a contact
    ground_reaction = -contact[:, 1:].sum(axis=0)
    weight = m.body_subtreemass[model_index(m).torso_body] * 9.81
    assert np.isclose(ground_reaction[2], weight, rtol=0.02)
    assert d.qpos[2] > 0.05  # stands, no collapse
