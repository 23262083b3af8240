"""The shape every service shares (STYLE 6): a stop flag set by SIGINT/SIGTERM, checked by the loop, the
order of the loop's heartbeat states, and the entry point's logging flag.

The flag is a plain attribute, safe to set from a signal handler (a ``threading.Event`` is not: its
lock may be held by the interrupted main thread) and from another thread (tests, replay workers).
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from types import FrameType

from schemas.heartbeat_pb2 import ServiceState

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Stop:
    """Set once, by a signal (its name is kept) or by ``set()`` from any thread."""

    def __init__(self) -> None:
        self.requested = False
        self.signal_name = ""

    def set(self, signal_name: str = "") -> None:
        self.signal_name = self.signal_name or signal_name
        self.requested = True

    def is_set(self) -> bool:
        return self.requested

    def wait(self, timeout_s: float) -> bool:
        """Sleep ``timeout_s`` (signals interrupt it), then report the flag."""
        if not self.requested and timeout_s > 0.0:
            time.sleep(timeout_s)
        return self.requested

    def __bool__(self) -> bool:
        return self.requested


@contextmanager
def stop_on_signals(stop: Stop | None = None, signals: Sequence[signal.Signals] = STOP_SIGNALS) -> Iterator[Stop]:
    """A ``Stop`` set by SIGINT/SIGTERM while the block runs; the previous handlers come back after it.
    Off the main thread (where Python allows no handlers) the flag is only set by ``set()``."""
    stop = Stop() if stop is None else stop
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, _frame: FrameType | None) -> None:
        stop.set(signal.Signals(signum).name)

    previous = {s: signal.signal(s, handler) for s in signals}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def loop_state(error: str = "", waiting: bool = False, degraded: bool = False) -> ServiceState:
    """A level's heartbeat state after one loop: ERROR (``error`` says why) before WAITING (no sim) before
    DEGRADED (a fallback in use) before RUNNING."""
    if error:
        return ServiceState.SERVICE_STATE_ERROR
    if waiting:
        return ServiceState.SERVICE_STATE_WAITING
    return ServiceState.SERVICE_STATE_DEGRADED if degraded else ServiceState.SERVICE_STATE_RUNNING


LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")


def add_log_level(parser: argparse.ArgumentParser) -> None:
    """``--log-level`` of a service's entry point (``python -m services.NAME``, ``cns run NAME``)."""
    parser.add_argument("--log-level", default="INFO", choices=LOG_LEVELS, help="logging threshold (default INFO)")


def configure_logging(level: str) -> None:
    """One log format for every service: ``LEVEL logger: message`` on stderr."""
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
