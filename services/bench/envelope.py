"""Why the levels are where they are: the CPG alone on the task courses and its walking envelope on flat ground.

The study behind the level table of docs/terrain.md (Methods §3.4's levels scaled to this robot): ``run_cpg_only``
walks one robot with the CPG alone (neutral μ, ω; a fixed morphology and ‖z‖) on a scene; ``walking_envelope``
measures the robot's extremes on flat ground; ``cpg_only_markdown`` and ``envelope_markdown`` print the tables::

    python -m services.bench.envelope envelopes
    python -m services.bench.envelope cpg --seeds 10 --workers 2
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass

import mujoco
import numpy as np

from services.constants import MID_PERIOD_TICKS
from services.cpg.cpg import Cpg, draw_initial
from services.cpg.morphology import MORPH_DEFAULT
from services.robot.frames import yaw_from_quat
from services.robot.initial import reset_to_home
from services.robot.model import default_leg_geometry, leg_geometry, load_model, model_index
from services.sim import terrain as T
from services.sim.targets import EPISODE_S, ON_AXIS, SUCCESS_RADIUS_M, episode_outcome, target_distances
from services.sim.tasks import N_LEVELS, TASKS, Task, TaskScene, build_task

CROSSED_PAST_M = 0.25
"""``CpgRun.crossed``: the torso centre this far past the obstacle's end [m]"""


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
    model = scene.model()
    data = mujoco.MjData(model)
    idx = model_index(model)
    reset_to_home(model, data)
    joint_noise, osc = draw_initial(np.random.default_rng(seed), 1)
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


def main(argv: list[str] | None = None) -> int:
    """``python -m services.bench.envelope envelopes|cpg``: print a table of docs/terrain.md (the level table
    itself: ``cns terrain table``)."""
    p = argparse.ArgumentParser(prog="python -m services.bench.envelope", description="Tables of docs/terrain.md.")
    p.add_argument("what", choices=["envelopes", "cpg"], help="which table to print")
    p.add_argument("--seeds", type=int, default=10, help="cpg: episodes per cell (default 10)")
    p.add_argument("--workers", type=int, default=2, help="cpg: processes (default 2)")
    a = p.parse_args(argv)
    if a.what == "envelopes":
        print(envelope_markdown())
    else:
        print(cpg_only_markdown(a.seeds, a.workers))
    return 0


if __name__ == "__main__":
    sys.exit(main())
