"""The bus checks generically; each receiver passes the range rules only its level knows (services/bus/validate.py)."""

from __future__ import annotations

import math

import pytest

from schemas.cpg_state_pb2 import CpgState
from schemas.joint_targets_pb2 import JointTargets
from schemas.lateral_command_pb2 import LateralCommand
from schemas.skill_pb2 import Skill
from services.bus.node import stamp
from services.bus.validate import Checker, check
from services.cpg.morphology import MORPH_DEFAULT, MORPH_MAX
from services.cpg.rules import CPG_STATE_RULES, LATERAL_COMMAND_RULES
from services.mid.policy_io import SKILL_RULES
from services.robot.model import default_leg_geometry
from services.sim.node import joint_target_rules

pytestmark = pytest.mark.maths


def _cpg_state(morphology: list[float], omega_m: float = 1.0) -> CpgState:
    six = [0.0] * 6
    msg = CpgState(morphology=morphology, omega_m=omega_m, mu=six, omega=six, r=six, r_dot=six, theta=six, alpha=six)
    msg.phase.extend(six)
    return stamp(msg, 1)


def test_generic_checks_sizes_and_finite_values_only() -> None:
    far = stamp(JointTargets(position=[10.0] * 18), 1)
    assert check(far) is None  # the bus alone does not know the joint ranges
    assert check(stamp(JointTargets(position=[0.0] * 7), 1)) == "JointTargets.position: 7 values, expected 18"
    assert check(stamp(JointTargets(position=[math.nan] * 18), 1)) == "JointTargets.position: non-finite value"
    assert check(JointTargets(position=[0.0] * 18)) == "JointTargets: no header"


def test_the_sim_refuses_joint_targets_outside_the_joint_ranges_of_its_model() -> None:
    geo = default_leg_geometry()
    sim_check = Checker(JointTargets.DESCRIPTOR, joint_target_rules(geo))
    inside = stamp(JointTargets(position=list(0.5 * (geo.joint_low_rad + geo.joint_high_rad).reshape(-1))), 1)
    assert sim_check(inside) is None
    q = list(inside.position)
    q[2] = float(geo.joint_high_rad[0, 2]) + 0.01
    reason = sim_check(stamp(JointTargets(position=q), 1))
    assert reason is not None and reason.startswith("JointTargets.position[2] = ")


def test_a_block_of_joint_targets_is_checked_row_by_row() -> None:
    """Lockstep blocks (``JointTargets.ticks``, issue 17): ticks x 18 values, every row inside the joint ranges,
    at most one high-level period long."""
    geo = default_leg_geometry()
    sim_check = Checker(JointTargets.DESCRIPTOR, joint_target_rules(geo))
    row = list(0.5 * (geo.joint_low_rad + geo.joint_high_rad).reshape(-1))
    assert sim_check(stamp(JointTargets(position=row * 12, ticks=12), 24)) is None
    assert check(stamp(JointTargets(position=row * 12 + [0.0], ticks=12), 24)) == (
        "JointTargets.position: 217 values, expected 216 (12 x 18)"
    )
    q = row * 12
    q[5 * 18 + 1] = float(geo.joint_low_rad[0, 1]) - 0.01  # tick 5 of the block, LF femur
    reason = sim_check(stamp(JointTargets(position=q, ticks=12), 24))
    assert reason is not None and reason.startswith(f"JointTargets.position[{5 * 18 + 1}] = ")
    assert check(stamp(JointTargets(position=row * 121, ticks=121), 24)) == "JointTargets.ticks = 121 > 120"


def test_cpg_mid_and_high_rules() -> None:
    lateral = Checker(LateralCommand.DESCRIPTOR, LATERAL_COMMAND_RULES)
    assert lateral(stamp(LateralCommand(delta_m_p=[0.0] * 5, z_norm=0.5), 1)) is None
    assert lateral(stamp(LateralCommand(delta_m_p=[0.0] * 4, z_norm=0.5), 1)) == (
        "LateralCommand.delta_m_p: 4 values, expected 5"
    )
    state = Checker(CpgState.DESCRIPTOR, CPG_STATE_RULES)
    assert state(_cpg_state(list(MORPH_DEFAULT))) is None
    too_long = list(MORPH_DEFAULT)
    too_long[0] = float(MORPH_MAX[0]) + 0.01  # outside Table 1
    assert check(_cpg_state(too_long)) is None and state(_cpg_state(too_long)).startswith("CpgState.morphology[0]")
    skill = Checker(Skill.DESCRIPTOR, SKILL_RULES)
    assert skill(stamp(Skill(z=[0.6, 0.6]), 1)) is None
    assert skill(stamp(Skill(z=[0.8, 0.8]), 1)) == "Skill.z norm 1.1314 > 1 (z lives in the unit disk, eq. 10)"
    assert skill(stamp(Skill(z=[0.1]), 1)) == "Skill.z: 1 values, expected 2"
