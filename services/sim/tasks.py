"""The four obstacle tasks of Fig. 4b with five difficulty levels, their targets and success.

Tasks (Methods §3.4): stairs (up, then down), gap (a ravine to cross), alley (walls, and a low roof at the
top levels), slope (up a ramp, across, down). Each is built deterministically from (task, level, seed): the
geometry from ``LEVELS`` (the single table of physical values, rendered into docs/terrain.md by
``level_table_markdown``), the two targets from the seed. Every course runs along world +x: the robot starts
at the origin facing +x, the obstacle begins at x = ``OBSTACLE_X0_M``.

Targets: an intermediate one just past the obstacle and a final one further on, drawn uniformly in the ranges
of ``TargetRange``. The teacher sees the headings of eq. (13) to both, in its yaw frame
(``target_headings``). An episode succeeds when the torso comes within ``SUCCESS_RADIUS_M`` of the final
target before ``EPISODE_S``; ``progress`` measures how far a robot got (the curriculum of
``services.high.curriculum`` reads it).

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

from services.constants import MID_PERIOD_TICKS
from services.cpg.cpg import Cpg
from services.robot.frames import yaw_from_quat
from services.robot.model import leg_geometry, model_index
from services.sim import terrain as T
from services.sim.environments import environment
from services.sim.heightmap import user_terrain

OBSTACLE_X0_M = T.ENV_OBSTACLE_X0_M
"""world x where every task's obstacle begins [m]; the torso starts at x = 0, its head 0.82 m before it"""
RUNOUT_M = T.ENV_RUNOUT_M
"""flat ground past the obstacle [m]"""
N_LEVELS = 5
"""difficulty levels d_l = 1..5 (eq. 12)"""
EPISODE_S = 60.0
"""episode length [s] (Fig. 4c: 60 s runs)"""
SUCCESS_RADIUS_M = 0.20
"""success: the torso centre within this horizontal distance of the final target [m]"""
FELL_IN_Z_M = -0.05
"""a torso centre below this height [m] is in a pit (or off the edge of the course)"""
CROSSED_PAST_M = 0.25
"""``CpgRun.crossed``: the torso centre this far past the obstacle's end [m]"""
TIPPED_UP_Z = 0.5
"""a torso whose up axis has a world z below this (tilted over 60°) has fallen (as VecRuntime.fallen)"""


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


# -- targets, headings, success ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TargetRange:
    """Where the two targets of an episode are drawn (uniformly), relative to the end of the obstacle."""

    intermediate_dx_m: tuple[float, float] = (0.25, 0.45)
    """intermediate target: x past the obstacle's end [m]"""
    intermediate_half_width_m: float | None = None
    """intermediate target: |y| at most this [m]; None: the terrain's ``target_half_width_m`` (0.20 m, alley 0.05 m)"""
    final_dx_m: tuple[float, float] = (0.90, 1.30)
    """final target: x past the obstacle's end [m]"""
    final_half_width_m: float = 0.40
    """final target: |y| at most this [m]"""


TARGETS = TargetRange()
"""the ranges of training and evaluation"""
ON_AXIS = TargetRange(intermediate_half_width_m=0.0, final_half_width_m=0.0)
"""both targets on the course axis y = 0: for the CPG alone, which cannot steer"""


def draw_targets(
    rng: np.random.Generator,
    obstacle_end_x_m: np.ndarray,
    intermediate_half_width_m: np.ndarray,
    lane_y_m: np.ndarray | float = 0.0,
    ranges: TargetRange = TARGETS,
) -> np.ndarray:
    """Targets (N, 2, 2) world xy [m]: [:, 0] intermediate, [:, 1] final, for N courses.

    ``obstacle_end_x_m`` (N,) and ``intermediate_half_width_m`` (N,) come from the courses, ``lane_y_m`` is
    the y of each course's axis. Draw order per call: intermediate dx, intermediate dy, final dx, final dy.
    """
    end = np.atleast_1d(np.asarray(obstacle_end_x_m, dtype=np.float64))
    n = end.shape[0]
    wi = np.broadcast_to(
        np.asarray(
            intermediate_half_width_m if ranges.intermediate_half_width_m is None else ranges.intermediate_half_width_m,
            dtype=np.float64,
        ),
        (n,),
    )
    y0 = np.broadcast_to(np.asarray(lane_y_m, dtype=np.float64), (n,))
    u = rng.uniform(size=(4, n))
    out = np.empty((n, 2, 2))
    out[:, 0, 0] = end + ranges.intermediate_dx_m[0] + u[0] * np.diff(ranges.intermediate_dx_m)[0]
    out[:, 0, 1] = y0 + (2.0 * u[1] - 1.0) * wi
    out[:, 1, 0] = end + ranges.final_dx_m[0] + u[2] * np.diff(ranges.final_dx_m)[0]
    out[:, 1, 1] = y0 + (2.0 * u[3] - 1.0) * ranges.final_half_width_m
    return out


def target_headings(xy_m: np.ndarray, yaw_rad: np.ndarray, targets_m: np.ndarray) -> np.ndarray:
    """Eq. (13) d = (g - x) / |g - x| to both targets, rotated into each robot's yaw frame: (N, 2, 2).

    ``xy_m`` (N, 2) torso positions and ``yaw_rad`` (N,) world yaws, ``targets_m`` (N, 2, 2) world xy.
    [n, k] = (forward, left) components of the unit vector to target k (0 intermediate, 1 final); a robot
    standing on a target gets (0, 0) for it.
    """
    xy = np.atleast_2d(np.asarray(xy_m, dtype=np.float64))
    g = np.asarray(targets_m, dtype=np.float64).reshape(xy.shape[0], 2, 2)
    d = g - xy[:, None, :]
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    d = np.where(norm > 1e-9, d / np.maximum(norm, 1e-9), 0.0)
    c, s = np.cos(yaw_rad)[:, None], np.sin(yaw_rad)[:, None]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def target_distances(xy_m: np.ndarray, targets_m: np.ndarray) -> np.ndarray:
    """Horizontal distances (N, 2) [m] from the torsos to the intermediate and the final target."""
    xy = np.atleast_2d(np.asarray(xy_m, dtype=np.float64))
    return np.linalg.norm(np.asarray(targets_m, dtype=np.float64).reshape(-1, 2, 2) - xy[:, None, :], axis=-1)


def progress(start_xy_m: np.ndarray, xy_m: np.ndarray, targets_m: np.ndarray) -> np.ndarray:
    """How far along the way to the final target (N,): 1 - d(now) / d(start), 0 at the start, 1 on the target.

    Negative when the robot is further from the final target than where it started.
    """
    d0 = target_distances(start_xy_m, targets_m)[:, 1]
    return 1.0 - target_distances(xy_m, targets_m)[:, 1] / np.maximum(d0, 1e-9)


def reached_final(xy_m: np.ndarray, targets_m: np.ndarray, radius_m: float = SUCCESS_RADIUS_M) -> np.ndarray:
    """(N,) the torso is within ``radius_m`` of the final target."""
    return target_distances(xy_m, targets_m)[:, 1] <= radius_m


def fallen(torso_xyz_m: np.ndarray, torso_quat_wxyz: np.ndarray) -> np.ndarray:
    """(N,) tipped over (up axis below ``TIPPED_UP_Z``) or in a pit (torso below ``FELL_IN_Z_M``)."""
    q = np.atleast_2d(np.asarray(torso_quat_wxyz, dtype=np.float64))
    x, y = q[:, 1], q[:, 2]
    up_z = 1.0 - 2.0 * (x * x + y * y)
    return (up_z < TIPPED_UP_Z) | (np.atleast_2d(torso_xyz_m)[:, 2] < FELL_IN_Z_M)


@dataclass(frozen=True)
class Outcome:
    """What ``episode_outcome`` decides for N robots at one instant."""

    done: np.ndarray
    """(N,) the episode is over: success, fall, or time up"""
    success: np.ndarray
    """(N,) reached the final target before ``EPISODE_S``"""
    fell: np.ndarray
    """(N,) tipped over or fell into a pit"""
    progress: np.ndarray
    """(N,) ``progress`` towards the final target"""


def episode_outcome(
    time_s: np.ndarray | float,
    start_xy_m: np.ndarray,
    torso_xyz_m: np.ndarray,
    torso_quat_wxyz: np.ndarray,
    targets_m: np.ndarray,
    episode_s: float = EPISODE_S,
) -> Outcome:
    """Success, fall, time-out and progress of N robots (vectorised)."""
    xyz = np.atleast_2d(np.asarray(torso_xyz_m, dtype=np.float64))
    t = np.broadcast_to(np.asarray(time_s, dtype=np.float64), (xyz.shape[0],))
    success = reached_final(xyz[:, :2], targets_m) & (t <= episode_s)
    fell = fallen(xyz, torso_quat_wxyz) & ~success
    done = success | fell | (t >= episode_s)
    return Outcome(done, success, fell, progress(start_xy_m, xyz[:, :2], targets_m))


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

    def model(self) -> mujoco.MjModel:
        """The compiled scene with the hexapod at the start (``home`` keyframe)."""
        return T.build_model(self.terrain)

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


# -- the CPG alone on a scene ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CpgRun:
    """What the CPG alone (neutral μ, ω; fixed morphology and ‖z‖) did in one episode."""

    success: bool
    """reached the final target before the end"""
    time_s: float
    """simulated time at the end [s] (at success, at a fall, or the full episode)"""
    fell: bool
    """tipped over or fell into a pit"""
    progress: float
    """``progress`` towards the final target at the end"""
    reached_intermediate: bool
    """came within ``SUCCESS_RADIUS_M`` of the intermediate target at some point"""
    crossed: bool
    """the torso got ``CROSSED_PAST_M`` past the obstacle's end without having fallen (steering aside)"""
    final_xyz_m: tuple[float, float, float]
    """torso position at the end [m]"""


def run_cpg_only(
    scene: TaskScene,
    seconds: float = EPISODE_S,
    morphology: np.ndarray | None = None,
    z_norm: float = 0.5,
    seed: int = 0,
) -> CpgRun:
    """Walk one robot with the CPG alone on a scene (``mujoco.mj_step``, 12-tick CPG blocks) until it succeeds,
    falls or runs out of time. The initial-state noise is the in-process runtime's (``draw_initial``)."""
    from services.runtime.vec_runtime import RuntimeConfig, draw_initial

    model = scene.model()
    data = mujoco.MjData(model)
    idx = model_index(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home"))
    joint_noise, osc = draw_initial(np.random.default_rng(seed), 1, RuntimeConfig())
    data.qpos[idx.joint_qpos] += joint_noise[0]
    cpg = Cpg(1, leg_geometry(model), morphology=morphology, z_norm=z_norm)
    cpg.state = osc
    start = scene.start_xy_m[None]
    targets = scene.targets_m[None]
    near_intermediate = crossed = False
    end_x = scene.terrain.obstacle_x_m[1] + CROSSED_PAST_M
    out = episode_outcome(0.0, start, data.qpos[None, :3], data.qpos[None, 3:7], targets, seconds)
    for _ in range(math.ceil(seconds / (MID_PERIOD_TICKS * model.opt.timestep))):
        q, _ = cpg.targets(MID_PERIOD_TICKS)
        for k in range(MID_PERIOD_TICKS):
            data.ctrl[:] = q[0, k]
            mujoco.mj_step(model, data)
        xyz = data.qpos[None, idx.root_qpos.start : idx.root_qpos.start + 3]
        quat = data.qpos[None, idx.root_qpos.start + 3 : idx.root_qpos.start + 7]
        near_intermediate |= bool(target_distances(xyz[:, :2], targets)[0, 0] <= SUCCESS_RADIUS_M)
        out = episode_outcome(data.time, start, xyz, quat, targets, seconds)
        crossed |= bool(xyz[0, 0] >= end_x and not out.fell[0])
        if out.done[0]:
            break
    return CpgRun(
        bool(out.success[0]),
        round(float(data.time), 3),
        bool(out.fell[0]),
        float(out.progress[0]),
        near_intermediate,
        crossed,
        tuple(float(v) for v in data.qpos[:3]),  # type: ignore[arg-type]
    )


# -- why the levels are where they are: the walking envelope -----------------------------------------------------------


@dataclass(frozen=True)
class WalkingEnvelope:
    """Extremes of the robot walking with the CPG alone on flat ground (after 1 s of settling), one morphology."""

    morphology: tuple[float, float, float, float, float]
    """m_p = (l, h, g_p, g_c, w_y) [m, m, m, m, -]"""
    top_m: float
    """highest point of any robot geom above the ground [m] (the knees): what a roof must clear"""
    width_m: float
    """twice the largest distance of any robot geom from the torso centre across the heading [m] (the feet)"""
    swing_apex_m: float
    """highest foot (sphere bottom) above the ground [m]: the tallest step a foot can be put on"""
    belly_m: float
    """lowest point of the torso plate above the ground [m]: a taller step in front of it stops the body"""
    torso_mean_z_m: float
    """mean torso-centre height above the ground [m] (close to the centre of mass height)"""
    advance_per_cycle_m: float
    """forward distance per gait cycle [m]: how far a foot moves between two footholds"""
    speed_m_s: float
    """mean forward speed [m/s]"""


def _geom_extents(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Top z (G,) and the world xy extreme points (G, 2, 2) of capsules/spheres (+ radius) and boxes (centre)."""
    pos = data.geom_xpos[geoms]
    mat = data.geom_xmat[geoms].reshape(-1, 3, 3)
    size = model.geom_size[geoms]
    kind = model.geom_type[geoms]
    cap = kind == mujoco.mjtGeom.mjGEOM_CAPSULE
    box = kind == mujoco.mjtGeom.mjGEOM_BOX
    axis = mat[:, :, 2] * np.where(cap, size[:, 1], 0.0)[:, None]  # capsule half-axis, world
    radius = np.where(box, 0.0, size[:, 0])
    box_up = np.where(box, np.abs(mat[:, 2, :] * size).sum(axis=1), 0.0)
    top = pos[:, 2] + np.abs(axis[:, 2]) + radius + box_up
    ends = np.stack([pos[:, :2] + axis[:, :2], pos[:, :2] - axis[:, :2]], axis=1)
    return top, ends


def walking_envelope(
    morphology: np.ndarray | None = None, z_norm: float = 0.5, seconds: float = 4.0, settle_s: float = 1.0
) -> WalkingEnvelope:
    """Measure ``WalkingEnvelope`` on the flat scene (deterministic: no noise, home stance of the morphology)."""
    from services.cpg.morphology import MORPH_DEFAULT
    from services.robot.model import load_model

    m = np.asarray(MORPH_DEFAULT if morphology is None else morphology, dtype=np.float64)
    model = load_model("flat")
    data = mujoco.MjData(model)
    idx = model_index(model)
    cpg = Cpg(1, leg_geometry(model), morphology=m, z_norm=z_norm)
    q0 = cpg.joint_targets()[0]
    foot_r = float(model.geom_size[idx.foot_geoms[0], 0])
    data.qpos[idx.root_qpos] = [0.0, 0.0, m[1] + foot_r + 0.002, 1.0, 0.0, 0.0, 0.0]  # its own stance, 2 mm up
    data.qpos[idx.joint_qpos] = q0
    data.ctrl[:] = q0
    robot = np.flatnonzero(model.geom_bodyid > 0)
    radial = np.where(model.geom_type[robot] == mujoco.mjtGeom.mjGEOM_BOX, 0.0, model.geom_size[robot, 0])
    torso_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "torso")
    top = width = apex = 0.0
    belly = np.inf
    zs = []
    x_start = alpha_start = t_start = None
    ticks = round(seconds / model.opt.timestep)
    for k in range(ticks):
        data.ctrl[:] = cpg.step()[0]
        mujoco.mj_step(model, data)
        if data.time < settle_s:
            continue
        if x_start is None:
            x_start, alpha_start, t_start = float(data.qpos[0]), float(cpg.state.alpha[0, 0]), float(data.time)
        tops, ends = _geom_extents(model, data, robot)
        yaw = float(yaw_from_quat(data.qpos[3:7]))
        rel = ends - data.qpos[None, None, :2]
        lateral = np.abs(-np.sin(yaw) * rel[..., 0] + np.cos(yaw) * rel[..., 1]).max(axis=1) + radial
        top, width = max(top, float(tops.max())), max(width, 2.0 * float(lateral.max()))
        apex = max(apex, float((data.geom_xpos[idx.foot_geoms, 2] - foot_r).max()))
        tz = data.geom_xmat[torso_geom].reshape(3, 3)
        belly = min(belly, float(data.geom_xpos[torso_geom, 2] - np.abs(tz[2, :] * model.geom_size[torso_geom]).sum()))
        zs.append(float(data.qpos[2]))
        del k
    assert x_start is not None and alpha_start is not None and t_start is not None
    cycles = (float(cpg.state.alpha[0, 0]) - alpha_start) / (2.0 * math.pi)
    dx = float(data.qpos[0]) - x_start
    r = 4
    return WalkingEnvelope(
        tuple(round(float(v), 4) for v in m),  # type: ignore[arg-type]
        round(top, r),
        round(width, r),
        round(apex, r),
        round(float(belly), r),
        round(float(np.mean(zs)), r),
        round(dx / max(cycles, 1e-9), r),
        round(dx / (float(data.time) - t_start), r),
    )


BEST_MORPHOLOGY: dict[Task, tuple[float, float, float, float, float]] = {
    Task.STAIRS: (0.06, 0.035, 0.03, 0.08, 1.3),
    Task.GAP: (0.09, 0.02, 0.03, 0.08, 1.5),
    Task.ALLEY: (0.03, 0.02, 0.03, 0.04, 1.1),
    Task.SLOPE: (0.03, 0.02, 0.03, 0.05, 1.1),
}
"""m_p = (l, h, g_p, g_c, w_y) with which the CPG alone crosses level 5 (found by a grid search, docs/terrain.md):
stairs: low body, highest swing; gap: longer stride, low and wide; alley: short stride, low, narrow, low swing;
slope: short stride, low, narrow."""


def tripod_margin_m(w_y: float = 1.3) -> float:
    """Distance [m] from the torso centre back to the edge LH-RM of the support tripod {LF, LH, RM} along -x, with
    every foot at its neutral point p = (0, L w_y, -h) of eq. (4): how far the centre of mass may move back (uphill
    on a slope: z_com tan θ) before the tripod tips, less the stride amplitude 0.75 l at the neutral μ."""
    from services.robot.model import default_leg_geometry

    geo = default_leg_geometry()
    reach = geo.femur_reach_m * w_y
    lh, rm = geo.mount_xyz_m[2, :2] + (0.0, reach), geo.mount_xyz_m[4, :2] - (0.0, reach)
    t = lh[1] / (lh[1] - rm[1])  # where the edge crosses y = 0
    return float(-(lh[0] + t * (rm[0] - lh[0])))


def static_slope_limit_deg(morphology: np.ndarray, torso_mean_z_m: float) -> float:
    """Steepest slope [deg] on which the tripod keeps the centre of mass (at the torso's mean height) inside it at
    the end of a stance stroke: tan θ = (tripod margin - 0.75 l) / z_com; capped by friction (μ = 1: 45°)."""
    m = np.asarray(morphology, dtype=np.float64)
    spare = tripod_margin_m(float(m[4])) - 0.75 * abs(float(m[0]))
    return min(math.degrees(math.atan2(max(spare, 0.0), torso_mean_z_m)), math.degrees(math.atan(T.GROUND_FRICTION[0])))


def _run_job(job: tuple[str, int, int, tuple[float, ...] | None]) -> tuple[tuple[str, int, int, object], CpgRun]:
    task, level, seed, morph = job
    scene = build_task(task, level, seed, ranges=ON_AXIS)
    return job, run_cpg_only(scene, seed=seed, morphology=None if morph is None else np.asarray(morph))


def measure_cpg_only(
    jobs: list[tuple[str, int, int, tuple[float, ...] | None]], workers: int = 2
) -> list[tuple[tuple[str, int, int, object], CpgRun]]:
    """Run (task, level, seed, morphology or None) episodes of the CPG alone, targets on the axis (``ON_AXIS``)."""
    if workers <= 1:
        return [_run_job(j) for j in jobs]
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers) as ex:
        return list(ex.map(_run_job, jobs))


def cpg_only_markdown(seeds: int = 10, workers: int = 2) -> str:
    """The CPG-alone table of docs/terrain.md: every task and level at the default morphology, and level 5 with
    ``BEST_MORPHOLOGY``; ``seeds`` episodes each (60 s, both targets on the course axis)."""
    jobs: list[tuple[str, int, int, tuple[float, ...] | None]] = [
        (t.value, k, s, None) for t in TASKS for k in range(1, N_LEVELS + 1) for s in range(seeds)
    ]
    jobs += [(t.value, N_LEVELS, s, BEST_MORPHOLOGY[t]) for t in TASKS for s in range(seeds)]
    results = measure_cpg_only(jobs, workers)
    lines = [
        "| task | morphology | " + " | ".join(f"level {k}" for k in range(1, N_LEVELS + 1)) + " |",
        "|" + "---|" * (N_LEVELS + 2),
    ]

    def cell(runs: list[CpgRun]) -> str:
        ok = [r.time_s for r in runs if r.success]
        t = f", {np.mean(ok):.0f} s" if ok else ""
        return f"{sum(r.success for r in runs)}/{len(runs)} ({sum(r.crossed for r in runs)} crossed{t})"

    for t in TASKS:
        for morph in (None, BEST_MORPHOLOGY[t]):
            cells = []
            for k in range(1, N_LEVELS + 1):
                runs = [r for (job, r) in results if job[0] == t.value and job[1] == k and job[3] == morph]
                cells.append(cell(runs) if runs else "")
            name = "default" if morph is None else "(" + ", ".join(f"{v:g}" for v in morph) + ")"
            lines.append(f"| {t.value} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def envelope_markdown() -> str:
    """The walking envelopes of docs/terrain.md: the default morphology and each task's ``BEST_MORPHOLOGY``."""
    rows = [("default", None)] + [(t.value, BEST_MORPHOLOGY[t]) for t in TASKS]
    lines = [
        "| morphology (l, h, g_p, g_c, w_y) | for | top [m] | width [m] | swing apex [m] | belly min [m] | "
        "torso mean z [m] | advance / cycle [m] | speed [m/s] | static slope limit [deg] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, morph in rows:
        e = walking_envelope(None if morph is None else np.asarray(morph))
        lim = static_slope_limit_deg(np.asarray(e.morphology), e.torso_mean_z_m)
        lines.append(
            "| (" + ", ".join(f"{v:g}" for v in e.morphology) + f") | {name} | {e.top_m:.3f} | {e.width_m:.3f} | "
            f"{e.swing_apex_m:.3f} | {e.belly_m:.3f} | {e.torso_mean_z_m:.3f} | {e.advance_per_cycle_m:.3f} | "
            f"{e.speed_m_s:.3f} | {lim:.1f} |"
        )
    return "\n".join(lines)


def _main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m services.sim.tasks", description="Tables of docs/terrain.md.")
    p.add_argument("what", choices=["levels", "envelopes", "cpg"], help="which table to print")
    p.add_argument("--seeds", type=int, default=10, help="cpg: episodes per cell (default 10)")
    p.add_argument("--workers", type=int, default=2, help="cpg: processes (default 2)")
    a = p.parse_args(argv)
    if a.what == "levels":
        print(level_table_markdown())
    elif a.what == "envelopes":
        print(envelope_markdown())
    else:
        print(cpg_only_markdown(a.seeds, a.workers))
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(_main())


def scene_from_env(environ: Mapping[str, str] | None = None) -> TaskScene | None:
    """The world the launcher asked for (``cns up --task/--level/--seed/--terrain``), or None for flat
    ground: ``CNS_TASK``, ``CNS_TASK_LEVEL``, ``CNS_TASK_SEED``, ``CNS_TERRAIN`` (+ ``CNS_TERRAIN_SCALE_XY``,
    ``CNS_TERRAIN_SCALE_Z``). The sim and the camera both read it, so they see the same course."""
    env = os.environ if environ is None else environ
    seed = int(env.get("CNS_TASK_SEED", "0"))
    if env.get("CNS_TERRAIN"):
        scale_xy, scale_z = float(env.get("CNS_TERRAIN_SCALE_XY", "0.02")), float(env.get("CNS_TERRAIN_SCALE_Z", "0.1"))
        return build_user(env["CNS_TERRAIN"], scale_xy, scale_z, seed=seed)
    if env.get("CNS_TASK"):
        return build_task(env["CNS_TASK"], int(env.get("CNS_TASK_LEVEL", "1")), seed)
    return None
