"""Properties of the rhythm generator, eq. (1)–(3)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.constants import TRIPOD_A, TRIPOD_B
from services.cpg import oscillator as osc

pytestmark = pytest.mark.maths


def _run(s: osc.OscillatorState, seconds: float, mu, omega, omega_m, variant=osc.CpgVariant.PAPER, dt=0.005):
    for _ in range(round(seconds / dt)):
        s = osc.step(s, mu, omega, omega_m, variant, dt)
    return s


@settings(max_examples=25, deadline=None)
@given(mu=st.floats(-1, 1), r0=st.floats(0.0, 5.0), v0=st.floats(-20, 20))
def test_amplitude_converges_to_f_mu(mu: float, r0: float, v0: float) -> None:
    s = osc.OscillatorState.initial(1)
    s.r[:] = r0
    s.v[:] = v0
    s = _run(s, 1.0, np.full((1, 6), mu), np.zeros((1, 6)), osc.omega_max_from_z_norm(np.array([0.5])))
    assert np.allclose(s.r, osc.f_mu(np.array(mu)), atol=1e-6)
    assert np.allclose(s.v, 0.0, atol=1e-5)


def test_f_maps_match_the_paper() -> None:
    assert osc.f_mu(np.array(-1.0)) == 1.0 and osc.f_mu(np.array(1.0)) == 4.0
    om = osc.omega_max_from_z_norm(np.array([1.0]))
    assert np.isclose(om[0], 8 * np.pi)
    assert np.isclose(osc.omega_max_from_z_norm(np.array([0.0]))[0], 0.2 * 8 * np.pi)
    assert np.allclose(osc.f_omega(np.array([[-1.0, 1.0]]), om), [[0.0, 8 * np.pi]])


def _circ_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs(np.angle(np.exp(1j * (a - b))))


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_tripod_phase_lock_from_random_phases(seed: int) -> None:
    rng = np.random.default_rng(seed)
    s = osc.OscillatorState.initial(4)
    s.alpha[:] = rng.uniform(0, 2 * np.pi, size=(4, 6))
    s.r[:] = osc.f_mu(np.zeros((4, 6)))  # coupling strength scales with r
    s = _run(s, 5.0, np.zeros((4, 6)), -np.ones((4, 6)), osc.omega_max_from_z_norm(np.full(4, 0.5)))
    a = s.alpha
    for group in (TRIPOD_A, TRIPOD_B):
        for j in group[1:]:
            assert np.all(_circ_dist(a[:, j], a[:, group[0]]) < 1e-3)
    assert np.all(np.abs(_circ_dist(a[:, TRIPOD_A[0]], a[:, TRIPOD_B[0]]) - np.pi) < 1e-3)


def test_alpha_keeps_oscillating_when_every_omega_is_minus_one() -> None:
    n, omega_m = 2, osc.omega_max_from_z_norm(np.array([0.5, 1.0]))
    omega = -np.ones((n, 6))  # f(ω) = 0: θ frozen
    paper = _run(osc.OscillatorState.initial(n), 2.0, np.zeros((n, 6)), omega, omega_m)
    start = paper.copy()
    paper = _run(paper, 2.0, np.zeros((n, 6)), omega, omega_m)
    advance = osc.mixed_phase(paper) - osc.mixed_phase(start)
    assert np.allclose(advance, 0.5 * omega_m[:, None] * 2.0, rtol=1e-3)  # α̇ = ω_m / 2 when locked
    assert np.allclose(paper.theta, start.theta)

    rl = osc.CpgVariant.CPG_RL
    single = _run(osc.OscillatorState.initial(n, rl), 2.0, np.zeros((n, 6)), omega, omega_m, rl)
    start = single.copy()
    single = _run(single, 2.0, np.zeros((n, 6)), omega, omega_m, rl)
    assert np.all(np.abs(osc.mixed_phase(single, rl) - osc.mixed_phase(start, rl)) < 1e-3)  # stopped


def test_no_alpha_variant_has_no_independent_rhythm() -> None:
    v = osc.CpgVariant.NO_ALPHA
    s0 = osc.OscillatorState.initial(1, v)
    s = _run(s0, 1.0, np.zeros((1, 6)), -np.ones((1, 6)), osc.omega_max_from_z_norm(np.array([1.0])), v)
    assert np.allclose(osc.mixed_phase(s, v), osc.mixed_phase(s0, v))
    s = _run(s0, 1.0, np.zeros((1, 6)), np.ones((1, 6)), osc.omega_max_from_z_norm(np.array([1.0])), v)
    assert np.allclose(osc.mixed_phase(s, v) - osc.mixed_phase(s0, v), 8 * np.pi, rtol=1e-9)


def test_trapezoidal_update_is_second_order() -> None:
    rng = np.random.default_rng(1)
    s0 = osc.OscillatorState.initial(1)
    s0.alpha[:] = rng.uniform(0, 2 * np.pi, size=(1, 6))
    s0.r[:] = 3.0
    mu, omega, om = rng.uniform(-1, 1, (1, 6)), rng.uniform(-1, 1, (1, 6)), osc.omega_max_from_z_norm(np.array([0.7]))
    horizon = 0.2

    def final(dt: float) -> np.ndarray:
        return _run(s0.copy(), horizon, mu, omega, om, dt=dt).as_array()

    ref = final(0.005 / 64)
    errs = [np.abs(final(dt) - ref).max() for dt in (0.005, 0.0025, 0.00125)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 1.8), (errs, orders)
    assert np.all(orders < 2.3), (errs, orders)
