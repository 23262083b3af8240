"""Terrain geometry and the MuJoCo scenes built from it.

Everything a terrain is made of is a frozen description (``Box``, ``HeightField``, ``Terrain``) built
deterministically from its parameters (and a seed where it is random); ``build_model`` turns one into a
MuJoCo scene that includes the hexapod of ``services/robot/assets/hexapod.xml`` (through ``scene_flat.xml``,
with ``mujoco.MjSpec``). The rooms beside this one: ``tasks`` (the four training tasks and their levels),
``environments`` (the unknown environments of Fig. 6), ``heightmap`` (user height maps), ``scanner`` (the
teacher's height samples, Methods §3.4) and ``contacts`` (contact forces and obstacle geoms). docs/terrain.md
has the pictures and the numbers.

Frames and units: world frame z up, metres, radians. Every terrain is laid out along world +x: the robot
starts at ``Terrain.start_xy_m`` facing +x (yaw 0) on ground at z = 0, the obstacle occupies
``Terrain.obstacle_x_m``. The ground is made of boxes ("slabs") with their top at z = 0 over a floor
plane at ``FLOOR_Z_M`` = -0.30 m, so a gap is simply a missing slab and a pit is 0.30 m deep: deeper
than the robot can reach (leg reach 0.205 m below the hip) and more than twice the highest foot lift
(0.13 m, docs/terrain.md), so a robot in a pit stays there (``targets.fallen``).

Collision classes (hexapod.xml): robot geoms contype 2 / conaffinity 1, world geoms contype 1 /
conaffinity 2: the world touches the robot, never itself.

Geom groups: the robot's geoms are in group 0. Ground, obstacles and walls are in ``TERRAIN_GROUP`` = 1,
ceilings (alley roofs, cave roofs) in ``CEILING_GROUP`` = 2. Both are seen by the head depth camera
(it sees groups 0-2, services/camera/depth.py) and by MuJoCo's default renderer; the height scan casts
rays against group 1 only (so it never sees the robot's own legs, nor a roof above the robot) and the
ceiling scan against group 2 only.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import cache
from typing import Literal

import mujoco
import numpy as np

from services.robot.initial import HOME_KEY
from services.robot.model import load_model, scene_path

TERRAIN_GROUP = 1
"""geom group of ground, obstacles and walls (the height scan's rays see this group only)"""
CEILING_GROUP = 2
"""geom group of roofs (alley ceilings, cave roofs): the ceiling scan sees this group only"""
WORLD_CONTYPE = 1
"""contype of every world geom (hexapod.xml: robot contype 2, conaffinity 1)"""
WORLD_CONAFFINITY = 2
"""conaffinity of every world geom: touches the robot, never another world geom"""
FLOOR_Z_M = -0.30
"""height of the infinite floor plane under the ground slabs [m]: the bottom of every pit"""
SLAB_HALF_WIDTH_M = 1.5
"""half-width (world y) of the ground slabs of a course [m]; beyond it lies the 0.30 m drop"""
OBSTACLE_HALF_WIDTH_M = SLAB_HALF_WIDTH_M - 0.01
"""half-width of obstacles across a course [m]: 1 cm inside the slab edge (no coplanar faces to flicker)"""
GROUND_FRICTION = (1.0, 0.02, 0.001)
"""sliding, torsional, rolling friction of every world geom (the same as the flat scene's floor)"""

GeomRole = Literal["ground", "obstacle", "wall", "ceiling"]
ROLE_GROUP: dict[str, int] = {
    "ground": TERRAIN_GROUP,
    "obstacle": TERRAIN_GROUP,
    "wall": TERRAIN_GROUP,
    "ceiling": CEILING_GROUP,
}
ROLE_RGBA: dict[str, tuple[float, float, float, float]] = {
    "obstacle": (0.78, 0.62, 0.42, 1.0),  # sandstone
    "wall": (0.55, 0.57, 0.62, 1.0),  # concrete
    "ceiling": (0.45, 0.38, 0.32, 0.55),  # rock, see-through in RGB previews only (depth ignores alpha)
    "rough": (0.52, 0.42, 0.30, 1.0),  # dirt
    "pit": (0.08, 0.08, 0.10, 1.0),
}


@cache
def home_torso_height_m() -> float:
    """Torso centre above the ground at the ``home`` stance [m], read from the flat scene's keyframe (0.062 m:
    h + foot radius at the default morphology, hexapod.xml)."""
    model = load_model("flat")
    return float(model.key_qpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY)][2])


# -- geometry descriptions -------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Box:
    """A static box of the world."""

    name: str
    """geom name in the model (unique within a terrain)"""
    center_m: tuple[float, float, float]
    """box centre, world frame [m]"""
    half_size_m: tuple[float, float, float]
    """half-lengths along the box's own x, y, z axes [m]"""
    pitch_rad: float = 0.0
    """slope of the box's top face along world +x [rad]: positive = rising with x (a rotation about -y)"""
    yaw_rad: float = 0.0
    """rotation about world z [rad], applied after the pitch"""
    role: GeomRole = "obstacle"
    """what it is: ground slab, obstacle, wall or ceiling (sets the geom group and the colour)"""

    def quat(self) -> tuple[float, float, float, float]:
        """Orientation (w, x, y, z): yaw about world z times pitch about world -y."""
        cy, sy = math.cos(0.5 * self.yaw_rad), math.sin(0.5 * self.yaw_rad)
        cp, sp = math.cos(0.5 * self.pitch_rad), math.sin(0.5 * self.pitch_rad)
        # q_yaw = (cy, 0, 0, sy), q_pitch = (cp, 0, -sp, 0); q = q_yaw * q_pitch
        return (cy * cp, sy * sp, -cy * sp, sy * cp)

    def top_z_m(self) -> float:
        """Highest point of the box [m] (for an unrotated box: its top face)."""
        c, s = abs(math.cos(self.pitch_rad)), abs(math.sin(self.pitch_rad))
        return self.center_m[2] + s * self.half_size_m[0] + c * self.half_size_m[2]


@dataclass(frozen=True, eq=False)
class HeightField:
    """A static MuJoCo height field (rough ground, user height maps)."""

    name: str
    """hfield asset and geom name"""
    center_xy_m: tuple[float, float]
    """centre of the field, world [m]"""
    half_extent_m: tuple[float, float]
    """half-lengths along world x and y [m]"""
    heights_m: np.ndarray
    """(rows, cols) surface heights above z = 0 [m]; row 0 at the lowest y, column 0 at the lowest x"""
    base_depth_m: float = 0.25
    """thickness of the solid under the lowest point [m]"""

    def digest(self) -> str:
        """SHA-256 of the field (heights and placement)."""
        h = hashlib.sha256(np.ascontiguousarray(self.heights_m, dtype=np.float64).tobytes())
        h.update(repr((self.name, self.center_xy_m, self.half_extent_m, self.base_depth_m)).encode())
        return h.hexdigest()


@dataclass(frozen=True, eq=False)
class Terrain:
    """A course along world +x: geometry, where the robot starts and where the obstacle is."""

    name: str
    """short name (``stairs-3``, ``rough``, ...)"""
    description: str
    """one line: what it is, with its numbers"""
    boxes: tuple[Box, ...]
    """static boxes: ground slabs, obstacles, walls, ceilings"""
    hfields: tuple[HeightField, ...] = ()
    """static height fields"""
    start_xy_m: tuple[float, float] = (0.0, 0.0)
    """torso start position, world xy [m]; the robot faces +x (yaw 0)"""
    start_ground_z_m: float = 0.0
    """ground height under the start [m]"""
    obstacle_x_m: tuple[float, float] = (0.8, 1.8)
    """world x range of the obstacle [m]; targets are placed past its end"""
    extent_x_m: tuple[float, float] = (-1.0, 4.0)
    """world x range of the ground [m]"""
    extent_y_m: tuple[float, float] = (-SLAB_HALF_WIDTH_M, SLAB_HALF_WIDTH_M)
    """world y range of the ground [m]"""
    target_half_width_m: float = 0.20
    """half-range in world y of the intermediate target [m] (narrow for alleys and bridges)"""

    def digest(self) -> str:
        """SHA-256 of the whole geometry: equal digests, equal worlds."""
        h = hashlib.sha256(repr((self.name, self.boxes, self.start_xy_m, self.start_ground_z_m)).encode())
        h.update(repr((self.obstacle_x_m, self.extent_x_m, self.extent_y_m, self.target_half_width_m)).encode())
        for f in self.hfields:
            h.update(f.digest().encode())
        return h.hexdigest()

    def shifted(self, dx_m: float, dy_m: float, name: str | None = None) -> Terrain:
        """The same terrain moved by (dx, dy) in world xy (for arenas of several courses)."""
        boxes = tuple(
            Box(
                f"{name or self.name}/{b.name}",
                (b.center_m[0] + dx_m, b.center_m[1] + dy_m, b.center_m[2]),
                b.half_size_m,
                b.pitch_rad,
                b.yaw_rad,
                b.role,
            )
            for b in self.boxes
        )
        fields = tuple(
            HeightField(
                f"{name or self.name}/{f.name}",
                (f.center_xy_m[0] + dx_m, f.center_xy_m[1] + dy_m),
                f.half_extent_m,
                f.heights_m,
                f.base_depth_m,
            )
            for f in self.hfields
        )
        return Terrain(
            name or self.name,
            self.description,
            boxes,
            fields,
            (self.start_xy_m[0] + dx_m, self.start_xy_m[1] + dy_m),
            self.start_ground_z_m,
            (self.obstacle_x_m[0] + dx_m, self.obstacle_x_m[1] + dx_m),
            (self.extent_x_m[0] + dx_m, self.extent_x_m[1] + dx_m),
            (self.extent_y_m[0] + dy_m, self.extent_y_m[1] + dy_m),
            self.target_half_width_m,
        )


# -- building blocks (used by tasks.py and the environments below) --------------------------------------------------


def ground_slabs(
    x_range_m: tuple[float, float],
    holes_x_m: tuple[tuple[float, float], ...] = (),
    half_width_m: float = SLAB_HALF_WIDTH_M,
) -> tuple[Box, ...]:
    """Ground boxes with their top at z = 0 from ``x_range_m``, leaving out ``holes_x_m`` (gaps)."""
    edges = [x_range_m[0]]
    for a, b in sorted(holes_x_m):
        edges += [a, b]
    edges.append(x_range_m[1])
    out = []
    for k in range(0, len(edges), 2):
        a, b = edges[k], edges[k + 1]
        if b - a > 1e-9:
            h = 0.5 * (0.0 - FLOOR_Z_M)
            out.append(
                Box(f"ground{k // 2}", (0.5 * (a + b), 0.0, -h), (0.5 * (b - a), half_width_m, h), role="ground")
            )
    return tuple(out)


def ramp(name: str, x0_m: float, x1_m: float, z0_m: float, z1_m: float, half_width_m: float, y_m: float = 0.0) -> Box:
    """A solid ramp whose top face runs straight from (x0, z0) to (x1, z1) (x0 < x1), filled down to z = 0."""
    dx, dz = x1_m - x0_m, z1_m - z0_m
    theta = math.atan2(dz, dx)
    half_len = 0.5 * math.hypot(dx, dz)
    # thick enough that the box reaches below z = 0 under its highest end
    half_thick = 0.5 * (max(z0_m, z1_m) * math.cos(theta) + 0.02)
    nx, nz = -math.sin(theta), math.cos(theta)  # top-face normal
    cx, cz = 0.5 * (x0_m + x1_m) - half_thick * nx, 0.5 * (z0_m + z1_m) - half_thick * nz
    return Box(name, (cx, y_m, cz), (half_len, half_width_m, half_thick), pitch_rad=theta)


def block(name: str, x0_m: float, x1_m: float, top_z_m: float, half_width_m: float, y_m: float = 0.0) -> Box:
    """A box standing on z = 0 from x0 to x1 with its top at ``top_z_m``."""
    return Box(name, (0.5 * (x0_m + x1_m), y_m, 0.5 * top_z_m), (0.5 * (x1_m - x0_m), half_width_m, 0.5 * top_z_m))


def stairs_boxes(
    x0_m: float, step_height_m: float, tread_m: float, n_steps: int, landing_m: float, half_width_m: float
) -> tuple[tuple[Box, ...], float]:
    """Stairs up ``n_steps`` then down as many, with a landing on top; returns the boxes and the end x."""
    length = 2 * n_steps * tread_m + landing_m
    boxes = tuple(
        block(f"step{k + 1}", x0_m + k * tread_m, x0_m + length - k * tread_m, (k + 1) * step_height_m, half_width_m)
        for k in range(n_steps)
    )
    return boxes, x0_m + length


def slope_boxes(
    x0_m: float, angle_rad: float, run_m: float, plateau_m: float, half_width_m: float
) -> tuple[tuple[Box, ...], float]:
    """A ramp up at ``angle_rad`` over ``run_m`` of x, a plateau, a ramp down; returns the boxes and the end x."""
    rise = run_m * math.tan(angle_rad)
    x1, x2, x3 = x0_m + run_m, x0_m + run_m + plateau_m, x0_m + 2 * run_m + plateau_m
    return (
        ramp("ramp_up", x0_m, x1, 0.0, rise, half_width_m),
        block("plateau", x1, x2, rise, half_width_m),
        ramp("ramp_down", x2, x3, rise, 0.0, half_width_m),
    ), x3


def alley_boxes(
    x0_m: float, width_m: float, length_m: float, wall_height_m: float, ceiling_m: float | None, wall_thick_m: float
) -> tuple[Box, ...]:
    """Two walls ``width_m`` apart (clear width) from x0 over ``length_m``, and a roof at ``ceiling_m`` if given."""
    cx, hx = x0_m + 0.5 * length_m, 0.5 * length_m
    hw = 0.5 * wall_thick_m
    out = [
        Box("wall_left", (cx, 0.5 * width_m + hw, 0.5 * wall_height_m), (hx, hw, 0.5 * wall_height_m), role="wall"),
        Box("wall_right", (cx, -0.5 * width_m - hw, 0.5 * wall_height_m), (hx, hw, 0.5 * wall_height_m), role="wall"),
    ]
    if ceiling_m is not None:
        t = 0.5 * (wall_height_m - ceiling_m)  # the roof fills the space between the walls up to their top
        out.append(Box("ceiling", (cx, 0.0, ceiling_m + t), (hx, 0.5 * width_m, t), role="ceiling"))
    return tuple(out)


# -- scenes ------------------------------------------------------------------------------------------------------------


def _add_material(spec: mujoco.MjSpec, name: str, rgba: tuple[float, float, float, float]) -> None:
    spec.add_material(name=name, rgba=list(rgba), reflectance=0.0, specular=0.1, shininess=0.1)


def build_spec(terrain: Terrain) -> mujoco.MjSpec:
    """The flat scene's spec (hexapod, lights, sky) with the terrain added and the ``home`` key moved to the start.

    The flat floor plane becomes the pit floor at ``FLOOR_Z_M``; every world geom gets the world collision
    class and its group (module docstring). qpos/qvel/ctrl layouts are those of the flat scene.
    """
    spec = mujoco.MjSpec.from_file(str(scene_path("flat")))
    floor = spec.geom("floor")
    floor.pos = [0.0, 0.0, FLOOR_Z_M]
    floor.group = TERRAIN_GROUP
    for role, rgba in ROLE_RGBA.items():
        _add_material(spec, f"cns_{role}", rgba)
    floor.material = "cns_pit"
    wb = spec.worldbody
    for b in terrain.boxes:
        wb.add_geom(
            name=b.name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=list(b.center_m),
            quat=list(b.quat()),
            size=list(b.half_size_m),
            contype=WORLD_CONTYPE,
            conaffinity=WORLD_CONAFFINITY,
            group=ROLE_GROUP[b.role],
            friction=list(GROUND_FRICTION),
            material="grid" if b.role == "ground" else f"cns_{b.role}",
        )
    for f in terrain.hfields:
        rows, cols = f.heights_m.shape
        lo, hi = float(f.heights_m.min()), float(f.heights_m.max())
        span = max(hi - lo, 1e-6)
        spec.add_hfield(
            name=f.name,
            nrow=rows,
            ncol=cols,
            size=[f.half_extent_m[0], f.half_extent_m[1], span, f.base_depth_m],
            userdata=((f.heights_m - lo) / span).astype(np.float64).ravel().tolist(),
        )
        wb.add_geom(
            name=f.name,
            type=mujoco.mjtGeom.mjGEOM_HFIELD,
            hfieldname=f.name,
            pos=[f.center_xy_m[0], f.center_xy_m[1], lo],
            contype=WORLD_CONTYPE,
            conaffinity=WORLD_CONAFFINITY,
            group=TERRAIN_GROUP,
            friction=list(GROUND_FRICTION),
            material="cns_rough",
        )
    key = spec.key(HOME_KEY)
    q = list(key.qpos)
    q[0], q[1] = terrain.start_xy_m
    q[2] = terrain.start_ground_z_m + home_torso_height_m()  # the flat scene's stance height above the start
    key.qpos = q
    spec.stat.center = [0.5 * sum(terrain.extent_x_m), 0.5 * sum(terrain.extent_y_m), 0.1]
    return spec


def build_model(terrain: Terrain) -> mujoco.MjModel:
    """The terrain as a compiled MuJoCo scene with the hexapod at its start (``home`` keyframe)."""
    return build_spec(terrain).compile()


def start_qpos(model: mujoco.MjModel, start_xy_m: tuple[float, float], ground_z_m: float = 0.0) -> np.ndarray:
    """The ``home`` keyframe's qpos with the torso moved to a start (yaw 0), for arenas with several starts."""
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY)
    q = model.key_qpos[key].copy()
    q[0], q[1] = start_xy_m
    q[2] = ground_z_m + home_torso_height_m()
    q[3:7] = (1.0, 0.0, 0.0, 0.0)
    return q


def arena(terrains: tuple[Terrain, ...], lane_spacing_m: float = 2 * SLAB_HALF_WIDTH_M + 1.0) -> tuple[Terrain, ...]:
    """Several courses side by side in world y (lane k at y = k * spacing), as shifted copies.

    ``build_model(merge(arena(...)))`` holds all of them in one model, so N robots stepped together (one
    ``MjData`` each, ``mujoco.rollout``) can each run their own task and level: robots never touch each
    other, and each starts in its own lane.
    """
    return tuple(t.shifted(0.0, k * lane_spacing_m, name=f"lane{k}") for k, t in enumerate(terrains))


def merge(terrains: tuple[Terrain, ...], name: str = "arena") -> Terrain:
    """One terrain holding the geometry of several (their own starts and targets are kept by the caller)."""
    return Terrain(
        name,
        f"{len(terrains)} courses",
        tuple(b for t in terrains for b in t.boxes),
        tuple(f for t in terrains for f in t.hfields),
        terrains[0].start_xy_m,
        terrains[0].start_ground_z_m,
        terrains[0].obstacle_x_m,
        (min(t.extent_x_m[0] for t in terrains), max(t.extent_x_m[1] for t in terrains)),
        (min(t.extent_y_m[0] for t in terrains), max(t.extent_y_m[1] for t in terrains)),
        terrains[0].target_half_width_m,
    )


# -- course layout shared by the tasks and the environments -------------------------------------------------------

ENV_OBSTACLE_X0_M = 1.0
"""world x where the obstacle of every unknown environment begins [m] (the tasks use the same)"""
ENV_RUNOUT_M = 2.5
"""flat ground past the obstacle [m]: room for the two targets (docs/terrain.md)"""
