"""``cns bench bus``: round trips on the bus and the lockstep real-time factor, in one run.

- ``raw_rtt_us``: bare zenoh-python ping-pong between two processes (the pong process answers from
  its subscriber callback, like zenoh's own z_pong), 160-byte payloads;
- ``hop_rtt_us``: our sim -> cpg -> sim hop through the bus layer (``services.bus.node``): a Clock
  out, validated on the other side, JointTargets (18 doubles) back, validated again; the cpg side
  does no CPG maths, so this is what our message layer costs on top of Zenoh; ``ratio_p50`` over ``raw_rtt_us``;
- ``fast_hop_rtt_us``: the same hop answered by the fast path (design brief §3): the cpg side's loop prepares the
  replies of the next ``MID_PERIOD_TICKS`` ticks and its Zenoh callback sends each as its Clock arrives
  (``Output.prepare``, ``Node.answer_ready``), taking turns with the plain hop; ``fast_ratio_p50`` over raw. The
  cpg service does not use it: it measured no faster than the loop's wake-up (docs/bus.md, issue 17 item 1);
- ``service_hop_rtt_us``: the same hop answered by the real cpg service, i.e. plus one CPG step
  (oscillator, pose solver, IK) and its CpgState message;
- ``lockstep_rtf``: sim time over wall time of the real sim (lockstep clock), cpg and mid services (the shipped
  mid policy, ``checkpoints/mid/policy.pt``);
- ``inprocess_rtf``: the same robot in one process, the same run: ``VecRuntime`` with one robot, its CPG and the same
  mid policy every 12 ticks, and ``lockstep_vs_inprocess`` = lockstep_rtf / inprocess_rtf (issue 17);
- with ``secure``, ``secure_hop_rtt_us``: the typed hop again with the secure profile (mutual TLS and the topic
  table's access-control list on both sides, certificates made for the run), taking turns with the plain hop
  round trip by round trip, and ``secure_ratio_p50`` over it (docs/security.md).

``bench_realtime`` (``cns bench bus --clock realtime``) instead runs the whole stack of ``cns up`` in realtime (sim on
alley level 5, cpg, mid, the student and the camera) and reports the jitter of the sim's 200 Hz loop: the period
between consecutive ticks from the sim's own send stamps (``Header.send_time_ns``), p50 / p99 / max [ms].
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zenoh

from schemas.clock_pb2 import Clock, ClockMode
from schemas.joint_targets_pb2 import JointTargets
from services.bus.config import BusConfig, free_loopback_endpoint
from services.bus.node import Node
from services.bus.security import make_certs
from services.constants import CPG_DT_S, MID_PERIOD_TICKS
from services.robot.model import default_leg_geometry
from services.sim.node import joint_target_rules

ROOT = Path(__file__).resolve().parents[2]
PAYLOAD_BYTES = 160  # about one JointTargets message


def _spawn(
    hub: str, *argv: str, secure_dir: str | None = None, env: dict[str, str] | None = None
) -> subprocess.Popen[bytes]:
    env = {**os.environ, **(env or {}), "CNS_ZENOH_HUB": hub}
    env.pop("CNS_SECURE_DIR", None)
    env.pop("CNS_HOST", None)
    if secure_dir is not None:
        env["CNS_SECURE_DIR"] = secure_dir
    return subprocess.Popen([sys.executable, *argv], env=env, start_new_session=True)


def _stop(p: subprocess.Popen[bytes]) -> None:
    p.terminate()
    try:
        p.wait(5)
    except subprocess.TimeoutExpired:
        p.kill()


def _percentiles(samples_s: list[float]) -> dict[str, float]:
    us = np.asarray(samples_s) * 1e6
    return {"p50": round(float(np.percentile(us, 50)), 1), "p99": round(float(np.percentile(us, 99)), 1)}


# -- echo sides (run in a child process: python -m services.bench.bus --echo raw|typed) ------------
def _echo_raw(bus: BusConfig) -> None:
    with zenoh.open(bus.zenoh_config()) as session:
        pub = session.declare_publisher("bench/pong", express=True)
        session.declare_subscriber("bench/ping", lambda s: pub.put(s.payload))
        session.liveliness().declare_token("bench/alive/raw")
        while True:
            time.sleep(1.0)


def _echo_typed(bus: BusConfig, fast: bool = False) -> None:
    """The cpg side of the typed hop. ``fast``: as a cpg could answer a lockstep mid period tick by tick, the loop
    prepares the replies of the next ``MID_PERIOD_TICKS`` ticks and Zenoh's callback sends each as its Clock
    arrives (``Node.answer_ready``); the loop answers a tick itself only when it was not prepared, or when the
    callback was not first. Else every reply comes from the loop, after the Clock woke it."""
    with Node("cpg", bus) as node:
        out = node.output("joint_targets")
        if fast:
            node.answer_ready("clock", out)
        clock = node.input("clock")
        q = JointTargets(position=np.zeros(18))
        prepared_to = -1  # the last tick with a prepared reply
        while True:
            msg = clock.wait(0.1)
            node.heartbeat(0)
            if msg is None:
                continue
            t = int(msg.header.sim_tick)
            if t > prepared_to:
                out.put(q, t)
            else:
                out.put_ready(t)  # the fallback: a no-op when the callback sent it
            if fast:
                for k in range(max(prepared_to, t) + 1, t + MID_PERIOD_TICKS + 1):
                    out.prepare(JointTargets(position=np.zeros(18)), k)
                prepared_to = t + MID_PERIOD_TICKS


# -- measuring side ---------------------------------------------------------------------------------
def _raw_rtt(hub: str, n: int) -> list[float]:
    child = _spawn(hub, "-m", "services.bench.bus", "--echo", "raw")
    try:
        with zenoh.open(BusConfig(hub=hub, is_hub=True).zenoh_config()) as session:
            pub = session.declare_publisher("bench/ping", express=True)
            sub = session.declare_subscriber("bench/pong", zenoh.handlers.FifoChannel(16))
            payload = bytes(PAYLOAD_BYTES)
            end = time.monotonic() + 30
            while time.monotonic() < end:  # until the echo answers
                pub.put(payload)
                if sub.try_recv() is not None:
                    break
                time.sleep(0.05)
            while sub.try_recv() is not None:
                pass
            out = []
            for _ in range(n):
                t0 = time.perf_counter()
                pub.put(payload)
                sub.recv()
                out.append(time.perf_counter() - t0)
            return out
    finally:
        _stop(child)


class _HopSide:
    """The measuring side of one typed hop: the sim's node on its own hub, and the echo child it waits for."""

    def __init__(self, argv: tuple[str, ...], secure_dir: str | None) -> None:
        hub = free_loopback_endpoint()
        self.child = _spawn(hub, *argv, secure_dir=secure_dir)
        try:
            self.node = Node("sim", BusConfig(hub=hub, is_hub=True, secure_dir=secure_dir))
        except BaseException:
            _stop(self.child)
            raise
        self.clock = self.node.output("clock")
        self.targets = self.node.input("joint_targets", rules=joint_target_rules(default_leg_geometry()))
        self.watch = self.node.watch()

    def ready(self) -> bool:
        self.watch.poll()
        self.node.heartbeat(0)
        return self.watch.alive("cpg")

    def round_trip_s(self, tick: int) -> float:
        t0 = time.perf_counter()
        self.clock.put(Clock(sim_time_s=tick * CPG_DT_S, mode=ClockMode.CLOCK_MODE_LOCKSTEP, dt_s=CPG_DT_S), tick)
        while True:
            msg = self.targets.wait(1.0)
            if msg is None:
                raise RuntimeError("the cpg side stopped answering")
            if msg.header.sim_tick == tick:
                break
        dt = time.perf_counter() - t0
        self.node.heartbeat(tick)
        return dt

    def close(self) -> None:
        try:
            self.node.close()
        finally:
            _stop(self.child)


def _hop_rtts(n: int, *hops: tuple[tuple[str, ...], str | None]) -> list[list[float]]:
    """Round trips of typed hops, one list per (echo argv, secure dir) of ``hops``; several hops take turns, one
    round trip each, so a machine's load drifts through all of them alike."""
    sides: list[_HopSide] = []
    try:
        for argv, d in hops:
            sides.append(_HopSide(argv, d))
        end = time.monotonic() + 30
        while not all([side.ready() for side in sides]) and time.monotonic() < end:
            time.sleep(0.02)
        out: list[list[float]] = [[] for _ in sides]
        for tick in range(n + 50):
            for side, samples in zip(sides, out, strict=True):
                dt = side.round_trip_s(tick)
                if tick >= 50:  # warm-up
                    samples.append(dt)
        return out
    finally:
        for side in sides:
            side.close()


MID_CHECKPOINT = ROOT / "checkpoints/mid/policy.pt"


def _inprocess_rtf(ticks: int) -> float:
    """Sim time over wall time of one robot in process: the runtime's CPG and physics, the mid policy every 12
    ticks (one thread, as the services run torch)."""
    import torch

    from services.learning.checkpoint import load_policy
    from services.mid.lsd import policy_observation
    from services.mid.node import DEFAULT_Z
    from services.mid.policy_io import MID_SPEC
    from services.runtime.vec_runtime import RuntimeConfig, VecRuntime

    torch.set_num_threads(1)
    mid = load_policy(MID_CHECKPOINT, MID_SPEC)
    z = np.asarray(DEFAULT_Z, dtype=float)[None]
    with VecRuntime(RuntimeConfig(n_robots=1, seed=0)) as rt:
        t0 = time.perf_counter()
        while rt.tick < ticks:
            rt.cpg.set_action(np.asarray(mid(policy_observation(rt, z)[0]), dtype=float)[None])
            rt.step_ticks(MID_PERIOD_TICKS)
        return rt.tick * CPG_DT_S / (time.perf_counter() - t0)


def _lockstep_rtf(hub: str, ticks: int) -> float:
    sim = _spawn(hub, "-m", "services.sim", "--clock", "lockstep", "--max-ticks", str(ticks))
    cpg = mid = None
    try:
        with Node("bench", BusConfig(hub=hub)) as node:
            clock, watch = node.input("clock"), node.watch()
            end = time.monotonic() + 60
            while time.monotonic() < end:  # the sim waits for the cpg: be on the bus before it starts
                watch.poll()
                if watch.alive("sim"):
                    break
                node.heartbeat(0)
                time.sleep(0.02)
            mid = _spawn(hub, "-m", "services.mid", "--checkpoint", str(MID_CHECKPOINT))
            cpg = _spawn(hub, "-m", "services.cpg", "--expect", "mid")
            t_first = tick_first = None
            end = time.monotonic() + 120
            last = 0
            while sim.poll() is None and time.monotonic() < end:
                time.sleep(0.01)  # look now and then: an observer woken by every tick would load the stack
                if (msg := clock.poll()) is None:
                    continue
                last = int(msg.header.sim_tick)
                if tick_first is None and last >= 10:
                    t_first, tick_first = time.perf_counter(), last
            t_last = time.perf_counter()
        if tick_first is None or t_first is None or last <= tick_first:
            raise RuntimeError("the lockstep stack did not run")
        return (last - tick_first) * CPG_DT_S / (t_last - t_first)
    finally:
        for p in (cpg, mid):
            if p is not None:
                _stop(p)
        _stop(sim)


def bench_bus(n: int = 2000, ticks: int = 2000, secure: bool = False) -> dict:
    raw = _raw_rtt(free_loopback_endpoint(), n)
    typed = ("-m", "services.bench.bus", "--echo", "typed")
    fast = ("-m", "services.bench.bus", "--echo", "typed-fast")
    secured: dict[str, object] = {}
    if secure:  # the plain and the secure hop take turns: the same load for both
        with tempfile.TemporaryDirectory(prefix="cns-bench-certs-") as certs:
            make_certs(certs)
            hop, hop_fast, hop_secure = _hop_rtts(n, (typed, None), (fast, None), (typed, certs))
        s = _percentiles(hop_secure)
        secured = {"secure_hop_rtt_us": s, "secure_ratio_p50": round(s["p50"] / _percentiles(hop)["p50"], 3)}
    else:
        hop, hop_fast = _hop_rtts(n, (typed, None), (fast, None))
    (service,) = _hop_rtts(n, (("-m", "services.cpg"), None))
    rtf = _lockstep_rtf(free_loopback_endpoint(), ticks)
    inprocess = _inprocess_rtf(ticks)
    r, h, h_fast = _percentiles(raw), _percentiles(hop), _percentiles(hop_fast)
    return {
        **secured,
        "raw_rtt_us": r,
        "hop_rtt_us": h,
        "fast_hop_rtt_us": h_fast,
        "service_hop_rtt_us": _percentiles(service),
        "ratio_p50": round(h["p50"] / r["p50"], 3),
        "fast_ratio_p50": round(h_fast["p50"] / r["p50"], 3),
        "lockstep_rtf": round(rtf, 2),
        "inprocess_rtf": round(inprocess, 2),
        "lockstep_vs_inprocess": round(rtf / inprocess, 3),
        "round_trips": n,
        "lockstep_ticks": ticks,
    }


def bench_realtime(seconds: float = 20.0) -> dict:
    """The jitter of the realtime sim's 200 Hz loop with every service of ``cns up`` running (module docstring)."""
    hub = free_loopback_endpoint()
    world = ("--task", "alley", "--level", "5")
    env_world = {"CNS_TASK": "alley", "CNS_TASK_LEVEL": "5"}
    procs = [_spawn(hub, "-m", "services.sim", *world)]
    try:
        with Node("bench", BusConfig(hub=hub)) as node:
            clock, watch = node.input("clock"), node.watch()
            procs += [
                _spawn(hub, "-m", "services.camera", "--noise", "student", env=env_world),
                _spawn(hub, "-m", "services.cpg"),
                _spawn(hub, "-m", "services.mid", "--checkpoint", str(MID_CHECKPOINT)),
                _spawn(hub, "-m", "services.high", "--policy", str(ROOT / "checkpoints/student/policy.pt")),
            ]
            names = ("sim", "camera", "cpg", "mid", "high")
            end = time.monotonic() + 120
            while time.monotonic() < end and not all(watch.alive(n) for n in names):
                watch.poll()
                node.heartbeat(0)
                time.sleep(0.05)
            if not all(watch.alive(n) for n in names):
                raise RuntimeError(f"not every service came up: {[n for n in names if not watch.alive(n)]}")
            stamps: list[tuple[int, int]] = []  # (tick, send_time_ns) of every Clock seen
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                node.heartbeat(0)
                for m in clock.poll_all():
                    stamps.append((int(m.header.sim_tick), int(m.header.send_time_ns)))
                time.sleep(0.002)
    finally:
        for p in reversed(procs):
            _stop(p)
    ticks = np.asarray([t for t, _ in stamps])
    sent_ns = np.asarray([s for _, s in stamps], dtype=np.int64)
    consecutive = np.diff(ticks) == 1  # a period is measured between two ticks seen one after the other
    period_ms = np.diff(sent_ns)[consecutive] / 1e6
    if period_ms.size < 100:
        raise RuntimeError(f"only {period_ms.size} tick periods seen in {seconds} s")
    return {
        "clock": "realtime",
        "seconds": seconds,
        "services": list(names),
        "tick_period_ms": {
            "p50": round(float(np.percentile(period_ms, 50)), 3),
            "p99": round(float(np.percentile(period_ms, 99)), 3),
            "max": round(float(period_ms.max()), 3),
        },
        "periods": int(period_ms.size),
        "ticks_missed": int((~consecutive).sum()),  # pairs not seen back to back (the probe's ring overran)
    }


if __name__ == "__main__":
    p = argparse.ArgumentParser(description="echo side of cns bench bus")
    p.add_argument("--echo", choices=["raw", "typed", "typed-fast"], required=True)
    args = p.parse_args()
    cfg = BusConfig.from_env()
    try:
        if args.echo == "raw":
            _echo_raw(cfg)
        else:
            _echo_typed(cfg, fast=args.echo == "typed-fast")
    except KeyboardInterrupt:
        pass
