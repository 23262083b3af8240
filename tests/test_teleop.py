"""The keyboard teleop drives in the robot's terms (issue 18, item 4): an L-shaped path by key presses, in process
(the shipped mid policy and the CPG, the commander's own key handling and skill map), turns the robot's path by the
90° the keys asked for, not by whatever the raw skill angle would give."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.constants import HIGH_PERIOD_TICKS, MID_PERIOD_TICKS
from services.high.commander import CommanderConfig, Teleop, skill_map
from services.high.policy_io import decode_action
from services.learning.checkpoint import load_policy
from services.mid.lsd import policy_observation
from services.mid.policy_io import MID_SPEC
from services.robot.frames import yaw_from_quat
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime
from tests.stack import ROOT

pytestmark = pytest.mark.maths


def _drive(rt: VecRuntime, mid, teleop: Teleop, seconds: float) -> np.ndarray:
    """Walk ``seconds`` as the commander drives (z from the teleop at each decision); the torso xy track (K, 2)."""
    track = []
    z = np.zeros((1, 2))
    for _ in range(round(seconds * 200 / MID_PERIOD_TICKS)):
        if rt.tick % HIGH_PERIOD_TICKS == 0:
            z = teleop.z_for()[None]
            _, _, z_norm = decode_action(np.concatenate([teleop.next_delta(), z[0]])[None])
            rt.set_lateral(np.zeros((1, 5)), z_norm)
        rt.step_mid(mid(policy_observation(rt, z)))
        teleop.observe_yaw(float(yaw_from_quat(rt.torso_quat())[0]))  # the commander reads every tick's IMU
        track.append(rt.torso_xyz()[0, :2].copy())
    return np.asarray(track)


def _direction_deg(track: np.ndarray) -> float:
    d = track[-1] - track[0]
    return math.degrees(math.atan2(d[1], d[0]))


def test_an_l_shaped_path_by_key_presses_turns_the_robot_by_90_degrees() -> None:
    cfg = CommanderConfig(z=(0.8, 0.0), mid_checkpoint=str(ROOT / "checkpoints/mid/policy.pt"))
    mid = load_policy(cfg.mid_checkpoint, MID_SPEC)
    teleop = Teleop(cfg, skill_map(cfg))
    with VecRuntime(RuntimeConfig(n_robots=1, seed=0)) as rt:
        _drive(rt, mid, teleop, 1.2)  # the CPG's soft start
        first = _drive(rt, mid, teleop, 6.0)
        for _ in range(6):  # 6 x 15° = 90° to the left
            assert teleop.key("a")
        _drive(rt, mid, teleop, 2.4)  # the turn itself
        second = _drive(rt, mid, teleop, 6.0)
    assert np.linalg.norm(first[-1] - first[0]) > 0.3 and np.linalg.norm(second[-1] - second[0]) > 0.3  # it walks
    leg1, leg2 = _direction_deg(first), _direction_deg(second)
    assert abs(leg1) < 25.0  # "forward" is forward
    turn = math.remainder(leg2 - leg1, 360.0)
    assert 60.0 < turn < 120.0, f"path {leg1:+.0f}° then {leg2:+.0f}°"
