"""A shipped teacher on the bus (issue 6, item 4): the high service steers the robot along the alley course with the
sim's privileged terrain, and when it is killed mid-crossing the robot keeps walking on its last skill."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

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
        st.start("cpg", "--expect", "mid", "--expect", "high")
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
        st.start("cpg", "--expect", "mid", "--expect", "high")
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
