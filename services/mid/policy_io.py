"""The mid level's policy input and output on the bus (Methods §3.3, eq. (6)–(10)).

Input o = [s, z] (36 values), built from the latest messages exactly as the skill environment builds
it in process (``services.mid.gym_env``: the same layout, the same clipping to the observation
bounds, float32), so that a policy trained there acts the same on the bus:

| index | name       | size | unit  | source message                                  |
|-------|------------|------|-------|-------------------------------------------------|
| 0:18  | joint_pos  | 18   | rad   | Proprioception.joint_pos                        |
| 18:22 | imu_quat   | 4    | -     | Proprioception.imu_quat (w, x, y, z)            |
| 22:25 | imu_gyro   | 3    | rad/s | Proprioception.imu_gyro                         |
| 25:28 | imu_accel  | 3    | m/s^2 | Proprioception.imu_accel                        |
| 28:33 | morphology | 5    | m, -  | CpgState.morphology (l, h, g_p, g_c, w_y)       |
| 33    | omega_m    | 1    | rad/s | CpgState.omega_m = u(‖z‖) Ω                     |
| 34:36 | z          | 2    | -     | Skill.z (high level), held; the unit disk       |

Rows 0:34 are s, in the order of ``observations.PROPRIO_LAYOUT`` (read from there, not repeated).
Before the first CpgState arrives, s carries the values a freshly built ``Cpg`` holds
(``MORPH_DEFAULT``, ω_m = u(0.5) Ω).

Output a = [μ (6), ω (6)] ∈ [-1, 1]^12, legs LF..RH -> ``CpgCommand(mu, omega)``.

``DecisionGate`` decides on which sim ticks a level acts (every 12 ticks for mid, 120 for high).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from schemas.cpg_command_pb2 import CpgCommand
from schemas.cpg_state_pb2 import CpgState
from schemas.proprioception_pb2 import Proprioception
from schemas.skill_pb2 import Skill
from services.bus.validate import Rule, Rules
from services.constants import N_LEGS
from services.cpg.cpg import N_ACTION
from services.cpg.morphology import MORPH_DEFAULT
from services.cpg.oscillator import omega_max_from_z_norm
from services.learning.checkpoint import CheckpointError, Policy, PolicySpec, load_policy
from services.mid.skills import OBS_HIGH, OBS_LOW, Z_DIM
from services.runtime.observations import PROPRIO_DIM, PROPRIO_LAYOUT

#: Policy input layout [s, z]: (field name, size), checked against every mid checkpoint.
MID_OBS_LAYOUT: tuple[tuple[str, int], ...] = (*((f.name, f.size) for f in PROPRIO_LAYOUT), ("z", Z_DIM))
MID_OBS_DIM = PROPRIO_DIM + Z_DIM  # 36
MID_ACT_DIM = N_ACTION  # 12 = [μ_1..6, ω_1..6]
#: What a mid checkpoint must be: written and read against it (``save_policy``, ``load_policy``).
MID_SPEC = PolicySpec("mid", MID_OBS_LAYOUT, MID_ACT_DIM)
#: The Fig. 4c baseline a mid policy belongs to, by the CPG variant it was trained on (docs/baselines.md).
MID_BASELINE_OF_VARIANT: dict[str, str | None] = {"paper": None, "no_alpha": "noalpha"}


def mid_spec(cpg_variant: str) -> PolicySpec:
    """The spec of a mid policy trained on ``cpg_variant`` (a key of ``MID_BASELINE_OF_VARIANT``): MID_SPEC for the
    paper's CPG, else MID_SPEC tagged with its baseline, so that each CPG refuses the other's skills."""
    if cpg_variant not in MID_BASELINE_OF_VARIANT:
        raise ValueError(
            f"no mid policy is trained on CPG variant {cpg_variant!r}; known: {list(MID_BASELINE_OF_VARIANT)}"
        )
    return PolicySpec("mid", MID_OBS_LAYOUT, MID_ACT_DIM, MID_BASELINE_OF_VARIANT[cpg_variant])


def mid_cpg_variant(baseline: str | None) -> str:
    """The CPG variant a mid checkpoint of ``baseline`` (its stored tag) was trained on; ValueError for a tag no mid
    policy carries."""
    for variant, tag in MID_BASELINE_OF_VARIANT.items():
        if tag == baseline:
            return variant
    raise ValueError(f"no mid policy belongs to baseline {baseline!r}")


#: ‖z‖ a fresh ``Cpg`` starts with (its ``z_norm`` default): ω_m before the first CpgState.
CPG_INITIAL_Z_NORM = 0.5
#: Bounds of s (34,) used for clipping, those of the skill environment's observation space.
PROPRIO_LOW, PROPRIO_HIGH = OBS_LOW[:PROPRIO_DIM], OBS_HIGH[:PROPRIO_DIM]


def _z_in_unit_disk(msg: Skill) -> str | None:
    n = math.hypot(*msg.z)
    return f"Skill.z norm {n:.4f} > 1 (z lives in the unit disk, eq. 10)" if n > 1.0 + 1e-6 else None


#: The mid level's own bus check of the Skill it obeys: z (2,) in [-1, 1]^2 and inside the unit disk (eq. (10)).
SKILL_RULES = Rules({"z": Rule(Z_DIM, -1.0, 1.0)}, across=_z_in_unit_disk)


def proprio_vector(prop: Proprioception, cpg_state: CpgState | None) -> np.ndarray:
    """s (34,) float64 [SI] from a Proprioception and the latest CpgState (None: a fresh Cpg's values).

    Filled field by field from ``PROPRIO_LAYOUT``, so its order is the one of ``observations``.
    Not clipped (``clip_proprio`` does that).
    """
    if cpg_state is None:
        morphology, omega_m = MORPH_DEFAULT, float(omega_max_from_z_norm(CPG_INITIAL_Z_NORM))
    else:
        morphology, omega_m = np.asarray(cpg_state.morphology, dtype=float), cpg_state.omega_m
    sources = {
        "joint_pos": prop.joint_pos,
        "imu_quat": prop.imu_quat,
        "imu_gyro": prop.imu_gyro,
        "imu_accel": prop.imu_accel,
        "morphology": morphology,
        "omega_m": (omega_m,),
    }
    parts = []
    for f in PROPRIO_LAYOUT:
        v = np.asarray(sources[f.name], dtype=float)
        if v.shape != (f.size,):
            raise ValueError(f"s field {f.name} has {v.size} values, expected {f.size}")
        parts.append(v)
    return np.concatenate(parts)


def clip_proprio(s: np.ndarray) -> np.ndarray:
    """s clipped to the observation bounds of the skill environment (gyro ±50 rad/s, accel ±500 m/s², ...)."""
    return np.clip(s, PROPRIO_LOW, PROPRIO_HIGH)


def clip_to_unit_disk(z: Sequence[float] | np.ndarray) -> np.ndarray:
    """z (2,) scaled back onto the unit disk if ‖z‖ > 1 (eq. (10): z lives in the unit disk)."""
    v = np.asarray(z, dtype=float).reshape(Z_DIM)
    n = float(np.hypot(v[0], v[1]))
    return v / n if n > 1.0 else v


def skill_z(msg: Skill) -> np.ndarray:
    """z (2,) of a Skill message, inside the unit disk."""
    return clip_to_unit_disk(msg.z)


def mid_observation(prop: Proprioception, cpg_state: CpgState | None, z: Sequence[float] | np.ndarray) -> np.ndarray:
    """The mid policy input o = [s, z] (36,) float32, clipped to the bounds as in the skill environment."""
    o = np.concatenate([proprio_vector(prop, cpg_state), clip_to_unit_disk(z)])
    return np.clip(o, OBS_LOW, OBS_HIGH).astype(np.float32)


def action_to_cpg_command(action: np.ndarray) -> CpgCommand:
    """CpgCommand(mu = a[0:6], omega = a[6:12]) from a (12,), clipped to [-1, 1].

    ValueError for a wrong size or a non-finite value: such an action must not reach the cpg.
    """
    a = np.asarray(action, dtype=float).reshape(-1)
    if a.shape != (MID_ACT_DIM,):
        raise ValueError(f"mid action has {a.size} values, expected {MID_ACT_DIM}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"mid action is not finite: {a}")
    a = np.clip(a, -1.0, 1.0)
    return CpgCommand(mu=a[:N_LEGS].tolist(), omega=a[N_LEGS:].tolist())


class DecisionGate:
    """Which sim ticks a level acts on: every tick with ``tick % period_ticks == 0``.

    With ``catch_up`` (realtime mode), a decision whose tick was overwritten in the size-1 ring
    before the loop read it is taken on the first later tick of the same period that is read (the
    previous message read was from an earlier period); so is the first decision of a level that starts
    (or restarts) while the sim runs: it acts on the first tick it reads rather than leave the robot without
    its decision until the next period (the slope teacher whose first decision came at tick 120 instead of 0 did
    not climb, on the bus and in process alike; docs/bus.md, "Clocks"). Without ``catch_up`` only a period's first
    tick opens it, nor in lockstep (a level that joins a lockstep run late waits for the next period, where the
    others wait for it). A tick lower than the last one seen means the sim restarted: the gate starts over.
    """

    def __init__(self, period_ticks: int, catch_up: bool = True) -> None:
        if period_ticks < 1:
            raise ValueError(f"period_ticks must be >= 1, got {period_ticks}")
        self.period_ticks = int(period_ticks)
        self.catch_up = catch_up
        self.last_seen_tick = -1
        self.last_decision_period = -1
        self.late_decisions = 0  # decisions taken after their tick was missed [-]

    def due(self, tick: int, lockstep: bool = False) -> bool:
        """Whether the level acts on a message of ``tick`` (each period at most once); in ``lockstep`` (the sim's
        Clock says so) only a period's first tick opens it, whatever ``catch_up``."""
        tick = int(tick)
        if tick < self.last_seen_tick:
            self.last_seen_tick, self.last_decision_period = -1, -1
        prev, self.last_seen_tick = self.last_seen_tick, tick
        period = tick // self.period_ticks
        if period <= self.last_decision_period:
            return False
        on_time = tick % self.period_ticks == 0
        late = self.catch_up and not lockstep and (prev < 0 or prev // self.period_ticks < period)
        if on_time or late:
            self.last_decision_period = period
            self.late_decisions += int(not on_time)
            return True
        return False


def load_service_policy(path: Path, spec: PolicySpec, torch_threads: int) -> Policy | None:
    """The deterministic policy a service runs, on ``torch_threads`` intra-op threads; None after one line on
    stderr (``<level>: <path>: <what is wrong>``) when the checkpoint cannot serve ``spec`` (before any bus)."""
    torch.set_num_threads(torch_threads)
    try:
        return load_policy(path, spec)
    except CheckpointError as e:
        print(f"{spec.level}: {e}", file=sys.stderr)
        return None
