"""Recording and replay of the bus (design brief §6): the ``recorder`` service writes every topic of
``schemas/topics.yaml`` into MCAP with protobuf schemas (Foxglove shows every channel), ``recover``
repairs the file of a killed recorder, ``replay`` puts a recording back on the bus.

    python -m services.recorder run.mcap [--duration S] [--topics a,b]
    cns record run.mcap | cns record --recover killed.mcap | cns replay run.mcap [--rate 2] [--loop]

See docs/recording.md.
"""

from services.recorder.record import (
    RecorderConfig,
    RecorderError,
    RecordSummary,
    RecoverResult,
    Stop,
    record,
    recover,
    stop_on_signals,
)
from services.recorder.replay import ReplayConfig, ReplaySummary, replay

__all__ = [
    "RecordSummary",
    "RecorderConfig",
    "RecorderError",
    "RecoverResult",
    "ReplayConfig",
    "ReplaySummary",
    "Stop",
    "record",
    "recover",
    "replay",
    "stop_on_signals",
]
