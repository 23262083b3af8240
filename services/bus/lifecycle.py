"""The shape every service shares (STYLE 6): a stop flag set by SIGINT/SIGTERM, checked by the loop."""

from __future__ import annotations

import signal
import threading


class StopFlag:
    """Set by SIGINT or SIGTERM (installed on construction, main thread only); ``wait`` sleeps
    until the flag is set or the timeout passes."""

    def __init__(self, signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)) -> None:
        self._event = threading.Event()
        for s in signals:
            signal.signal(s, self._on_signal)

    def _on_signal(self, *_: object) -> None:
        self._event.set()

    def set(self) -> None:
        self._event.set()

    @property
    def requested(self) -> bool:
        return self._event.is_set()

    def wait(self, timeout_s: float) -> bool:
        return self._event.wait(timeout_s)
