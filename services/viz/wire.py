"""Protobuf wire bytes of the two per-tick Foxglove messages, written directly: building them from foxglove-sdk's
objects costs about 0.25 ms a tick here (19 transforms of nested objects), these about 0.02 ms. Field numbers are
those of the SDK's schemas (``foxglove.FrameTransforms``, ``foxglove.JointStates``); tests/test_foxglove.py decodes
the bytes with the advertised schema and compares them with the SDK's own encoding."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from foxglove import Schema
from foxglove.messages import FrameTransforms, JointStates

# (tag byte, float64) pairs: translation x, y, z (fields 1-3) then rotation x, y, z, w (fields 1-4)
_DOUBLES = np.dtype([(f"{k}{i}", "u1" if k == "t" else "<f8") for i in range(7) for k in ("t", "v")])
_DOUBLE_TAGS = (0x09, 0x11, 0x19, 0x09, 0x11, 0x19, 0x21)
_VECTOR3_LEN, _QUATERNION_LEN = 3 * 9, 4 * 9


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b, n = n & 0x7F, n >> 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _field(number: int, payload: bytes) -> bytes:
    """A length-delimited field (message or string)."""
    return _varint(number << 3 | 2) + _varint(len(payload)) + payload


def _timestamp(t_ns: int) -> bytes:
    """google.protobuf.Timestamp: seconds (1), nanos (2); zeros left out as proto3 does."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return (b"\x08" + _varint(sec) if sec else b"") + (b"\x10" + _varint(nsec) if nsec else b"")


class Encoded:
    """Ready bytes of a Foxglove message with its schema (what ``FoxgloveMessage`` asks for)."""

    __slots__ = ("_data", "_schema")

    def __init__(self, data: bytes, schema: Schema) -> None:
        self._data, self._schema = data, schema

    def encode(self) -> bytes:
        return self._data

    def get_schema(self) -> Schema:
        return self._schema


class TransformsWire:
    """``foxglove.FrameTransforms`` of parent -> each child frame, from positions (n, 3) and MuJoCo quaternions
    (n, 4) as (w, x, y, z)."""

    _schema = FrameTransforms.get_schema()

    def __init__(self, parent: str, children: Sequence[str]) -> None:
        self.frames = [_field(2, parent.encode()) + _field(3, c.encode()) for c in children]
        self._rows = np.zeros(len(children), dtype=_DOUBLES)
        for i, tag in enumerate(_DOUBLE_TAGS):
            self._rows[f"t{i}"] = tag

    def encode(self, xpos: np.ndarray, xquat_wxyz: np.ndarray, t_ns: int) -> Encoded:
        rows = self._rows
        for i in range(3):
            rows[f"v{i}"] = xpos[:, i]
        for i, j in enumerate((1, 2, 3, 0)):  # Foxglove's (x, y, z, w)
            rows[f"v{3 + i}"] = xquat_wxyz[:, j]
        stamp = _field(1, _timestamp(t_ns))
        raw = rows.tobytes()
        step = rows.itemsize
        translation_head = b"\x22" + _varint(_VECTOR3_LEN)
        rotation_head = b"\x2a" + _varint(_QUATERNION_LEN)
        parts = []
        for k, frames in enumerate(self.frames):
            row = raw[k * step : (k + 1) * step]
            body = stamp + frames + translation_head + row[:_VECTOR3_LEN] + rotation_head + row[_VECTOR3_LEN:]
            parts.append(_field(1, body))
        return Encoded(b"".join(parts), self._schema)


class JointsWire:
    """``foxglove.JointStates``: a name and a position [rad] per joint."""

    _schema = JointStates.get_schema()

    def __init__(self, names: Sequence[str]) -> None:
        self.names = [_field(1, n.encode()) + b"\x11" for n in names]  # name (1), then position's tag (2, double)

    def encode(self, positions_rad: np.ndarray, t_ns: int) -> Encoded:
        values = np.asarray(positions_rad, dtype="<f8").tobytes()
        joints = b"".join(_field(2, name + values[8 * i : 8 * i + 8]) for i, name in enumerate(self.names))
        return Encoded(_field(1, _timestamp(t_ns)) + joints, self._schema)
