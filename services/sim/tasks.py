"""The four obstacle tasks of Fig. 4b with five difficulty levels, and their scenes (a course with its targets).

Tasks (Methods §3.4): stairs (up, then down), gap (a ravine to cross), alley (walls, and a low roof at the
top levels), slope (up a ramp, across, down). Each is built deterministically from (task, level, seed): the
geometry from ``LEVELS`` (the single table of physical values, rendered into docs/terrain.md by
``level_table_markdown``), the two targets from the seed. Every course runs along world +x: the robot starts
at the origin facing +x, the obstacle begins at x = ``OBSTACLE_X0_M``.

The targets, the headings to them (eq. (13)) and how an episode ends are ``services.sim.targets``'s; the
CPG-alone study behind the level table is ``services.bench.envelope``.

Scaled to this robot (docs/robot.md, measured walking envelopes in docs/terrain.md): level 1 is crossed by
the CPG alone at the default morphology; level 5 needs a shape the default morphology does not have.
"""

from __future__ import annotations

import math
import os
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from enum import StrEnum
from pathlib import Path

import mujoco
import numpy as np

from services.sim import terrain as T
from services.sim.environments import environment
from services.sim.heightmap import user_terrain
from services.sim.markers import add_target_markers, place_markers_home
from services.sim.targets import TARGETS, TargetRange, draw_targets

OBSTACLE_X0_M = T.ENV_OBSTACLE_X0_M
"""world x where every task's obstacle begins [m]; the torso starts at x = 0, its head 0.82 m before it"""
RUNOUT_M = T.ENV_RUNOUT_M
"""flat ground past the obstacle [m]"""
N_LEVELS = 5
"""difficulty levels d_l = 1..5 (eq. (12))"""


class Task(StrEnum):
    """The four obstacle tasks of Fig. 4b."""

    STAIRS = "stairs"
    GAP = "gap"
    ALLEY = "alley"
    SLOPE = "slope"


TASKS: tuple[Task, ...] = tuple(Task)


# -- the level table ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StairsLevel:
    """Stairs: ``n_steps`` up, a landing, ``n_steps`` down, across the whole course width."""

    step_height_m: float
    """height of each step [m]"""
    tread_m: float = 0.30
    """depth of each step [m] (about the robot's foot span front to hind, 0.34 m)"""
    n_steps: int = 3
    """steps up (and as many down)"""
    landing_m: float = 0.60
    """length of the top landing [m]"""


@dataclass(frozen=True)
class GapLevel:
    """Gap: a ravine across the whole course, as deep as the pit floor."""

    width_m: float
    """width along x [m]"""
    depth_m: float = -T.FLOOR_Z_M
    """depth [m]: a robot that falls in cannot climb out"""


@dataclass(frozen=True)
class AlleyLevel:
    """Alley: two walls (solid to the course edges, so there is no way around) and, at the top levels, a roof."""

    width_m: float
    """clear width between the walls [m]"""
    ceiling_m: float | None = None
    """height of the roof's underside above the ground [m]; None: open"""
    length_m: float = 1.2
    """length along x [m]"""
    wall_height_m: float = 0.30
    """wall height [m]: above any foot the robot can lift"""


@dataclass(frozen=True)
class SlopeLevel:
    """Slope: a ramp up, a plateau, a ramp down, across the whole course width."""

    angle_deg: float
    """ramp angle [deg]"""
    run_m: float = 0.80
    """horizontal length of each ramp [m]"""
    plateau_m: float = 0.40
    """length of the plateau [m]"""

    @property
    def rise_m(self) -> float:
        """plateau height [m]"""
        return self.run_m * math.tan(math.radians(self.angle_deg))


LevelParams = StairsLevel | GapLevel | AlleyLevel | SlopeLevel

LEVELS: dict[Task, tuple[LevelParams, ...]] = {
    Task.STAIRS: tuple(StairsLevel(s) for s in (0.020, 0.035, 0.050, 0.070, 0.090)),
    Task.GAP: tuple(GapLevel(w) for w in (0.03, 0.06, 0.09, 0.11, 0.14)),
    Task.ALLEY: (
        AlleyLevel(0.80),
        AlleyLevel(0.65),
        AlleyLevel(0.56),
        AlleyLevel(0.52, 0.20),
        AlleyLevel(0.48, 0.17),
    ),
    Task.SLOPE: tuple(SlopeLevel(a) for a in (5.0, 10.0, 15.0, 20.0, 25.0)),
}
"""The physical values of every task and level: the single source (docs/terrain.md renders it)."""


def level_params(task: Task | str, level: int) -> LevelParams:
    """The row of ``LEVELS`` for a task and level 1..5."""
    t = Task(task)
    if not 1 <= int(level) <= N_LEVELS:
        raise ValueError(f"level must be 1..{N_LEVELS}, got {level}")
    return LEVELS[t][int(level) - 1]


def task_terrain(task: Task | str, level: int) -> T.Terrain:
    """The course of a task at a level (geometry only; no randomness)."""
    t, p = Task(task), level_params(task, level)
    x0, hw = OBSTACLE_X0_M, T.OBSTACLE_HALF_WIDTH_M
    holes: tuple[tuple[float, float], ...] = ()
    half_width_target = 0.20
    if isinstance(p, StairsLevel):
        boxes, end = T.stairs_boxes(x0, p.step_height_m, p.tread_m, p.n_steps, p.landing_m, hw)
        text = f"{p.n_steps} steps of {p.step_height_m} m up and down, tread {p.tread_m} m, landing {p.landing_m} m"
    elif isinstance(p, GapLevel):
        boxes, end = (), x0 + p.width_m
        holes = ((x0, end),)
        text = f"gap {p.width_m} m wide, {p.depth_m} m deep"
    elif isinstance(p, AlleyLevel):
        wall = T.SLAB_HALF_WIDTH_M - 0.5 * p.width_m  # the walls reach the course edges: no way around
        boxes = T.alley_boxes(x0, p.width_m, p.length_m, p.wall_height_m, p.ceiling_m, wall)
        end = x0 + p.length_m
        roof = "open" if p.ceiling_m is None else f"roof at {p.ceiling_m} m"
        text = f"alley {p.width_m} m wide, {p.length_m} m long, {roof}"
        half_width_target = 0.05
    else:
        boxes, end = T.slope_boxes(x0, math.radians(p.angle_deg), p.run_m, p.plateau_m, hw)
        text = f"ramps of {p.angle_deg:g}° up to a {p.rise_m:.3f} m plateau ({p.plateau_m} m) and down"
    x_range = (-1.0, end + RUNOUT_M)
    return T.Terrain(
        f"{t.value}-{int(level)}",
        text,
        T.ground_slabs(x_range, holes) + boxes,
        obstacle_x_m=(x0, end),
        extent_x_m=x_range,
        target_half_width_m=half_width_target,
    )


_QUANTITIES: dict[Task, tuple[tuple[str, str], ...]] = {  # (field of the level dataclass, label [unit])
    Task.STAIRS: (("step_height_m", "step height [m]"),),
    Task.GAP: (("width_m", "width [m]"),),
    Task.ALLEY: (("width_m", "width between walls [m]"), ("ceiling_m", "roof height [m]")),
    Task.SLOPE: (("angle_deg", "ramp angle [deg]"),),
}


def _fixed_text(p: LevelParams, varied: set[str]) -> str:
    parts = []
    for f in fields(p):
        if f.name in varied:
            continue
        parts.append(f"{f.name} = {getattr(p, f.name):g}")
    if isinstance(p, SlopeLevel):
        parts.append("rise = run·tan(angle)")
    return ", ".join(parts)


def level_table_markdown() -> str:
    """``LEVELS`` as a Markdown table (one row per varied quantity), as in docs/terrain.md."""
    head = "| task | quantity | " + " | ".join(f"level {k}" for k in range(1, N_LEVELS + 1)) + " | fixed |"
    lines = [head, "|" + "---|" * (N_LEVELS + 3)]
    for t in TASKS:
        varied = {q[0] for q in _QUANTITIES[t]}
        for name, label in _QUANTITIES[t]:
            cells = []
            for p in LEVELS[t]:
                v = getattr(p, name)
                cells.append("–" if v is None else f"{v:g}")
            lines.append(f"| {t.value} | {label} | " + " | ".join(cells) + f" | {_fixed_text(LEVELS[t][0], varied)} |")
    return "\n".join(lines)


# -- scenes: a task, an environment or a user map with its targets -----------------------------------------------------


@dataclass(frozen=True, eq=False)
class TaskScene:
    """One episode's world: the course and its two targets."""

    name: str
    """task (``stairs``...), environment (``rough``...) or ``user``"""
    level: int
    """difficulty 1..5 of a task; 0 for environments and user maps"""
    seed: int
    """seed of the targets (and of random geometry)"""
    terrain: T.Terrain
    """the course"""
    targets_m: np.ndarray
    """(2, 2) world xy [m] of the intermediate and the final target"""

    def spec(self) -> mujoco.MjSpec:
        """The scene's spec: the course (``terrain.build_spec``) and the two target markers (``markers``), parked."""
        spec = T.build_spec(self.terrain)
        add_target_markers(spec)
        return spec

    def model(self) -> mujoco.MjModel:
        """The compiled scene with the hexapod at the start (``home`` keyframe) and the markers at the targets."""
        model = self.spec().compile()
        place_markers_home(model, self.targets_m)
        return model

    @property
    def start_xy_m(self) -> np.ndarray:
        return np.asarray(self.terrain.start_xy_m, dtype=np.float64)


def _seeded(seed: int, *salt: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), *salt]))


def scene_for(name: str, terrain: T.Terrain, level: int, seed: int, ranges: TargetRange) -> TaskScene:
    """A scene of any terrain with its two targets drawn from (seed, level, name)."""
    rng = _seeded(seed, 0x7A59E7, level, zlib.crc32(name.encode()))
    targets = draw_targets(
        rng, np.array([terrain.obstacle_x_m[1]]), np.array([terrain.target_half_width_m]), ranges=ranges
    )[0]
    return TaskScene(name, level, seed, terrain, targets)


def build_task(task: Task | str, level: int, seed: int = 0, ranges: TargetRange = TARGETS) -> TaskScene:
    """A task at a level with targets drawn from ``seed``: same arguments, same world and targets."""
    return scene_for(Task(task).value, task_terrain(task, level), int(level), seed, ranges)


def build_environment(name: str, seed: int = 0, ranges: TargetRange = TARGETS) -> TaskScene:
    """An unknown environment of Fig. 6 (``environments.ENVIRONMENTS``) with targets past its obstacle."""
    return scene_for(name, environment(name, seed), 0, seed, ranges)


def build_user(
    path: str | Path, scale_xy_m: float, scale_z_m: float, seed: int = 0, ranges: TargetRange = TARGETS
) -> TaskScene:
    """A user height map (``heightmap.user_terrain``) with targets past it."""
    return scene_for("user", user_terrain(path, scale_xy_m, scale_z_m), 0, seed, ranges)


FLAT_STRETCH_M = 1.0
"""length of the flat course's empty stretch where the tasks have their obstacle [m]: the targets lie past it"""
FLAT_GROUND_END_X_M = 50.0
"""end of the flat course's ground [m]: far enough that a robot without a high level does not walk off it"""


def flat_terrain() -> T.Terrain:
    """Flat ground laid out like a task course (start at the origin facing +x), with no obstacle."""
    end = OBSTACLE_X0_M + FLAT_STRETCH_M
    x_range = (-1.0, FLAT_GROUND_END_X_M)
    return T.Terrain(
        "flat",
        f"flat ground to x = {FLAT_GROUND_END_X_M:g} m, targets past x = {end:g} m",
        T.ground_slabs(x_range),
        obstacle_x_m=(OBSTACLE_X0_M, end),
        extent_x_m=x_range,
    )


def build_flat(seed: int = 0, ranges: TargetRange = TARGETS) -> TaskScene:
    """The flat course with its two targets drawn from ``seed`` (``cns up`` without a task)."""
    return scene_for("flat", flat_terrain(), 0, seed, ranges)


# -- the curriculum arena: every task and level in one model -----------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Arena:
    """All tasks x levels side by side in one model, one lane each, for N robots with their own levels.

    Lane k = task index x 5 + (level - 1) (task index into ``tasks``). Robots stepped together with one
    ``MjData`` each never touch, so robot n simply starts in the lane of its (task, level).
    """

    tasks: tuple[Task, ...]
    """the tasks, in lane order"""
    lanes: tuple[T.Terrain, ...]
    """lane k's course, shifted to its place"""
    terrain: T.Terrain
    """all lanes merged (``build_model(arena.terrain)``)"""

    def lane(self, task_index: np.ndarray, level: np.ndarray) -> np.ndarray:
        """Lane numbers (N,) for task indices (N,) into ``tasks`` and levels (N,) 1..5."""
        return np.asarray(task_index, dtype=np.int64) * N_LEVELS + (np.asarray(level, dtype=np.int64) - 1)

    def start_xy_m(self, lane: np.ndarray) -> np.ndarray:
        """(N, 2) start positions of lanes (N,)."""
        return np.array([self.lanes[k].start_xy_m for k in np.atleast_1d(lane)], dtype=np.float64)

    def draw_targets(self, rng: np.random.Generator, lane: np.ndarray, ranges: TargetRange = TARGETS) -> np.ndarray:
        """(N, 2, 2) targets for robots in lanes (N,)."""
        lane = np.atleast_1d(lane)
        ends = np.array([self.lanes[k].obstacle_x_m[1] for k in lane])
        widths = np.array([self.lanes[k].target_half_width_m for k in lane])
        y = np.array([self.lanes[k].start_xy_m[1] for k in lane])
        return draw_targets(rng, ends, widths, y, ranges)


def curriculum_arena(tasks: tuple[Task | str, ...] = TASKS) -> Arena:
    """The arena of ``tasks`` x 5 levels (lanes 4 m apart in y)."""
    ts = tuple(Task(t) for t in tasks)
    lanes = T.arena(tuple(task_terrain(t, k) for t in ts for k in range(1, N_LEVELS + 1)))
    return Arena(ts, lanes, T.merge(lanes))


def scene_from_env(environ: Mapping[str, str] | None = None) -> TaskScene | None:
    """The world the launcher asked for (``cns up --task/--level/--seed/--env/--terrain``; ``cns up`` alone: the flat
    course), or None for the robot's plain flat ground: ``CNS_ENV``, ``CNS_TASK``, ``CNS_TASK_LEVEL``,
    ``CNS_TASK_SEED``, ``CNS_TERRAIN`` (+ ``CNS_TERRAIN_SCALE_XY``, ``CNS_TERRAIN_SCALE_Z``), ``CNS_COURSE=flat``.
    The sim and the camera both read it, so they see the same course."""
    env = os.environ if environ is None else environ
    seed = int(env.get("CNS_TASK_SEED", "0"))
    if env.get("CNS_ENV"):  # cns up --env: an unknown environment of Fig. 6
        return build_environment(env["CNS_ENV"], seed)
    if env.get("CNS_TERRAIN"):
        scale_xy, scale_z = float(env.get("CNS_TERRAIN_SCALE_XY", "0.02")), float(env.get("CNS_TERRAIN_SCALE_Z", "0.1"))
        return build_user(env["CNS_TERRAIN"], scale_xy, scale_z, seed=seed)
    if env.get("CNS_TASK"):
        return build_task(env["CNS_TASK"], int(env.get("CNS_TASK_LEVEL", "1")), seed)
    if env.get("CNS_COURSE") == "flat":
        return build_flat(seed)
    return None
