"""Validation of received messages (design brief §3): decodes, finite values, array sizes, ranges.

A message that fails is dropped and counted by the receiving ``Input``; it never reaches an
actuator. ``check(msg)`` returns None for a good message or a one-line reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
from google.protobuf.descriptor import Descriptor, FieldDescriptor
from google.protobuf.message import Message

from services.constants import LEG_NAMES, N_JOINTS, N_LEGS
from services.cpg.morphology import MORPH_MAX, MORPH_MIN, N_MORPH
from services.sim.model import default_leg_geometry

_FLOATS = (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT)


@dataclass(frozen=True)
class Rule:
    """Size and per-element bounds of one field (size None: any; empty allowed if ``optional``)."""

    size: int | None = None
    low: float | tuple[float, ...] = -math.inf
    high: float | tuple[float, ...] = math.inf
    optional: bool = False


def _joint_bounds() -> tuple[tuple[float, ...], tuple[float, ...]]:
    g = default_leg_geometry()
    return tuple(g.joint_low_rad.reshape(-1)), tuple(g.joint_high_rad.reshape(-1))


_JL, _JH = _joint_bounds()
_UNIT = Rule(None, -1.0, 1.0)
RULES: dict[str, dict[str, Rule]] = {
    "JointTargets": {"position": Rule(N_JOINTS, _JL, _JH)},
    "CpgCommand": {"mu": Rule(N_LEGS, -1.0, 1.0), "omega": Rule(N_LEGS, -1.0, 1.0)},
    "Skill": {"z": Rule(2, -1.0, 1.0)},
    "LateralCommand": {"delta_m_p": Rule(N_MORPH, -1.0, 1.0), "z_norm": Rule(None, 0.0, 1.0)},
    "Proprioception": {
        "joint_pos": Rule(N_JOINTS, -math.pi, math.pi),
        "imu_quat": Rule(4, -1.0 - 1e-6, 1.0 + 1e-6),
        "imu_gyro": Rule(3),
        "imu_accel": Rule(3),
        "foot_contact": Rule(N_LEGS),
        "foot_force": Rule(3 * N_LEGS),
    },
    "BodyState": {
        "position": Rule(3),
        "orientation": Rule(4, -1.0 - 1e-6, 1.0 + 1e-6),
        "linear_velocity": Rule(3),
        "angular_velocity": Rule(3),
    },
    "CpgState": {
        "morphology": Rule(N_MORPH, tuple(MORPH_MIN), tuple(MORPH_MAX)),
        "mu": Rule(N_LEGS, -1.0, 1.0),
        "omega": Rule(N_LEGS, -1.0, 1.0),
        "r": Rule(N_LEGS),
        "r_dot": Rule(N_LEGS),
        "theta": Rule(N_LEGS),
        "alpha": Rule(N_LEGS),
        "phase": Rule(N_LEGS),
        "omega_m": Rule(None, 0.0, 8.0 * math.pi + 1e-9),
    },
    "Clock": {"sim_time_s": Rule(None, 0.0), "dt_s": Rule(None, 1e-6, 1.0)},
    "LegDamage": {"fixed_joint_pos": Rule(3, -math.pi, math.pi, optional=True)},
    "PrivilegedTerrain": {"target_heading": Rule(2, -math.pi - 1e-9, math.pi + 1e-9, optional=True)},
}


@dataclass(frozen=True)
class _Plan:
    """What ``check`` does for one message type, worked out once."""

    has_header: bool
    float_fields: tuple[tuple[str, bool], ...]  # (name, repeated) of every double/float field
    ranged: tuple[tuple[str, bool, Rule, np.ndarray, np.ndarray], ...]  # name, repeated, rule, low, high


@cache
def _plan(desc: Descriptor) -> _Plan:
    floats = tuple((fd.name, bool(fd.is_repeated)) for fd in desc.fields if fd.type in _FLOATS)
    ranged = []
    for field, rule in RULES.get(desc.name, {}).items():
        fd = desc.fields_by_name[field]
        n = rule.size or 1
        low = np.broadcast_to(np.asarray(rule.low, dtype=float), (n,))
        high = np.broadcast_to(np.asarray(rule.high, dtype=float), (n,))
        ranged.append((field, bool(fd.is_repeated), rule, low, high))
    return _Plan("header" in desc.fields_by_name, floats, tuple(ranged))


def check(msg: Message) -> str | None:
    """None if ``msg`` is acceptable, else why not (one line)."""
    desc = msg.DESCRIPTOR
    plan = _plan(desc)
    name = desc.name
    if plan.has_header and not msg.HasField("header"):
        return f"{name}: no header"
    for field, repeated in plan.float_fields:  # every float at the top level must be finite
        v = getattr(msg, field)
        if not (np.isfinite(v).all() if repeated else math.isfinite(v)):
            return f"{name}.{field}: non-finite value"
    for field, repeated, rule, low, high in plan.ranged:
        values = np.asarray(getattr(msg, field), dtype=float) if repeated else np.asarray([getattr(msg, field)])
        if rule.size is not None and values.size != rule.size:
            if rule.optional and values.size == 0:
                continue
            return f"{name}.{field}: {values.size} values, expected {rule.size}"
        bad = np.flatnonzero((values < low) | (values > high))
        if bad.size:
            k = int(bad[0])
            return f"{name}.{field}[{k}] = {values[k]} outside [{low[k]}, {high[k]}]"
    return _extra(msg)


def _is_repeated(fd: FieldDescriptor) -> bool:
    return bool(fd.is_repeated)


def _extra(msg: Message) -> str | None:
    """Rules that span fields."""
    name = msg.DESCRIPTOR.name
    if name == "Skill" and math.hypot(*msg.z) > 1.0 + 1e-6:
        return f"Skill.z norm {math.hypot(*msg.z):.4f} > 1 (z lives in the unit disk, eq. 10)"
    if name == "PrivilegedTerrain" and len(msg.heights) != msg.nx * msg.ny:
        return f"PrivilegedTerrain.heights: {len(msg.heights)} values for a {msg.nx} x {msg.ny} grid"
    if name == "DepthImage" and len(msg.data) != msg.height * msg.step:
        return f"DepthImage.data: {len(msg.data)} bytes, expected height * step = {msg.height * msg.step}"
    if name == "LegDamage":
        which = msg.WhichOneof("leg")
        if which is None:
            return "LegDamage: neither leg_index nor leg_name set"
        if which == "leg_index" and msg.leg_index >= N_LEGS:
            return f"LegDamage.leg_index {msg.leg_index} >= {N_LEGS}"
        if which == "leg_name" and msg.leg_name not in LEG_NAMES:
            return f"LegDamage.leg_name {msg.leg_name!r} is not one of {', '.join(LEG_NAMES)}"
    return None
