"""The mid-level service (cerebellum / M1): the skill policy π(a|s, z) on the bus, 16.67 Hz on the sim clock.

Methods §3.3, eq. (6)–(10); design brief §1, §3, §4.

Each Proprioception of a tick with ``sim_tick % 12 == 0`` gives one decision: o = [s, z]
(``policy_io.mid_observation``, s with the latest CpgState's morphology and ω_m), a = π(o)
(deterministic, tanh(mean)), published as a CpgCommand stamped with that same tick. In lockstep mode
the cpg waits for this command before it computes the block of ticks 12k..12k+11.

z is the latest Skill of the high level. In realtime a Skill that arrives after the decision of its own mid period
(the high level decides the same tick, and its answer comes a few ticks later) makes the mid decide again at once
on the newest proprioception, so the new z acts from there rather than from the next period (in process it acts
from the high level's tick). Before any Skill arrives, ``MidConfig.default_z`` (0.5, 0):
straight ahead at half speed, which matches the ‖z‖ = 0.5 a freshly started cpg uses for ω_m, so a
stack without a high level walks forward. When the high level is lost (PeerWatch: liveliness gone or
heartbeat missed) the last z is kept and the state is DEGRADED (brief §4).

Lockstep parity: every decision waits for the CpgState of its tick; on high-level ticks
(``sim_tick % 120 == 0``), in lockstep mode (Clock.mode) and while the high level is alive, it also
waits for the Skill of that tick, since in process the high level decides first and the mid level acts with
the new z. Both waits last as long as the level waited for lives (``PeerWatch.alive(lockstep=True)``: its
liveliness token, and a heartbeat within ``LOCKSTEP_HEARTBEAT_TIMEOUT_S``), not a fixed time: the sim stands
meanwhile, and a slow machine must not make another robot. ``MidConfig.expect`` names levels (``high``) that
must be alive before the first decision in lockstep: a mid level that answered tick 0 before the high level
joined would have acted with ``default_z`` where in process the high level's first z acts, and the cpg (waiting
for the same levels, ``--expect``) would take that command.

States: WAITING (no proprioception for ``sim_timeout_s``: the sim is absent; idles without error),
DEGRADED (a high level was seen and is lost), ERROR (the policy gave a non-finite action, nothing
published), RUNNING otherwise. A malformed input message is dropped and counted by the bus layer
(Heartbeat.dropped); nothing else happens.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from schemas.heartbeat_pb2 import ServiceState
from schemas.proprioception_pb2 import Proprioception
from services.bus.config import BusConfig
from services.bus.lifecycle import Stop, loop_state, stop_on_signals
from services.bus.node import Node, is_lockstep
from services.constants import HIGH_PERIOD_TICKS, MID_PERIOD_TICKS
from services.cpg.rules import CPG_STATE_RULES
from services.mid.policy_io import (
    MID_SPEC,
    SKILL_RULES,
    DecisionGate,
    action_to_cpg_command,
    load_service_policy,
    mid_observation,
    skill_z,
)

log = logging.getLogger("cns.mid")
IDLE_WAIT_S = 0.05  # longest sleep without a decision pending (heartbeats come from this loop, at 10 Hz)

DEFAULT_Z = (0.5, 0.0)  # [-] forward at half speed; ‖z‖ = 0.5 is the cpg's initial ω_m setting


@dataclass(frozen=True)
class MidConfig:
    """Settings of the mid service; built by ``services.mid.__main__`` from the command line."""

    checkpoint: Path
    """policy checkpoint of level "mid" (docs/checkpoints.md)"""
    default_z: tuple[float, float] = DEFAULT_Z
    """skill z [-] used until the first Skill message arrives; inside the unit disk"""
    poll_period_s: float = 0.001
    """sleep between two polls of the inputs [s]; bounds the added latency of a decision"""
    sim_timeout_s: float = 0.5
    """no proprioception for this long [s]: the sim is absent, state WAITING"""
    catch_up: bool = True
    """realtime: act on the first tick read of a period whose first tick was overwritten unread, and on the first
    tick read after a start (``DecisionGate``)"""
    expect: tuple[str, ...] = ()
    """lockstep: levels (high) that must be alive before the first decision (waited for as long as it takes)"""
    torch_threads: int = 1
    """torch intra-op threads; one is fastest for a batch of one and leaves the cores to the sim"""
    name: str = "mid"
    """service name: liveliness token and heartbeat key"""
    bus: BusConfig = field(default_factory=BusConfig.from_env)
    """where the service sits on the bus (CNS_ZENOH_HUB, CNS_ROBOT, ...)"""

    def __post_init__(self) -> None:
        zx, zy = self.default_z
        if not (math.isfinite(zx) and math.isfinite(zy) and math.hypot(zx, zy) <= 1.0):
            raise ValueError(f"default_z {self.default_z} must lie in the unit disk")
        for name in ("poll_period_s", "sim_timeout_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.torch_threads < 1:
            raise ValueError(f"torch_threads must be >= 1, got {self.torch_threads}")


def main(cfg: MidConfig, stop: Stop | None = None) -> int:
    """Run the mid service until SIGINT/SIGTERM (or ``stop``); exit code 0, or 2 (one line) for a bad checkpoint."""
    policy = load_service_policy(cfg.checkpoint, MID_SPEC, cfg.torch_threads)
    if policy is None:
        return 2
    log.info("loaded %s (%s)", cfg.checkpoint, policy.meta.get("notes") or policy.meta.get("command", ""))
    with stop_on_signals(stop) as stop_event, Node(cfg.name, cfg.bus) as node:
        prop_in = node.input("proprioception")
        cpg_in = node.input("cpg_state", rules=CPG_STATE_RULES)
        skill_in = node.input("skill", rules=SKILL_RULES)
        clock_in = node.input("clock")
        command_out = node.output("cpg_command")
        peers = node.watch()
        gate = DecisionGate(MID_PERIOD_TICKS, catch_up=cfg.catch_up)
        z = np.asarray(cfg.default_z, dtype=float)
        skill_seen = False
        pending: tuple[Proprioception, bool] | None = None  # decision waiting for its inputs, lockstep
        action_error = ""
        tick = 0
        decided_tick, decided_z_tick, z_tick = -1, -1, -1  # the last decision's tick and its Skill's; the Skill's
        redecisions = 0  # realtime: decisions taken again when the high level's z of their period came after them
        woke: Proprioception | None = None  # what the idle wait below received
        while not stop_event.is_set():
            peers.poll()
            cpg_in.poll()
            clock_in.poll()
            redo = False
            wait_for_cpg = wait_for_skill = False  # what a pending decision waits for (lockstep)
            if (skill := skill_in.poll()) is not None:
                z, skill_seen = skill_z(skill), True
                # realtime: the high level decided the tick of this period's decision, which went out first with
                # the old z; decide again now, as in process the new z acts from the high level's tick on
                redo = (
                    decided_tick // MID_PERIOD_TICKS == skill.header.sim_tick // MID_PERIOD_TICKS
                    and decided_z_tick != skill.header.sim_tick
                    and not is_lockstep(clock_in)
                )
                z_tick = skill.header.sim_tick
            prop, woke = (woke if woke is not None else prop_in.poll()), None
            if prop is not None:
                tick = prop.header.sim_tick
                if gate.due(tick, lockstep=is_lockstep(clock_in)):
                    pending = prop, False
            if redo and pending is None and prop_in.latest is not None:
                pending = prop_in.latest, False
                redecisions += 1
            high_alive = peers.alive("high")
            if pending is not None:
                prop, lockstep = pending
                t = prop.header.sim_tick
                # once lockstep, always for this decision: a Clock that ages while the sim stands is no realtime
                lockstep = lockstep or is_lockstep(clock_in)
                pending = prop, lockstep
                # the sim's first Clock says which mode this is: a mid level that joins while the sim repeats tick 0
                # may hear the tick's proprioception first. Before the first decision in lockstep: the expected
                # levels and the cpg (whose CpgState(0) carries the high level's first m_p), as long as it takes.
                waiting_for_level = clock_in.latest is None or (
                    lockstep and command_out.sent == 0 and not all(peers.alive(s) for s in (*cfg.expect, "cpg"))
                )
                wait_for_skill = (
                    t % HIGH_PERIOD_TICKS == 0
                    and lockstep
                    and peers.alive("high", lockstep=True)
                    and (skill_in.latest is None or skill_in.latest.header.sim_tick != t)
                )
                # lockstep: s ends with the m_p, ω_m in effect at tick t, which CpgState(t) carries (the
                # cpg publishes it before it waits for this command)
                wait_for_cpg = (
                    lockstep
                    and peers.alive("cpg", lockstep=True)
                    and (cpg_in.latest is None or cpg_in.latest.header.sim_tick != t)
                )
                if not (waiting_for_level or wait_for_skill or wait_for_cpg):
                    pending = None
                    try:
                        command = action_to_cpg_command(policy(mid_observation(prop, cpg_in.latest, z)))
                    except ValueError as e:
                        action_error = f"tick {t}: {e}"
                        log.error("no command: %s", action_error)
                    else:
                        action_error = ""
                        command_out.put(command, t)
                        decided_tick, decided_z_tick = t, z_tick
            elif prop_in.latest is not None and is_lockstep(clock_in):  # the sim still stands at the decided tick
                command_out.repeat(prop_in.latest.header.sim_tick)
            waiting = prop_in.age_s() > cfg.sim_timeout_s
            node.set_state(loop_state(action_error, waiting, degraded=skill_seen and not high_alive), action_error)
            node.heartbeat(tick)
            if pending is None:  # idle: sleep until the next proprioception (woken at once when it comes)
                woke = prop_in.wait(IDLE_WAIT_S)
            elif wait_for_cpg and not wait_for_skill:  # only the CpgState of its tick: woken when it comes (the
                cpg_in.wait(cfg.poll_period_s)  # loop reads its ``latest``; a Skill must go through the poll above)
            else:  # the Skill of its tick, or a level to come up: look again soon
                stop_event.wait(cfg.poll_period_s)
        node.set_state(ServiceState.SERVICE_STATE_STOPPING)
        node.heartbeat(tick, force=True)
        log.info(
            "stopping after %d commands (%d late decisions, %d taken again for a late z, %d repeated in lockstep)",
            command_out.sent,
            gate.late_decisions,
            redecisions,
            command_out.repeated,
        )
    return 0
