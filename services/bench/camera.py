"""``cns bench camera``: depth frames/s of both renderers (ray casting, OpenGL) for 1 and 64 robots.

A "frame" is one robot's depth image (``CameraConfig`` default: 64 x 64 px), from qpos to the clipped
float32 image: kinematics + render, through ``DepthRenderer.render_batch`` with one renderer kept across
calls (as the in-process runtime and the camera service use it). Robots stand at the ``home`` stance,
spread over the floor, with seeded random yaw and a little roll and pitch, so that rays hit both the
floor and nothing (the horizon).

``decision_images_s`` times what the student's training renders (``RobotCameras``, the in-process path of
``HighTaskEnv.depth_images``): N = 64 robots spread over the lanes of the four tasks' arena, each somewhere
along its course with its own targets' posts, the student's noise on (``DECISION_NOISE``), on one thread and
on ``nthread``.

GL runs on whatever ``MUJOCO_GL`` selects (this module sets ``egl`` if it is unset and mujoco is not
imported yet); where GL is unavailable its entries are null and ``gl_error`` says why.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # effective only if mujoco is not imported yet

import dataclasses
import platform
import time

import mujoco
import numpy as np

from services.camera.depth import STUDENT_NOISE, CameraConfig, RendererKind, camera_model, make_renderer
from services.camera.robots import RobotCameras
from services.robot.model import model_index
from services.sim.markers import SurfaceProbe
from services.sim.tasks import curriculum_arena
from services.sim.terrain import home_torso_height_m

DECISION_ROBOTS = 64
"""robots of the decision-time measurement"""
DECISION_NOISE = STUDENT_NOISE
"""noise of the decision-time measurement: the student's (every stage of ``DepthNoise`` on)"""


def robot_poses(model: mujoco.MjModel, n: int, seed: int = 0) -> np.ndarray:
    """qpos (n, nq): home stance, xy spread over +-2 m, yaw uniform, roll and pitch within +-0.1 rad."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    q = np.tile(data.qpos, (n, 1))
    root = model_index(model).root_qpos.start
    q[:, root : root + 2] = rng.uniform(-2.0, 2.0, (n, 2))
    roll, pitch = rng.uniform(-0.1, 0.1, (2, n))
    yaw = rng.uniform(-np.pi, np.pi, n)
    for k in range(n):
        quat = np.zeros(4)
        mujoco.mju_euler2Quat(quat, np.array([roll[k], pitch[k], yaw[k]]), "xyz")
        q[k, root + 3 : root + 7] = quat
    return q


def _frames_s(
    kind: RendererKind, model: mujoco.MjModel, cfg: CameraConfig, n: int, seconds: float, nthread: int
) -> float:
    qpos = robot_poses(model, n)
    with make_renderer(kind, model, cfg, nthread) as r:
        r.render_batch(qpos)  # warm-up (GL: first frame compiles shaders)
        calls, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds or calls == 0:
            r.render_batch(qpos)
            calls += 1
        wall = time.perf_counter() - t0
    return n * calls / wall


def _decision_images_s(cfg: CameraConfig, n: int, seconds: float, nthread: int) -> float:
    """Images/s of ``RobotCameras.render`` for n robots of the arena at seeded places along their courses."""
    arena = curriculum_arena()
    rng = np.random.default_rng(0)
    lane = np.arange(n) % len(arena.lanes)
    targets = arena.draw_targets(rng, lane)
    with RobotCameras.for_terrain(arena.terrain, cfg, DECISION_NOISE, "raycast", nthread) as cams:
        data = mujoco.MjData(cams.model)
        mujoco.mj_resetDataKeyframe(cams.model, data, 0)
        q = np.tile(data.qpos, (n, 1))
        root = model_index(cams.model).root_qpos.start
        start = arena.start_xy_m(lane)
        q[:, root] = start[:, 0] + rng.uniform(0.0, 1.0, n) * (targets[:, 1, 0] - start[:, 0])
        q[:, root + 1] = start[:, 1]
        q[:, root + 2] = SurfaceProbe(cams.model).surface_z_m(q[:, root : root + 2]) + home_torso_height_m()
        cams.render(q, targets)  # warm-up (thread pool)
        calls, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds or calls == 0:
            cams.render(q, targets)
            calls += 1
        wall = time.perf_counter() - t0
    return n * calls / wall


def bench_camera(
    seconds: float = 2.0, sizes: tuple[int, ...] = (1, 64), nthread: int = 2, cfg: CameraConfig | None = None
) -> dict:
    """Frames/s per renderer and robot count, e.g. ``{"raycast_frames_s": {"1": .., "64": ..}, ...}``.

    ``raycast`` and ``gl`` run on one thread; ``raycast_threads`` splits each batch over ``nthread``
    threads (``RaycastDepth(nthread=...)``); ``decision_images_s`` is keyed by thread count (module docstring).
    """
    cfg = CameraConfig() if cfg is None else cfg
    model = camera_model(cfg=cfg)
    out: dict = {}
    runs: tuple[tuple[str, RendererKind, int], ...] = (
        ("raycast", "raycast", 1),
        ("raycast_threads", "raycast", nthread),
        ("gl", "gl", 1),
    )
    for label, kind, threads in runs:
        rates: dict[str, float | None] = {}
        for n in sizes:
            try:
                rates[str(n)] = round(_frames_s(kind, model, cfg, n, seconds, threads), 1)
            except RuntimeError as e:  # GL unavailable on this machine
                rates[str(n)] = None
                out[f"{label}_error"] = str(e)
        out[f"{label}_frames_s"] = rates
        out[f"{label}_ms_per_frame"] = {k: (round(1e3 / v, 3) if v else None) for k, v in rates.items()}
    decision = {str(t): round(_decision_images_s(cfg, DECISION_ROBOTS, seconds, t), 1) for t in sorted({1, nthread})}
    out["decision_images_s"] = decision
    out["decision_ms_per_image"] = {k: round(1e3 / v, 3) for k, v in decision.items()}
    out["decision_robots"] = DECISION_ROBOTS
    out["decision_noise"] = dataclasses.asdict(DECISION_NOISE)
    out["nthread"] = nthread
    out["default_renderer"] = "raycast"
    out["image_px"] = [cfg.height_px, cfg.width_px]
    out["seconds_per_measurement"] = seconds
    out["machine"] = {
        "cpu": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "mujoco": mujoco.__version__,
        "mujoco_gl": os.environ.get("MUJOCO_GL", ""),
    }
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(bench_camera(), indent=2))
