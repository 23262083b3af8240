"""The policy IO of the mid and high services: observations built from bus messages equal the in-process layout,
actions become commands, the decision gate, the teleoperation keys."""

from __future__ import annotations

import math

import numpy as np
import pytest

from schemas.privileged_terrain_pb2 import PrivilegedTerrain
from services.cpg.cpg import Cpg
from services.high.commander import CommanderConfig, Teleop, split_keys
from services.high.node import command_messages, high_observation
from services.high.policy_io import HIGH_OBS_LAYOUT
from services.mid.policy_io import (
    MID_OBS_DIM,
    MID_OBS_LAYOUT,
    DecisionGate,
    action_to_cpg_command,
    mid_observation,
    proprio_vector,
)
from services.robot.model import default_leg_geometry
from services.runtime import observations as obs
from tests.messages import cpg_state_message, home_proprioception

pytestmark = pytest.mark.maths


def test_mid_observation_matches_the_in_process_layout() -> None:
    prop = home_proprioception(12)
    cpg = Cpg(1, default_leg_geometry(), morphology=np.array([0.1, 0.03, 0.04, 0.07, 1.2]), z_norm=0.3)
    state = cpg_state_message(11, cpg.morphology[0], 0.3)
    s_ref = obs.proprioception(
        np.array([prop.joint_pos]),
        np.array([prop.imu_quat]),
        np.array([prop.imu_gyro]),
        np.array([prop.imu_accel]),
        cpg,
    )[0]
    assert np.array_equal(proprio_vector(prop, state), s_ref)
    o = mid_observation(prop, state, (0.3, -0.4))
    assert o.dtype == np.float32 and o.shape == (MID_OBS_DIM,)
    assert np.array_equal(o, np.concatenate([s_ref, [0.3, -0.4]]).astype(np.float32))
    fresh = Cpg(1, default_leg_geometry())  # before any CpgState: what a fresh cpg holds
    s0 = proprio_vector(prop, None)
    assert np.array_equal(s0[obs.PROPRIO["morphology"]], fresh.morphology[0])
    assert np.array_equal(s0[obs.PROPRIO["omega_m"]], fresh.omega_m)
    wild = home_proprioception(0, gyro=(80.0, 0.0, 0.0))
    assert mid_observation(wild, state, (2.0, 0.0))[obs.PROPRIO["imu_gyro"]][0] == 50.0  # clipped as in the env
    assert np.allclose(mid_observation(wild, state, (2.0, 0.0))[34:], [1.0, 0.0])  # z onto the unit disk


def test_action_to_cpg_command() -> None:
    a = np.linspace(-1.5, 1.5, 12)
    cmd = action_to_cpg_command(a)
    assert list(cmd.mu) == list(np.clip(a[:6], -1, 1)) and list(cmd.omega) == list(np.clip(a[6:], -1, 1))
    for bad in (np.full(12, np.nan), np.zeros(11)):
        with pytest.raises(ValueError):
            action_to_cpg_command(bad)


def test_decision_gate() -> None:
    gate = DecisionGate(12)
    assert [t for t in (5, 6, 12, 12, 13, 24, 30, 31) if gate.due(t)] == [5, 12, 24]  # a late start acts at once
    assert gate.due(37) and gate.late_decisions == 2  # tick 36 was never read: act on 37
    assert not gate.due(38) and gate.due(0)  # a lower tick: the sim restarted
    strict = DecisionGate(12, catch_up=False)
    assert [t for t in (11, 13, 24) if strict.due(t)] == [24]
    joined = DecisionGate(12)  # a level that joins a lockstep run late waits for the next period
    assert [t for t in (5, 6, 12, 30, 36) if joined.due(t, lockstep=True)] == [12, 36]


def test_high_observation_and_commands() -> None:
    assert [n for n, _ in HIGH_OBS_LAYOUT] == [*(n for n, _ in MID_OBS_LAYOUT[:-1]), "heights", "target_heading"]
    terrain = PrivilegedTerrain(nx=2, ny=3, spacing_m=0.1, heights=[-0.05] * 6, target_heading=[0.2, -1.0])
    o = high_observation(home_proprioception(120), None, terrain, 6)
    assert o.shape == (42,) and np.allclose(o[34:40], -0.05) and np.allclose(o[40:], [0.2, -1.0])
    with pytest.raises(ValueError, match="expects 9"):
        high_observation(home_proprioception(120), None, terrain, 9)
    lateral, skill = command_messages([0.1, 2.0, 0, 0, -1], [0.9, 0.9])
    assert list(lateral.delta_m_p) == [0.1, 1.0, 0, 0, -1]
    assert math.hypot(*skill.z) == pytest.approx(1.0) and lateral.z_norm == pytest.approx(1.0)


def test_teleop_keys() -> None:
    t = Teleop(CommanderConfig(z=(0.5, 0.0)))  # no skill map: z points along the path
    assert split_keys("w\x1b[A\x1b[Da+") == ["w", "\x1b[A", "\x1b[D", "a", "+"]
    for k in split_keys("w\x1b[A\x1b[Da++]]"):
        assert t.key(k)
    assert t.z_norm == pytest.approx(0.7) and math.degrees(t.path_rad) == pytest.approx(30.0)
    assert np.allclose(t.z_for(math.radians(30.0)), [0.7, 0.0])  # the torso already faces the path
    assert t.next_delta()[4] == 1.0 and t.next_delta()[4] == 1.0 and t.next_delta()[4] == 0.0  # two wider steps
    t.key("s")  # backward: against the path
    assert np.allclose(t.z_for(math.radians(30.0)), [-0.7, 0.0])
    t.key(" ")
    assert np.allclose(t.z_for(0.0), 0.0)
    t.key("w")  # walks on at the last speed
    assert t.z_norm == pytest.approx(0.7) and not t.backward and not t.key("q")
