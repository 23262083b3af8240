"""Leg damage (Fig. 5): the broken leg holds still while the others walk, in-process and on the bus."""

from __future__ import annotations

import numpy as np
import pytest

from schemas.leg_damage_pb2 import LegDamage
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime
from services.sim.damage import FOLDED_RAD, leg_index
from tests.stack import Stack, wait_for


@pytest.mark.maths
def test_broken_leg_holds_still_in_process() -> None:
    k = leg_index("LM")
    with VecRuntime(RuntimeConfig(n_robots=2, seed=1)) as rt:
        rt.damage.set("LM", robots=0)
        for _ in range(20):  # 1.2 s: the leg folds up
            rt.step_mid(None)
        qs = []
        for _ in range(50):
            states, _, targets = rt.step_mid(None)
            qs.append(rt.qpos(states)[:, :, rt.index.joint_qpos].reshape(2, -1, 6, 3))
            assert np.allclose(targets[0, :, 3 * k : 3 * k + 3], FOLDED_RAD)
        q = np.concatenate(qs, axis=1)  # (robots, ticks, legs, joints)
        assert np.ptp(q[0, :, k], axis=0).max() < 0.1  # broken leg: still (the body shakes it by < 0.1 rad)
        assert np.ptp(q[0, :, 0], axis=0).max() > 0.3  # LF still walks
        assert np.ptp(q[1, :, k], axis=0).max() > 0.3  # robot 1's LM is intact
        s = rt.proprioception()
        assert np.allclose(s[0, 3 * k : 3 * k + 3], FOLDED_RAD)  # feedback fixed at the constants
        assert not np.allclose(s[1, 3 * k : 3 * k + 3], FOLDED_RAD)


@pytest.mark.stack
def test_leg_damage_command_on_the_bus() -> None:
    k = leg_index("RF")
    with Stack() as st:
        prop = st.probe.input("proprioception")
        out = st.probe.output("leg_damage")
        st.start("sim")
        st.start("cpg")
        st.wait_alive("sim")
        st.wait_alive("cpg")
        wait_for(lambda: prop.poll() and prop.latest.header.sim_tick > 100, 20, "the sim running")
        out.put(LegDamage(leg_name="RF", broken=True), 0)

        def broken() -> bool:
            return prop.poll() is not None and np.allclose(prop.latest.joint_pos[3 * k : 3 * k + 3], FOLDED_RAD)

        wait_for(broken, 5.0, "RF to read its fixed angles")
        assert st.procs["sim"].poll() is None
        out.put(LegDamage(leg_name="RF", broken=False), 0)
        wait_for(lambda: not broken(), 5.0, "RF repaired")


@pytest.mark.maths
def test_the_folded_leg_is_clear_of_the_ground_the_others_stand_on() -> None:
    from services.robot.model import FeetInTorsoFrame, load_model

    model = load_model()
    feet = FeetInTorsoFrame(model)
    stand = model.key_qpos[0].copy()  # the standing keyframe
    folded = stand.copy()
    k = leg_index("LM")
    folded[7 + 3 * k : 10 + 3 * k] = FOLDED_RAD
    z_stand, z_folded = feet(stand)[0, :, 2], feet(folded)[0, :, 2]  # torso frame [m]
    assert z_folded[k] > z_stand.max() + 0.10  # 10 cm above the feet on the ground
