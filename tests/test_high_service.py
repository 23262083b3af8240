"""A shipped teacher on the bus (issue 6, item 4): the high service steers the robot along the alley course with the
sim's privileged terrain, and when it is killed mid-crossing the robot keeps walking on its last skill; the student
walks on its last decision when the camera is killed."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from schemas.heartbeat_pb2 import ServiceState
from schemas.skill_pb2 import Skill
from services.cpg.morphology import N_MORPH
from services.high.student import StudentNet, save_student
from services.sim import tasks
from services.sim.targets import fallen
from tests.stack import ROOT, Stack

pytestmark = pytest.mark.stack

MID = ROOT / "checkpoints" / "mid" / "policy.pt"
TEACHER = ROOT / "checkpoints" / "high" / "alley" / "policy.pt"
KILL_X_M = 1.4  # the kill: once the torso is this far along, inside the alley (x 1.0-2.2 m): mid-crossing
REACH_TICKS = 8000  # 40 s to get there
WALK_TICKS = 800  # then 4 s on the last skill (measured up to 0.66 m/s; the ground ends 3.3 m past the kill point)


@pytest.mark.skipif(not (MID.exists() and TEACHER.exists()), reason="no shipped mid policy or alley teacher")
def test_the_alley_teacher_steers_on_the_bus_and_killing_it_leaves_the_robot_walking() -> None:
    scene = tasks.build_task("alley", 5, 0)
    with Stack() as st:
        body = st.probe.input("body_state")
        task = ("--task", "alley", "--level", "5", "--task-seed", "0")
        sim = st.start("sim", "--clock", "lockstep", "--max-ticks", str(REACH_TICKS + WALK_TICKS), *task)
        st.wait_alive("sim", 60.0)
        st.start("mid", "--checkpoint", str(MID))
        st.start("high", "--checkpoint", str(TEACHER))
        st.start("cpg", "--expect", "mid,high")
        at_kill = last = None
        end = time.monotonic() + 300
        while sim.poll() is None and time.monotonic() < end:
            m = body.wait(0.2)
            if m is None:
                continue
            last = m
            if at_kill is None and m.position[0] - scene.start_xy_m[0] >= KILL_X_M:
                at_kill = m
                st.signal("high", signal.SIGKILL)
            if at_kill is not None and m.header.sim_tick >= at_kill.header.sim_tick + WALK_TICKS:
                break
        assert at_kill is not None, f"the teacher did not reach x = {KILL_X_M} m in {REACH_TICKS * 0.005:g} s"
        assert st.procs["high"].wait(5) == -signal.SIGKILL
    assert last is not None and last.header.sim_tick >= at_kill.header.sim_tick + WALK_TICKS

    xy_kill, xy_end = np.asarray(at_kill.position[:2]), np.asarray(last.position[:2])
    t_kill = at_kill.header.sim_tick * 0.005
    assert not fallen(np.asarray(last.position)[None], np.asarray(last.orientation)[None])[0], "it fell"
    walked = float(np.linalg.norm(xy_end - xy_kill))
    # measured 0.31-2.42 m over 6 runs (the last skill may press the robot along a wall): walking, not standing
    assert walked > 0.15, f"after high was killed the robot moved only {walked:.2f} m in {WALK_TICKS * 0.005:g} s"
    print(  # the numbers of the closing note
        f"killed at {t_kill:.1f} s inside the alley, then {walked:.2f} m on the last skill, "
        f"torso z {last.position[2]:.3f} m"
    )


GAP_TEACHER = ROOT / "checkpoints" / "high" / "gap" / "policy.pt"
REST_TICKS = 1600  # 8 s watched after the success
REST_COAST_M = 0.3  # from the success point: up to 0.6 s walking to the next decision + the blend (~0.05 m)
REST_STILL_M = 0.01  # and still after the first 2 s at rest (in process < 1e-6 m)


@pytest.mark.skipif(not (MID.exists() and GAP_TEACHER.exists()), reason="no shipped mid policy or gap teacher")
def test_the_gap_teacher_comes_to_rest_at_the_goal_on_the_bus() -> None:
    """The sim flags the final target reached (PrivilegedTerrain.final_reached), the high service rests (both
    pathways) and the cpg stands: after the success the torso stays near the goal and does not fall."""
    scene = tasks.build_task("gap", 1, 0)
    with Stack() as st:
        body, lateral = st.probe.input("body_state"), st.probe.input("lateral_command")
        task = ("--task", "gap", "--level", "1", "--task-seed", "0")
        sim = st.start("sim", "--clock", "lockstep", "--max-ticks", "8000", *task)
        st.wait_alive("sim", 60.0)
        st.start("mid", "--checkpoint", str(MID))
        st.start("high", "--checkpoint", str(GAP_TEACHER))
        st.start("cpg", "--expect", "mid,high")
        goal = at_2s = last = None
        rests = []
        end = time.monotonic() + 120
        while sim.poll() is None and time.monotonic() < end:
            if (lat := lateral.poll()) is not None:
                rests.append(lat.rest)
            m = body.wait(0.2)
            if m is None:
                continue
            last = m
            if goal is None and np.linalg.norm(np.asarray(m.position[:2]) - scene.targets_m[1]) <= 0.2:
                goal = m
            if goal is not None and at_2s is None and m.header.sim_tick >= goal.header.sim_tick + 400:
                at_2s = m
            if goal is not None and m.header.sim_tick >= goal.header.sim_tick + REST_TICKS:
                break
        assert goal is not None, f"the gap teacher did not reach the final target: last {last}"
    assert last is not None and at_2s is not None and last.header.sim_tick >= goal.header.sim_tick + REST_TICKS
    assert rests and rests[-1] and not rests[0], "the high service did not send the rest"
    assert not fallen(np.asarray(last.position)[None], np.asarray(last.orientation)[None])[0], "it fell at rest"
    coast = float(np.linalg.norm(np.asarray(last.position[:2]) - np.asarray(goal.position[:2])))
    still = float(np.linalg.norm(np.asarray(last.position[:2]) - np.asarray(at_2s.position[:2])))
    assert coast < REST_COAST_M and still < REST_STILL_M, (coast, still)
    print(f"goal at {goal.header.sim_tick * 0.005:.2f} s, {coast:.3f} m from it at rest, {still:.1e} m in the last 6 s")


def steady_student_checkpoint(path: Path, z: tuple[float, float]) -> Path:
    """A student network whose action is constant: δm_p = 0, the skill ``z`` (plumbing only, not a trained student:
    a random-init one may send a ‖z‖ too small to walk, and this test is about the camera, not the policy)."""
    net = StudentNet()
    out = net.actor[-1]
    assert isinstance(out, torch.nn.Linear)
    with torch.no_grad():
        out.weight.zero_()
        out.bias.copy_(torch.atanh(torch.tensor([0.0] * N_MORPH + list(z))))
    return save_student(path, net, notes="constant output, not trained")


CAMERA_KILL_TICK = 400  # 2 s of walking on the student's decisions, then the camera is killed
CAMERA_WALK_TICKS = 600  # and 3 s watched after (short of the final target, where the student would rest)


@pytest.mark.skipif(not MID.exists(), reason="no shipped mid policy")
def test_killing_the_camera_leaves_the_student_walking_on_its_last_decision(tmp_path: Path) -> None:
    """sim + cpg + mid + high (a constant-output student, see ``steady_student_checkpoint``) + camera (the student's
    noise) on the slope course: the student decides from the camera's images; after the camera is SIGKILLed the
    high service stays up, DEGRADED, and keeps sending its last skill, and the robot walks on without falling."""
    student = steady_student_checkpoint(tmp_path / "student.pt", (0.0, 0.5))
    with Stack() as st:
        body, skill = st.probe.input("body_state"), st.probe.input("skill")
        depth = st.probe.input("depth")
        task = ("--task", "slope", "--level", "1", "--task-seed", "0")
        env = {"CNS_TASK": "slope", "CNS_TASK_LEVEL": "1", "CNS_TASK_SEED": "0"}  # the camera's copy of the course
        max_ticks = CAMERA_KILL_TICK + CAMERA_WALK_TICKS + 200
        sim = st.start("sim", "--clock", "lockstep", "--max-ticks", str(max_ticks), *task)
        st.wait_alive("sim", 60.0)
        st.start("camera", "--noise", "student", env=env)
        st.start("mid", "--checkpoint", str(MID))
        st.start("high", "--student", str(student))
        st.start("cpg", "--expect", "mid,high")
        at_kill = last = None
        skills_before: list[Skill] = []
        skills_after: list[Skill] = []
        end = time.monotonic() + 240
        while sim.poll() is None and time.monotonic() < end:
            depth.poll()
            if (s := skill.poll()) is not None:
                (skills_before if at_kill is None else skills_after).append(s)
            m = body.wait(0.2)
            if m is None:
                continue
            last = m
            if at_kill is None and m.header.sim_tick >= CAMERA_KILL_TICK:
                at_kill = m
                st.signal("camera", signal.SIGKILL)
            if at_kill is not None and m.header.sim_tick >= at_kill.header.sim_tick + CAMERA_WALK_TICKS:
                break
        assert at_kill is not None, f"the sim did not reach tick {CAMERA_KILL_TICK}: last {last}"
        assert depth.received > 0 and skills_before, "the student decided from no image"
        assert st.procs["camera"].wait(5) == -signal.SIGKILL
        assert st.procs["high"].poll() is None, "the high service died with the camera"
        assert st.alive("high") and st.watch.peers["high"].state == ServiceState.SERVICE_STATE_DEGRADED
    assert last is not None and last.header.sim_tick >= at_kill.header.sim_tick + CAMERA_WALK_TICKS
    assert len(skills_after) >= 3, "the high service stopped sending its last skill"
    assert all(np.allclose(s.z, skills_before[-1].z) for s in skills_after)
    assert not fallen(np.asarray(at_kill.position)[None], np.asarray(at_kill.orientation)[None])[0], (
        f"it fell before the kill: {at_kill.position}"
    )
    assert not fallen(np.asarray(last.position)[None], np.asarray(last.orientation)[None])[0], (
        f"it fell: {at_kill.position} -> {last.position}"
    )
    walked = float(np.linalg.norm(np.asarray(last.position[:2]) - np.asarray(at_kill.position[:2])))
    assert walked > 0.15, f"after the camera was killed the robot moved only {walked:.2f} m"
    print(
        f"camera killed at {at_kill.header.sim_tick * 0.005:.1f} s, then {walked:.2f} m on the last decision: "
        f"{np.round(at_kill.position, 2)} -> {np.round(last.position, 2)}"
    )
