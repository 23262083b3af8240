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
