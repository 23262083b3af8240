"""The high service as a subprocess on a test bus that plays its neighbours: the commander publishes its fixed
command; a policy decides from the privileged terrain and holds without it; the student decides from depth images."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from schemas.depth_image_pb2 import DepthImage
from schemas.heartbeat_pb2 import ServiceState
from schemas.privileged_terrain_pb2 import PrivilegedTerrain
from services.camera.image import ENCODING
from services.cpg.morphology import N_MORPH
from services.high.node import command_messages, high_observation
from services.high.policy_io import HIGH_SPEC
from services.high.student import StudentNet, StudentPilot, load_student, save_student
from services.high.student_node import decide
from services.learning.checkpoint import load_policy, random_policy_checkpoint
from tests.messages import home_proprioception
from tests.service_bus import Bus, next_message, service, stop
from tests.stack import hold_for

pytestmark = pytest.mark.service


def test_high_commander_publishes_the_command() -> None:
    bus = Bus("high")
    try:
        lateral_in, skill_in = bus.node.input("lateral_command"), bus.node.input("skill")
        args = ("services.high", "--commander", "--z", "0.8", "0.0", "--delta-m", "0", "0", "0", "0", "0.5")
        with service(bus, *args) as proc:
            for tick in (120, 121, 240):  # 121 is no decision tick
                bus.out["proprioception"].put(home_proprioception(tick), tick)
                if tick % 120:
                    continue
                lateral = next_message(lateral_in, tick, f"the LateralCommand of tick {tick}")
                skill = next_message(skill_in, tick, f"the Skill of tick {tick}")
                assert list(skill.z) == [0.8, 0.0]
                assert list(lateral.delta_m_p) == [0, 0, 0, 0, 0.5] and lateral.z_norm == pytest.approx(0.8)
                assert not lateral.HasField("omega_m")
            rc, err = stop(proc)
            assert rc == 0, err
    finally:
        bus.close()


def test_high_policy_decides_and_holds_without_terrain(tmp_path: Path) -> None:
    bus = Bus("high")
    try:
        ckpt = random_policy_checkpoint(tmp_path / "high.pt", HIGH_SPEC, seed=5, n_heights=6)
        policy = load_policy(ckpt, HIGH_SPEC)
        lateral_in, skill_in = bus.node.input("lateral_command"), bus.node.input("skill")
        terrain = PrivilegedTerrain(nx=2, ny=3, spacing_m=0.1, heights=[-0.05, -0.04, -0.06, -0.05, -0.03, -0.05])
        terrain.target_heading.extend([0.3, -1.2])
        with service(bus, "services.high", "--checkpoint", str(ckpt)) as proc:
            bus.out["privileged_terrain"].put(terrain, 120)
            bus.out["proprioception"].put(home_proprioception(120), 120)
            lateral = next_message(lateral_in, 120, "the LateralCommand of tick 120")
            skill = next_message(skill_in, 120, "the Skill of tick 120")
            a = policy(high_observation(home_proprioception(120), None, terrain, 6))
            expected_lateral, expected_skill = command_messages(a[:N_MORPH], a[N_MORPH:])
            assert list(lateral.delta_m_p) == list(expected_lateral.delta_m_p)
            assert list(skill.z) == list(expected_skill.z) and lateral.z_norm == expected_lateral.z_norm
            bus.out["proprioception"].put(home_proprioception(240), 240)  # no terrain of tick 240: hold
            held = next_message(lateral_in, 240, "the held LateralCommand")
            assert list(held.delta_m_p) == [0.0] * N_MORPH and held.z_norm == lateral.z_norm
            assert list(next_message(skill_in, 240, "the held Skill").z) == list(skill.z)
            bus.wait_state(ServiceState.SERVICE_STATE_DEGRADED, sim_tick=241)
            rc, err = stop(proc)
            assert rc == 0, err
    finally:
        bus.close()


def _depth_image(depth_m: np.ndarray) -> DepthImage:
    """A 32FC1 DepthImage as the camera publishes it (``services.camera.node.DepthCamera.message``)."""
    h, w = depth_m.shape
    return DepthImage(width=w, height=h, encoding=ENCODING, step=w * 4, data=depth_m.astype("<f4").tobytes())


def test_high_student_decides_from_depth_images_without_terrain_holds_without_them_and_rests(tmp_path: Path) -> None:
    """A random-init student (plumbing only, not a trained policy): its decisions are the ones of its images, with
    no PrivilegedTerrain on the bus; when the images stop it holds the last decision (camera lost, DEGRADED); a
    PrivilegedTerrain without any heights that says ``final_reached`` makes it rest, with no image."""
    torch.manual_seed(3)
    ckpt = save_student(tmp_path / "student.pt", StudentNet())
    pilot = StudentPilot(load_student(ckpt)[0], 1)  # the service's decisions, with its heading memory
    far, wall = np.full((64, 64), 3.0, np.float32), np.full((64, 64), 0.3, np.float32)
    bus = Bus("high")
    try:
        depth_out = bus.node.output("depth")
        lateral_in, skill_in = bus.node.input("lateral_command"), bus.node.input("skill")
        with service(bus, "services.high", "--student", str(ckpt)) as proc:
            bus.out["proprioception"].put(home_proprioception(120), 120)  # no image yet: nothing to decide or hold
            bus.wait_state(ServiceState.SERVICE_STATE_DEGRADED, sim_tick=121)
            assert lateral_in.poll() is None and skill_in.poll() is None
            z_of = {}
            for tick, image in ((240, far), (360, wall)):
                depth_out.put(_depth_image(image), tick)
                bus.out["proprioception"].put(home_proprioception(tick), tick)
                lateral = next_message(lateral_in, tick, f"the LateralCommand of tick {tick}")
                skill = next_message(skill_in, tick, f"the Skill of tick {tick}")
                a = decide(pilot, home_proprioception(tick), None, _depth_image(image))
                expected_lateral, expected_skill = command_messages(a[:N_MORPH], a[N_MORPH:])
                assert np.allclose(lateral.delta_m_p, expected_lateral.delta_m_p, atol=1e-5)
                assert np.allclose(skill.z, expected_skill.z, atol=1e-5) and not lateral.rest
                z_of[tick] = np.asarray(skill.z)
            assert not np.allclose(z_of[240], z_of[360]), "the decision does not depend on the image"
            # the camera is lost: no image for longer than depth_stale_s (0.5 s), and no command meanwhile
            hold_for(lambda: lateral_in.poll() is None, 0.8, "no command between two decision ticks")
            bus.out["proprioception"].put(home_proprioception(480), 480)
            held = next_message(lateral_in, 480, "the held LateralCommand")
            assert list(held.delta_m_p) == [0.0] * N_MORPH and held.z_norm == lateral.z_norm
            assert np.allclose(next_message(skill_in, 480, "the held Skill").z, z_of[360])
            bus.wait_state(ServiceState.SERVICE_STATE_DEGRADED, sim_tick=481)
            bus.out["privileged_terrain"].put(PrivilegedTerrain(final_reached=True), 600)  # no heights
            bus.out["proprioception"].put(home_proprioception(600), 600)
            rest = next_message(lateral_in, 600, "the rest LateralCommand")
            assert rest.rest and rest.z_norm == 0.0 and list(next_message(skill_in, 600, "the rest Skill").z) == [0, 0]
            rc, err = stop(proc)
            assert rc == 0, err
    finally:
        bus.close()
