"""A shipped teacher on the bus (issue 6, item 4): the high service steers the robot along the alley course with the
sim's privileged terrain, and when it is killed mid-crossing the robot keeps walking on its last skill."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from services.sim import tasks
from tests.stack import ROOT, Stack

MID = ROOT / "checkpoints" / "mid" / "policy.pt"
TEACHER = ROOT / "checkpoints" / "high" / "alley" / "policy.pt"
KILL_TICK = 3000  # 15 s: the teacher needs ~30-40 s for level 5, so this is mid-crossing
END_TICK = 5000  # 10 s on the last skill


@pytest.mark.skipif(not (MID.exists() and TEACHER.exists()), reason="no shipped mid policy or alley teacher")
def test_the_alley_teacher_steers_on_the_bus_and_killing_it_leaves_the_robot_walking() -> None:
    scene = tasks.build_task("alley", 5, 0)
    with Stack() as st:
        body = st.probe.input("body_state")
        task = ("--task", "alley", "--level", "5", "--task-seed", "0")
        sim = st.start("sim", "--clock", "lockstep", "--max-ticks", str(END_TICK), *task)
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
            if at_kill is None and m.header.sim_tick >= KILL_TICK:
                at_kill = m
                st.signal("high", signal.SIGKILL)
        assert sim.returncode == 0, "the sim did not finish"
        assert st.procs["high"].wait(5) == -signal.SIGKILL
    assert at_kill is not None and last is not None and last.header.sim_tick == END_TICK

    xy_kill, xy_end = np.asarray(at_kill.position[:2]), np.asarray(last.position[:2])
    p_kill = float(tasks.progress(scene.start_xy_m[None], xy_kill[None], scene.targets_m[None])[0])
    assert p_kill > 0.2, f"the teacher made {p_kill:.2f} of the way in {KILL_TICK * 0.005:g} s"
    assert not tasks.fallen(np.asarray(last.position)[None], np.asarray(last.orientation)[None])[0], "it fell"
    walked = float(np.linalg.norm(xy_end - xy_kill))
    assert walked > 0.3, f"after high was killed the robot moved only {walked:.2f} m in 10 s"
