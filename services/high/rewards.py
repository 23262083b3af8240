"""The high level's reward, eq. (12)–(18) of Methods §3.4, one function per term, vectorised over N robots.

    r^h = d_l (w_v r_v + w_d r_d + w_b r_b + w_s r_s + w_T r_T)                        (12)
    d   = (g − x) / ‖g − x‖                                                             (13)
    r_v = min(<d, v>, v_max),  v_max = 0.3 m/s                                         (14)
    r_d = exp(−‖d − d_c‖)                                                              (15)
    r_b = −v_z²                                                                         (16)
    r_s = −1 if |f_xy| > 4 |f_z| (a foot pushed sideways), else 0                       (17)
    r_T = −0.1                                                                          (18)

The terms are returned as a dict keyed like the weights ("v", "d", "b", "s", "T"); ``total_reward`` is eq. (12)
of such a dict (a test checks total = d_l x the weighted sum). How the per-tick quantities become one value per
high-level decision (0.6 s) is ``services.high.env``'s business and is written down there; this module holds the
formulas, eq. (16)–(17) included; the sim measures what they read (contact forces: ``services.sim.contacts``).

Weights (Methods §3.4, "the weight set differs for the four obstacle environments"), ``TASK_WEIGHTS``:

| task   | w_v | w_d | w_b | w_s | w_T | why (paper)                                  |
|--------|-----|-----|-----|-----|-----|----------------------------------------------|
| stairs | 1.0 | 1.0 | 0.5 | 1.0 | 1.0 | climb quickly: less weight on balance        |
| gap    | 1.0 | 1.0 | 2.0 | 1.0 | 1.0 | balance matters more                          |
| alley  | 2.0 | 1.0 | 2.0 | 2.0 | 1.0 | move quickly, do not hit the walls            |
| slope  | 1.0 | 1.5 | 1.0 | 1.0 | 1.0 | adjust the heading quickly, do not fall       |
"""

from __future__ import annotations

from dataclasses import astuple, dataclass, fields

import numpy as np

from services.sim.tasks import Task

V_MAX_M_S = 0.3
"""v_max of eq. (14): the robot's maximum running speed [m/s] (Methods §3.4)"""
R_T_PER_DECISION = -0.1
"""r_T of eq. (18) [-], per high-level decision"""
COLLISION_RATIO = 4.0
"""eq. (17): a foot collides when its horizontal force exceeds this multiple of its vertical force"""
TERMS: tuple[str, ...] = ("v", "d", "b", "s", "T")
"""reward terms of eq. (12) in the order of the weight set {w_v, w_d, w_b, w_s, w_T}"""


@dataclass(frozen=True)
class RewardWeights:
    """The weight set {w_v, w_d, w_b, w_s, w_T} of eq. (12)."""

    v: float = 1.0
    """w_v: speed tracking, eq. (14)"""
    d: float = 1.0
    """w_d: direction tracking, eq. (15)"""
    b: float = 1.0
    """w_b: balance, eq. (16)"""
    s: float = 1.0
    """w_s: collision, eq. (17)"""
    T: float = 1.0
    """w_T: completion time, eq. (18)"""

    def as_array(self) -> np.ndarray:
        """(5,) in the order of ``TERMS``."""
        return np.array(astuple(self), dtype=np.float64)


assert tuple(f.name for f in fields(RewardWeights)) == TERMS

TASK_WEIGHTS: dict[Task, RewardWeights] = {
    Task.STAIRS: RewardWeights(v=1.0, d=1.0, b=0.5, s=1.0, T=1.0),
    Task.GAP: RewardWeights(v=1.0, d=1.0, b=2.0, s=1.0, T=1.0),
    Task.ALLEY: RewardWeights(v=2.0, d=1.0, b=2.0, s=2.0, T=1.0),
    Task.SLOPE: RewardWeights(v=1.0, d=1.5, b=1.0, s=1.0, T=1.0),
}
"""Methods §3.4, the four weight sets."""


def reward_v(d_world: np.ndarray, v_world_m_s: np.ndarray, v_max_m_s: float = V_MAX_M_S) -> np.ndarray:
    """Eq. (14): min(<d, v>, v_max) for unit target directions d (N, 2) and horizontal velocities v (N, 2) [m/s],
    both in the world frame; not bounded below (moving away from the target is negative)."""
    return np.minimum(np.einsum("ij,ij->i", np.asarray(d_world), np.asarray(v_world_m_s)), v_max_m_s)


def reward_d(d_world: np.ndarray, d_c_world: np.ndarray) -> np.ndarray:
    """Eq. (15): exp(−‖d − d_c‖) for the target direction d (N, 2) and the robot's current direction d_c (N, 2),
    world frame; 1 when they agree, e^-2 when opposite (unit vectors), e^-1 for d_c = 0 (standing still)."""
    return np.exp(-np.linalg.norm(np.asarray(d_world) - np.asarray(d_c_world), axis=-1))


def vertical_speed(qvel: np.ndarray, root_dof_adr: int = 0) -> np.ndarray:
    """v_z of eq. (16) [m/s]: the torso's vertical speed in the world frame, from generalized velocities (..., nv).

    The free joint's first three velocities are the torso's linear velocity in the world frame (MuJoCo
    convention), so v_z is qvel[root + 2]; ``root_dof_adr`` is ``model_index(model).root_qvel.start``.
    """
    return np.asarray(qvel, dtype=np.float64)[..., root_dof_adr + 2]


def reward_b(v_z_m_s: np.ndarray) -> np.ndarray:
    """Eq. (16): r_b = −v_z² per sample, v_z [m/s] (..., the torso's world vertical speed)."""
    v = np.asarray(v_z_m_s, dtype=np.float64)
    return -(v * v)


def foot_collision_flags(foot_force_n: np.ndarray) -> np.ndarray:
    """Eq. (17): |f_xy| > 4 |f_z| per foot, for contact forces (..., 6, 3) [N] (any frame with z up); (..., 6) bool.

    A foot in the air (zero force) is not colliding; a foot pushed sideways by a riser or a wall is.
    """
    f = np.asarray(foot_force_n, dtype=np.float64)
    return np.hypot(f[..., 0], f[..., 1]) > COLLISION_RATIO * np.abs(f[..., 2])


def reward_s(foot_force_n: np.ndarray) -> np.ndarray:
    """Eq. (17): r_s = −1 if any foot collides (``foot_collision_flags``), else 0, for forces (..., F, 3) [N]: the
    net force of each foot (F = 6) or each contact of each foot (F = 6 x contacts); shape (...)."""
    return -np.any(foot_collision_flags(foot_force_n), axis=-1).astype(np.float64)


def reward_T(n: int) -> np.ndarray:
    """Eq. (18): r_T = −0.1 for each of n robots."""
    return np.full(int(n), R_T_PER_DECISION)


def best_terms(n: int, v_max_m_s: float = V_MAX_M_S) -> dict[str, np.ndarray]:
    """The largest value each term of eq. (12) can take, for n robots: r_v = v_max (eq. (14)), r_d = 1 (eq. (15)),
    r_b = 0 (eq. (16)), r_s = 0 (eq. (17)), r_T = −0.1 (eq. (18)); ``total_reward`` of them is the most one decision
    can pay."""
    best = {"v": v_max_m_s, "d": 1.0, "b": 0.0, "s": 0.0, "T": R_T_PER_DECISION}
    return {k: np.full(int(n), best[k]) for k in TERMS}


def weight_matrix(task_of: np.ndarray, tasks: tuple[Task, ...], weights: dict[Task, RewardWeights]) -> np.ndarray:
    """(N, 5) weights in the order of ``TERMS`` for robots whose task is ``tasks[task_of[n]]``."""
    table = np.stack([weights[t].as_array() for t in tasks])
    return table[np.asarray(task_of, dtype=np.int64)]


def total_reward(terms: dict[str, np.ndarray], weights: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Eq. (12): d_l x Σ_k w_k r_k for terms keyed by ``TERMS`` (each (N,)), weights (N, 5), levels d_l (N,)."""
    stacked = np.stack([np.asarray(terms[k], dtype=np.float64) for k in TERMS], axis=-1)
    return np.asarray(level, dtype=np.float64) * np.einsum("ij,ij->i", np.asarray(weights), stacked)
