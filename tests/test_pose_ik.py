"""Eq. (4) pose solver, eq. (5) morphology update, and the leg IK/FK."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from services.cpg.ik import fk, ik
from services.cpg.morphology import MORPH_MAX, MORPH_MIN, update_morphology
from services.cpg.pose import STRIDE_LIMIT_M, foot_positions_leg_frame, leg_to_body, stride_amplitude
from services.robot.model import default_leg_geometry

pytestmark = pytest.mark.maths

GEO = default_leg_geometry()
L = GEO.coxa_m + GEO.femur_m


def test_eq4_against_hand_computed_values() -> None:
    morph = np.array([[0.1, 0.05, 0.04, 0.07, 1.2]])  # l, h, g_p, g_c, w_y
    r = np.array([[2.0, 2.0, 3.0, 1.0, 2.5, 2.0]])
    phi = np.array([[0.0, np.pi / 2, np.pi, 3 * np.pi / 2, np.pi / 6, -np.pi / 2]])
    p = foot_positions_leg_frame(r, phi, morph, L)[0]
    amp = STRIDE_LIMIT_M * np.tanh(0.1 * (r[0] - 1.0) / STRIDE_LIMIT_M)  # l (r - 1), saturated (docs/cpg.md)
    expect = np.array(
        [
            [-amp[0], L * 1.2, -0.05],  # φ = 0: sin = 0 -> stance branch, p_z = -h
            [0.0, L * 1.2, -0.05 + 0.07],  # φ = π/2: swing top, -h + g_c
            [amp[2], L * 1.2, -0.05],  # φ = π: p_x = -l (r-1) cos π = +l (r-1)
            [0.0, L * 1.2, -0.05 - 0.04],  # φ = 3π/2: stance bottom, -h - g_p; r = 1 -> p_x = 0
            [-amp[4] * np.cos(np.pi / 6), L * 1.2, -0.05 + 0.07 * 0.5],
            [0.0, L * 1.2, -0.05 - 0.04],
        ]
    )
    assert np.allclose(p, expect, atol=1e-12)


def test_leg_frame_y_points_outward() -> None:
    p = leg_to_body(np.tile([0.0, 0.2, -0.05], (1, 6, 1)))
    assert np.all(p[0, :3, 1] > 0) and np.all(p[0, 3:, 1] < 0)


def test_eq5_step_and_clamp() -> None:
    m = np.array([[0.0, 0.05, 0.045, 0.06, 1.3]])
    up = update_morphology(m, np.ones((1, 5)))
    assert np.allclose(up - m, 0.02 * (MORPH_MAX - MORPH_MIN))
    assert np.allclose(update_morphology(m, np.full((1, 5), 7.0)), up)  # δ clipped to [-1, 1]
    top = m.copy()
    for _ in range(100):
        top = update_morphology(top, np.ones((1, 5)))
    assert np.allclose(top, MORPH_MAX)


_q = st.tuples(st.floats(-1.2, 1.2), st.floats(-0.6, 1.4), st.floats(-2.5, -0.3))


@settings(max_examples=200, deadline=None)
@given(qs=st.lists(_q, min_size=6, max_size=6))
def test_ik_inverts_fk_on_reachable_points(qs: list[tuple[float, float, float]]) -> None:
    q = np.array(qs)[None]
    radial = GEO.femur_m * np.cos(q[..., 1]) + GEO.tibia_m * np.cos(q[..., 1] + q[..., 2])
    assume(np.all(radial > 0.01))  # the IK's workspace: foot outward of the femur joint
    p = fk(q, GEO)
    q2, ok = ik(p, GEO)
    assert ok.all()
    assert np.allclose(q2, q, atol=1e-7)
    assert np.allclose(fk(q2, GEO), p, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(
    direction=st.tuples(st.floats(-1, 1), st.floats(0.2, 1), st.floats(-1, 0.3)),
    scale_m=st.floats(0.5, 3.0),
)
def test_ik_clamps_unreachable_points(direction: tuple[float, float, float], scale_m: float) -> None:
    d = np.array(direction) / np.linalg.norm(direction)
    p = np.tile(d * scale_m, (1, 6, 1))  # far beyond the 0.25 m reach
    p[..., 1] *= np.array([1, 1, 1, -1, -1, -1])  # outward on both sides
    q, ok = ik(p, GEO)
    assert not ok.any()
    assert np.all(q >= GEO.joint_low_rad - 1e-12) and np.all(q <= GEO.joint_high_rad + 1e-12)
    reach = np.linalg.norm(fk(q, GEO) - p, axis=-1)
    assert np.all(np.isfinite(q)) and np.all(reach > 0.1)


def test_stride_limit_saturates_smoothly_and_keeps_order() -> None:
    """docs/cpg.md "Stride limit": |amplitude| < limit, odd, increasing in l (r - 1), ~identity when small."""
    step = np.linspace(-0.12, 0.12, 49)
    r = np.full_like(step, 4.0)
    amp = stride_amplitude(step, r)
    assert np.all(np.abs(amp) < STRIDE_LIMIT_M)
    assert np.all(np.diff(amp) > 0.0)
    np.testing.assert_allclose(amp, -amp[::-1], atol=1e-15)
    small = stride_amplitude(np.array([0.004]), np.array([2.0]))
    assert abs(small[0] - 0.004) < 2e-5  # tanh(x) ≈ x - x³/3
