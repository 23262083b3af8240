"""Whole-stack scenarios on the bus: lockstep parity, walking, graceful degradation (brief §2, §4)."""

from __future__ import annotations

import signal
import subprocess
import time
from typing import Any

import numpy as np
import pytest

from schemas.body_state_pb2 import BodyState
from schemas.topics import key as topic_key
from services.bus.node import Input
from services.runtime.observations import up_z
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime
from tests.stack import ROOT, Stack, cpu_burners, steady_mid_checkpoint, wait_for, wait_sim_s

pytestmark = pytest.mark.stack

NOMINAL_HEIGHT_M = 0.062  # home keyframe torso height


def _run_inprocess(ticks: int, seed: int) -> np.ndarray:
    with VecRuntime(RuntimeConfig(n_robots=1, seed=seed)) as rt:
        blocks, rest = divmod(ticks, 12)
        for _ in range(blocks):
            rt.step_mid(None)
        if rest:
            rt.step_ticks(rest)
        return rt.torso_xyz()[0].copy()


def _run_to_end(sim: subprocess.Popen, body: Input, stall_s: float = 60.0) -> Any:
    """The last BodyState of a lockstep sim that stops by itself at --max-ticks (asserts that it did). No wall-time
    cap on the run (a busy machine makes lockstep slow, not wrong): it fails only when the sim stands still for
    ``stall_s``."""
    last = None
    last_progress_s = time.monotonic()
    while sim.poll() is None and time.monotonic() - last_progress_s < stall_s:
        m = body.wait(0.2)
        if m is not None and (last is None or m.header.sim_tick != last.header.sim_tick):
            last_progress_s = time.monotonic()
        last = m if m is not None else last
    tick = last.header.sim_tick if last is not None else None
    assert sim.returncode == 0, f"the lockstep sim stood still at tick {tick} for {stall_s:.0f} s"
    return last


@pytest.mark.parametrize("block_ticks", [1, 12])
def test_lockstep_reproduces_the_inprocess_runtime(block_ticks: int) -> None:
    """One round trip per tick, or one per mid period (the cpg's targets as a block, ``--block-ticks 12``, the
    default): the same robot."""
    ticks, seed = 2000, 3  # 10 s of sim time
    with Stack() as st:
        body = st.probe.input("body_state")
        wires: list[bytes] = []  # as sent (not the probe's own marked wake-up samples on the key: Input.wait)
        st.probe.session.declare_subscriber(
            topic_key("body_state"), lambda s: wires.append(s.payload.to_bytes()) if s.attachment is None else None
        )
        lockstep = ("--clock", "lockstep", "--max-ticks", str(ticks), "--block-ticks", str(block_ticks))
        sim = st.start("sim", *lockstep, "--seed", str(seed))
        st.wait_alive("sim")  # the probe is on the bus before the run starts (the sim waits for the cpg)
        st.start("cpg", "--seed", str(seed))
        last = _run_to_end(sim, body)
    sent = [BodyState.FromString(w) for w in wires]
    wire = max(sent, key=lambda m: m.header.sim_tick)  # the newest
    assert last is not None and last.header.sim_tick == ticks == wire.header.sim_tick
    # blocks: one message per block, the earlier ticks as rows (the last block, from tick 1992, stops at 2000), every
    # tick sent once that way; a service's input reads the newest tick only
    assert [r.header.sim_tick for r in wire.earlier] == (list(range(1993, ticks)) if block_ticks > 1 else [])
    assert sorted({r.header.sim_tick for m in sent for r in [*m.earlier, m]}) == list(range(ticks + 1))
    assert len(sent) < ticks / 11 if block_ticks > 1 else len(sent) > ticks
    assert not last.earlier
    expect = _run_inprocess(ticks, seed)
    assert np.abs(np.asarray(last.position) - expect).max() < 1e-6
    assert expect[0] > 1.0  # it did walk


def _torso(body) -> tuple[np.ndarray, float]:
    m = body.latest
    return np.asarray(m.position), float(up_z(np.asarray(m.orientation)))


def test_kill_and_restart_cpg_realtime() -> None:
    with Stack() as st:
        body, targets = st.probe.input("body_state"), st.probe.input("joint_targets")
        st.start("sim")
        st.start("cpg")
        st.wait_alive("cpg")
        wait_for(lambda: body.poll() and body.latest.header.sim_tick > 400, 30, "2 s of walking")
        x0 = _torso(body)[0][0]
        wait_sim_s(body, 1.0, 10, "a second of walking")
        assert _torso(body)[0][0] - x0 > 0.1  # walking forward

        st.signal("cpg", signal.SIGKILL)
        st.procs["cpg"].wait(5)
        wait_for(lambda: not st.alive("cpg"), 2.0, "cpg loss to be seen")
        targets.poll()
        held = np.asarray(targets.latest.position)
        heights = []
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            if body.wait(0.05) is not None:
                heights.append(_torso(body)[0][2])
        assert min(heights) >= 0.7 * NOMINAL_HEIGHT_M  # stands on the held targets, no collapse
        assert _torso(body)[1] > 0.9
        x_stand = _torso(body)[0][0]

        st.start("cpg")
        jumps, prev = [], held
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            m = targets.wait(0.05)
            if m is not None:
                q = np.asarray(m.position)
                jumps.append(np.abs(q - prev).max())
                prev = q
        assert jumps, "the restarted cpg published nothing"
        assert max(jumps) <= 0.2  # bumpless
        body.poll()
        assert _torso(body)[0][0] - x_stand > 0.1  # walks again


def test_sigstop_of_cpg_is_detected_and_sigcont_recovers() -> None:
    with Stack() as st:
        st.start("sim")
        st.start("cpg")
        st.wait_alive("cpg")
        st.signal("cpg", signal.SIGSTOP)
        t0 = time.monotonic()
        wait_for(lambda: not st.alive("cpg"), 0.5, "the hang to be detected within 0.5 s")
        detected_s = time.monotonic() - t0
        st.signal("cpg", signal.SIGCONT)
        wait_for(lambda: st.alive("cpg"), 2.0, "cpg to recover after SIGCONT")
        assert detected_s <= 0.5


def test_lockstep_parity_with_a_mid_policy(tmp_path) -> None:
    """sim + cpg + mid (a randomly initialised, real network) in lockstep vs the in-process runtime."""
    from services.learning.checkpoint import load_policy, random_policy_checkpoint
    from services.mid.node import DEFAULT_Z
    from services.mid.policy_io import MID_SPEC
    from services.mid.skills import OBS_HIGH, OBS_LOW

    ckpt = tmp_path / "mid.pt"
    random_policy_checkpoint(ckpt, MID_SPEC, seed=5)
    ticks, seed = 2000, 4
    with Stack() as st:
        body = st.probe.input("body_state")
        sim = st.start("sim", "--clock", "lockstep", "--max-ticks", str(ticks), "--seed", str(seed))
        st.wait_alive("sim")
        st.start("mid", "--checkpoint", str(ckpt))
        st.start("cpg", "--seed", str(seed), "--expect", "mid")  # waits for mid before tick 0
        last = None
        end = time.monotonic() + 180
        while sim.poll() is None and time.monotonic() < end:
            m = body.wait(0.2)
            last = m if m is not None else last
        assert sim.returncode == 0
    policy = load_policy(ckpt, MID_SPEC)
    z = np.asarray(DEFAULT_Z)
    with VecRuntime(RuntimeConfig(n_robots=1, seed=seed)) as rt:
        blocks, rest = divmod(ticks, 12)
        for _ in range(blocks + (rest > 0)):
            o = np.clip(np.concatenate([rt.proprioception()[0], z]), OBS_LOW, OBS_HIGH).astype(np.float32)
            a = np.asarray(policy(o), dtype=float)
            if rt.tick + 12 <= ticks:
                rt.step_mid(a[None])
            else:
                rt.cpg.set_action(a[None])
                rt.step_ticks(ticks - rt.tick)
        expect = rt.torso_xyz()[0].copy()
    assert last is not None and last.header.sim_tick == ticks
    assert np.abs(np.asarray(last.position) - expect).max() < 1e-6


def _mid_checkpoint(tmp_path):
    from services.learning.checkpoint import random_policy_checkpoint
    from services.mid.policy_io import MID_SPEC

    ckpt = tmp_path / "mid.pt"
    random_policy_checkpoint(ckpt, MID_SPEC, seed=5)
    return ckpt


def test_kill_high_keeps_walking_and_kill_mid_falls_back_to_the_tripod(tmp_path) -> None:
    with Stack() as st:
        body, cpg_state = st.probe.input("body_state"), st.probe.input("cpg_state")
        st.start("sim")
        st.start("cpg")
        st.start("mid", "--checkpoint", str(steady_mid_checkpoint(tmp_path)))
        st.start("high", "--commander", "--z", "0.9", "0.0")
        for name in ("cpg", "mid", "high"):
            st.wait_alive(name)
        wait_for(lambda: cpg_state.poll() and abs(cpg_state.latest.omega_m - 0.92 * 8 * np.pi) < 1e-6, 20, "‖z‖ = 0.9")

        st.signal("high", signal.SIGKILL)
        wait_for(lambda: not st.alive("high"), 2.0, "high loss to be seen")
        wait_sim_s(cpg_state, 1.0, 10, "the cpg going on without high")
        assert abs(cpg_state.latest.omega_m - 0.92 * 8 * np.pi) < 1e-6  # cpg keeps the last ω_m
        assert st.procs["mid"].poll() is None and st.procs["cpg"].poll() is None

        st.signal("mid", signal.SIGKILL)
        wait_for(lambda: not st.alive("mid"), 2.0, "mid loss to be seen")
        wait_for(
            lambda: (
                cpg_state.poll() and np.allclose(cpg_state.latest.mu, -0.5) and np.allclose(cpg_state.latest.omega, -1)
            ),
            2.0,
            "neutral μ, ω",
        )
        body.poll()
        x0 = body.latest.position[0]
        wait_sim_s(body, 2.0, 20, "two seconds on the tripod")
        assert body.latest.position[0] - x0 > 0.3  # the tripod from α alone walks forward
        assert _torso(body)[1] > 0.9


def test_sigstop_of_every_level_is_detected_within_half_a_second(tmp_path) -> None:
    with Stack() as st:
        st.start("sim")
        st.start("cpg")
        st.start("mid", "--checkpoint", str(_mid_checkpoint(tmp_path)))
        st.start("high", "--commander", "--z", "0.5", "0.0")
        st.start("camera")
        for name in ("sim", "cpg", "mid", "high", "camera"):
            st.wait_alive(name)
            st.signal(name, signal.SIGSTOP)
            t0 = time.monotonic()
            wait_for(lambda n=name: not st.alive(n), 0.5, f"the hang of {name} to be seen within 0.5 s")
            assert time.monotonic() - t0 <= 0.5
            st.signal(name, signal.SIGCONT)
            wait_for(lambda n=name: st.alive(n), 3.0, f"{name} to recover after SIGCONT")


def test_sim_publishes_privileged_terrain_on_a_task() -> None:
    with Stack() as st:
        terrain = st.probe.input("privileged_terrain")
        st.start("sim", "--task", "stairs", "--level", "3")
        st.start("cpg")
        m = wait_for(lambda: terrain.poll(), 30, "privileged terrain")
        assert m.header.sim_tick % 120 == 0
        assert m.nx * m.ny == len(m.heights) == 121
        h = np.asarray(m.heights)
        assert np.ptp(h) < 0.01 and np.all((-0.15 < h) & (h < -0.03))  # flat ground at the start, below the torso
        assert len(m.target_heading) == 2 and np.all(np.abs(m.target_heading) < 0.5)  # both targets ahead


def _high_inprocess(task: str, level: int, task_seed: int, seed: int, ticks: int, decide: Any) -> np.ndarray:
    """The in-process rollout of the bus's robot (``services.high.rollout``): its torso at the end."""
    from services.high.rollout import rollout

    return rollout(task, level, task_seed, seed, ticks, decide, mid_checkpoint=ROOT / "checkpoints/mid/policy.pt")


def test_lockstep_parity_with_a_teacher_on_a_task_course() -> None:
    """sim + cpg + mid + high (the shipped slope teacher) in lockstep on slope level 5 vs the same robot in process:
    torso within 1e-6 m after 20 s (it climbs, reaches the goal and rests there). The mid level waits for the high
    level before its first decision (``--expect high``): else it answers tick 0 with its default z when it joins
    first, and the robot is another one from the first tick on."""
    from services.high.policy_io import HIGH_SPEC
    from services.learning.checkpoint import load_policy
    from services.sim.targets import reached_final
    from services.sim.tasks import build_task

    task, level, task_seed, seed, ticks = "slope", 5, 0, 0, 4000
    teacher_ckpt = ROOT / f"checkpoints/high/{task}/policy.pt"
    with Stack() as st:
        body = st.probe.input("body_state")
        sim = st.start(
            "sim", "--clock", "lockstep", "--max-ticks", str(ticks), "--seed", str(seed),
            "--task", task, "--level", str(level), "--task-seed", str(task_seed),
        )  # fmt: skip
        st.wait_alive("sim")
        st.start("mid", "--checkpoint", str(ROOT / "checkpoints/mid/policy.pt"), "--expect", "high")
        st.start("cpg", "--seed", str(seed), "--expect", "mid,high")
        st.start("high", "--checkpoint", str(teacher_ckpt))
        last = _run_to_end(sim, body)
    teacher = load_policy(teacher_ckpt, HIGH_SPEC)
    expect = _high_inprocess(task, level, task_seed, seed, ticks, lambda rt, scene, o: teacher(o))
    assert last is not None and last.header.sim_tick == ticks
    assert np.abs(np.asarray(last.position) - expect).max() < 1e-6
    assert reached_final(expect[None, :2], build_task(task, level, task_seed).targets_m[None])[0]  # climbed, rests


def test_lockstep_parity_with_the_student_and_the_camera_on_a_task_course() -> None:
    """sim + cpg + mid + high (the shipped student) + camera in lockstep on alley level 5 vs the same robot in
    process, with two CPU-burning processes beside them: torso within 1e-6 m after 20 s. The camera renders the
    image of each decision tick and nothing between (its noise stream then draws what ``RobotCameras`` draws in
    process), the student waits for it."""
    from dataclasses import replace

    import torch

    from services.camera.depth import STUDENT_NOISE
    from services.camera.robots import RobotCameras
    from services.high.student import StudentPilot, load_student

    task, level, task_seed, seed, camera_seed, ticks = "alley", 5, 0, 0, 7, 4000
    student_ckpt = ROOT / "checkpoints/student/policy.pt"
    world = {"CNS_TASK": task, "CNS_TASK_LEVEL": str(level), "CNS_TASK_SEED": str(task_seed)}  # the camera's course
    # two cores kept busy beside the five services (issue 17, item 3): slow, never another robot
    with cpu_burners(2), Stack() as st:
        body = st.probe.input("body_state")
        sim = st.start(
            "sim", "--clock", "lockstep", "--max-ticks", str(ticks), "--seed", str(seed),
            "--task", task, "--level", str(level), "--task-seed", str(task_seed),
        )  # fmt: skip
        st.wait_alive("sim")
        st.start("camera", "--noise", "student", "--seed", str(camera_seed), env=world)
        st.wait_alive("camera", 60.0)  # as the start gate of cns up: the first decision is waited for, not missed
        st.start("mid", "--checkpoint", str(ROOT / "checkpoints/mid/policy.pt"), "--expect", "high")
        st.start("cpg", "--seed", str(seed), "--expect", "mid,high")
        st.start("high", "--policy", str(student_ckpt))
        last = _run_to_end(sim, body)
    pilot = StudentPilot(load_student(student_ckpt)[0], 1)  # its heading memory, as the service keeps it
    torch.set_num_threads(1)  # as the high service runs it
    cams: dict[str, RobotCameras] = {}

    def decide(rt: VecRuntime, scene: Any, o: np.ndarray) -> np.ndarray:
        if not cams:
            cams["c"] = RobotCameras.for_terrain(scene.terrain, noise=replace(STUDENT_NOISE, seed=camera_seed))
        depth = cams["c"].render(rt.qpos(), scene.targets_m[None])
        return pilot(depth, o[None, :34])[0][0]

    try:
        expect = _high_inprocess(task, level, task_seed, seed, ticks, decide)
    finally:
        for c in cams.values():
            c.close()
    assert last is not None and last.header.sim_tick == ticks
    assert np.abs(np.asarray(last.position) - expect).max() < 1e-6
    assert expect[0] > 1.0  # it walked into the alley
