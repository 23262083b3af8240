"""``cns bench bus``: round trips on the bus and the lockstep real-time factor, in one run.

- ``raw_rtt_us``: bare zenoh-python ping-pong between two processes (the pong process answers from
  its subscriber callback, like zenoh's own z_pong), 160-byte payloads;
- ``hop_rtt_us``: our sim -> cpg -> sim hop through the bus layer (``services.bus.node``): a Clock
  out, validated on the other side, JointTargets (18 doubles) back, validated again; the cpg side
  does no CPG maths, so this is what our message layer costs on top of Zenoh;
- ``service_hop_rtt_us``: the same hop answered by the real cpg service, i.e. plus one CPG step
  (oscillator, pose solver, IK) and its CpgState message;
- ``lockstep_rtf``: sim time over wall time of the real sim (lockstep clock) and cpg services;
- with ``secure``, ``secure_hop_rtt_us``: the typed hop again with the secure profile (mutual TLS and the topic
  table's access-control list on both sides, certificates made for the run), taking turns with the plain hop
  round trip by round trip, and ``secure_ratio_p50`` over it (docs/security.md).
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np
import zenoh

from schemas.clock_pb2 import Clock, ClockMode
from schemas.joint_targets_pb2 import JointTargets
from services.bus.config import BusConfig
from services.bus.node import Node
from services.bus.security import make_certs
from services.constants import CPG_DT_S
from services.robot.model import default_leg_geometry
from services.sim.node import joint_target_rules

PAYLOAD_BYTES = 160  # about one JointTargets message


def _free_hub() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _spawn(hub: str, *argv: str, secure_dir: str | None = None) -> subprocess.Popen[bytes]:
    env = {**os.environ, "CNS_ZENOH_HUB": hub}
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


def _echo_typed(bus: BusConfig) -> None:
    with Node("cpg", bus) as node:
        clock, out = node.input("clock"), node.output("joint_targets")
        q = JointTargets(position=np.zeros(18))
        while True:
            msg = clock.wait(0.1)
            node.heartbeat(0)
            if msg is not None:
                out.put(q, msg.header.sim_tick)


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
        hub = _free_hub()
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


def _hop_rtts(n: int, argv: tuple[str, ...], secure_dirs: tuple[str | None, ...] = (None,)) -> list[list[float]]:
    """Round trips of the typed hop, one list per entry of ``secure_dirs``; several hops take turns, one round trip
    each, so a machine's load drifts through all of them alike."""
    sides: list[_HopSide] = []
    try:
        for d in secure_dirs:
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


def _lockstep_rtf(hub: str, ticks: int) -> float:
    sim = _spawn(hub, "-m", "services.sim", "--clock", "lockstep", "--max-ticks", str(ticks))
    cpg = None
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
            cpg = _spawn(hub, "-m", "services.cpg")
            t_first = tick_first = None
            end = time.monotonic() + 120
            last = 0
            while sim.poll() is None and time.monotonic() < end:
                msg = clock.wait(0.2)
                if msg is None:
                    continue
                last = int(msg.header.sim_tick)
                if tick_first is None and last >= 10:
                    t_first, tick_first = time.perf_counter(), last
            t_last = time.perf_counter()
        if tick_first is None or t_first is None or last <= tick_first:
            raise RuntimeError("the lockstep stack did not run")
        return (last - tick_first) * CPG_DT_S / (t_last - t_first)
    finally:
        if cpg is not None:
            _stop(cpg)
        _stop(sim)


def bench_bus(n: int = 2000, ticks: int = 2000, secure: bool = False) -> dict:
    raw = _raw_rtt(_free_hub(), n)
    typed = ("-m", "services.bench.bus", "--echo", "typed")
    secured: dict[str, object] = {}
    if secure:  # the plain and the secure hop take turns: the same load for both
        with tempfile.TemporaryDirectory(prefix="cns-bench-certs-") as certs:
            make_certs(certs)
            hop, hop_secure = _hop_rtts(n, typed, (None, certs))
        s = _percentiles(hop_secure)
        secured = {"secure_hop_rtt_us": s, "secure_ratio_p50": round(s["p50"] / _percentiles(hop)["p50"], 3)}
    else:
        (hop,) = _hop_rtts(n, typed)
    (service,) = _hop_rtts(n, ("-m", "services.cpg"))
    rtf = _lockstep_rtf(_free_hub(), ticks)
    r, h = _percentiles(raw), _percentiles(hop)
    return {
        **secured,
        "raw_rtt_us": r,
        "hop_rtt_us": h,
        "service_hop_rtt_us": _percentiles(service),
        "ratio_p50": round(h["p50"] / r["p50"], 3),
        "lockstep_rtf": round(rtf, 2),
        "round_trips": n,
        "lockstep_ticks": ticks,
    }


if __name__ == "__main__":
    p = argparse.ArgumentParser(description="echo side of cns bench bus")
    p.add_argument("--echo", choices=["raw", "typed"], required=True)
    args = p.parse_args()
    cfg = BusConfig.from_env()
    try:
        (_echo_raw if args.echo == "raw" else _echo_typed)(cfg)
    except KeyboardInterrupt:
        pass
