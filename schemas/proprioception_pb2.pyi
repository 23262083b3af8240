from schemas import header_pb2 as _header_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Proprioception(_message.Message):
    __slots__ = ("header", "joint_pos", "imu_quat", "imu_gyro", "imu_accel", "foot_contact", "foot_force", "earlier")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    JOINT_POS_FIELD_NUMBER: _ClassVar[int]
    IMU_QUAT_FIELD_NUMBER: _ClassVar[int]
    IMU_GYRO_FIELD_NUMBER: _ClassVar[int]
    IMU_ACCEL_FIELD_NUMBER: _ClassVar[int]
    FOOT_CONTACT_FIELD_NUMBER: _ClassVar[int]
    FOOT_FORCE_FIELD_NUMBER: _ClassVar[int]
    EARLIER_FIELD_NUMBER: _ClassVar[int]
    header: _header_pb2.Header
    joint_pos: _containers.RepeatedScalarFieldContainer[float]
    imu_quat: _containers.RepeatedScalarFieldContainer[float]
    imu_gyro: _containers.RepeatedScalarFieldContainer[float]
    imu_accel: _containers.RepeatedScalarFieldContainer[float]
    foot_contact: _containers.RepeatedScalarFieldContainer[bool]
    foot_force: _containers.RepeatedScalarFieldContainer[float]
    earlier: _containers.RepeatedCompositeFieldContainer[Proprioception]
    def __init__(self, header: _Optional[_Union[_header_pb2.Header, _Mapping]] = ..., joint_pos: _Optional[_Iterable[float]] = ..., imu_quat: _Optional[_Iterable[float]] = ..., imu_gyro: _Optional[_Iterable[float]] = ..., imu_accel: _Optional[_Iterable[float]] = ..., foot_contact: _Optional[_Iterable[bool]] = ..., foot_force: _Optional[_Iterable[float]] = ..., earlier: _Optional[_Iterable[_Union[Proprioception, _Mapping]]] = ...) -> None: ...
