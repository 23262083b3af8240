"""The cpg service: the spinal cord on the bus, 200 Hz on the sim clock (design brief §1, §4).

On every sim tick t (``clock``) it applies the lateral command, publishes its state
(``cpg_state``: the oscillator at tick t, and m_p and ω_m, which end the mid level's input s),
applies the mid command, advances the CPG one step (eq. (3)) and publishes the joint targets for the
step t -> t+1. While the sim steps, it computes tick t+1 ahead with the inputs held and uses that
unless a command changes them (the CPG is open loop). In realtime the clock input keeps the newest tick only; ticks
the cpg missed (a busy machine) are advanced over (``CATCH_UP_MAX_TICKS``), so the gait runs on sim time, as in
process, not on the cpg's share of the CPU.

Inputs and fallbacks
- ventromedial ``cpg_command`` (mid, every 12 ticks): held until the next one; while the mid level
  is lost (no liveliness token or no heartbeat for 0.3 s) the neutral μ, ω apply, so the tripod
  gait comes from the independent phase α alone;
- lateral ``lateral_command`` (high, every 120 ticks): δm_p applied once per message by eq. (5),
  ‖z‖ sets ω_m, ``rest`` stands at the home stance (``Cpg.set_rest``); while the high level is lost the last
  morphology, ω_m and rest stay.

Blocks (lockstep, ``Clock.block_ticks`` > 1, the sim's default 12): the cpg answers tick t with the targets of
every tick up to the next mid decision in one JointTargets (``ticks``; pose and IK once over the block,
``Cpg.targets``, as the in-process runtime computes a mid period), the sim steps through them and asks again
there, so there is one round trip per mid period instead of one per tick (issue 17, item 2). CpgState then goes
out once per block, for its first tick.

Lockstep (the clock says so): at t = 12k the cpg waits for the mid command stamped t while mid is
alive, at t = 120k likewise for the high level, so the bus stack computes exactly what the
in-process runtime computes. A level counts as lost there only without its liveliness token or after
``LOCKSTEP_HEARTBEAT_TIMEOUT_S`` without a heartbeat: a slow machine is waited for, never answered with neutral
commands. ``expect`` names levels to wait for before tick 0.

Bumpless start: a cpg that starts while the sim is already running (a restart) blends from the
measured joint angles to its own targets over ``ramp_s``, so the targets never jump.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from schemas.clock_pb2 import ClockMode
from schemas.cpg_state_pb2 import CpgState
from schemas.heartbeat_pb2 import ServiceState
from schemas.joint_targets_pb2 import JointTargets
from services.bus.config import BusConfig
from services.bus.lifecycle import Stop, stop_on_signals
from services.bus.node import Input, Node, Output
from services.constants import HIGH_PERIOD_TICKS, MID_PERIOD_TICKS
from services.cpg.cpg import Cpg, draw_initial
from services.cpg.oscillator import CpgVariant, OscillatorState
from services.cpg.rules import LATERAL_COMMAND_RULES
from services.robot.model import default_leg_geometry

log = logging.getLogger("cns.cpg")
SLOW_LEVEL_S = 10.0  # lockstep: a live level this slow to answer is worth a line in the log (not an error)
CATCH_UP_MAX_TICKS = 12
"""realtime: sim ticks the cpg may have missed (its clock input keeps the newest only) and still advances its
oscillator over, so that the gait stays on the sim clock; a longer gap (a stall, SIGSTOP) is not caught up, so the
targets go on from where the sim holds them (bumpless)"""


@dataclass(frozen=True)
class CpgNodeConfig:
    """Settings of the cpg service."""

    variant: CpgVariant = CpgVariant.PAPER
    """oscillator variant (paper, no_alpha, frozen_alpha, cpg_rl; docs/baselines.md)"""
    seed: int = 0
    """seed of the initial phase noise (the draw of the in-process runtime's robot 0)"""
    z_norm: float = 0.5
    """‖z‖ until the high level speaks, sets ω_m"""
    expect: tuple[str, ...] = ()
    """lockstep: levels (mid, high) that must be alive before tick 0 is answered"""
    ramp_s: float = 1.0
    """bumpless start: blend time from the measured joint angles to the CPG's targets [s]"""
    bus: BusConfig = field(default_factory=BusConfig.from_env)
    """where the service sits on the bus (CNS_ZENOH_HUB, CNS_ROBOT, ...)"""


def _command_for(inp: Input, tick: int, level: str, node: Node, lockstep: bool, stop: Stop, state_out: Output):
    """The newest command of a level; in lockstep, the one stamped ``tick``, waited for as long as the level lives
    (``PeerWatch.alive(lockstep=True)``): a slow level is no lost one. Heartbeats go on meanwhile, so the levels
    that wait on this one in turn (the sim) do not take the cpg for hung."""
    msg = inp.poll()
    if not lockstep:
        return msg
    watch = node.watch()
    since_s, told = time.monotonic(), False
    while (msg is None or msg.header.sim_tick != tick) and not stop.requested:
        if not told and time.monotonic() - since_s > SLOW_LEVEL_S:
            log.warning("lockstep: waiting %.0f s for the %s command of tick %d (alive)", SLOW_LEVEL_S, level, tick)
            told = True
        node.heartbeat(tick)
        state_out.repeat(tick)  # CpgState(t), when the mid level waits for it too (``Output.repeat``)
        watch.poll()
        if not watch.alive(level, lockstep=True):
            log.warning("lockstep: %s lost while the cpg waited for its command of tick %d", level, tick)
            return None
        msg = inp.wait(0.01)
    return msg if msg is not None and msg.header.sim_tick == tick else None


def main(cfg: CpgNodeConfig, stop: Stop | None = None) -> int:
    """Run the cpg until SIGINT/SIGTERM (or ``stop``); exit code 0."""
    cpg = Cpg(1, default_leg_geometry(), cfg.variant, z_norm=cfg.z_norm)
    _, cpg.state = draw_initial(np.random.default_rng(cfg.seed), 1, cfg.variant)
    with stop_on_signals(stop) as stop, Node("cpg", cfg.bus) as node:
        clock_in, prop_in = node.input("clock"), node.input("proprioception")
        mid_in, high_in = node.input("cpg_command"), node.input("lateral_command", rules=LATERAL_COMMAND_RULES)
        out_q, out_state = node.output("joint_targets"), node.output("cpg_state", express=False)
        watch = node.watch()
        last_start, last_tick, last_msg = -1, -1, None  # the last answer: first and last tick it covers
        ramp_from: np.ndarray | None = None
        ramp_ticks = max(1, round(cfg.ramp_s * 200))
        ramp_k = 0
        caught_up = 0  # realtime: missed sim ticks the oscillator advanced over
        # (tick, (oscillator, soft-start ticks, rest ticks) after it, targets) computed ahead
        spec: tuple[int, tuple[OscillatorState, np.ndarray, np.ndarray], np.ndarray] | None = None
        ahead: CpgState | None = None  # lockstep: the CpgState of the next block's first tick, sent with this block
        node.set_state(ServiceState.SERVICE_STATE_WAITING)
        while not stop.requested:
            node.heartbeat(max(last_tick, 0))
            clock = clock_in.wait(0.05)
            if last_tick < 0:
                prop_in.poll()  # only a (re)start needs the measured joint angles
            if clock is None:
                if clock_in.age_s() > 0.5:
                    node.set_state(ServiceState.SERVICE_STATE_WAITING)
                continue
            t = int(clock.header.sim_tick)
            if t == last_start and last_msg is not None:  # the sim asks again: answer again
                out_q.put(last_msg, t)
                continue
            if last_start < t <= last_tick:  # a tick of the last block: the sim steps through it, nothing to answer
                continue
            if t < last_start:  # the sim restarted: start over, bumplessly
                last_start = last_tick = -1
            lockstep = clock.mode == ClockMode.CLOCK_MODE_LOCKSTEP
            out_q.set_express(lockstep)  # realtime: batched, so a stalled link to the recorder holds more ticks
            watch.poll()
            if lockstep and last_tick < 0 and not all(watch.alive(s, lockstep) for s in cfg.expect):
                continue  # wait for the expected levels; the sim repeats tick t
            if last_tick < 0 and t > 0:  # joining a running sim: start from the measured joint angles
                if prop_in.latest is None:
                    continue
                ramp_from, ramp_k = np.asarray(prop_in.latest.joint_pos, dtype=float), 0
                cpg.skip_soft_start()  # the blend from the measured joints replaces it
            missed = t - last_tick - 1
            if not lockstep and last_tick >= 0 and 0 < missed <= CATCH_UP_MAX_TICKS:
                cpg.advance(missed)  # the ticks the sim stepped on held targets: the oscillator ran on
                caught_up += missed
                ramp_k += missed if ramp_from is not None else 0  # the bumpless blend runs on sim time too
            mid_alive, high_alive = watch.alive("mid", lockstep), watch.alive("high", lockstep)
            before = _inputs(cpg)
            if not high_alive:
                high_in.poll()  # nobody should be talking: drain and count whatever arrives
            elif not lockstep or t % HIGH_PERIOD_TICKS == 0:
                lat = _command_for(high_in, t, "high", node, lockstep, stop, out_state)
                if lat is not None:
                    cpg.set_lateral(np.asarray(lat.delta_m_p)[None], float(lat.z_norm))
                    cpg.set_rest(lat.rest)
                    if lat.HasField("omega_m"):
                        cpg.omega_m[:] = lat.omega_m
            # CpgState(t): the oscillator at tick t and the m_p, ω_m in effect for the step t -> t+1;
            # the mid level's input at tick t ends with them (the high level reads the one of t-1).
            # A mid decision in lockstep waits for it, so then it goes out first; else after the targets.
            state_msg = _state_msg(cpg)
            mid_decides = mid_alive and lockstep and t % MID_PERIOD_TICKS == 0
            state_sent = False
            if ahead is not None and ahead.header.sim_tick == t:  # it went out with the last block
                state_sent = _unstamped(ahead) == state_msg
                if not state_sent:  # cannot happen (below): send the one of the tick
                    log.error("lockstep: the CpgState(%d) sent ahead differs from the one of its tick", t)
            if mid_decides and not state_sent:
                out_state.put(state_msg, t)
                state_sent = True
            if not mid_alive:
                mid_in.poll()
                cpg.set_neutral_action()
            elif not lockstep or t % MID_PERIOD_TICKS == 0:
                cmd = _command_for(mid_in, t, "mid", node, lockstep, stop, out_state)
                if cmd is not None:
                    cpg.set_action(np.concatenate([cmd.mu, cmd.omega])[None])
            # lockstep: the targets up to the next mid decision in one block, as far as the sim takes them
            n = min(max(int(clock.block_ticks), 1), MID_PERIOD_TICKS - t % MID_PERIOD_TICKS) if lockstep else 1
            if n > 1:  # pose and IK once over the block, as the in-process runtime computes a mid period
                block = cpg.targets(n)[0][0]
            elif spec is not None and spec[0] == t and _same(before, _inputs(cpg)):
                _, (cpg.state, cpg.ticks_since_start, cpg.rest_ticks), q = spec  # computed ahead (open loop)
                block = q[None]
            else:
                block = cpg.step()
            rows = []
            for q in block:
                if ramp_from is not None:
                    ramp_k += 1
                    w = min(1.0, ramp_k / ramp_ticks)
                    q = (1.0 - w) * ramp_from + w * q
                    if w >= 1.0:
                        ramp_from = None
                rows.append(q)
            last_msg = JointTargets(position=np.concatenate(rows).tolist(), ticks=n if n > 1 else 0)
            out_q.put(last_msg, t)
            if not state_sent:
                out_state.put(state_msg, t)  # a block's CpgState: of its first tick only
            last_start, last_tick = t, t + n - 1
            # the block ends at the next mid decision, whose CpgState is known now unless a lateral command may come
            # at that tick (a high decision tick): send it ahead, so that the mid has it when the tick's
            # proprioception arrives and does not wait for the cpg to wake on the clock first (issue 17)
            ahead = None
            if lockstep and n > 1 and mid_alive and (t + n) % MID_PERIOD_TICKS == 0 and (t + n) % HIGH_PERIOD_TICKS:
                ahead = _state_msg(cpg)
                out_state.put(ahead, t + n)
            if n == 1:  # speculate tick t+1 with the inputs held; used unless a command changes them first
                saved = cpg.state.copy(), cpg.ticks_since_start.copy(), cpg.rest_ticks.copy()
                q_next = cpg.step()[0]
                spec = (t + 1, (cpg.state, cpg.ticks_since_start, cpg.rest_ticks), q_next)
                cpg.state, cpg.ticks_since_start, cpg.rest_ticks = saved
            else:
                spec = None
            node.set_state(ServiceState.SERVICE_STATE_RUNNING if mid_alive else ServiceState.SERVICE_STATE_DEGRADED)
        node.set_state(ServiceState.SERVICE_STATE_STOPPING)
        node.heartbeat(max(last_tick, 0), force=True)
        if caught_up:
            log.info("realtime: advanced the oscillator over %d missed sim ticks", caught_up)
    return 0


def _inputs(cpg: Cpg) -> tuple[np.ndarray, ...]:
    return cpg.mu.copy(), cpg.omega.copy(), cpg.morphology.copy(), cpg.omega_m.copy(), cpg.rest.copy()


def _same(a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...]) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def _unstamped(msg: CpgState) -> CpgState:
    out = CpgState()
    out.CopyFrom(msg)
    out.ClearField("header")
    return out


def _state_msg(cpg: Cpg) -> CpgState:
    s = cpg.state
    return CpgState(
        morphology=cpg.morphology[0].tolist(),
        omega_m=float(cpg.omega_m[0]),
        mu=cpg.mu[0].tolist(),
        omega=cpg.omega[0].tolist(),
        r=s.r[0].tolist(),
        r_dot=s.v[0].tolist(),
        theta=s.theta[0].tolist(),
        alpha=s.alpha[0].tolist(),
        phase=cpg.phase()[0].tolist(),
    )
