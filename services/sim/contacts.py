"""Contacts measured in a terrain scene: the world-frame force of each foot contact (from ``hexapod.xml``'s
``*_foot_contacts`` sensors, read by the runtimes for eq. (17)) and which world geoms are obstacles (the body
collisions of Fig. 4c). The reward formulas of eq. (16)–(17) are the high level's (``services.high.rewards``)."""

from __future__ import annotations

import mujoco
import numpy as np


def contact_forces_world(contacts: np.ndarray) -> np.ndarray:
    """World-frame force vectors (..., 3) [N] of contact-sensor readings (..., 10) = [found, f (contact frame:
    normal, tangent, binormal components), normal (world), tangent (world)] (``hexapod.xml``'s
    ``*_foot_contacts``); an empty slot (all zeros) gives 0. The sign (on the foot or on the world) does not
    matter to eq. (17)."""
    c = np.asarray(contacts, dtype=np.float64)
    f, n, t = c[..., 1:4], c[..., 4:7], c[..., 7:10]
    return f[..., :1] * n + f[..., 1:2] * t + f[..., 2:3] * np.cross(n, t)


OBSTACLE_ROLES: tuple[str, ...] = ("obstacle", "wall", "ceiling")
"""box roles that are obstacles, not ground: what a body collision (Fig. 4c's count) is a contact with"""


def obstacle_geoms(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom,) bool: the world geoms of a ``build_model`` scene that are obstacles (stairs, ramps, walls, roofs;
    ``OBSTACLE_ROLES``), told apart from ground slabs, height fields and the pit floor by their material."""
    mats = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, f"cns_{r}") for r in OBSTACLE_ROLES} - {-1}
    return (model.geom_bodyid == 0) & np.isin(model.geom_matid, sorted(mats))
