"""Validation of received messages (design brief §3): decodes, a header, finite values, array sizes,
ranges.

The bus knows what the schemas and ``services.constants`` fix (``GENERIC``: 18 joints, 6 legs,
unit ranges of normalised commands); a receiving service adds the rules only its level knows
(``Rules``: the sim the joint ranges of its model, the cpg Table 1, the mid level the unit disk of
z) with ``Node.input(topic, rules=...)``, so the bus builds no robot. A message that fails is
dropped and counted by the receiving ``Input``; it never reaches an actuator. ``Checker(msg)``
returns None for a good message or a one-line reason; ``check(msg)`` applies the generic rules alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import cache

import numpy as np
from google.protobuf.descriptor import Descriptor, FieldDescriptor
from google.protobuf.message import Message

from services.constants import HIGH_PERIOD_TICKS, LEG_NAMES, N_JOINTS, N_LEGS

_FLOATS = (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT)
MAX_ROWS = HIGH_PERIOD_TICKS  # a block covers at most one high-level period (Rule.rows)
EARLIER = "earlier"  # Proprioception / BodyState of a lockstep block: the earlier ticks' messages (schemas); an Input
# drops them unread (services.bus.node), so only the recorder, which writes each as a message, sees them


@dataclass(frozen=True)
class Rule:
    """Size and per-element bounds of one field (size None: any; empty allowed if ``optional``)."""

    size: int | None = None
    low: float | tuple[float, ...] = -math.inf
    high: float | tuple[float, ...] = math.inf
    optional: bool = False
    rows: str = ""
    """the integer field that counts rows (empty: one): the field holds max(rows, 1) rows of ``size`` values, each
    row checked against low / high (JointTargets: a block of ticks)"""

    @property
    def unbounded(self) -> bool:
        """No bounds to check (a size rule only; finiteness is checked for every float anyway)."""
        return self.low == -math.inf and self.high == math.inf

    @property
    def uniform(self) -> bool:
        """The same bounds for every element."""
        return not isinstance(self.low, tuple) and not isinstance(self.high, tuple)


@dataclass(frozen=True)
class Rules:
    """A receiver's own checks of one message type, on top of ``GENERIC``: field rules (a field named in
    both replaces the generic rule) and a rule across fields (None for a good message, else why not)."""

    fields: Mapping[str, Rule] = field(default_factory=dict)
    across: Callable[[Message], str | None] | None = None


#: What the schemas and services.constants fix, checked for every receiver.
GENERIC: dict[str, dict[str, Rule]] = {
    "JointTargets": {"position": Rule(N_JOINTS, rows="ticks")},
    "CpgCommand": {"mu": Rule(N_LEGS, -1.0, 1.0), "omega": Rule(N_LEGS, -1.0, 1.0)},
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
        "mu": Rule(N_LEGS, -1.0, 1.0),
        "omega": Rule(N_LEGS, -1.0, 1.0),
        "r": Rule(N_LEGS),
        "r_dot": Rule(N_LEGS),
        "theta": Rule(N_LEGS),
        "alpha": Rule(N_LEGS),
        "phase": Rule(N_LEGS),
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


def _plan(desc: Descriptor, own: Mapping[str, Rule]) -> _Plan:
    floats = tuple((fd.name, bool(fd.is_repeated)) for fd in desc.fields if fd.type in _FLOATS)
    ranged = []
    for name, rule in {**GENERIC.get(desc.name, {}), **own}.items():
        fd = desc.fields_by_name[name]
        n = rule.size or 1
        low = np.broadcast_to(np.asarray(rule.low, dtype=float), (n,))
        high = np.broadcast_to(np.asarray(rule.high, dtype=float), (n,))
        ranged.append((name, bool(fd.is_repeated), rule, low, high))
    return _Plan("header" in desc.fields_by_name, floats, tuple(ranged))


class Checker:
    """The checks of one message type for one receiver: ``GENERIC`` and the receiver's ``Rules``."""

    def __init__(self, desc: Descriptor, rules: Rules | None = None) -> None:
        self.name = desc.name
        self._plan = _plan(desc, {} if rules is None else rules.fields)
        self._across = None if rules is None else rules.across

    def __call__(self, msg: Message) -> str | None:
        """None if ``msg`` is acceptable, else why not (one line). Plain Python over the (short) repeated fields,
        numpy only for per-element bounds: this runs for every message every service receives."""
        plan, name = self._plan, self.name
        if plan.has_header and not msg.HasField("header"):
            return f"{name}: no header"
        for field_name, repeated in plan.float_fields:  # every float at the top level must be finite
            v = getattr(msg, field_name)
            if not (all(map(math.isfinite, v)) if repeated else math.isfinite(v)):
                return f"{name}.{field_name}: non-finite value"
        for field_name, repeated, rule, low, high in plan.ranged:
            raw = getattr(msg, field_name)
            if not repeated:  # a scalar: plain comparisons
                if not low[0] <= raw <= high[0]:
                    return f"{name}.{field_name}[0] = {float(raw)} outside [{low[0]}, {high[0]}]"
                continue
            n_rows = max(int(getattr(msg, rule.rows)), 1) if rule.rows else 1
            if n_rows > MAX_ROWS:
                return f"{name}.{rule.rows} = {n_rows} > {MAX_ROWS}"
            size = len(raw)
            if rule.size is not None and size != rule.size * n_rows:
                if rule.optional and size == 0:
                    continue
                per_row = f" ({n_rows} x {rule.size})" if n_rows > 1 else ""
                return f"{name}.{field_name}: {size} values, expected {rule.size * n_rows}{per_row}"
            if rule.unbounded or not size:
                continue
            if rule.uniform:  # one bound for every element: the extremes say it
                if low[0] <= min(raw) and max(raw) <= high[0]:
                    continue
            values = np.asarray(raw, dtype=float)
            if n_rows > 1:
                low, high = np.tile(low, n_rows), np.tile(high, n_rows)
            bad = np.flatnonzero((values < low) | (values > high))
            if bad.size:
                k = int(bad[0])
                return f"{name}.{field_name}[{k}] = {values[k]} outside [{low[k]}, {high[k]}]"
        reason = _extra(msg)
        if reason is None and self._across is not None:
            reason = self._across(msg)
        return reason


@cache
def _generic(desc: Descriptor) -> Checker:
    return Checker(desc)


def check(msg: Message) -> str | None:
    """None if ``msg`` passes the generic checks (``GENERIC``), else why not (one line)."""
    return _generic(msg.DESCRIPTOR)(msg)


def _extra(msg: Message) -> str | None:
    """Generic rules that span fields."""
    name = msg.DESCRIPTOR.name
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
