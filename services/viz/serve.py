"""The foxglove service: the live bus of one robot on a Foxglove WebSocket (``cns up --foxglove [PORT]``).

    with stop_on_signals() as stop:
        serve(ServeConfig(port=8765), stop)

It subscribes to every published topic of the table like the recorder (FIFOs drained by its loop, never work in
Zenoh's callbacks) and hands each payload to ``LiveServer``; the world of the 3D scene is the one the sim plays
(``WORLD_ENV``, set by ``cns up`` for every service). A client connects at ``ws://HOST:PORT``.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import zenoh

from schemas.heartbeat_pb2 import ServiceState
from schemas.topics import load_topics, subscription_key
from services.bus.config import BusConfig
from services.bus.lifecycle import Stop, stop_on_signals
from services.bus.node import Node
from services.viz.live import DEFAULT_PORT, LiveServer
from services.viz.view import FoxgloveView

SERVICE = "foxglove"
FIFO_CAPACITY = 4096
_IDLE_S = 0.002
_DRAIN_BATCH = 200


@dataclass(frozen=True)
class ServeConfig:
    port: int = DEFAULT_PORT
    """WebSocket port"""
    host: str = "127.0.0.1"
    """address to listen on (0.0.0.0: every interface, for Foxglove on another machine)"""
    bus: BusConfig = field(default_factory=BusConfig.from_env)


def serve(cfg: ServeConfig, stop: Stop, on_ready: Callable[[str], None] | None = None) -> int:
    """Serve until ``stop``; messages served. ``on_ready(url)`` once the server listens."""
    topics = tuple(t for t in load_topics() if t.pattern == "pub")
    served = 0
    with Node(SERVICE, cfg.bus) as node:
        server = LiveServer(cfg.port, cfg.bus.robot, FoxgloveView.for_world(os.environ), host=cfg.host)
        try:
            subs = [
                node.session.declare_subscriber(
                    subscription_key(t, cfg.bus.robot), zenoh.handlers.FifoChannel(FIFO_CAPACITY)
                )
                for t in topics
            ]
            node.set_state(ServiceState.SERVICE_STATE_RUNNING)
            node.heartbeat(force=True)
            if on_ready is not None:
                on_ready(f"ws://{cfg.host}:{server.port}")
            while not stop:
                n = 0
                for t, sub in zip(topics, subs, strict=True):
                    for _ in range(_DRAIN_BATCH):
                        sample = sub.handler.try_recv()
                        if sample is None:
                            break
                        if sample.kind == zenoh.SampleKind.PUT:
                            served += server.log(t, str(sample.key_expr), sample.payload.to_bytes(), time.time_ns())
                        n += 1
                if not n:
                    time.sleep(_IDLE_S)
                node.heartbeat()
            node.set_state(ServiceState.SERVICE_STATE_STOPPING)
            node.heartbeat(force=True)
        finally:
            server.stop()
    return served


def main(cfg: ServeConfig, stop: Stop | None = None) -> int:
    """The service until SIGINT/SIGTERM (or ``stop``); exit code."""

    def ready(url: str) -> None:
        print(f"foxglove: serving robot {cfg.bus.robot} at {url} (Foxglove: Open connection)", file=sys.stderr)

    try:
        with stop_on_signals(stop) as stop_event:
            n = serve(cfg, stop_event, ready)
    except zenoh.ZError as e:
        print(f"foxglove: error: cannot open the Zenoh session: {e}", file=sys.stderr)
        return 2
    except RuntimeError as e:  # the WebSocket server cannot listen (port in use)
        print(f"foxglove: error: {e}", file=sys.stderr)
        return 2
    print(f"foxglove: served {n} messages", file=sys.stderr)
    return 0
