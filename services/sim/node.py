"""The sim service: MuJoCo plays the body on the bus (design brief §1–4).

Every tick it publishes ``proprioception`` (what the robot's own sensors read), ``body_state``
(ground truth) and ``clock``; it applies the newest valid ``joint_targets`` and holds the last
ones when the cpg is silent, so the robot stands instead of collapsing (brief §4).

Clocks
- ``realtime``: steps at 200 Hz of wall time with the latest targets, as a robot would;
- ``lockstep``: steps tick t -> t+1 only when the joint targets of tick t have arrived. The cpg may answer a block
  of ticks at once (``JointTargets.ticks``, at most ``Clock.block_ticks``: a mid period by default, since the CPG
  is open loop between mid commands); the sim then steps through the block and publishes once, at its last tick:
  the clock, and the proprioception and body state of that tick carrying the block's earlier ticks as rows
  (``earlier``; the recorder writes each as a message of its own), and asks again at that tick (issue 17, item 2:
  one round of messages per mid period). It waits
  for the cpg's first answer; once the cpg has been seen and is then lost (no liveliness token, or
  ``LOCKSTEP_HEARTBEAT_TIMEOUT_S`` without a heartbeat: a slow cpg is waited for), it steps with the held
  targets every ``lockstep_timeout_s``. In lockstep the bus stack reproduces the in-process
  runtime (``VecRuntime``) for the same seed: same model, same initial noise
  (``cpg.draw_initial``: the joint draw comes first in the seed's stream), same per-step physics, same sensor timing.

Start gate (``--start-gate``, as ``cns up`` starts it): tick 0 is held, no physics step, until the
launcher opens the gate (services/bus/gate.py), so the episode clock starts when every level is healthy.

The sim is the Zenoh hub by default (it listens on CNS_ZENOH_HUB); see services/bus/config.py.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import mujoco
import numpy as np

from schemas.body_state_pb2 import BodyState
from schemas.clock_pb2 import Clock, ClockMode
from schemas.heartbeat_pb2 import ServiceState
from schemas.joint_targets_pb2 import JointTargets
from schemas.privileged_terrain_pb2 import PrivilegedTerrain
from schemas.proprioception_pb2 import Proprioception
from services.bus.config import BusConfig
from services.bus.gate import StartGate
from services.bus.lifecycle import Stop, stop_on_signals
from services.bus.node import REPEAT_PERIOD_S, Node, stamp
from services.bus.validate import Rule, Rules
from services.constants import CPG_DT_S, HIGH_PERIOD_TICKS, MID_PERIOD_TICKS, N_JOINTS, N_LEGS
from services.robot.frames import yaw_from_quat
from services.robot.geometry import LegGeometry
from services.robot.initial import JOINT_NOISE_RAD, draw_joint_noise, reset_to_home
from services.robot.model import FULL_PHYSICS, leg_geometry, load_model, model_index, sensor_layout
from services.sim.damage import LegDamage
from services.sim.scanner import HeightScanner
from services.sim.targets import reached_final, target_headings
from services.sim.tasks import TaskScene

ClockName = Literal["realtime", "lockstep"]
GATE_POLL_S = 0.005
"""how often a sim held at the start gate looks whether it opened [s]"""
GATE_REPUBLISH_S = 0.1
"""how often a sim held at the start gate publishes tick 0 again [s]"""


@dataclass(frozen=True)
class SimConfig:
    """Settings of the sim service."""

    clock: ClockName = "realtime"
    """realtime (200 Hz wall timer) or lockstep (step when the cpg answered the tick)"""
    seed: int = 0
    """seed of the initial-state noise (the same draw as the in-process runtime's robot 0)"""
    scene: str = "flat"
    """scene of services.robot.model.SCENES"""
    lockstep_timeout_s: float = 0.05
    """lockstep: with the cpg lost, step on held targets this often [s]"""
    max_ticks: int = 0
    """stop after this many ticks (0: run until a signal)"""
    broken_legs: tuple[str, ...] = ()
    """legs broken from the start (Fig. 5), e.g. ("LM",)"""
    world: TaskScene | None = None
    """a course of services.sim.tasks (task, environment or user map) instead of ``scene``"""
    joint_noise_rad: float = JOINT_NOISE_RAD
    """uniform noise on the initial joint angles [rad], as the in-process runtime draws it"""
    start_gate: bool = False
    """hold tick 0 until the launcher of this host opens the start gate (services.bus.gate; ``cns up``)"""
    block_ticks: int = MID_PERIOD_TICKS
    """lockstep: the most ticks stepped on one block of targets (``Clock.block_ticks``; 1: one answer per tick)"""
    bus: BusConfig = field(default_factory=lambda: BusConfig.from_env(is_hub=True))
    """where the service sits on the bus; the sim is the hub (it listens on CNS_ZENOH_HUB)"""


def joint_target_rules(geometry: LegGeometry) -> Rules:
    """The sim's own check of JointTargets: each of the 18 targets inside its joint's range [rad] of the
    MJCF, so an out-of-range command never reaches an actuator (the bus alone knows only the size)."""
    low, high = tuple(geometry.joint_low_rad.reshape(-1)), tuple(geometry.joint_high_rad.reshape(-1))
    return Rules({"position": Rule(N_JOINTS, low, high, rows="ticks")})


def target_row(msg: JointTargets | None, tick: int) -> np.ndarray | None:
    """The 18 targets [rad] ``msg`` holds for ``tick`` (one tick, or a row of a block), None if it covers it not."""
    if msg is None:
        return None
    i = tick - int(msg.header.sim_tick)
    if not 0 <= i < max(int(msg.ticks), 1):
        return None
    return np.asarray(msg.position[i * N_JOINTS : (i + 1) * N_JOINTS], dtype=np.float64)


class Body:
    """One MuJoCo hexapod with the initial state of the in-process runtime's robot 0."""

    def __init__(self, cfg: SimConfig) -> None:
        self.scene = cfg.world
        self.model = load_model(cfg.scene) if self.scene is None else self.scene.model()
        self.scanner = None if self.scene is None else HeightScanner(self.model)
        self.data = mujoco.MjData(self.model)
        self.index = model_index(self.model)
        self.sensors = sensor_layout(self.model)
        reset_to_home(self.model, self.data)
        joint_noise = draw_joint_noise(np.random.default_rng(cfg.seed), 1, cfg.joint_noise_rad)
        self.data.qpos[self.index.joint_qpos] += joint_noise[0]
        self.data.ctrl[self.index.actuator] = self.data.qpos[self.index.joint_qpos]  # hold the reset pose
        mujoco.mj_forward(self.model, self.data)
        self.tick = 0
        self.final_reached = False
        """the torso has come within the success radius of the course's final target (latched)"""
        self.damage = LegDamage(1)
        for leg in cfg.broken_legs:
            self.damage.set(leg)

    def apply(self, position_rad: np.ndarray) -> None:
        self.data.ctrl[self.index.actuator] = self.damage.targets(position_rad[None])[0]

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data)
        self.tick += 1
        if self.scene is not None and not self.final_reached:
            xy = self.data.qpos[self.index.root_qpos][None, :2]
            self.final_reached = bool(reached_final(xy, self.scene.targets_m[None])[0])

    def state(self) -> np.ndarray:
        out = np.empty(mujoco.mj_stateSize(self.model, FULL_PHYSICS))
        mujoco.mj_getState(self.model, self.data, out, FULL_PHYSICS)
        return out

    def proprioception(self) -> Proprioception:
        sd = self.data.sensordata
        contact = sd[self.sensors.foot_contact].reshape(N_LEGS, 4)
        return Proprioception(
            joint_pos=self.damage.feedback(sd[self.sensors.joint_pos][None])[0].tolist(),
            imu_quat=sd[self.sensors.quat].tolist(),
            imu_gyro=sd[self.sensors.gyro].tolist(),
            imu_accel=sd[self.sensors.accel].tolist(),
            foot_contact=(contact[:, 0] > 0.5).tolist(),
            foot_force=(-contact[:, 1:]).reshape(-1).tolist(),  # ground reaction on the foot, world frame
        )

    def privileged_terrain(self) -> PrivilegedTerrain | None:
        """Height samples around the torso (yaw frame) and headings to the two targets (teacher input)."""
        if self.scanner is None or self.scene is None:
            return None
        q = self.data.qpos[self.index.root_qpos]
        xyz, yaw = q[None, :3], yaw_from_quat(q[None, 3:7])
        scan = self.scanner.heights(xyz, yaw)[0]  # (ny, nx): row along y, column along x
        d = target_headings(xyz[:, :2], yaw, self.scene.targets_m[None])[0]  # (2 targets, (forward, left))
        c = self.scanner.cfg
        return PrivilegedTerrain(
            nx=c.nx,
            ny=c.ny,
            spacing_m=c.spacing_m,
            center_x_m=c.center_ahead_m,
            center_y_m=0.0,
            heights=scan.T.reshape(-1).tolist(),  # x-major, as the message lays it out
            target_heading=np.arctan2(d[:, 1], d[:, 0]).tolist(),  # eq. (13) as angles in the yaw frame
            final_reached=self.final_reached,  # the high level rests
        )

    def body_state(self) -> BodyState:
        q, v = self.data.qpos[self.index.root_qpos], self.data.qvel[self.index.root_qvel]
        return BodyState(
            position=q[:3].tolist(),
            orientation=q[3:7].tolist(),
            linear_velocity=v[:3].tolist(),
            angular_velocity=v[3:].tolist(),
        )


def _hold_until_gate(node: Node, publish: Callable[[], None], stop: Stop) -> None:
    """The body stands still until the start gate opens: tick 0 again every ``GATE_REPUBLISH_S`` (levels
    that join meanwhile see it and answer it), heartbeats (the sim is healthy), no physics step."""
    gate = StartGate(node.session, node.robot, node.host)
    node.set_state(ServiceState.SERVICE_STATE_WAITING)
    last_publish_s = time.monotonic()
    try:
        while not stop.requested and not gate.open():
            node.heartbeat(0)
            if time.monotonic() - last_publish_s > GATE_REPUBLISH_S:
                publish()
                last_publish_s = time.monotonic()
            time.sleep(GATE_POLL_S)
    finally:
        gate.close()
    node.set_state(ServiceState.SERVICE_STATE_RUNNING)


def main(cfg: SimConfig, stop: Stop | None = None) -> int:
    """Run the sim until SIGINT/SIGTERM, ``stop`` or ``cfg.max_ticks``; exit code 0."""
    body = Body(cfg)
    mode = ClockMode.CLOCK_MODE_LOCKSTEP if cfg.clock == "lockstep" else ClockMode.CLOCK_MODE_REALTIME
    block_ticks = cfg.block_ticks if cfg.clock == "lockstep" else 0
    with stop_on_signals(stop) as stop, Node("sim", cfg.bus) as node:
        # express in lockstep, where the next tick waits on it; batched in realtime, where the 200 Hz streams share
        # the queued batches of a stalled link (the soak's recorder lost runs of clocks when each was a batch)
        out_clock = node.output("clock", express=cfg.clock == "lockstep")
        out_prop, out_body = node.output("proprioception", express=False), node.output("body_state", express=False)
        targets = node.input("joint_targets", rules=joint_target_rules(leg_geometry(body.model)))
        damage_in = node.input("leg_damage")
        out_terrain = node.output("privileged_terrain")
        watch = node.watch()

        # lockstep: the ticks stepped inside a block, published with its last one (``put_block``): one round of
        # messages per block, not one per tick (issue 17; the recorder writes every tick as before)
        rows: list[tuple[Proprioception, BodyState]] = []

        def publish() -> None:
            t = body.tick
            clock = Clock(sim_time_s=t * CPG_DT_S, mode=mode, dt_s=CPG_DT_S, block_ticks=block_ticks)
            out_clock.put(clock, t)  # first: it paces the cpg
            out_prop.put_block(body.proprioception(), [p for p, _ in rows], t)
            out_body.put_block(body.body_state(), [b for _, b in rows], t)
            rows.clear()
            if t % HIGH_PERIOD_TICKS == 0 and (terrain := body.privileged_terrain()) is not None:
                out_terrain.put(terrain, t)

        node.set_state(ServiceState.SERVICE_STATE_RUNNING)
        publish()
        if cfg.start_gate:
            _hold_until_gate(node, publish, stop)
        cpg_seen = False
        block: JointTargets | None = None  # lockstep: the newest targets, one tick or a block of them
        next_s = time.monotonic()
        last_publish_s = time.monotonic()
        while not stop.requested and (cfg.max_ticks <= 0 or body.tick < cfg.max_ticks):
            node.heartbeat(body.tick)
            for cmd in damage_in.poll_all():  # Fig. 5: break or repair a leg
                leg = cmd.leg_name if cmd.WhichOneof("leg") == "leg_name" else int(cmd.leg_index)
                body.damage.set(leg, cmd.broken, np.asarray(cmd.fixed_joint_pos) if cmd.fixed_joint_pos else None)
                body.apply(body.data.ctrl[body.index.actuator].copy())  # at once, also on held targets
            watch.poll()
            cpg_alive = watch.alive("cpg", lockstep=cfg.clock == "lockstep")
            cpg_seen |= cpg_alive
            if cfg.clock == "lockstep":
                row = target_row(block, body.tick)
                if row is None and (msg := targets.wait(cfg.lockstep_timeout_s)) is not None:
                    block = msg
                    row = target_row(block, body.tick)
                if row is not None:
                    body.apply(row)
                elif cpg_alive or not cpg_seen:
                    if time.monotonic() - last_publish_s > REPEAT_PERIOD_S:  # late joiners still get tick t
                        publish()
                        last_publish_s = time.monotonic()
                    node.set_state(
                        ServiceState.SERVICE_STATE_WAITING if not cpg_seen else ServiceState.SERVICE_STATE_RUNNING
                    )
                    continue
                else:
                    node.set_state(ServiceState.SERVICE_STATE_DEGRADED)  # cpg lost: hold the last targets
            else:
                msg = targets.poll()
                if msg is not None:  # realtime: one tick's targets (the first row of a block)
                    body.apply(np.asarray(msg.position[:N_JOINTS]))
                node.set_state(ServiceState.SERVICE_STATE_RUNNING if cpg_alive else ServiceState.SERVICE_STATE_DEGRADED)
                next_s += CPG_DT_S
                delay = next_s - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                elif delay < -0.1:  # far behind (machine stalled): do not try to catch up
                    next_s = time.monotonic()
            body.step()
            if cfg.clock == "lockstep" and target_row(block, body.tick) is not None:  # inside a block
                rows.append((stamp(body.proprioception(), body.tick), stamp(body.body_state(), body.tick)))
                continue
            publish()
            last_publish_s = time.monotonic()
        if rows:  # stopped inside a block (``max_ticks``): its last tick goes out with the earlier ones
            rows.pop()
            publish()
        node.set_state(ServiceState.SERVICE_STATE_STOPPING)
        node.heartbeat(body.tick, force=True)
    return 0
