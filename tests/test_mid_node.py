"""The mid service as a subprocess on a test bus that plays its neighbours: decisions on its ticks, the skill of
the high level, garbage dropped and counted, lockstep, high lost; a bad checkpoint refused in one line."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from schemas.clock_pb2 import Clock, ClockMode
from schemas.heartbeat_pb2 import ServiceState
from schemas.proprioception_pb2 import Proprioception
from schemas.skill_pb2 import Skill
from services.bus.config import BusConfig
from services.bus.node import Node, stamp
from services.high.policy_io import HIGH_SPEC
from services.learning.checkpoint import load_policy, random_policy_checkpoint
from services.mid.policy_io import MID_SPEC, mid_observation
from tests.messages import cpg_state_message, home_proprioception
from tests.service_bus import POLL_S, WAIT_S, Bus, beating, next_message, service, stop
from tests.stack import ROOT, free_port, wait_for

pytestmark = pytest.mark.service


@pytest.fixture
def mid_bus() -> Iterator[Bus]:
    bus = Bus("mid")
    try:
        yield bus
    finally:
        bus.close()


def test_mid_service(tmp_path: Path, mid_bus: Bus) -> None:
    bus = mid_bus
    ckpt = random_policy_checkpoint(tmp_path / "mid.pt", MID_SPEC, seed=3)
    policy = load_policy(ckpt, MID_SPEC)
    commands = bus.node.input("cpg_command")
    state = cpg_state_message(11, np.array([0.08, 0.04, 0.035, 0.06, 1.25]), z_norm=0.6)

    def action(tick: int, z: tuple[float, float]) -> np.ndarray:
        return policy(mid_observation(home_proprioception(tick), state, z))

    def decide(tick: int, z: tuple[float, float]) -> None:
        bus.out["proprioception"].put(home_proprioception(tick), tick)
        cmd = next_message(commands, tick, f"the CpgCommand of tick {tick}")
        assert np.array_equal(np.array([*cmd.mu, *cmd.omega]), action(tick, z)), f"tick {tick}"

    args = ("--checkpoint", str(ckpt), "--z", "0.3", "0.4")
    with service(bus, "services.mid", *args) as proc:
        bus.wait_counted("received", "cpg_state", lambda: bus.out["cpg_state"].put(state, 11), "the CpgState")
        decide(12, (0.3, 0.4))  # before any Skill: the --z default
        bus.out["proprioception"].put(home_proprioception(13), 13)  # not a decision tick: no command ...
        decide(24, (0.3, 0.4))  # ... the next one is stamped 24

        with beating(Node("high", BusConfig(robot=bus.robot, hub=bus.hub_endpoint))) as high:
            skill_out = high.output("skill")
            z1 = (-0.6, 0.2)
            bus.wait_counted("received", "skill", lambda: skill_out.put(Skill(z=z1), 24), "the Skill")
            # realtime: the Skill of the last decision's period came after it: decided again at once, with z1
            cmd = next_message(commands, 24, "the CpgCommand of tick 24 again, with the Skill of tick 24")
            assert np.array_equal(np.array([*cmd.mu, *cmd.omega]), action(24, z1))
            bus.wait_state(ServiceState.SERVICE_STATE_RUNNING, sim_tick=25)  # 25: no decision tick
            decide(36, z1)

            # malformed inputs are dropped and counted; the service keeps answering
            garbage = {
                "proprioception": [
                    b"\xff\xfe\x00 not protobuf",
                    Proprioception(joint_pos=[0.0] * 17, imu_quat=[1, 0, 0, 0]).SerializeToString(),
                    home_proprioception(37, gyro=(math.nan, 0.0, 0.0)).SerializeToString(),
                ],
                "cpg_state": [cpg_state_message(38, np.array([0.5, 0.04, 0.035, 0.06, 1.25])).SerializeToString()],
                "skill": [stamp(Skill(z=[0.9, 0.9]), 39).SerializeToString(), b"\x12\x01"],
            }
            for topic, payloads in garbage.items():
                for p in payloads:
                    bus.wait_counted("dropped", topic, lambda t=topic, p=p: bus.put_raw(t, p), f"a drop on {topic}")
            decide(48, z1)

            # lockstep: on a high-level tick the decision waits for that tick's Skill
            z2 = (0.1, -0.7)
            clocks = bus.counter("received", "clock")  # the realtime one of ``service``
            bus.out["clock"].put(Clock(sim_time_s=0.6, mode=ClockMode.CLOCK_MODE_LOCKSTEP, dt_s=0.005), 120)
            wait_for(lambda: bus.counter("received", "clock") > clocks, WAIT_S, "the Clock", POLL_S)
            seen = bus.counter("received", "proprioception")
            bus.out["clock"].put(Clock(sim_time_s=0.6, mode=ClockMode.CLOCK_MODE_LOCKSTEP, dt_s=0.005), 120)
            bus.out["proprioception"].put(home_proprioception(120), 120)
            wait_for(
                lambda: bus.counter("received", "proprioception") > seen,
                WAIT_S,
                "the Proprioception of tick 120",
                POLL_S,
            )
            early = commands.poll()  # a copy of tick 48's command may come (lockstep repeats an answer while the
            assert early is None or early.header.sim_tick == 48  # sim stands at its tick): none of 120, it waits
            skill_out.put(Skill(z=z2), 120)
            cmd = next_message(commands, 120, "the CpgCommand of tick 120")
            assert np.array_equal(np.array([*cmd.mu, *cmd.omega]), action(120, z2))

        # high lost: DEGRADED, the last z is kept
        bus.wait_state(ServiceState.SERVICE_STATE_DEGRADED, sim_tick=121)
        decide(132, z2)
        assert proc.poll() is None
        rc, err = stop(proc)
        assert rc == 0, err
        assert bus.beat is not None and bus.beat.dropped["proprioception"] >= 3


def test_mid_refuses_a_missing_or_incompatible_checkpoint(tmp_path: Path) -> None:
    high = random_policy_checkpoint(tmp_path / "high.pt", HIGH_SPEC, seed=0, n_heights=4, hidden=(16,))
    cases = {tmp_path / "missing.pt": "no such checkpoint file", high: "expected a 'mid' policy"}
    env = {**os.environ, "CNS_ZENOH_HUB": f"tcp/127.0.0.1:{free_port()}", "PYTHONPATH": str(ROOT)}
    procs = {
        p: subprocess.Popen(
            [sys.executable, "-m", "services.mid", "--checkpoint", str(p)],
            env=env,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for p in cases
    }
    for path, proc in procs.items():
        try:
            _, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 2
        assert len(err.strip().splitlines()) == 1 and str(path) in err and cases[path] in err, err
