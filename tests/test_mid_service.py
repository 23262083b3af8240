"""The shipped mid-level policy on the bus: a skill sent by the high level moves the robot along the heading
that the same policy gives that skill in process (issue 5, item 4)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from services.learning.checkpoint import load_policy
from services.mid.lsd import policy_observation
from services.mid.policy_io import MID_SPEC
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime
from tests.stack import ROOT, Stack

pytestmark = pytest.mark.stack

CHECKPOINT = ROOT / "checkpoints" / "mid" / "policy.pt"
SECONDS = 10.0
TICKS = round(SECONDS / 0.005)


def inprocess_xy(z: tuple[float, float], seconds: float, seed: int = 0) -> np.ndarray:
    """Torso xy path (steps, 2) of one default-morphology robot under the policy with skill z, as training runs it."""
    policy = load_policy(CHECKPOINT, MID_SPEC)
    z_arr = np.asarray(z, dtype=float)
    norm = float(np.linalg.norm(z_arr))
    with VecRuntime(RuntimeConfig(n_robots=1, seed=seed, z_norm=norm)) as rt:
        path = [rt.torso_xyz()[0, :2].copy()]
        for _ in range(round(seconds / 0.06)):
            rt.step_mid(np.asarray(policy(policy_observation(rt, z_arr[None])), dtype=float))
            path.append(rt.torso_xyz()[0, :2].copy())
    return np.asarray(path)


def heading_deg(d: np.ndarray) -> float:
    return math.degrees(math.atan2(d[1], d[0]))


def angle_diff_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


@pytest.mark.skipif(not CHECKPOINT.exists(), reason="no shipped mid checkpoint")
def test_a_skill_on_the_bus_moves_the_robot_along_its_learned_heading() -> None:
    # the unit skill whose learned heading is furthest from straight ahead (what a skill-less tripod does)
    candidates = [(math.cos(a), math.sin(a)) for a in np.radians([90.0, 180.0, 270.0])]
    ref = {z: inprocess_xy(z, SECONDS) for z in candidates}
    z = max(candidates, key=lambda c: angle_diff_deg(heading_deg(ref[c][-1] - ref[c][0]), 0.0))
    ref_d = ref[z][-1] - ref[z][0]
    assert np.linalg.norm(ref_d) > 1.0, f"in process the skill {z} moved only {np.linalg.norm(ref_d):.2f} m"

    # lockstep: the cpg waits for mid and high before tick 0, so the high level's ‖z‖ (ω_m) and z act from the
    # first tick, as in process; the sim is the hub, so it starts first and repeats tick 0 until the cpg answers
    with Stack() as st:
        body = st.probe.input("body_state")
        sim = st.start("sim", "--clock", "lockstep", "--max-ticks", str(TICKS))
        st.wait_alive("sim", 30.0)
        st.start("mid", "--checkpoint", str(CHECKPOINT), "--z", f"{z[0]:.6f}", f"{z[1]:.6f}")
        st.start("high", "--commander", "--z", f"{z[0]:.6f}", f"{z[1]:.6f}")
        st.start("cpg", "--expect", "mid,high")
        last, end = None, time.monotonic() + 180
        while sim.poll() is None and time.monotonic() < end:
            m = body.wait(0.2)
            last = m if m is not None else last
        assert sim.returncode == 0
    assert last is not None and last.header.sim_tick == TICKS, "the sim did not reach 10 s"
    assert last.position[2] > 0.02, "the robot is down"
    d = np.asarray(last.position[:2]) - ref[z][0]

    err = angle_diff_deg(heading_deg(d), heading_deg(ref_d))
    assert err < 25.0, f"bus heading {heading_deg(d):.0f}° vs in process {heading_deg(ref_d):.0f}° for z = {z}"
    assert np.linalg.norm(d) > 0.6 * np.linalg.norm(ref_d)
