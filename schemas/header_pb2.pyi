from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class Header(_message.Message):
    __slots__ = ("sim_tick", "send_time_ns", "seq", "source_id")
    SIM_TICK_FIELD_NUMBER: _ClassVar[int]
    SEND_TIME_NS_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
    SOURCE_ID_FIELD_NUMBER: _ClassVar[int]
    sim_tick: int
    send_time_ns: int
    seq: int
    source_id: int
    def __init__(self, sim_tick: _Optional[int] = ..., send_time_ns: _Optional[int] = ..., seq: _Optional[int] = ..., source_id: _Optional[int] = ...) -> None: ...
