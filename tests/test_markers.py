"""The target markers (services/sim/markers.py): the head camera sees them, nothing else does.

Seen: from the start pose of a gap course the final target's post is nearer in the depth image than the course
behind it, in process (``RobotCameras``) and in the camera service's model. Not felt: ``mj_step`` of a scene with
the markers gives the same states, sensors and contacts as without; the height and ceiling scans read the same.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless GL for the GL test

from pathlib import Path

import mujoco
import numpy as np
import pytest

from services.camera.depth import (
    CameraConfig,
    DepthNoise,
    DepthRenderer,
    GLDepth,
    NoiseConfig,
    RaycastDepth,
    camera_model,
)
from services.camera.robots import RobotCameras
from services.cpg.cpg import Cpg
from services.robot.initial import reset_to_home
from services.robot.model import leg_geometry
from services.sim.contacts import obstacle_geoms
from services.sim.markers import MARKERS, SurfaceProbe, has_target_markers, marker_mocap_ids
from services.sim.scanner import HeightScanner
from services.sim.tasks import TASKS, build_environment, build_task, curriculum_arena
from services.sim.terrain import build_model, build_spec


def _pixel(renderer: DepthRenderer, data: mujoco.MjData, point_m: np.ndarray) -> tuple[int, int, float]:
    """(row, column) of the pixel a world point projects into, and its z-depth [m] (data posed)."""
    assert isinstance(renderer, RaycastDepth)
    pnt, rot = renderer.camera_pose_world(data)
    c = rot.T @ (np.asarray(point_m) - pnt)
    cfg = renderer.cfg
    return (
        int(np.floor(c[1] / c[2] * cfg.focal_px + 0.5 * cfg.height_px)),
        int(np.floor(c[0] / c[2] * cfg.focal_px + 0.5 * cfg.width_px)),
        float(c[2]),
    )


def _final_post_point(model: mujoco.MjModel, targets_m: np.ndarray) -> np.ndarray:
    """A point on the final post's axis, 0.15 m above the surface [m]."""
    pos = SurfaceProbe(model).marker_positions(targets_m)[1]
    return pos - np.array([0.0, 0.0, 0.5 * MARKERS[1].height_m - 0.15])


@pytest.mark.maths
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_start_pose_sees_the_final_post_in_process(seed: int) -> None:
    scene = build_task("gap", 5, seed)
    with RobotCameras.for_terrain(scene.terrain) as cams:
        data = mujoco.MjData(cams.model)
        reset_to_home(cams.model, data)
        depth = cams.render(data.qpos[None], scene.targets_m[None])[0]
        bare = RaycastDepth(camera_model(spec=build_spec(scene.terrain))).render_qpos(data.qpos)
        cams.renderer.render(data)  # pose data for the projection
        point = _final_post_point(cams.model, scene.targets_m)
        i, j, z_m = _pixel(cams.renderer, data, point)
    assert 0 <= i < depth.shape[0] and 0 <= j < depth.shape[1]
    assert depth[i, j] < bare[i, j] - 0.3  # the post stands in front of the course behind it
    assert z_m - 1.5 * MARKERS[1].radius_m < depth[i, j] < z_m  # its front face, about a radius before the axis
    assert np.array_equal(depth[bare - depth < 1e-6], bare[bare - depth < 1e-6])  # the rest is the bare course


@pytest.mark.maths
def test_gl_sees_the_posts_where_the_ray_caster_does() -> None:
    scene = build_task("gap", 5, 0)
    cams = RobotCameras.for_terrain(scene.terrain)
    try:
        gl = GLDepth(cams.model)
    except RuntimeError as e:
        pytest.skip(f"OpenGL unavailable here: {e}")
    data = mujoco.MjData(cams.model)
    reset_to_home(cams.model, data)
    data.mocap_pos[marker_mocap_ids(cams.model)] = SurfaceProbe(cams.model).marker_positions(scene.targets_m)
    ray = cams.renderer.render(data)
    i, j, _ = _pixel(cams.renderer, data, _final_post_point(cams.model, scene.targets_m))
    with gl:
        depth = gl.render(data)
    assert abs(float(depth[i, j]) - float(ray[i, j])) < 0.02
    cams.close()


@pytest.mark.maths
def test_camera_service_model_has_the_posts_at_the_targets(monkeypatch: pytest.MonkeyPatch) -> None:
    from services.camera.node import CameraServiceConfig, DepthCamera

    monkeypatch.setenv("CNS_TASK", "gap")
    monkeypatch.setenv("CNS_TASK_LEVEL", "5")
    monkeypatch.setenv("CNS_TASK_SEED", "1")
    scene = build_task("gap", 5, 1)
    camera = DepthCamera(CameraServiceConfig())
    try:
        assert has_target_markers(camera.model)
        np.testing.assert_allclose(camera.data.mocap_pos[marker_mocap_ids(camera.model), :2], scene.targets_m)
        depth = camera.render()  # at the home pose, as the service renders before the first body state
        i, j, _ = _pixel(camera.renderer, camera.data, _final_post_point(camera.model, scene.targets_m))
        bare = RaycastDepth(camera_model(spec=build_spec(scene.terrain))).render_qpos(camera.data.qpos)
        assert depth[i, j] < bare[i, j] - 0.3
    finally:
        camera.close()


@pytest.mark.maths
def test_sim_scene_carries_the_posts_at_its_targets() -> None:
    for scene in (build_task("stairs", 3, 4), build_environment("rough", 2)):
        model = scene.model()
        data = mujoco.MjData(model)
        reset_to_home(model, data)
        pos = data.mocap_pos[marker_mocap_ids(model)]
        np.testing.assert_allclose(pos[:, :2], scene.targets_m)
        ground = SurfaceProbe(model).surface_z_m(scene.targets_m)
        np.testing.assert_allclose(pos[:, 2] - ground, [0.5 * m.height_m for m in MARKERS])


@pytest.mark.maths
@pytest.mark.parametrize("task", [t.value for t in TASKS])
def test_markers_do_not_touch_the_dynamics(task: str) -> None:
    """400 ticks of the CPG walking into the obstacle: states, sensors and contacts equal with and without."""
    scene = build_task(task, 5, 0)
    with_markers, bare = scene.model(), build_model(scene.terrain)
    datas = [mujoco.MjData(m) for m in (with_markers, bare)]
    for m, d in zip((with_markers, bare), datas, strict=True):
        reset_to_home(m, d)
        d.qpos[0] = 0.75  # the head at the obstacle
    cpg = Cpg(1, leg_geometry(bare))
    for _ in range(400):
        u = cpg.step()[0]
        for m, d in zip((with_markers, bare), datas, strict=True):
            d.ctrl[:] = u
            mujoco.mj_step(m, d)
        a, b = datas
        assert a.ncon == b.ncon
    a, b = datas
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
    assert np.array_equal(a.sensordata, b.sensordata)
    assert a.qpos[0] > 0.8  # it walked
    n = bare.ngeom
    assert np.array_equal(obstacle_geoms(with_markers)[:n], obstacle_geoms(bare))
    assert not obstacle_geoms(with_markers)[n:].any()
    assert np.all(with_markers.geom_contype[n:] == 0) and np.all(with_markers.geom_conaffinity[n:] == 0)


@pytest.mark.maths
def test_scans_do_not_see_the_markers() -> None:
    scene = build_task("alley", 4, 0)
    model = scene.model()  # posts at the targets
    bare = build_model(scene.terrain)
    xyz = np.array([[*scene.targets_m[k], 0.06] for k in range(2)]) - np.array([0.1, 0.0, 0.0])
    yaw = np.array([0.0, 0.3])
    s, b = HeightScanner(model), HeightScanner(bare)
    assert np.array_equal(s.heights(xyz, yaw), b.heights(xyz, yaw))
    assert np.array_equal(s.ceiling(xyz, yaw), b.ceiling(xyz, yaw))
    assert np.allclose(s.data.mocap_pos[marker_mocap_ids(model), :2], scene.targets_m)  # the posts were there


@pytest.mark.maths
def test_robot_cameras_each_robot_sees_its_own_targets_and_only_those_asked() -> None:
    arena = curriculum_arena(("gap",))
    rng = np.random.default_rng(0)
    lane = np.array([4, 4, 4, 2])
    targets = arena.draw_targets(rng, lane)
    targets[1] = targets[0] + np.array([0.0, 0.5])  # three robots in one lane: the second's targets 0.5 m left,
    targets[2] = targets[0]  # the third's the same as the first's
    with RobotCameras.for_terrain(arena.terrain) as cams:
        data = mujoco.MjData(cams.model)
        reset_to_home(cams.model, data)
        q = np.tile(data.qpos, (4, 1))
        q[:, :2] = arena.start_xy_m(lane)
        all_four = cams.render(q, targets)
        asked = np.array([True, False, True, True])
        some = cams.render(q, targets, asked)
        assert np.isnan(some[1]).all() and not np.isnan(some[asked]).any()
        np.testing.assert_array_equal(some[asked], all_four[asked])
        assert not np.array_equal(all_four[0], all_four[1])  # same pose, own posts
        np.testing.assert_array_equal(all_four[0], all_four[2])  # same pose and targets
        with RobotCameras(cams.model, nthread=2) as threaded:
            np.testing.assert_array_equal(threaded.render(q, targets), all_four)
        noise = NoiseConfig(gaussian_std_m=0.01, dropout_fraction=0.02, blur_kernel_px=3, seed=5)
        with RobotCameras(cams.model, noise=noise) as noisy:
            np.testing.assert_array_equal(noisy.render(q, targets), DepthNoise(noise, CameraConfig())(all_four))


@pytest.mark.maths
def test_high_env_depth_images_at_decisions_leave_the_env_as_it_was(tmp_path: Path) -> None:
    from services.high.env import HighEnvConfig, HighTaskEnv
    from services.learning.checkpoint import load_policy, random_policy_checkpoint
    from services.mid.policy_io import MID_SPEC

    mid = load_policy(random_policy_checkpoint(tmp_path / "mid.pt", MID_SPEC, seed=0), MID_SPEC)
    cfg = HighEnvConfig(n_robots=3, tasks=("gap",), seed=3)
    action = np.zeros((3, 7))
    with HighTaskEnv(mid, cfg, level=5) as seeing, HighTaskEnv(mid, cfg, level=5) as blind:
        cams = seeing.cameras()
        first = seeing.depth_images(cams)
        assert first.shape == (3, 64, 64) and first.dtype == np.float32
        # each robot stands at its lane's start with its own targets: the posts make the images differ
        assert not np.array_equal(first[0], first[1])
        bare = RaycastDepth(camera_model(spec=build_spec(seeing.arena.terrain))).render_batch(seeing.rt.qpos())
        assert np.all((bare - first).reshape(3, -1).max(axis=1) > 0.3)  # a post in front of the course, each
        a, b = seeing.step(action), blind.step(action)
        later = seeing.depth_images(cams, mask=np.array([True, False, True]))
        assert np.isnan(later[1]).all() and not np.isnan(later[[0, 2]]).any()
        c, d = seeing.step(action), blind.step(action)
        for x, y in ((a, b), (c, d)):
            np.testing.assert_array_equal(x.obs, y.obs)
            np.testing.assert_array_equal(x.reward, y.reward)
        np.testing.assert_array_equal(seeing.rt.state, blind.rt.state)
        cams.close()


@pytest.mark.stack
def test_on_the_bus_the_camera_sees_the_post_of_the_sims_course() -> None:
    """sim and camera as processes, both on gap 5 (``CNS_TASK*``, as ``cns up --task`` sets them): the published
    depth image at the sim's pose shows the final post where a bare course reads the background."""
    from services.camera.image import decode_depth
    from tests.stack import Stack, wait_for

    world = {"CNS_TASK": "gap", "CNS_TASK_LEVEL": "5", "CNS_TASK_SEED": "0"}
    scene = build_task("gap", 5, 0)
    with Stack() as st:
        depth_in, body_in = st.probe.input("depth"), st.probe.input("body_state")
        st.start("sim", env=world)
        st.start("camera", env=world)
        img = wait_for(lambda: depth_in.poll(), 60, "a depth image")
        body = wait_for(lambda: body_in.poll() or body_in.latest, 10, "a body state")
    assert img is not None and body is not None
    depth = decode_depth(img)
    model = camera_model(spec=build_spec(scene.terrain))
    data = mujoco.MjData(model)
    reset_to_home(model, data)
    data.qpos[:3], data.qpos[3:7] = body.position, body.orientation  # the robot stands at its start
    ray = RaycastDepth(model)
    bare = ray.render(data)
    i, j, _ = _pixel(ray, data, _final_post_point(scene.model(), scene.targets_m))
    assert depth[i, j] < bare[i, j] - 0.3
