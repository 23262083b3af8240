from schemas import header_pb2 as _header_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class PrivilegedTerrain(_message.Message):
    __slots__ = ("header", "nx", "ny", "spacing_m", "center_x_m", "center_y_m", "heights", "target_heading", "final_reached")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    NX_FIELD_NUMBER: _ClassVar[int]
    NY_FIELD_NUMBER: _ClassVar[int]
    SPACING_M_FIELD_NUMBER: _ClassVar[int]
    CENTER_X_M_FIELD_NUMBER: _ClassVar[int]
    CENTER_Y_M_FIELD_NUMBER: _ClassVar[int]
    HEIGHTS_FIELD_NUMBER: _ClassVar[int]
    TARGET_HEADING_FIELD_NUMBER: _ClassVar[int]
    FINAL_REACHED_FIELD_NUMBER: _ClassVar[int]
    header: _header_pb2.Header
    nx: int
    ny: int
    spacing_m: float
    center_x_m: float
    center_y_m: float
    heights: _containers.RepeatedScalarFieldContainer[float]
    target_heading: _containers.RepeatedScalarFieldContainer[float]
    final_reached: bool
    def __init__(self, header: _Optional[_Union[_header_pb2.Header, _Mapping]] = ..., nx: _Optional[int] = ..., ny: _Optional[int] = ..., spacing_m: _Optional[float] = ..., center_x_m: _Optional[float] = ..., center_y_m: _Optional[float] = ..., heights: _Optional[_Iterable[float]] = ..., target_heading: _Optional[_Iterable[float]] = ..., final_reached: _Optional[bool] = ...) -> None: ...
