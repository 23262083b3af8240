from schemas import header_pb2 as _header_pb2
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class ClockMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    CLOCK_MODE_UNSPECIFIED: _ClassVar[ClockMode]
    CLOCK_MODE_REALTIME: _ClassVar[ClockMode]
    CLOCK_MODE_LOCKSTEP: _ClassVar[ClockMode]
CLOCK_MODE_UNSPECIFIED: ClockMode
CLOCK_MODE_REALTIME: ClockMode
CLOCK_MODE_LOCKSTEP: ClockMode

class Clock(_message.Message):
    __slots__ = ("header", "sim_time_s", "mode", "dt_s", "block_ticks")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    SIM_TIME_S_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    DT_S_FIELD_NUMBER: _ClassVar[int]
    BLOCK_TICKS_FIELD_NUMBER: _ClassVar[int]
    header: _header_pb2.Header
    sim_time_s: float
    mode: ClockMode
    dt_s: float
    block_ticks: int
    def __init__(self, header: _Optional[_Union[_header_pb2.Header, _Mapping]] = ..., sim_time_s: _Optional[float] = ..., mode: _Optional[_Union[ClockMode, str]] = ..., dt_s: _Optional[float] = ..., block_ticks: _Optional[int] = ...) -> None: ...
