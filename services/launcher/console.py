"""The launcher's console: every line of every service, prefixed with its name (coloured on a terminal)."""

from __future__ import annotations

import contextlib
import os
import threading
from typing import IO, TextIO

_COLOURS = (36, 33, 32, 35, 34, 91, 92, 93, 94, 95, 96)
"""ANSI colour codes given to the services in launch-file order"""


class Console:
    """Prefixed, optionally coloured lines from many threads to one stream."""

    def __init__(self, stream: TextIO, names: list[str], colour: bool | None) -> None:
        self.stream = stream
        self.width = max(len(n) for n in [*names, "launcher"])
        if colour is None:
            isatty = getattr(stream, "isatty", lambda: False)
            colour = bool(isatty()) and "NO_COLOR" not in os.environ and os.environ.get("TERM") != "dumb"
        self.colour = colour
        self._codes = {n: _COLOURS[i % len(_COLOURS)] for i, n in enumerate(names)}
        self._codes["launcher"] = 1  # bold
        self._lock = threading.Lock()

    def line(self, name: str, text: str) -> None:
        prefix = f"{name:<{self.width}} |"
        if self.colour:
            prefix = f"\033[{self._codes.get(name, 0)}m{prefix}\033[0m"
        with self._lock, contextlib.suppress(OSError, ValueError):
            self.stream.write(f"{prefix} {text}\n")
            self.stream.flush()


def copy_output(name: str, pipe: IO[bytes], log: IO[str], console: Console) -> None:
    """Reader thread: every line of a child to its log file and the console."""
    with pipe, log:
        for raw in iter(pipe.readline, b""):
            text = raw.decode("utf-8", "replace").rstrip("\r\n")
            with contextlib.suppress(OSError, ValueError):
                log.write(text + "\n")
                log.flush()
            console.line(name, text)
