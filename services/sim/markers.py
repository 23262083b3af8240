"""Marker posts at the two targets of an episode, for the head depth camera (and any viewer) to see.

Each target gets a vertical cylinder standing on the terrain surface at its xy: the intermediate target a
thin, lower post, the final target a thicker, higher one (``MARKERS``), so that the two can be told apart in a
depth image. They are mocap bodies (``add_target_markers``), so a scene's markers move to an episode's
targets by writing ``MjData.mocap_pos`` (``marker_positions``), without recompiling: the curriculum arena
redraws its targets every episode, and N robots of one model each see their own.

They are invisible to everything but sight: their geoms have contype = conaffinity = 0 (no contact, no
collision count), no mass (a mocap body has no degree of freedom anyway), and sit in geom group
``MARKER_GROUP`` = 0, which the head camera sees (groups 0-2) and the height and ceiling scans (groups 1 and
2, ``scanner``) do not. The physics state (``FULL_PHYSICS``: time, qpos, qvel, act) does not hold mocap
poses. Until placed, a marker is parked under the pit floor, out of every ray's reach.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from services.sim.terrain import FLOOR_Z_M, TERRAIN_GROUP

MARKER_GROUP = 0
"""geom group of the target markers: seen by the depth camera (groups 0-2), not by the scans (groups 1, 2)"""


@dataclass(frozen=True)
class MarkerShape:
    """One target's post: a vertical cylinder standing on the surface."""

    body: str
    """name of the mocap body (its geom has the same name)"""
    radius_m: float
    """cylinder radius [m]"""
    height_m: float
    """cylinder height above the surface [m]"""
    rgba: tuple[float, float, float, float]
    """colour in RGB views"""


MARKERS: tuple[MarkerShape, MarkerShape] = (
    MarkerShape("target_intermediate", 0.03, 0.40, (1.0, 0.55, 0.0, 1.0)),
    MarkerShape("target_final", 0.06, 0.60, (0.1, 0.85, 0.2, 1.0)),
)
"""(intermediate, final): 6 cm wide, 0.40 m high, orange; 12 cm wide, 0.60 m high, green (the colours of
``cns terrain preview``); at 2 m about 2 and 4 px wide in the 64 x 64 depth image"""
PARKED_Z_M = FLOOR_Z_M - 10.0
"""centre height of a marker not placed yet [m]: under the infinite pit floor, no ray reaches it"""


def add_target_markers(spec: mujoco.MjSpec) -> None:
    """Add the two marker posts to a scene spec as mocap bodies of the world, parked (module docstring)."""
    for m in MARKERS:
        body = spec.worldbody.add_body(name=m.body, mocap=True, pos=[0.0, 0.0, PARKED_Z_M])
        body.add_geom(
            name=m.body,
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[m.radius_m, 0.5 * m.height_m, 0.0],
            contype=0,
            conaffinity=0,
            group=MARKER_GROUP,
            mass=0.0,
            rgba=list(m.rgba),
        )


def marker_mocap_ids(model: mujoco.MjModel) -> np.ndarray:
    """(2,) mocap indices of the intermediate and the final marker; KeyError if the model has none."""
    out = []
    for m in MARKERS:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, m.body)
        if body < 0:
            raise KeyError(f"the model has no target marker {m.body!r} (``tasks.TaskScene.model`` adds them)")
        out.append(int(model.body_mocapid[body]))
    return np.array(out, dtype=np.int64)


def has_target_markers(model: mujoco.MjModel) -> bool:
    """The model carries the two marker bodies."""
    return all(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, m.body) >= 0 for m in MARKERS)


class SurfaceProbe:
    """Terrain surface height [m] below world xy points, by one vertical ray each against ``TERRAIN_GROUP``."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, self.data)  # static world geoms' poses
        self._group = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        self._group[TERRAIN_GROUP] = 1
        self._down = np.array([0.0, 0.0, -1.0])
        self._geomid = np.zeros(1, dtype=np.int32)

    def surface_z_m(self, xy_m: np.ndarray) -> np.ndarray:
        """(...,) surface heights under (..., 2) world xy [m]; the pit floor's height where there is no ground."""
        xy = np.asarray(xy_m, dtype=np.float64)
        flat = xy.reshape(-1, 2)
        out = np.empty(flat.shape[0])
        top_m = 100.0
        for k, (x, y) in enumerate(flat):
            origin = np.array([x, y, top_m])
            d = mujoco.mj_ray(self.model, self.data, origin, self._down, self._group, 1, -1, self._geomid)
            out[k] = top_m - d if d >= 0.0 else FLOOR_Z_M
        return out.reshape(xy.shape[:-1])

    def marker_positions(self, targets_m: np.ndarray) -> np.ndarray:
        """(..., 2, 3) world centres [m] of the two posts standing at targets (..., 2, 2) world xy."""
        t = np.asarray(targets_m, dtype=np.float64)
        half = np.array([0.5 * m.height_m for m in MARKERS])
        z = self.surface_z_m(t) + half
        return np.concatenate([t, z[..., None]], axis=-1)


def place_markers_home(model: mujoco.MjModel, targets_m: np.ndarray) -> None:
    """Make (2, 2) world xy targets the markers' initial place: body_pos and every keyframe's mocap pose, so an
    ``MjData`` made or reset (``mj_resetData``, ``mj_resetDataKeyframe``) from the model shows them there."""
    pos = SurfaceProbe(model).marker_positions(np.asarray(targets_m, dtype=np.float64).reshape(2, 2))
    ids = marker_mocap_ids(model)
    for k, m in enumerate(MARKERS):
        model.body_pos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, m.body)] = pos[k]
    for key in range(model.nkey):
        mpos = model.key_mpos[key].reshape(model.nmocap, 3)
        mpos[ids] = pos
        model.key_mpos[key] = mpos.ravel()
