from schemas import header_pb2 as _header_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class LateralCommand(_message.Message):
    __slots__ = ("header", "delta_m_p", "z_norm", "omega_m", "rest")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    DELTA_M_P_FIELD_NUMBER: _ClassVar[int]
    Z_NORM_FIELD_NUMBER: _ClassVar[int]
    OMEGA_M_FIELD_NUMBER: _ClassVar[int]
    REST_FIELD_NUMBER: _ClassVar[int]
    header: _header_pb2.Header
    delta_m_p: _containers.RepeatedScalarFieldContainer[float]
    z_norm: float
    omega_m: float
    rest: bool
    def __init__(self, header: _Optional[_Union[_header_pb2.Header, _Mapping]] = ..., delta_m_p: _Optional[_Iterable[float]] = ..., z_norm: _Optional[float] = ..., omega_m: _Optional[float] = ..., rest: _Optional[bool] = ...) -> None: ...
