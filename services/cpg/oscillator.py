"""Half-centre rhythm generator: the Hopf oscillator of Methods §3.1, vectorised over robots.

References
- eq. (1): amplitude r, its rate v, adjustable phase θ, independent tripod phase α;
- eq. (2): the phase bias matrix Ψ that locks the tripods {LF, LH, RM} and {LM, RF, RH} π apart;
- eq. (3): the trapezoidal update with dt = 0.005 s;
- f(μ), f(ω), ω_m = u(‖z‖) Ω: the text under eq. (2).

State arrays have shape (N, 6): N robots, legs in the order of ``services.constants.LEG_NAMES``.

Deviation, written down: eq. (3) is implicit (ẋ^t depends on x^t). We evaluate ẋ^t at the explicit
Euler predictor (Heun's method), which keeps the trapezoidal form and its second-order accuracy
and needs no solver for the non-linear coupling term.

Variants (for the baselines of Fig. 4c, docs/baselines.md):
- ``paper``: φ = α + θ, eq. (1) as written;
- ``no_alpha``: the NoAlpha baseline: no independent phase and no phase coupling. α ≡ 0, φ = θ,
  θ̇_i = f(ω_i), θ starts at 0 on every leg (the paper's θ_0): no tripod relation is built in, so the
  mid level has to learn the coordination ("the robot needs to learn to crawl first");
- ``frozen_alpha``: a weaker ablation, not a Fig. 4c baseline: α frozen at its tripod initial
  offsets, so φ = α_0 + θ keeps the tripod relation and the rhythm comes from θ̇ = f(ω) alone;
- ``cpg_rl``: the single-phase oscillator of CPG-RL (Bellegarda & Ijspeert 2022):
  θ̇_i = f(ω_i) + Σ_j r_j m_ij sin(θ_j − θ_i − Ψ_ij), φ = θ (α unused).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from services.constants import CPG_DT_S, N_LEGS

# eq. (2): Ψ = 2π [...]; row i, column j is the bias of leg j relative to leg i.
PSI = (
    2.0
    * np.pi
    * np.array(
        [
            [0.0, 0.5, 0.0, 0.5, 0.0, 0.5],
            [-0.5, 0.0, -0.5, 0.0, -0.5, 0.0],
            [0.0, 0.5, 0.0, 0.5, 0.0, 0.5],
            [-0.5, 0.0, -0.5, 0.0, -0.5, 0.0],
            [0.0, 0.5, 0.0, 0.5, 0.0, 0.5],
            [-0.5, 0.0, -0.5, 0.0, -0.5, 0.0],
        ]
    )
)
COUPLING_M = np.ones((N_LEGS, N_LEGS))  # m_ij = 1 (text under eq. (1))
#: Tripod initial phases consistent with Ψ: group {LF, LH, RM} at 0, the other group at π.
TRIPOD_PHASE0 = np.array([0.0, np.pi, 0.0, np.pi, 0.0, np.pi])

A_CONVERGENCE = 150.0  # a [1/s], convergence factor of eq. (1); paper silent, CPG-RL's value
MU_MIN, MU_MAX = 1.0, 4.0  # f(μ) range [-] (text under eq. (2))
OMEGA_MIN = 0.0  # [rad/s] lower end of f(ω)
OMEGA_MAX_RAD_S = 8.0 * np.pi  # Ω [rad/s]; the paper writes "8π Hz", a phase rate
U_MIN, U_MAX = 0.2, 1.0  # u: ‖z‖ ∈ [0, 1] -> [0.2, 1.0]

#: Neutral commands when the mid level is silent (design brief §4; the paper defines none):
#: μ = -0.5 gives r -> 1.75, a stride amplitude of 0.75 l that keeps the centre of mass inside the
#: support tripod at the default l (docs/robot.md); ω = -1 freezes θ (f(ω) = 0), so the gait comes
#: from the independent phase α alone (Fig. 2c).
NEUTRAL_MU = -0.5
NEUTRAL_OMEGA = -1.0


class CpgVariant(StrEnum):
    PAPER = "paper"
    NO_ALPHA = "no_alpha"
    FROZEN_ALPHA = "frozen_alpha"
    CPG_RL = "cpg_rl"


def f_mu(mu: np.ndarray) -> np.ndarray:
    """f(μ): [-1, 1] -> [μ_min, μ_max] = [1, 4], the natural amplitude."""
    return MU_MIN + (np.clip(mu, -1.0, 1.0) + 1.0) * 0.5 * (MU_MAX - MU_MIN)


def f_omega(omega: np.ndarray, omega_m: np.ndarray) -> np.ndarray:
    """f(ω): [-1, 1] -> [0, ω_m] [rad/s]; omega (N, 6), omega_m (N,)."""
    return OMEGA_MIN + (np.clip(omega, -1.0, 1.0) + 1.0) * 0.5 * (omega_m[:, None] - OMEGA_MIN)


def omega_max_from_z_norm(z_norm: np.ndarray | float) -> np.ndarray:
    """ω_m = u(‖z‖) Ω [rad/s], u linear from [0, 1] to [0.2, 1.0]."""
    n = np.clip(np.asarray(z_norm, dtype=float), 0.0, 1.0)
    return (U_MIN + (U_MAX - U_MIN) * n) * OMEGA_MAX_RAD_S


@dataclass
class OscillatorState:
    """The oscillator of N robots; every field has shape (N, 6)."""

    r: np.ndarray  # amplitude [-]
    v: np.ndarray  # ṙ [1/s]
    theta: np.ndarray  # adjustable phase θ [rad], unbounded
    alpha: np.ndarray  # independent tripod phase α [rad], unbounded

    @classmethod
    def initial(
        cls,
        n: int,
        variant: CpgVariant = CpgVariant.PAPER,
        rng: np.random.Generator | None = None,
        phase_noise_rad: float = 0.0,
    ) -> OscillatorState:
        """r = 1 (p_x = 0: feet at their neutral point), v = 0, the tripod offsets in the phase
        that carries the rhythm (α; θ for the single-phase CPG-RL variant), the other phase 0;
        NoAlpha has no tripod offsets anywhere: α ≡ 0 and θ = 0.

        ``phase_noise_rad`` adds uniform noise in [-noise, noise] to α and θ (to θ alone for NoAlpha,
        drawn the same way so the random stream stays aligned), for tests and domain randomisation.
        """
        tripod = np.tile(TRIPOD_PHASE0, (n, 1))
        alpha, theta = (
            (np.zeros((n, N_LEGS)), tripod) if variant is CpgVariant.CPG_RL else (tripod, np.zeros((n, N_LEGS)))
        )
        if phase_noise_rad > 0.0:
            rng = rng if rng is not None else np.random.default_rng()
            alpha = alpha + rng.uniform(-phase_noise_rad, phase_noise_rad, size=(n, N_LEGS))
            theta = theta + rng.uniform(-phase_noise_rad, phase_noise_rad, size=(n, N_LEGS))
        if variant is CpgVariant.NO_ALPHA:  # no α at all (θ is 0 + noise, as in the paper's variant)
            alpha = np.zeros((n, N_LEGS))
        return cls(r=np.ones((n, N_LEGS)), v=np.zeros((n, N_LEGS)), theta=theta, alpha=alpha)

    def copy(self) -> OscillatorState:
        return OscillatorState(self.r.copy(), self.v.copy(), self.theta.copy(), self.alpha.copy())

    def as_array(self) -> np.ndarray:
        """(N, 4, 6): r, v, θ, α stacked (for messages and checkpoints)."""
        return np.stack([self.r, self.v, self.theta, self.alpha], axis=1)

    @classmethod
    def from_array(cls, x: np.ndarray) -> OscillatorState:
        x = np.asarray(x, dtype=float)
        return cls(x[:, 0].copy(), x[:, 1].copy(), x[:, 2].copy(), x[:, 3].copy())


def coupling(phase: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Σ_j r_j m_ij sin(phase_j − phase_i − Ψ_ij) for every leg i; inputs (N, 6)."""
    diff = phase[:, None, :] - phase[:, :, None] - PSI  # [n, i, j] = phase_j - phase_i - Ψ_ij
    return (np.sin(diff) * (COUPLING_M * r[:, None, :])).sum(axis=2)


def derivatives(
    s: OscillatorState,
    mu: np.ndarray,
    omega: np.ndarray,
    omega_m: np.ndarray,
    variant: CpgVariant = CpgVariant.PAPER,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (1): (ṙ, v̇, θ̇, α̇) for commands μ, ω ∈ [-1, 1]^(N, 6) and ω_m (N,) [rad/s]."""
    return _derivatives(s.r, s.v, s.theta, s.alpha, f_mu(mu), f_omega(omega, omega_m), 0.5 * omega_m[:, None], variant)


def _derivatives(
    r: np.ndarray,
    v: np.ndarray,
    theta: np.ndarray,
    alpha: np.ndarray,
    r_target: np.ndarray,
    theta_rate: np.ndarray,
    alpha_rate: np.ndarray,
    variant: CpgVariant,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (1) with the input maps f(μ), f(ω), ω_m / 2 already evaluated (they are constant over a tick)."""
    a = A_CONVERGENCE
    v_dot = (a * a / 4.0) * (r_target - r) - a * v
    if variant is CpgVariant.PAPER:
        return v, v_dot, theta_rate, alpha_rate + coupling(alpha, r)
    if variant in (CpgVariant.NO_ALPHA, CpgVariant.FROZEN_ALPHA):
        return v, v_dot, theta_rate, np.zeros_like(alpha)
    if variant is CpgVariant.CPG_RL:
        return v, v_dot, theta_rate + coupling(theta, r), np.zeros_like(alpha)
    raise ValueError(f"unknown CPG variant {variant!r}")  # pragma: no cover - Enum is closed


def step(
    s: OscillatorState,
    mu: np.ndarray,
    omega: np.ndarray,
    omega_m: np.ndarray,
    variant: CpgVariant = CpgVariant.PAPER,
    dt: float = CPG_DT_S,
) -> OscillatorState:
    """One tick of eq. (3), inputs held over the tick; returns a new state."""
    r_target, theta_rate, alpha_rate = f_mu(mu), f_omega(omega, omega_m), 0.5 * omega_m[:, None]
    d0 = _derivatives(s.r, s.v, s.theta, s.alpha, r_target, theta_rate, alpha_rate, variant)
    p = (s.r + dt * d0[0], s.v + dt * d0[1], s.theta + dt * d0[2], s.alpha + dt * d0[3])  # Euler predictor
    d1 = _derivatives(*p, r_target, theta_rate, alpha_rate, variant)
    h = 0.5 * dt
    return OscillatorState(  # eq. (3): x^t = x^{t-1} + (ẋ^{t-1} + ẋ^t) dt / 2
        s.r + h * (d0[0] + d1[0]),
        s.v + h * (d0[1] + d1[1]),
        s.theta + h * (d0[2] + d1[2]),
        s.alpha + h * (d0[3] + d1[3]),
    )


def mixed_phase(s: OscillatorState, variant: CpgVariant = CpgVariant.PAPER) -> np.ndarray:
    """φ_i = α_i + θ_i (text under eq. (1)); the NoAlpha and CPG-RL baselines use θ alone."""
    if variant in (CpgVariant.NO_ALPHA, CpgVariant.CPG_RL):
        return s.theta
    return s.alpha + s.theta
