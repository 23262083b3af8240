"""Bus messages of cns (package ``cns.v1``): the ``*.proto`` files here are the one source of truth.

The generated modules (``*_pb2.py``, made by ``python -m schemas.generate``) are imported lazily,
on the first call of ``registry()``, so that the generator still runs when they are stale or broken.

    from schemas import proprioception_pb2
    from schemas import message_class, file_descriptor_set
    cls = message_class("Proprioception")          # or "cns.v1.Proprioception"
    fds = file_descriptor_set(cls)                 # bytes, for an MCAP schema record
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Mapping
from functools import cache
from types import MappingProxyType, ModuleType

from google.protobuf.descriptor import FileDescriptor
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from google.protobuf.message import Message

PROTO_PACKAGE = "cns.v1"
HEADER = "Header"

__all__ = [
    "HEADER",
    "PROTO_PACKAGE",
    "file_descriptor_set",
    "generated_modules",
    "message_class",
    "registry",
]


@cache
def generated_modules() -> tuple[ModuleType, ...]:
    """Every ``schemas/*_pb2`` module, imported."""
    names = sorted(m.name for m in pkgutil.iter_modules(__path__) if m.name.endswith("_pb2"))
    return tuple(importlib.import_module(f"{__name__}.{n}") for n in names)


@cache
def _registry() -> Mapping[str, type[Message]]:
    out: dict[str, type[Message]] = {}
    for module in generated_modules():
        for name, desc in module.DESCRIPTOR.message_types_by_name.items():
            if desc.full_name != f"{PROTO_PACKAGE}.{name}":
                raise RuntimeError(f"{desc.full_name} in {module.__name__} is outside package {PROTO_PACKAGE}")
            if name in out:
                raise RuntimeError(f"message {name} defined twice ({module.__name__})")
            out[name] = getattr(module, name)
    return MappingProxyType(dict(sorted(out.items())))


def registry() -> Mapping[str, type[Message]]:
    """Top-level message name (e.g. ``"Proprioception"``) -> generated class, for every message."""
    return _registry()


def message_class(name: str) -> type[Message]:
    """The class of a message by short (``"Clock"``) or full (``"cns.v1.Clock"``) name; KeyError if unknown."""
    short = name.removeprefix(f"{PROTO_PACKAGE}.")
    try:
        return _registry()[short]
    except KeyError:
        raise KeyError(f"unknown message {name!r}; known: {', '.join(_registry())}") from None


def file_descriptor_set(message: type[Message] | Message | str) -> bytes:
    """Serialised ``FileDescriptorSet`` of a message's file and all its imports, dependencies first.

    This is the schema data of an MCAP channel with the ``protobuf`` schema encoding (schema name:
    the message's full name, e.g. ``cns.v1.Proprioception``).
    """
    cls = message_class(message) if isinstance(message, str) else message
    fds = FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: FileDescriptor) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fd.CopyToProto(fds.file.add())

    add(cls.DESCRIPTOR.file)
    return fds.SerializeToString(deterministic=True)
