from schemas import header_pb2 as _header_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class LegDamage(_message.Message):
    __slots__ = ("header", "leg_index", "leg_name", "broken", "fixed_joint_pos")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    LEG_INDEX_FIELD_NUMBER: _ClassVar[int]
    LEG_NAME_FIELD_NUMBER: _ClassVar[int]
    BROKEN_FIELD_NUMBER: _ClassVar[int]
    FIXED_JOINT_POS_FIELD_NUMBER: _ClassVar[int]
    header: _header_pb2.Header
    leg_index: int
    leg_name: str
    broken: bool
    fixed_joint_pos: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, header: _Optional[_Union[_header_pb2.Header, _Mapping]] = ..., leg_index: _Optional[int] = ..., leg_name: _Optional[str] = ..., broken: _Optional[bool] = ..., fixed_joint_pos: _Optional[_Iterable[float]] = ...) -> None: ...
