from schemas import header_pb2 as _header_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class CpgState(_message.Message):
    __slots__ = ("header", "morphology", "omega_m", "mu", "omega", "r", "r_dot", "theta", "alpha", "phase")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    MORPHOLOGY_FIELD_NUMBER: _ClassVar[int]
    OMEGA_M_FIELD_NUMBER: _ClassVar[int]
    MU_FIELD_NUMBER: _ClassVar[int]
    OMEGA_FIELD_NUMBER: _ClassVar[int]
    R_FIELD_NUMBER: _ClassVar[int]
    R_DOT_FIELD_NUMBER: _ClassVar[int]
    THETA_FIELD_NUMBER: _ClassVar[int]
    ALPHA_FIELD_NUMBER: _ClassVar[int]
    PHASE_FIELD_NUMBER: _ClassVar[int]
    header: _header_pb2.Header
    morphology: _containers.RepeatedScalarFieldContainer[float]
    omega_m: float
    mu: _containers.RepeatedScalarFieldContainer[float]
    omega: _containers.RepeatedScalarFieldContainer[float]
    r: _containers.RepeatedScalarFieldContainer[float]
    r_dot: _containers.RepeatedScalarFieldContainer[float]
    theta: _containers.RepeatedScalarFieldContainer[float]
    alpha: _containers.RepeatedScalarFieldContainer[float]
    phase: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, header: _Optional[_Union[_header_pb2.Header, _Mapping]] = ..., morphology: _Optional[_Iterable[float]] = ..., omega_m: _Optional[float] = ..., mu: _Optional[_Iterable[float]] = ..., omega: _Optional[_Iterable[float]] = ..., r: _Optional[_Iterable[float]] = ..., r_dot: _Optional[_Iterable[float]] = ..., theta: _Optional[_Iterable[float]] = ..., alpha: _Optional[_Iterable[float]] = ..., phase: _Optional[_Iterable[float]] = ...) -> None: ...
