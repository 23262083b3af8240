"""The CPG module of N robots: oscillator (eq. (1)–(3)) -> pose solver (eq. (4)) -> IK -> 18 joint targets.

This object is the one source of the spinal cord: the in-process runtime, the Gymnasium
environments, training, evaluation and the cpg service all step it.

Inputs, held until replaced (design brief §1):
- ventromedial ``set_action(a)``: a = [μ, ω] ∈ [-1, 1]^12 per robot, from the mid level;
- lateral ``set_lateral(delta_morph, z_norm)``: δm_p ∈ [-1, 1]^5 applied once by eq. (5), and
  ‖z‖ that sets ω_m = u(‖z‖) Ω, from the high level.

The CPG is open loop (no sensory input), so a block of ticks can be computed ahead in one go
(``targets``), which is what lets the in-process runtime hand whole 12-tick blocks to
``mujoco.rollout``.

Soft start (deviation, the paper is silent on how a gait starts): for ``SOFT_START_S`` after a
reset the foot targets blend from the home stance to eq. (4) with a smoothstep weight, because the jump
to a new morphology's height, width and full stride within ~30 ms (a = 150) tips robots over
(docs/cpg.md, "Soft start", has the measurement).

Rest (an addition, the paper has no stop; docs/high.md, "Rest at the goal"): the lateral ``set_rest(True)``
blends the foot targets to the home stance over ``REST_BLEND_S`` with the same smoothstep, and the robot stands;
``set_rest(False)`` blends back to eq. (4). The oscillator runs on underneath, so the gait resumes in phase.
"""

from __future__ import annotations

import numpy as np

from services.constants import CPG_DT_S, N_JOINTS, N_LEGS
from services.cpg import oscillator as osc
from services.cpg.ik import ik
from services.cpg.morphology import MORPH_DEFAULT, N_MORPH, clamp_morphology, update_morphology
from services.cpg.pose import foot_positions_leg_frame, leg_to_body
from services.robot.geometry import LegGeometry
from services.robot.initial import JOINT_NOISE_RAD, draw_joint_noise

N_ACTION = 2 * N_LEGS  # a = [μ_1..6, ω_1..6]
SOFT_START_S = 1.0  # [s] blend time from the home stance to eq. (4) after a reset
PHASE_NOISE_RAD = 0.05  # [rad] default half-width of the uniform noise on the initial oscillator phases
REST_BLEND_S = 1.0  # [s] blend time from eq. (4) to the home stance on a rest command (and back)


def draw_initial(
    rng: np.random.Generator,
    k: int,
    variant: osc.CpgVariant = osc.CpgVariant.PAPER,
    joint_noise_rad: float = JOINT_NOISE_RAD,
    phase_noise_rad: float = PHASE_NOISE_RAD,
) -> tuple[np.ndarray, osc.OscillatorState]:
    """Initial-state noise of k robots: joint-angle offsets (k, 18) [rad] added to the home keyframe,
    then the oscillator state. The one place every runtime draws it, in this order, so the bus sim
    (the joint draw alone, ``draw_joint_noise``) and the cpg reproduce the in-process start from one seed."""
    joint = draw_joint_noise(rng, k, joint_noise_rad)
    return joint, osc.OscillatorState.initial(k, variant, rng, phase_noise_rad)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


class Cpg:
    """N independent CPG modules stepped together; every array has N as its first axis."""

    def __init__(
        self,
        n_robots: int,
        geometry: LegGeometry,
        variant: osc.CpgVariant | str = osc.CpgVariant.PAPER,
        morphology: np.ndarray | None = None,
        z_norm: np.ndarray | float = 0.5,
        dt: float = CPG_DT_S,
    ) -> None:
        self.n = int(n_robots)
        self.geometry = geometry
        self.variant = osc.CpgVariant(variant)
        self.dt = dt
        self.state = osc.OscillatorState.initial(self.n, self.variant)
        m = MORPH_DEFAULT if morphology is None else np.asarray(morphology, dtype=float)
        self.morphology = clamp_morphology(np.broadcast_to(m, (self.n, N_MORPH)).copy())
        self.omega_m = np.broadcast_to(osc.omega_max_from_z_norm(z_norm), (self.n,)).copy()
        self.mu = np.full((self.n, N_LEGS), osc.NEUTRAL_MU)
        self.omega = np.full((self.n, N_LEGS), osc.NEUTRAL_OMEGA)
        self.soft_start_ticks = max(1, round(SOFT_START_S / dt))
        self.ticks_since_start = np.zeros(self.n, dtype=np.int64)  # per robot, for the soft start
        self.rest = np.zeros(self.n, dtype=bool)
        """(N,) the lateral rest command, held: stand at the home stance"""
        self.rest_ticks = np.zeros(self.n, dtype=np.int64)
        """(N,) 0: eq. (4), ``rest_blend_ticks``: the home stance; one tick per tick towards ``rest``"""
        self.rest_blend_ticks = max(1, round(REST_BLEND_S / dt))
        # the home stance: eq. (4) at r = 1, sin φ = 0 with the default morphology (the MJCF keyframe)
        home = foot_positions_leg_frame(np.ones(N_LEGS), np.zeros(N_LEGS), MORPH_DEFAULT, geometry.femur_reach_m)
        self._home_feet_body = leg_to_body(home)  # (6, 3) [m]

    # -- inputs -------------------------------------------------------------------------------
    def set_action(self, action: np.ndarray) -> None:
        """Ventromedial input a = [μ, ω] (N, 12), clipped to [-1, 1]."""
        a = np.clip(np.asarray(action, dtype=float).reshape(self.n, N_ACTION), -1.0, 1.0)
        self.mu = a[:, :N_LEGS].copy()
        self.omega = a[:, N_LEGS:].copy()

    def set_neutral_action(self, mask: np.ndarray | None = None) -> None:
        """Neutral μ, ω (design brief §4: mid level silent) for all robots or those in ``mask``."""
        mask = np.ones(self.n, dtype=bool) if mask is None else mask
        self.mu[mask] = osc.NEUTRAL_MU
        self.omega[mask] = osc.NEUTRAL_OMEGA

    def set_lateral(self, delta_morph: np.ndarray | None, z_norm: np.ndarray | float | None) -> None:
        """Lateral input: δm_p (N, 5) by eq. (5) (applied once) and ‖z‖ -> ω_m."""
        if delta_morph is not None:
            d = np.broadcast_to(np.asarray(delta_morph, dtype=float), (self.n, N_MORPH))
            self.morphology = update_morphology(self.morphology, d)
        if z_norm is not None:
            self.omega_m = np.broadcast_to(osc.omega_max_from_z_norm(z_norm), (self.n,)).copy()

    def set_rest(self, rest: np.ndarray | bool) -> None:
        """Lateral rest command (N,) or one for all: True stands at the home stance, False walks (module docstring)."""
        self.rest = np.broadcast_to(np.asarray(rest, dtype=bool), (self.n,)).copy()

    def set_morphology(self, morphology: np.ndarray) -> None:
        """Set m_p directly (episode resets, CLI), clamped to Table 1."""
        self.morphology = clamp_morphology(np.broadcast_to(np.asarray(morphology, float), (self.n, N_MORPH)).copy())

    # -- outputs ------------------------------------------------------------------------------
    def phase(self) -> np.ndarray:
        """Mixed phase φ (N, 6) [rad]."""
        return osc.mixed_phase(self.state, self.variant)

    def foot_targets(self) -> np.ndarray:
        """Eq. (4) foot targets for the current state, torso axes relative to the mounts (N, 6, 3),
        blended from the home stance during the soft start."""
        p_leg = foot_positions_leg_frame(self.state.r, self.phase(), self.morphology, self.geometry.femur_reach_m)
        return self._rest_blend(self._soft_start(leg_to_body(p_leg), self.ticks_since_start), self.rest_ticks)

    def _soft_start(self, p_body: np.ndarray, ticks: np.ndarray) -> np.ndarray:
        """Blend foot targets (..., N, 6, 3) from the home stance; ``ticks`` (..., N) since the reset."""
        if ticks.min() >= self.soft_start_ticks:  # the common case after the first second: no work
            return p_body
        w = _smoothstep(ticks / self.soft_start_ticks)
        home = self._home_feet_body
        return home + w[..., None, None] * (p_body - home)

    def _rest_blend(self, p_body: np.ndarray, rest_ticks: np.ndarray) -> np.ndarray:
        """Blend foot targets (..., N, 6, 3) towards the home stance by ``rest_ticks`` (..., N) of the blend."""
        if rest_ticks.max() <= 0:  # walking: no work, targets unchanged
            return p_body
        w = 1.0 - _smoothstep(rest_ticks / self.rest_blend_ticks)
        home = self._home_feet_body
        return home + w[..., None, None] * (p_body - home)

    def _rest_ticks_ahead(self, n_ticks: int) -> np.ndarray:
        """``rest_ticks`` after each of the next ``n_ticks`` ticks (n_ticks, N): one a tick towards ``rest``."""
        sign = np.where(self.rest, 1, -1)
        k = np.arange(1, n_ticks + 1)[:, None]
        return np.clip(self.rest_ticks[None] + sign[None] * k, 0, self.rest_blend_ticks)

    def joint_targets(self) -> np.ndarray:
        """Joint targets (N, 18) [rad] for the current state, in actuator order."""
        q, _ = ik(self.foot_targets(), self.geometry)
        return q.reshape(self.n, N_JOINTS)

    def step(self) -> np.ndarray:
        """Advance one tick (eq. (3)) and return the new joint targets (N, 18)."""
        self.state = osc.step(self.state, self.mu, self.omega, self.omega_m, self.variant, self.dt)
        self.ticks_since_start += 1
        self.rest_ticks = self._rest_ticks_ahead(1)[0]
        return self.joint_targets()

    def advance(self, n_ticks: int) -> None:
        """Advance the oscillator ``n_ticks`` ticks by eq. (3) with the inputs held, without computing their targets
        (a realtime cpg that missed sim ticks keeps its phase on the sim clock)."""
        for _ in range(n_ticks):
            self.state = osc.step(self.state, self.mu, self.omega, self.omega_m, self.variant, self.dt)
        if n_ticks > 0:
            self.ticks_since_start += n_ticks
            self.rest_ticks = self._rest_ticks_ahead(n_ticks)[-1].copy()

    def targets(self, n_ticks: int) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``n_ticks`` ticks with the inputs held; returns joint targets (N, n_ticks, 18)
        and mixed phases (N, n_ticks, 6) of every tick. Pose and IK run once over the block."""
        r = np.empty((n_ticks, self.n, N_LEGS))
        phi = np.empty((n_ticks, self.n, N_LEGS))
        for t in range(n_ticks):  # the oscillator is sequential in time, vectorised over robots
            self.state = osc.step(self.state, self.mu, self.omega, self.omega_m, self.variant, self.dt)
            r[t] = self.state.r
            phi[t] = self.phase()
        p_leg = foot_positions_leg_frame(r, phi, self.morphology[None], self.geometry.femur_reach_m)
        ticks = self.ticks_since_start[None] + np.arange(1, n_ticks + 1)[:, None]
        self.ticks_since_start += n_ticks
        rest_ticks = self._rest_ticks_ahead(n_ticks)
        self.rest_ticks = rest_ticks[-1].copy()
        q, _ = ik(self._rest_blend(self._soft_start(leg_to_body(p_leg), ticks), rest_ticks), self.geometry)
        return (
            q.reshape(n_ticks, self.n, N_JOINTS).transpose(1, 0, 2),
            phi.transpose(1, 0, 2),
        )

    # -- bookkeeping --------------------------------------------------------------------------
    def reset(
        self, mask: np.ndarray | None = None, rng: np.random.Generator | None = None, phase_noise_rad: float = 0.0
    ) -> None:
        """Reset the oscillators (and neutral inputs) of all robots or those in ``mask``."""
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        fresh = osc.OscillatorState.initial(int(mask.sum()), self.variant, rng, phase_noise_rad)
        for name in ("r", "v", "theta", "alpha"):
            getattr(self.state, name)[mask] = getattr(fresh, name)
        self.ticks_since_start[mask] = 0
        self.rest[mask] = False
        self.rest_ticks[mask] = 0
        self.set_neutral_action(mask)

    def skip_soft_start(self, mask: np.ndarray | None = None) -> None:
        """End the soft start now (a cpg joining a running robot blends from measured joints instead)."""
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        self.ticks_since_start[mask] = self.soft_start_ticks

    def derivatives(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(ṙ, v̇, θ̇, α̇) at the current state and inputs, for s^d."""
        return osc.derivatives(self.state, self.mu, self.omega, self.omega_m, self.variant)
