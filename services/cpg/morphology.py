"""Morphological parameters m_p = {l, h, g_p, g_c, w_y} (Methods §3.2, Table 1) and eq. (5).

Arrays of morphologies have shape (..., 5) in the order of ``MORPH_NAMES``.
"""

from __future__ import annotations

import numpy as np

MORPH_NAMES: tuple[str, ...] = ("l", "h", "gp", "gc", "wy")
N_MORPH = 5
# Table 1 ranges. l: step length [m]; h: body height [m]; g_p: max ground penetration in stance [m];
# g_c: max ground clearance in swing [m]; w_y: width factor [-] (p_y = L * w_y).
MORPH_MIN = np.array([-0.12, 0.02, 0.03, 0.04, 1.1])
MORPH_MAX = np.array([0.12, 0.08, 0.06, 0.08, 1.5])
# Default shape (paper silent): forward step l = 0.06 m, mid-range height and width, the smallest
# penetration (it makes the torso bob, eq. (4)) and a clearance that clears 5 cm. Chosen and measured
# in docs/robot.md.
MORPH_DEFAULT = np.array([0.06, 0.05, 0.03, 0.05, 1.3])
#: eq. (5): g(δx) = 0.02 (x_max - x_min) δx, the largest change of one high-level decision.
MORPH_STEP_FRACTION = 0.02


def clamp_morphology(m: np.ndarray) -> np.ndarray:
    """Clamp morphologies (..., 5) to Table 1."""
    return np.clip(m, MORPH_MIN, MORPH_MAX)


def update_morphology(m: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Eq. (5): m <- m + 0.02 (max - min) δm, δm clipped to [-1, 1], result clamped to Table 1."""
    delta = np.clip(delta, -1.0, 1.0)
    return clamp_morphology(m + MORPH_STEP_FRACTION * (MORPH_MAX - MORPH_MIN) * delta)


def sample_morphology(rng: np.random.Generator, n: int) -> np.ndarray:
    """Morphologies drawn uniformly from Table 1 (Methods §3.3), shape (n, 5)."""
    return rng.uniform(MORPH_MIN, MORPH_MAX, size=(n, N_MORPH))


def morphology_from_kwargs(**overrides: float | None) -> np.ndarray:
    """The default morphology with some parameters replaced (paper symbols as keys).

    Raises ValueError with a readable message for an unknown name or a value outside Table 1.
    """
    m = MORPH_DEFAULT.copy()
    for name, value in overrides.items():
        if value is None:
            continue
        if name not in MORPH_NAMES:
            raise ValueError(f"unknown morphology parameter {name!r}; expected one of {MORPH_NAMES}")
        k = MORPH_NAMES.index(name)
        if not MORPH_MIN[k] <= value <= MORPH_MAX[k]:
            raise ValueError(f"{name}={value} is outside Table 1 range [{MORPH_MIN[k]}, {MORPH_MAX[k]}]")
        m[k] = value
    return m
