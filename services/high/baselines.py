"""The baselines of Fig. 4c: what the high level commands, through which pathway, on which CPG (docs/baselines.md).

Each baseline is one ``Pathways``: the CPG variant under it, whether a mid policy runs between it and the CPG, its
action a^h and how a^h becomes the CPG's inputs (``decode``). The proposed method (``baseline`` None) is the paper's
a^h = [δm_p, z] (``policy_io.decode_action``), the others:

- None (proposed): paper CPG, the shipped mid; a^h = [δm_p, z] (7): δm_p by eq. (5), ω_m = u(‖z‖) Ω, μ, ω from mid;
- noalpha: no_alpha CPG (φ = θ), its own mid; a^h = [δm_p, z] (7), decoded as the proposed method's;
- nolpath: paper CPG, the shipped mid; a^h = z (2): m_p fixed at ``MORPH_DEFAULT``, ω_m = u(‖z‖) Ω;
- novpath: paper CPG, no mid; a^h = [μ (6), ω (6), δm_p (5), a_ω_m (1)] (18): μ, ω held for the decision, δm_p by
  eq. (5), ω_m = u((a_ω_m + 1) / 2) Ω ∈ [0.2, 1] Ω;
- cpgrl: cpg_rl CPG (one phase, θ̇ = f(ω) + coupling), no mid; a^h = [μ (6), ω (6)] (12): μ, ω held, m_p fixed,
  ω_m = Ω.

NoLpath keeps ω_m = u(‖z‖) Ω because the mid policy was trained with it (ω_m is in its input and sets its skills'
pace); removing it would change the skills, not only the lateral loop. The policies of the baselines see the
teacher's observation (``HIGH_OBS_LAYOUT``) and are trained by the teacher's recipe (``cns train high --baseline``).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from services.constants import N_LEGS
from services.cpg.cpg import N_ACTION
from services.cpg.morphology import N_MORPH
from services.cpg.oscillator import CpgVariant
from services.high.policy_io import HIGH_ACT_DIM, HIGH_OBS_LAYOUT, decode_action
from services.learning.checkpoint import PolicySpec
from services.mid.policy_io import MID_SPEC, mid_spec
from services.mid.skills import Z_DIM


class Baseline(StrEnum):
    """The four baselines of Fig. 4c, by the names their checkpoints and folders carry."""

    NOALPHA = "noalpha"
    NOVPATH = "novpath"
    NOLPATH = "nolpath"
    CPGRL = "cpgrl"


BASELINE_NAMES: tuple[str, ...] = tuple(b.value for b in Baseline)
"""what ``--baseline`` may name"""
BASELINES_DIR = "checkpoints/baselines"
"""the shipped baselines: ``<dir>/<name>/<task>/policy.pt`` (and ``<dir>/noalpha/mid/policy.pt``)"""
NOALPHA_MID_CHECKPOINT = f"{BASELINES_DIR}/noalpha/mid/policy.pt"
"""the NoAlpha mid policy, trained on the no_alpha CPG by the shipped mid recipe"""
PROPOSED_MID_CHECKPOINT = "checkpoints/mid/policy.pt"
"""the shipped mid policy of the proposed method (and of NoLpath)"""
OMEGA_M_Z_NORM_FIXED = 1.0
"""CPG-RL's fixed ‖z‖-equivalent: ω_m = u(1) Ω = Ω, f(ω) spans [0, Ω] (Bellegarda & Ijspeert: ν ∈ [0, 4.5] Hz)"""


@dataclass(frozen=True)
class Command:
    """One decision's CPG inputs for N robots (``Pathways.decode``)."""

    delta_morph: np.ndarray | None
    """δm_p (N, 5) ∈ [-1, 1] for eq. (5), applied once; None: m_p stays as it is (the default of the reset)"""
    z: np.ndarray
    """(N, 2) skill for the mid policy on the unit disk (zeros where no mid runs)"""
    z_norm: np.ndarray
    """(N,) ∈ [0, 1]: ω_m = u(z_norm) Ω"""
    cpg_action: np.ndarray | None
    """[μ, ω] (N, 12) ∈ [-1, 1] held for the decision when no mid policy runs; None: the mid policy gives it"""


@dataclass(frozen=True)
class Pathways:
    """What the high level of one method commands and through which levels (module docstring)."""

    baseline: str | None
    """a ``Baseline`` name, None for the proposed method"""
    cpg_variant: CpgVariant
    """the oscillator under it"""
    uses_mid: bool
    """a mid policy sits between the high level and the CPG (the ventromedial pathway)"""
    act_dim: int
    """size of a^h"""

    @property
    def high_spec(self) -> PolicySpec:
        """What a high checkpoint of this method must be (``load_policy`` refuses another method's)."""
        return PolicySpec("high", HIGH_OBS_LAYOUT, self.act_dim, self.baseline)

    @property
    def mid_spec(self) -> PolicySpec | None:
        """What the mid checkpoint underneath must be; None without a mid level."""
        if not self.uses_mid:
            return None
        return mid_spec(self.cpg_variant.value) if self.cpg_variant is not CpgVariant.PAPER else MID_SPEC

    @property
    def default_mid_checkpoint(self) -> str:
        """The shipped mid policy this method stands on ("" without a mid level)."""
        if not self.uses_mid:
            return ""
        return NOALPHA_MID_CHECKPOINT if self.baseline == Baseline.NOALPHA else PROPOSED_MID_CHECKPOINT

    @property
    def rest_action(self) -> np.ndarray:
        """a^h sent with the rest flag at the goal: no shape change, the slowest ω_m, no skill displacement."""
        a = np.zeros(self.act_dim, dtype=np.float32)
        if self.baseline == Baseline.NOVPATH:
            a[-1] = -1.0  # ω_m = u(0) Ω, as ‖z‖ = 0 gives the proposed method
        return a

    def decode(self, action: np.ndarray) -> Command:
        """a^h (N, act_dim) -> the CPG inputs of the module docstring's table. ValueError for a non-finite action
        (it must not reach the levels below) or one of the wrong size."""
        a = np.asarray(action, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != self.act_dim:
            raise ValueError(f"action must have shape (N, {self.act_dim}), got {a.shape}")
        n = a.shape[0]
        if self.baseline in (None, Baseline.NOALPHA):
            delta, z, z_norm = decode_action(a)
            return Command(delta, z, z_norm, None)
        if self.baseline == Baseline.NOLPATH:  # z alone, onto the unit disk as eq. (10)
            _, z, z_norm = decode_action(np.concatenate([np.zeros((n, N_MORPH)), a], axis=1))
            return Command(None, z, z_norm, None)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"non-finite high-level command of baseline {self.baseline}: {a}")
        a = np.clip(a, -1.0, 1.0)
        no_z = np.zeros((n, Z_DIM))
        if self.baseline == Baseline.NOVPATH:
            delta = a[:, N_ACTION : N_ACTION + N_MORPH]
            z_norm = 0.5 * (a[:, -1] + 1.0)  # [-1, 1] -> [0, 1]: ω_m = u(z_norm) Ω ∈ [0.2, 1] Ω
            return Command(delta, no_z, z_norm, a[:, :N_ACTION].copy())
        return Command(None, no_z, np.full(n, OMEGA_M_Z_NORM_FIXED), a[:, :N_ACTION].copy())  # CPG-RL


PROPOSED = Pathways(None, CpgVariant.PAPER, True, HIGH_ACT_DIM)
"""the paper's method: a^h = [δm_p, z] over the mid policy on the paper's CPG"""
_PATHWAYS: dict[str | None, Pathways] = {
    None: PROPOSED,
    Baseline.NOALPHA.value: Pathways(Baseline.NOALPHA.value, CpgVariant.NO_ALPHA, True, HIGH_ACT_DIM),
    Baseline.NOLPATH.value: Pathways(Baseline.NOLPATH.value, CpgVariant.PAPER, True, Z_DIM),
    Baseline.NOVPATH.value: Pathways(Baseline.NOVPATH.value, CpgVariant.PAPER, False, N_ACTION + N_MORPH + 1),
    Baseline.CPGRL.value: Pathways(Baseline.CPGRL.value, CpgVariant.CPG_RL, False, 2 * N_LEGS),
}


def pathways(baseline: str | None) -> Pathways:
    """The ``Pathways`` of a baseline name (None: the proposed method); ValueError (one line) for another name."""
    if baseline not in _PATHWAYS:
        raise ValueError(f"unknown baseline {baseline!r}; choose from {', '.join(BASELINE_NAMES)}")
    return _PATHWAYS[baseline]
