"""The high-level service (cortex / basal ganglia) in policy mode: the teacher η(a^h | s, s^e), 1.67 Hz.

Methods §3.4, eq. (11)–(18); design brief §1, §4, §7. The other modes: ``commander`` replaces the network by
commands from the command line or the keyboard, ``student_node`` runs the depth-image student (it decides through
``publish_decision`` and holds through ``publish_hold`` as this one does).

On each tick with ``sim_tick % 120 == 0`` the service pairs that tick's Proprioception with the
PrivilegedTerrain of the same tick (the sim publishes it on these ticks only), builds o (v1 layout
below), computes a^h = η(o) (deterministic) and publishes, stamped with the tick,

- ``LateralCommand(delta_m_p = a^h[0:5], z_norm = ‖z‖)`` (lateral pathway: eq. (5) and ω_m = u(‖z‖) Ω),
- ``Skill(z)`` (ventromedial pathway, to the mid level),

with z = a^h[5:7] scaled back onto the unit disk when ‖z‖ > 1 (the actor's tanh gives a square).

Rest at the goal (docs/high.md, "Rest at the goal"): once a PrivilegedTerrain says ``final_reached`` (the sim
latches it), every decision is the rest command instead of the policy's: ``LateralCommand(δm_p = 0, z_norm = 0,
rest = true)`` (the cpg stands at the home stance) and ``Skill(z = 0)`` (``policy_io.REST_ACTION``), down both
pathways; the service stays at rest until it restarts.

High observation, layout v1: ``services.high.policy_io`` (``HIGH_OBS_LAYOUT``, one builder shared with the
in-process task environment ``services.high.env``): s (34, clipped as the mid level's) + PrivilegedTerrain.heights
(n = nx * ny, x-major) + PrivilegedTerrain.target_heading (2). n is fixed by the checkpoint; a PrivilegedTerrain
with another grid size cannot be used (state ERROR).

Degradation (brief §4), documented choice: when no usable PrivilegedTerrain of the decision tick has
arrived within ``HighConfig.terrain_wait_s``, the service holds its last output: it republishes the
last z (Skill) and a LateralCommand with the last ‖z‖ and δm_p = 0 (holding the shape: δm_p is applied
once per message, so resending the last δm_p would keep changing it). Before its first decision
there is nothing to hold and nothing is published (the levels below keep their own defaults). State
DEGRADED while holding.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from schemas.cpg_state_pb2 import CpgState
from schemas.heartbeat_pb2 import ServiceState
from schemas.lateral_command_pb2 import LateralCommand
from schemas.privileged_terrain_pb2 import PrivilegedTerrain
from schemas.proprioception_pb2 import Proprioception
from schemas.skill_pb2 import Skill
from services.bus.config import BusConfig
from services.bus.lifecycle import Stop, loop_state, stop_on_signals
from services.bus.node import Node, Output, is_lockstep
from services.constants import HIGH_PERIOD_TICKS
from services.cpg.morphology import N_MORPH
from services.cpg.rules import CPG_STATE_RULES
from services.high.policy_io import (
    HIGH_SPEC,
    N_TARGETS,
    REST_ACTION,
    decode_action,
    high_observation_vector,
    split_action,
)
from services.mid.policy_io import DecisionGate, clip_to_unit_disk, load_service_policy, proprio_vector

log = logging.getLogger("cns.high")


def high_observation(
    prop: Proprioception, cpg_state: CpgState | None, terrain: PrivilegedTerrain, n_heights: int
) -> np.ndarray:
    """o (34 + n_heights + 2,) float32 of the v1 layout; ValueError if the terrain does not fit."""
    if len(terrain.heights) != n_heights:
        raise ValueError(
            f"PrivilegedTerrain has {len(terrain.heights)} heights ({terrain.nx} x {terrain.ny}), "
            f"the checkpoint expects {n_heights}"
        )
    if len(terrain.target_heading) != N_TARGETS:
        raise ValueError(f"PrivilegedTerrain has {len(terrain.target_heading)} target headings, expected {N_TARGETS}")
    return high_observation_vector(proprio_vector(prop, cpg_state), terrain.heights, terrain.target_heading)


def command_messages(
    delta_m_p: Sequence[float] | np.ndarray, z: Sequence[float] | np.ndarray, rest: bool = False
) -> tuple[LateralCommand, Skill]:
    """(LateralCommand(δm_p clipped to [-1, 1], ‖z‖, rest), Skill(z on the unit disk)) of one decision."""
    d, zz, z_norm = decode_action(
        np.concatenate([np.asarray(delta_m_p, dtype=float).reshape(N_MORPH), np.asarray(z, dtype=float).reshape(2)])
    )
    return LateralCommand(delta_m_p=d.tolist(), z_norm=float(z_norm), rest=rest), Skill(z=zz.tolist())


def publish_command(
    lateral_out: Output,
    skill_out: Output,
    delta_m_p: Sequence[float] | np.ndarray,
    z: np.ndarray,
    tick: int,
    rest: bool = False,
) -> None:
    """Both pathways of one decision, stamped with ``tick``: lateral first, then the skill; ``rest``: stand."""
    lateral, skill = command_messages(delta_m_p, z, rest)
    lateral_out.put(lateral, tick)
    skill_out.put(skill, tick)


def publish_decision(lateral_out: Output, skill_out: Output, action: np.ndarray, tick: int, rest: bool) -> np.ndarray:
    """Publish a^h (7,) of ``tick``, or the rest command (``REST_ACTION``, rest flag) when ``rest``; the z sent (on
    the unit disk), which a hold repeats. The teacher and the student decide through this one function."""
    delta, z = split_action(REST_ACTION if rest else action)
    publish_command(lateral_out, skill_out, delta, z, tick, rest=rest)
    return clip_to_unit_disk(z)


def repeat_decision(lateral_out: Output, skill_out: Output, tick: int) -> None:
    """Lockstep: the decision of ``tick`` again (both pathways, in order) while the sim still stands there
    (``Output.repeat``: a lost put would stall the levels that wait for it)."""
    if lateral_out.repeat(tick):
        skill_out.repeat(tick, period_s=0.0)


def publish_hold(lateral_out: Output, skill_out: Output, last_z: np.ndarray | None, tick: int, rest: bool) -> None:
    """The hold of the module docstring: the last z and ‖z‖ again with δm_p = 0 (shape kept); nothing before the
    first decision (``last_z`` None)."""
    if last_z is not None:
        publish_command(lateral_out, skill_out, np.zeros(N_MORPH), last_z, tick, rest=rest)


@dataclass(frozen=True)
class HighConfig:
    """Settings of the high service in policy mode; built by ``services.high.__main__``."""

    checkpoint: Path
    """policy checkpoint of level "high" (docs/checkpoints.md)"""
    terrain_wait_s: float = 0.2
    """longest wait [s] after a decision tick's proprioception for its PrivilegedTerrain, then hold"""
    lockstep_wait_s: float = 5.0
    """lockstep, before the sim's first PrivilegedTerrain: longest wait [s] for it, then hold (a sim without a task
    publishes none); once one came, the terrain of each decision tick is waited for while the sim lives"""
    poll_period_s: float = 0.002
    """sleep between two polls of the inputs [s]"""
    sim_timeout_s: float = 0.5
    """no proprioception for this long [s]: the sim is absent, state WAITING"""
    catch_up: bool = True
    """realtime: decide on the first tick read of a period whose first tick was overwritten unread, and on the first
    tick read after a start (``DecisionGate``)"""
    torch_threads: int = 1
    """torch intra-op threads"""
    name: str = "high"
    """service name: liveliness token and heartbeat key"""
    bus: BusConfig = field(default_factory=BusConfig.from_env)
    """where the service sits on the bus"""

    def __post_init__(self) -> None:
        for name in ("terrain_wait_s", "lockstep_wait_s", "poll_period_s", "sim_timeout_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.torch_threads < 1:
            raise ValueError(f"torch_threads must be >= 1, got {self.torch_threads}")


def main(cfg: HighConfig, stop: Stop | None = None) -> int:
    """Run the teacher policy until SIGINT/SIGTERM (or ``stop``); exit code 0, or 2 (one line) for a bad checkpoint."""
    policy = load_service_policy(cfg.checkpoint, HIGH_SPEC, cfg.torch_threads)
    if policy is None:
        return 2
    n_heights = policy.field("heights").stop - policy.field("heights").start
    log.info("loaded %s: %d height samples", cfg.checkpoint, n_heights)
    with stop_on_signals(stop) as stop_event, Node(cfg.name, cfg.bus) as node:
        prop_in = node.input("proprioception")
        cpg_in = node.input("cpg_state", rules=CPG_STATE_RULES)
        terrain_in = node.input("privileged_terrain")
        clock_in = node.input("clock")
        lateral_out = node.output("lateral_command")
        skill_out = node.output("skill")
        gate = DecisionGate(HIGH_PERIOD_TICKS, catch_up=cfg.catch_up)
        pending: tuple[Proprioception, float, bool] | None = None  # decision tick's s, since [s], lockstep
        peers = node.watch()
        last_z: np.ndarray | None = None
        holding, resting, terrain_error, tick = False, False, "", 0
        while not stop_event.is_set():
            cpg_in.poll()
            terrain_in.poll()
            clock_in.poll()
            peers.poll()
            if (prop := prop_in.poll()) is not None:
                tick = prop.header.sim_tick
                if gate.due(tick, lockstep=is_lockstep(clock_in)):
                    pending = (prop, time.monotonic(), False)
            if pending is not None:
                prop, since_s, lockstep = pending
                lockstep = lockstep or is_lockstep(clock_in)  # once lockstep, always for this decision
                pending = (prop, since_s, lockstep)
                t = prop.header.sim_tick
                terrain = terrain_in.latest
                fresh = terrain is not None and terrain.header.sim_tick // HIGH_PERIOD_TICKS == t // HIGH_PERIOD_TICKS
                if not lockstep:
                    deadline = since_s + cfg.terrain_wait_s
                elif terrain is None:  # a sim that never published terrain may have no task
                    deadline = since_s + cfg.lockstep_wait_s
                else:  # the sim publishes it with the tick: wait while the sim lives
                    deadline = math.inf if peers.alive("sim", lockstep=True) else 0.0
                if clock_in.latest is None:  # the sim's first Clock says which mode this is: wait for it
                    deadline = math.inf
                if fresh or time.monotonic() > deadline:
                    pending = None
                    decided = False
                    if fresh and terrain is not None:
                        try:
                            o = high_observation(prop, cpg_in.latest, terrain, n_heights)
                            resting |= terrain.final_reached  # at the goal: rest from now on
                            action = REST_ACTION if resting else policy(o)
                            last_z = publish_decision(lateral_out, skill_out, action, t, resting)
                            decided, terrain_error = True, ""
                        except ValueError as e:
                            terrain_error = f"tick {t}: {e}"
                            log.error("holding: %s", terrain_error)
                    holding = not decided
                    if holding:  # hold: same z, shape kept (δm_p = 0)
                        publish_hold(lateral_out, skill_out, last_z, t, resting)
            elif prop_in.latest is not None and is_lockstep(clock_in):  # the sim still stands at the decided tick
                repeat_decision(lateral_out, skill_out, prop_in.latest.header.sim_tick)
            waiting = prop_in.age_s() > cfg.sim_timeout_s
            node.set_state(loop_state(terrain_error, waiting, degraded=holding), terrain_error)
            node.heartbeat(tick)
            stop_event.wait(cfg.poll_period_s)
        node.set_state(ServiceState.SERVICE_STATE_STOPPING)
        node.heartbeat(tick, force=True)
    return 0
