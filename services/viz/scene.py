"""The MuJoCo world as Foxglove's 3D scene: ``foxglove.SceneUpdate`` once, ``foxglove.FrameTransforms`` per tick.

No URDF: one ``SceneEntity`` per body with visual geoms, in the body's frame (``frame_id`` = the body's name,
``frame_locked``), each geom a primitive at its ``geom_pos`` / ``geom_quat`` in that frame; the world body's geoms
(the terrain) are in frame ``world``. Every tick, one transform world -> body per moving body, from MuJoCo's
``xpos`` / ``xquat`` after ``mj_kinematics``. MuJoCo quaternions are (w, x, y, z), Foxglove's (x, y, z, w).

Geom types: box -> cube, sphere -> sphere, cylinder -> cylinder, capsule -> a cylinder and two end spheres (Foxglove
has no capsule), plane -> a thin square of ``PLANE_SIZE_M`` (a MuJoCo plane is infinite), height field -> a
triangle list of its grid. Meshes and ellipsoids (none in the hexapod or the worlds) are left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    TriangleListPrimitive,
    Vector3,
)

WORLD_FRAME = "world"
PLANE_SIZE_M = 40.0
"""side of the square that draws an infinite MuJoCo plane [m]"""
PLANE_THICKNESS_M = 0.002
HFIELD_MAX_CELLS = 100
"""a height field finer than this many cells per side is drawn subsampled (the scene stays a few MB at most)"""

_PLANE, _HFIELD, _SPHERE, _CAPSULE, _CYLINDER, _BOX = (
    int(mujoco.mjtGeom.mjGEOM_PLANE),
    int(mujoco.mjtGeom.mjGEOM_HFIELD),
    int(mujoco.mjtGeom.mjGEOM_SPHERE),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    int(mujoco.mjtGeom.mjGEOM_CYLINDER),
    int(mujoco.mjtGeom.mjGEOM_BOX),
)


@dataclass
class _Primitives:
    """The primitives of one body's entity."""

    cubes: list[CubePrimitive] = field(default_factory=list)
    spheres: list[SpherePrimitive] = field(default_factory=list)
    cylinders: list[CylinderPrimitive] = field(default_factory=list)
    triangles: list[TriangleListPrimitive] = field(default_factory=list)


def timestamp(t_ns: int) -> Timestamp:
    return Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)


def _pose(pos: np.ndarray, quat_wxyz: np.ndarray) -> Pose:
    w, x, y, z = (float(q) for q in quat_wxyz)
    return Pose(
        position=Vector3(x=float(pos[0]), y=float(pos[1]), z=float(pos[2])),
        orientation=Quaternion(x=x, y=y, z=z, w=w),
    )


def body_frame(model: mujoco.MjModel, body: int) -> str:
    """The Foxglove frame of a body: its name (``body<N>`` if unnamed), ``world`` for body 0."""
    if body == 0:
        return WORLD_FRAME
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body{body}"


def _color(model: mujoco.MjModel, g: int) -> Color:
    rgba = model.mat_rgba[model.geom_matid[g]] if model.geom_matid[g] >= 0 else model.geom_rgba[g]
    return Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def _hfield(model: mujoco.MjModel, g: int, pose: Pose, color: Color) -> TriangleListPrimitive:
    """The grid of a height field geom as triangles, in the geom's frame (MuJoCo's hfield layout)."""
    h = int(model.geom_dataid[g])
    nrow, ncol = int(model.hfield_nrow[h]), int(model.hfield_ncol[h])
    sx, sy, sz, _ = (float(v) for v in model.hfield_size[h])
    heights = model.hfield_data[model.hfield_adr[h] : model.hfield_adr[h] + nrow * ncol].reshape(nrow, ncol)
    rows = np.unique(np.linspace(0, nrow - 1, min(nrow, HFIELD_MAX_CELLS + 1)).round().astype(int))
    cols = np.unique(np.linspace(0, ncol - 1, min(ncol, HFIELD_MAX_CELLS + 1)).round().astype(int))
    ys = -sy + 2 * sy * rows / max(nrow - 1, 1)  # row r is at y, column c at x (mjGEOM_HFIELD)
    xs = -sx + 2 * sx * cols / max(ncol - 1, 1)
    zs = sz * heights[np.ix_(rows, cols)]
    points = [Point3(x=float(x), y=float(y), z=float(zs[i, j])) for i, y in enumerate(ys) for j, x in enumerate(xs)]
    n = len(xs)
    indices: list[int] = []
    for i in range(len(ys) - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            indices += [a, b, d, a, d, c]
    return TriangleListPrimitive(pose=pose, points=points, color=color, indices=indices)


def scene_update(model: mujoco.MjModel, t_ns: int = 0, groups: tuple[int, ...] = (0, 1, 2)) -> SceneUpdate:
    """Every visual geom of ``model`` (geom groups ``groups``, MuJoCo's visible ones by default), per body."""
    entities: dict[int, _Primitives] = {}
    for g in range(model.ngeom):
        if int(model.geom_group[g]) not in groups or model.geom_rgba[g][3] == 0:
            continue
        kind = int(model.geom_type[g])
        body = int(model.geom_bodyid[g])
        prims = entities.setdefault(body, _Primitives())
        pose, color, size = _pose(model.geom_pos[g], model.geom_quat[g]), _color(model, g), model.geom_size[g]
        if kind == _BOX:
            full = Vector3(x=2 * float(size[0]), y=2 * float(size[1]), z=2 * float(size[2]))
            prims.cubes.append(CubePrimitive(pose=pose, size=full, color=color))
        elif kind == _SPHERE:
            d = 2 * float(size[0])
            prims.spheres.append(SpherePrimitive(pose=pose, size=Vector3(x=d, y=d, z=d), color=color))
        elif kind in (_CYLINDER, _CAPSULE):  # half-length along the geom's z
            r, half = float(size[0]), float(size[1])
            prims.cylinders.append(
                CylinderPrimitive(
                    pose=pose,
                    size=Vector3(x=2 * r, y=2 * r, z=2 * half),
                    bottom_scale=1.0,  # 0 would draw a cone
                    top_scale=1.0,
                    color=color,
                )
            )
            if kind == _CAPSULE:
                axis = np.zeros(3)
                mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, half]), model.geom_quat[g])
                for sign in (1.0, -1.0):
                    end = model.geom_pos[g] + sign * axis
                    prims.spheres.append(
                        SpherePrimitive(
                            pose=_pose(end, model.geom_quat[g]), size=Vector3(x=2 * r, y=2 * r, z=2 * r), color=color
                        )
                    )
        elif kind == _PLANE:
            flat = Vector3(x=PLANE_SIZE_M, y=PLANE_SIZE_M, z=PLANE_THICKNESS_M)
            prims.cubes.append(CubePrimitive(pose=pose, size=flat, color=color))
        elif kind == _HFIELD:
            prims.triangles.append(_hfield(model, g, pose, color))
    stamp = timestamp(t_ns)
    return SceneUpdate(
        entities=[
            SceneEntity(
                timestamp=stamp,
                frame_id=body_frame(model, body),
                id=f"geoms/{body_frame(model, body)}",
                frame_locked=True,
                cubes=prims.cubes,
                spheres=prims.spheres,
                cylinders=prims.cylinders,
                triangles=prims.triangles,
            )
            for body, prims in sorted(entities.items())
        ]
    )


def frame_transforms(model: mujoco.MjModel, data: mujoco.MjData, t_ns: int) -> FrameTransforms:
    """World -> body for every body but the world, from ``data.xpos`` / ``data.xquat`` (after mj_kinematics)."""
    stamp = timestamp(t_ns)
    transforms = []
    for b in range(1, model.nbody):
        p, q = data.xpos[b], data.xquat[b]
        transforms.append(
            FrameTransform(
                timestamp=stamp,
                parent_frame_id=WORLD_FRAME,
                child_frame_id=body_frame(model, b),
                translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                rotation=Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0])),
            )
        )
    return FrameTransforms(transforms=transforms)
