"""The world: terrain geometry, MuJoCo scenes with the hexapod, unknown environments and privileged senses.

Everything a terrain is made of is a frozen description (``Box``, ``HeightField``, ``Terrain``) built
deterministically from its parameters (and a seed where it is random); ``build_model`` turns one into a
MuJoCo scene that includes the hexapod of ``assets/hexapod.xml`` (through ``scene_flat.xml``, with
``mujoco.MjSpec``). The four training tasks and their levels live in ``services/sim/tasks.py``; this
module holds the geometry they are made of, the unknown environments of Fig. 6, user height maps, and
the privileged senses of the teacher (Methods §3.4). docs/terrain.md has the pictures and the numbers.

Frames and units: world frame z up, metres, radians. Every terrain is laid out along world +x: the robot
starts at ``Terrain.start_xy_m`` facing +x (yaw 0) on ground at z = 0, the obstacle occupies
``Terrain.obstacle_x_m``. The ground is made of boxes ("slabs") with their top at z = 0 over a floor
plane at ``FLOOR_Z_M`` = -0.30 m, so a gap is simply a missing slab and a pit is 0.30 m deep: deeper
than the robot can reach (leg reach 0.205 m below the hip) and more than twice the highest foot lift
(0.13 m, docs/terrain.md), so a robot in a pit stays there (``tasks.fallen``).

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
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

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
    return float(model.key_qpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")][2])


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
    key = spec.key("home")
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
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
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


# -- unknown environments (Fig. 6) ------------------------------------------------------------------------------------

ENV_OBSTACLE_X0_M = 1.0
"""world x where the obstacle of every unknown environment begins [m] (the tasks use the same)"""
ENV_RUNOUT_M = 2.5
"""flat ground past the obstacle [m]: room for the two targets (docs/terrain.md)"""
ROUGH_AMPLITUDE_M = 0.025
"""rough ground: standard deviation of the heights before the start/finish taper [m]"""
ROUGH_CORRELATION_M = 0.12
"""rough ground: Gaussian smoothing length of the white noise [m]"""
ROUGH_CELL_M = 0.02
"""rough ground: height-field cell size [m]"""
CURB_HEIGHT_M = 0.08
"""curb: height of the single step up [m] (between stairs level 4, 0.07 m, and level 5, 0.09 m)"""
CAVE_WIDTH_RANGE_M = (0.50, 0.62)
"""cave: clear width of each 0.25 m section, drawn uniformly [m]"""
CAVE_CEILING_RANGE_M = (0.17, 0.24)
"""cave: roof height of each section, drawn uniformly [m] (alley level 5 has 0.17 m, level 4 0.20 m)"""
BRIDGE_ANGLE_DEG = 30.0
"""bridge: angle of both ramps [deg], steeper than the hardest trained slope (25°)"""
BRIDGE_RISE_M = 0.25
"""bridge: deck height above the banks [m]"""
BRIDGE_HALF_WIDTH_M = 0.40
"""bridge: half-width [m]; on both sides is a 0.30 m deep ravine"""


def _course(name: str, description: str, boxes: tuple[Box, ...], x_end: float, holes=(), **kw: object) -> Terrain:
    x_range = (-1.0, x_end + ENV_RUNOUT_M)
    return Terrain(
        name,
        description,
        ground_slabs(x_range, holes) + boxes,
        obstacle_x_m=(ENV_OBSTACLE_X0_M, x_end),
        extent_x_m=x_range,
        **kw,  # type: ignore[arg-type]
    )


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], sigma_cells: float) -> np.ndarray:
    import cv2

    noise = rng.standard_normal(shape)
    k = int(2 * math.ceil(3 * sigma_cells) + 1)
    smooth = cv2.GaussianBlur(noise, (k, k), sigma_cells, borderType=cv2.BORDER_REFLECT)
    return smooth / max(float(smooth.std()), 1e-12)


def rough(seed: int = 0) -> Terrain:
    """Rough ground (Fig. 6 "dirt ground"): a seeded random height field 3.0 m long, tapered to z = 0 at both ends."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7200]))
    length, half_w = 3.0, SLAB_HALF_WIDTH_M
    cols, rows = round(length / ROUGH_CELL_M) + 1, round(2 * half_w / ROUGH_CELL_M) + 1
    z = ROUGH_AMPLITUDE_M * _smooth_noise(rng, (rows, cols), ROUGH_CORRELATION_M / ROUGH_CELL_M)
    x = np.linspace(0.0, length, cols)
    taper = np.clip(np.minimum(x, length - x) / 0.3, 0.0, 1.0)  # 0.3 m ramps in and out
    z = z * taper[None, :]
    x0 = ENV_OBSTACLE_X0_M
    field_ = HeightField("rough", (x0 + 0.5 * length, 0.0), (0.5 * length, half_w), z)
    x_range = (-1.0, x0 + length + ENV_RUNOUT_M)
    slabs = ground_slabs(x_range, ((x0, x0 + length),))
    return Terrain(
        "rough",
        f"random height field, std {ROUGH_AMPLITUDE_M} m, correlation {ROUGH_CORRELATION_M} m, "
        f"3.0 m long (seed {seed})",
        slabs,
        (field_,),
        obstacle_x_m=(x0, x0 + length),
        extent_x_m=x_range,
    )


def curb() -> Terrain:
    """A curb: one step up of ``CURB_HEIGHT_M`` onto a pavement that runs to the end (Fig. 6b)."""
    x0, edge = ENV_OBSTACLE_X0_M, 0.5
    pavement = block("curb", x0, x0 + edge + ENV_RUNOUT_M, CURB_HEIGHT_M, OBSTACLE_HALF_WIDTH_M)
    return _course("curb", f"one {CURB_HEIGHT_M} m step up onto a pavement", (pavement,), x0 + edge)


def cave(seed: int = 0) -> Terrain:
    """A cave: eight 0.25 m sections of random width and random low roof (seeded), walls 0.35 m high."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xCA7E]))
    x0, seg, n, top = ENV_OBSTACLE_X0_M, 0.25, 8, 0.35
    boxes: list[Box] = []
    widths = rng.uniform(*CAVE_WIDTH_RANGE_M, size=n)
    roofs = rng.uniform(*CAVE_CEILING_RANGE_M, size=n)
    shifts = rng.uniform(-0.03, 0.03, size=n)
    for k in range(n):
        cx = x0 + (k + 0.5) * seg
        left_in, right_in = shifts[k] + 0.5 * widths[k], shifts[k] - 0.5 * widths[k]
        hl = 0.5 * (SLAB_HALF_WIDTH_M - left_in)
        hr = 0.5 * (SLAB_HALF_WIDTH_M + right_in)
        boxes.append(Box(f"rock_left{k}", (cx, left_in + hl, 0.5 * top), (0.5 * seg, hl, 0.5 * top), role="wall"))
        boxes.append(Box(f"rock_right{k}", (cx, right_in - hr, 0.5 * top), (0.5 * seg, hr, 0.5 * top), role="wall"))
        t = 0.5 * (top - roofs[k])
        boxes.append(Box(f"roof{k}", (cx, shifts[k], roofs[k] + t), (0.5 * seg, 0.5 * widths[k], t), role="ceiling"))
    end = x0 + n * seg
    lo, hi = CAVE_CEILING_RANGE_M
    return _course(
        "cave",
        f"{n * seg:.1f} m cave, width {widths.min():.2f}-{widths.max():.2f} m, "
        f"roof {roofs.min():.3f}-{roofs.max():.3f} m"
        f" (drawn from {lo}-{hi} m, seed {seed})",
        tuple(boxes),
        end,
        target_half_width_m=0.05,
    )


def bridge() -> Terrain:
    """A stone bridge over a ravine: ramps at ``BRIDGE_ANGLE_DEG`` up to a deck ``BRIDGE_RISE_M`` high, 0.8 m wide."""
    x0 = ENV_OBSTACLE_X0_M
    run = BRIDGE_RISE_M / math.tan(math.radians(BRIDGE_ANGLE_DEG))
    deck = 0.5
    x1, x2, x3 = x0 + run, x0 + run + deck, x0 + 2 * run + deck
    hw = BRIDGE_HALF_WIDTH_M
    boxes = (
        ramp("bridge_up", x0, x1, 0.0, BRIDGE_RISE_M, hw),
        Box("bridge_deck", (0.5 * (x1 + x2), 0.0, 0.5 * BRIDGE_RISE_M), (0.5 * deck, hw, 0.5 * BRIDGE_RISE_M)),
        ramp("bridge_down", x2, x3, BRIDGE_RISE_M, 0.0, hw),
    )
    return _course(
        "bridge",
        f"bridge {2 * hw:.1f} m wide, ramps {BRIDGE_ANGLE_DEG:.0f}°, deck {BRIDGE_RISE_M} m high, over a ravine",
        boxes,
        x3,
        holes=((x0, x3),),
        target_half_width_m=0.10,
    )


def course(seed: int = 0) -> Terrain:
    """A combined course (Fig. 6 "multi-obstacle"): stairs, a gap, an alley and a slope, 0.8 m of flat between.

    Numbers (level-2-like, fixed): stairs 3 x 0.03 m, gap 0.10 m, alley 0.60 m wide, slope 10°; the seed
    only shuffles their order.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xC0DE]))
    order = [str(s) for s in rng.permutation(["stairs", "gap", "alley", "slope"])]
    x = ENV_OBSTACLE_X0_M
    boxes: list[Box] = []
    holes: list[tuple[float, float]] = []
    for part in order:
        if part == "stairs":
            bx, x_next = stairs_boxes(x, 0.03, 0.30, 3, 0.6, OBSTACLE_HALF_WIDTH_M)
        elif part == "gap":
            bx, x_next = (), x + 0.10
            holes.append((x, x_next))
        elif part == "alley":
            bx, x_next = alley_boxes(x, 0.60, 1.2, 0.30, None, SLAB_HALF_WIDTH_M - 0.30), x + 1.2
        else:
            bx, x_next = slope_boxes(x, math.radians(10.0), 0.8, 0.4, OBSTACLE_HALF_WIDTH_M)
        boxes += [Box(f"{part}/{b.name}", b.center_m, b.half_size_m, b.pitch_rad, b.yaw_rad, b.role) for b in bx]
        x = x_next + 0.8
    return _course(
        "course",
        f"{' -> '.join(order)}: stairs 3 x 0.03 m, gap 0.10 m, alley 0.60 m, slope 10° (seed {seed})",
        tuple(boxes),
        x - 0.8,
        holes=tuple(holes),
        target_half_width_m=0.10,
    )


ENVIRONMENTS: tuple[str, ...] = ("rough", "curb", "cave", "bridge", "course")
"""the unknown environments of Fig. 6, by name"""


def environment(name: str, seed: int = 0) -> Terrain:
    """An unknown environment by name (``ENVIRONMENTS``); seeded ones draw from ``seed``."""
    if name == "rough":
        return rough(seed)
    if name == "curb":
        return curb()
    if name == "cave":
        return cave(seed)
    if name == "bridge":
        return bridge()
    if name == "course":
        return course(seed)
    raise ValueError(f"unknown environment {name!r}; known: {', '.join(ENVIRONMENTS)}")


# -- user terrains ----------------------------------------------------------------------------------------------------

USER_MAX_SIDE_PX = 2048
"""largest height map side [px] accepted by ``user_terrain``"""
USER_MAP_X0_M = 0.5
"""world x where a user height map begins [m]; the robot starts on flat ground before it"""


def _read_height_map(path: Path) -> np.ndarray:
    """The map as float64 (rows, cols): PNG pixels scaled to [0, 1] by the bit depth, .npy values as they are."""
    suffix = path.suffix.lower()
    if suffix not in (".png", ".npy"):
        raise ValueError(f"height map {path}: expected a grayscale .png or a .npy array, got {suffix or 'no suffix'!r}")
    if not path.is_file():
        raise ValueError(f"height map {path}: no such file")
    if suffix == ".npy":
        try:
            a = np.load(path, allow_pickle=False)
        except Exception as e:
            raise ValueError(f"height map {path}: not a readable .npy array ({type(e).__name__})") from None
        if not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating):
            raise ValueError(f"height map {path}: array of {a.dtype}, expected real numbers")
        a = a.astype(np.float64)
    else:
        import cv2

        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ValueError(f"height map {path}: not a readable PNG image")
        if img.ndim == 3:
            raise ValueError(f"height map {path}: image has {img.shape[2]} channels, expected a grayscale PNG")
        if img.dtype not in (np.uint8, np.uint16):
            raise ValueError(f"height map {path}: {img.dtype} pixels, expected 8 or 16 bit grayscale")
        a = img.astype(np.float64) / float(np.iinfo(img.dtype).max)
    if a.ndim != 2:
        raise ValueError(f"height map {path}: array of shape {a.shape}, expected 2-D (rows, cols)")
    if min(a.shape) < 2 or max(a.shape) > USER_MAX_SIDE_PX:
        raise ValueError(f"height map {path}: {a.shape[0]} x {a.shape[1]} px, expected 2..{USER_MAX_SIDE_PX} per side")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"height map {path}: contains NaN or infinite values")
    return a


def user_terrain(path: str | Path, scale_xy_m: float, scale_z_m: float) -> Terrain:
    """A terrain from a height map: a grayscale PNG (8 or 16 bit) or a 2-D .npy array.

    - ``scale_xy_m``: horizontal size of one pixel [m/px];
    - ``scale_z_m``: vertical scale [m]: height = pixel / max pixel value (255 or 65535) x scale for a PNG,
      height = value x scale for a .npy array;
    - layout: a top view with image columns along world +x (the robot walks left to right) and the image's top
      row at the largest y; the map begins at x = ``USER_MAP_X0_M`` after flat start ground, and flat ground
      follows it; the map is shifted vertically so that the median of its first three columns is at z = 0
      (the robot walks onto it without a step); the exit ground is at the median of its last three columns.

    Any problem with the file or the scales raises ``ValueError`` with a one-line message.
    """
    path = Path(path)
    if not (np.isfinite(scale_xy_m) and scale_xy_m > 0.0) or not (np.isfinite(scale_z_m) and scale_z_m > 0.0):
        raise ValueError(f"height map {path}: scales must be positive, got xy {scale_xy_m} m/px, z {scale_z_m} m")
    a = _read_height_map(path) * scale_z_m
    z = a[::-1, :]  # image row 0 is the top of the map (+y); MuJoCo's hfield row 0 is at -y
    z = z - float(np.median(z[:, :3]))
    rows, cols = z.shape
    lx, ly = (cols - 1) * scale_xy_m, (rows - 1) * scale_xy_m
    if lx > 200.0 or ly > 200.0:
        raise ValueError(f"height map {path}: {lx:.0f} x {ly:.0f} m is too large (at most 200 m per side)")
    x0 = USER_MAP_X0_M
    hw = 0.5 * ly
    exit_z = float(np.median(z[:, -3:]))
    field_ = HeightField("user", (x0 + 0.5 * lx, 0.0), (0.5 * lx, hw), z, base_depth_m=max(0.1, float(np.ptp(z))))
    x_end = x0 + lx
    half_w = max(hw, 0.5)
    exit_box = Box(
        "exit",
        (x_end + 0.5 * ENV_RUNOUT_M, 0.0, 0.5 * (exit_z + FLOOR_Z_M)),
        (0.5 * ENV_RUNOUT_M, half_w, 0.5 * (exit_z - FLOOR_Z_M)),
        role="ground",
    )
    return Terrain(
        "user",
        f"{path.name}: {cols} x {rows} px at {scale_xy_m} m/px ({lx:.2f} x {ly:.2f} m), heights "
        f"{float(z.min()):+.3f}..{float(z.max()):+.3f} m",
        (*ground_slabs((-1.0, x0), half_width_m=half_w), exit_box),
        (field_,),
        obstacle_x_m=(x0, x_end),
        extent_x_m=(-1.0, x_end + ENV_RUNOUT_M),
        extent_y_m=(-half_w, half_w),
        target_half_width_m=min(0.2, 0.5 * hw),
    )


# -- privileged senses (the teacher's s^e, Methods §3.4) --------------------------------------------------------------


@dataclass(frozen=True)
class HeightScanConfig:
    """The grid of the height samples around the robot, in its yaw frame (x along its heading, y to its left)."""

    nx: int = 11
    """samples along the heading"""
    ny: int = 11
    """samples across the heading"""
    spacing_m: float = 0.06
    """grid spacing [m]: the grid spans 0.60 x 0.60 m"""
    center_ahead_m: float = 0.10
    """grid centre ahead of the torso centre [m]: x from -0.20 to +0.40 m, y from -0.30 to +0.30 m"""
    ray_height_m: float = 1000.0
    """the rays start this far above (ground scan) or below (ceiling scan) the torso [m]: nearly parallel rays"""
    ground_clip_m: tuple[float, float] = (-1.0, 1.0)
    """ground heights relative to the torso are clipped to this range [m]; no hit reads the lower end"""
    ceiling_max_m: float = 1.0
    """ceiling clearance above the torso is clipped to [0, this] [m]; no roof reads this value"""

    def __post_init__(self) -> None:
        if self.nx < 1 or self.ny < 1 or not self.spacing_m > 0.0 or not self.ray_height_m > 10.0:
            raise ValueError(f"bad height scan grid {self}")

    def points_yaw_frame(self) -> np.ndarray:
        """(ny, nx, 2) sample positions [m], yaw frame: row i runs along y (rightmost first), column j along x
        (rearmost first)."""
        x = self.center_ahead_m + (np.arange(self.nx) - 0.5 * (self.nx - 1)) * self.spacing_m
        y = (np.arange(self.ny) - 0.5 * (self.ny - 1)) * self.spacing_m
        xx, yy = np.meshgrid(x, y)
        return np.stack([xx, yy], axis=-1)


class HeightScanner:
    """Height samples (ground) and roof clearances (ceiling) around N robots, by ray casting.

    Ground: for each sample point, the height of the terrain (geom group ``TERRAIN_GROUP``) straight below it,
    minus the torso height: ``heights(xyz, yaw)[n, i, j]`` = z_terrain - z_torso [m] (about -0.062 m on flat
    ground at the home stance; more negative over a pit; positive on a wall). Relative values make the input
    independent of where the course is. Ceiling: ``ceiling(xyz, yaw)[n, i, j]`` = z_roof_underside - z_torso [m]
    of ``CEILING_GROUP`` geoms straight above the point, ``ceiling_max_m`` where there is none.

    One ``mujoco.mj_multiRay`` call per robot and scan (a C loop over the 121 rays); the rays fan out from a
    point ``ray_height_m`` above (below) the torso through the sample points at torso height, so they are
    parallel to within 0.5 mrad: a hit 1 m below the torso lies at most 0.5 mm from the vertical through its
    sample point. Only static world geoms of the one group are tested, so neither the robot's legs nor its
    torso ever shadow the terrain. The scanner keeps its own ``MjData`` (static geoms do not move): it needs only
    the torso poses, not the robots' states.
    """

    def __init__(self, model: mujoco.MjModel, cfg: HeightScanConfig = HeightScanConfig()) -> None:
        self.model = model
        self.cfg = cfg
        self.data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, self.data)  # world geom poses
        self._points = cfg.points_yaw_frame().reshape(-1, 2)  # (R, 2)
        self._n = self._points.shape[0]
        self._ground_group = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        self._ground_group[TERRAIN_GROUP] = 1
        self._ceiling_group = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        self._ceiling_group[CEILING_GROUP] = 1
        self._geomid = np.empty(self._n, dtype=np.int32)
        self._dist = np.empty(self._n)
        self._vec = np.empty((self._n, 3))

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx) of one robot's scan."""
        return (self.cfg.ny, self.cfg.nx)

    def _world_points(self, xyz: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        px, py = self._points[None, :, 0], self._points[None, :, 1]
        return np.stack([xyz[:, :1] + c * px - s * py, xyz[:, 1:2] + s * px + c * py], axis=-1)  # (N, R, 2)

    def _cast(self, xyz: np.ndarray, yaw: np.ndarray, up: bool) -> np.ndarray:
        """Signed vertical distance (N, R) from torso height to the hit (nan: no hit)."""
        xyz = np.atleast_2d(np.asarray(xyz, dtype=np.float64))
        yaw = np.broadcast_to(np.asarray(yaw, dtype=np.float64), (xyz.shape[0],))
        pts = self._world_points(xyz, yaw)
        out = np.empty((xyz.shape[0], self._n))
        h = self.cfg.ray_height_m
        sign = -1.0 if up else 1.0  # origin above (ground scan) or below (ceiling scan) the torso
        group = self._ceiling_group if up else self._ground_group
        for n in range(xyz.shape[0]):
            origin = np.array([xyz[n, 0], xyz[n, 1], xyz[n, 2] + sign * h])
            self._vec[:, 0] = pts[n, :, 0] - origin[0]
            self._vec[:, 1] = pts[n, :, 1] - origin[1]
            self._vec[:, 2] = -sign * h
            self._vec /= np.linalg.norm(self._vec, axis=1, keepdims=True)
            mujoco.mj_multiRay(
                self.model,
                self.data,
                origin,
                self._vec.reshape(-1),
                group,
                1,  # flg_static: world geoms are static
                -1,  # bodyexclude: none (the group mask already leaves the robot out)
                self._geomid,
                self._dist,
                None,
                self._n,
                h + 100.0,
            )
            hit_z = origin[2] + self._dist * self._vec[:, 2]
            out[n] = np.where(self._dist >= 0.0, hit_z - xyz[n, 2], np.nan)
        return out

    def heights(self, xyz: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """Ground height minus torso height [m], (N, ny, nx), for torso positions (N, 3) and yaws (N,) [rad]."""
        lo, hi = self.cfg.ground_clip_m
        z = self._cast(xyz, yaw, up=False)
        return np.clip(np.nan_to_num(z, nan=lo), lo, hi).reshape(-1, *self.shape)

    def ceiling(self, xyz: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """Roof clearance above the torso [m], (N, ny, nx); ``ceiling_max_m`` where there is no roof."""
        top = self.cfg.ceiling_max_m
        z = self._cast(xyz, yaw, up=True)
        return np.clip(np.nan_to_num(z, nan=top), 0.0, top).reshape(-1, *self.shape)


def yaw_from_quat(quat_wxyz: np.ndarray) -> np.ndarray:
    """Yaw [rad] (ZYX convention) of orientations (..., 4) given as w, x, y, z (MuJoCo's free-joint order)."""
    w, x, y, z = (quat_wxyz[..., k] for k in range(4))
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


COLLISION_RATIO = 4.0
"""eq. (17): a foot collides when its horizontal force exceeds this multiple of its vertical force"""


def foot_collision_flags(foot_force_n: np.ndarray) -> np.ndarray:
    """Eq. (17): |f_xy| > 4 |f_z| per foot, for contact forces (..., 6, 3) [N] (any frame with z up); (..., 6) bool.

    A foot in the air (zero force) is not colliding; a foot pushed sideways by a riser or a wall is.
    """
    f = np.asarray(foot_force_n, dtype=np.float64)
    return np.hypot(f[..., 0], f[..., 1]) > COLLISION_RATIO * np.abs(f[..., 2])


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


def collision_reward(foot_force_n: np.ndarray) -> np.ndarray:
    """Eq. (17): r_s = -1 if any foot collides (``foot_collision_flags``), else 0, for forces (..., F, 3): the net
    force of each foot (F = 6) or each contact of each foot (F = 6 x contacts); shape (...)."""
    return -np.any(foot_collision_flags(foot_force_n), axis=-1).astype(np.float64)


def vertical_speed(qvel: np.ndarray, root_dof_adr: int = 0) -> np.ndarray:
    """v_z of eq. (16) [m/s]: the torso's vertical speed in the world frame, from generalized velocities (..., nv).

    The free joint's first three velocities are the torso's linear velocity in the world frame (MuJoCo
    convention), so v_z is qvel[root + 2]; ``root_dof_adr`` is ``model_index(model).root_qvel.start``.
    """
    return np.asarray(qvel, dtype=np.float64)[..., root_dof_adr + 2]


def balance_reward(v_z_m_s: np.ndarray) -> np.ndarray:
    """Eq. (16): r_b = -v_z^2."""
    v = np.asarray(v_z_m_s, dtype=np.float64)
    return -(v * v)
