from schemas import header_pb2 as _header_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class LauncherCommand(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    LAUNCHER_COMMAND_UNSPECIFIED: _ClassVar[LauncherCommand]
    LAUNCHER_COMMAND_PS: _ClassVar[LauncherCommand]
    LAUNCHER_COMMAND_KILL: _ClassVar[LauncherCommand]
    LAUNCHER_COMMAND_RESTART: _ClassVar[LauncherCommand]
    LAUNCHER_COMMAND_DOWN: _ClassVar[LauncherCommand]

class ProcessState(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    PROCESS_STATE_UNSPECIFIED: _ClassVar[ProcessState]
    PROCESS_STATE_PENDING: _ClassVar[ProcessState]
    PROCESS_STATE_STARTING: _ClassVar[ProcessState]
    PROCESS_STATE_HEALTHY: _ClassVar[ProcessState]
    PROCESS_STATE_UNRESPONSIVE: _ClassVar[ProcessState]
    PROCESS_STATE_BACKOFF: _ClassVar[ProcessState]
    PROCESS_STATE_EXITED: _ClassVar[ProcessState]
    PROCESS_STATE_FAILED: _ClassVar[ProcessState]
LAUNCHER_COMMAND_UNSPECIFIED: LauncherCommand
LAUNCHER_COMMAND_PS: LauncherCommand
LAUNCHER_COMMAND_KILL: LauncherCommand
LAUNCHER_COMMAND_RESTART: LauncherCommand
LAUNCHER_COMMAND_DOWN: LauncherCommand
PROCESS_STATE_UNSPECIFIED: ProcessState
PROCESS_STATE_PENDING: ProcessState
PROCESS_STATE_STARTING: ProcessState
PROCESS_STATE_HEALTHY: ProcessState
PROCESS_STATE_UNRESPONSIVE: ProcessState
PROCESS_STATE_BACKOFF: ProcessState
PROCESS_STATE_EXITED: ProcessState
PROCESS_STATE_FAILED: ProcessState

class LauncherRequest(_message.Message):
    __slots__ = ("header", "command", "service", "signal")
    HEADER_FIELD_NUMBER: _ClassVar[int]
    COMMAND_FIELD_NUMBER: _ClassVar[int]
    SERVICE_FIELD_NUMBER: _ClassVar[int]
    SIGNAL_FIELD_NUMBER: _ClassVar[int]
    header: _header_pb2.Header
    command: LauncherCommand
    service: str
    signal: str
    def __init__(self, header: _Optional[_Union[_header_pb2.Header, _Mapping]] = ..., command: _Optional[_Union[LauncherCommand, str]] = ..., service: _Optional[str] = ..., signal: _Optional[str] = ...) -> None: ...

class LauncherReply(_message.Message):
    __slots__ = ("header", "host", "ok", "error", "services")
    class ServiceStatus(_message.Message):
        __slots__ = ("name", "state", "restarts", "pid", "exit_code")
        NAME_FIELD_NUMBER: _ClassVar[int]
        STATE_FIELD_NUMBER: _ClassVar[int]
        RESTARTS_FIELD_NUMBER: _ClassVar[int]
        PID_FIELD_NUMBER: _ClassVar[int]
        EXIT_CODE_FIELD_NUMBER: _ClassVar[int]
        name: str
        state: ProcessState
        restarts: int
        pid: int
        exit_code: int
        def __init__(self, name: _Optional[str] = ..., state: _Optional[_Union[ProcessState, str]] = ..., restarts: _Optional[int] = ..., pid: _Optional[int] = ..., exit_code: _Optional[int] = ...) -> None: ...
    HEADER_FIELD_NUMBER: _ClassVar[int]
    HOST_FIELD_NUMBER: _ClassVar[int]
    OK_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    SERVICES_FIELD_NUMBER: _ClassVar[int]
    header: _header_pb2.Header
    host: str
    ok: bool
    error: str
    services: _containers.RepeatedCompositeFieldContainer[LauncherReply.ServiceStatus]
    def __init__(self, header: _Optional[_Union[_header_pb2.Header, _Mapping]] = ..., host: _Optional[str] = ..., ok: _Optional[bool] = ..., error: _Optional[str] = ..., services: _Optional[_Iterable[_Union[LauncherReply.ServiceStatus, _Mapping]]] = ...) -> None: ...
