"""The head depth camera: analytic depths (floor, wall), ray casting vs OpenGL, noise, and the service."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless GL for the GLDepth tests

import math
import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from schemas.body_state_pb2 import BodyState
from schemas.heartbeat_pb2 import ServiceState
from schemas.proprioception_pb2 import Proprioception
from schemas.topics import key as topic_key
from services.bus.config import BusConfig
from services.bus.node import Node
from services.camera.depth import (
    CameraConfig,
    DepthNoise,
    GLDepth,
    NoiseConfig,
    RaycastDepth,
    camera_model,
    make_renderer,
    render_batch,
)
from services.camera.image import ENCODING, decode_depth
from services.robot.model import model_index, scene_path
from tests.stack import free_port, hold_for, wait_for

ROOT = Path(__file__).resolve().parents[1]
CFG = CameraConfig()
WALL_FACE_X_M = 0.9  # world x of the wall's face towards the robot
WALL_HALF_Y_M, WALL_TOP_Z_M = 1.5, 1.5


# -- helpers ---------------------------------------------------------------------------------------


def quat_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, np.array([roll, pitch, yaw]), "xyz")
    return q


def rot(quat: np.ndarray) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, quat)
    return m.reshape(3, 3)


def home_qpos(model: mujoco.MjModel, xyz: tuple[float, float, float], quat: np.ndarray) -> np.ndarray:
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home"))
    d.qpos[:3], d.qpos[3:7] = xyz, quat
    return d.qpos.copy()


def pixel_rays_world(xyz: tuple[float, float, float], quat: np.ndarray, cfg: CameraConfig = CFG):
    """Camera centre and per-pixel directions (H, W, 3) in the world, scaled to 1 along the optical axis.

    Written from the documented geometry only (not from the module's rotation code): optical axis =
    torso +x pitched down, right = torso -y, down = axis x right.
    """
    r = rot(quat)
    p = math.radians(cfg.pitch_down_deg)
    axis = r @ np.array([math.cos(p), 0.0, -math.sin(p)])
    right = r @ np.array([0.0, -1.0, 0.0])
    down = np.cross(axis, right)
    centre = np.asarray(xyz) + r @ np.asarray(cfg.pos_torso_m)
    f = 0.5 * cfg.height_px / math.tan(math.radians(cfg.fovy_deg) / 2)
    u = (np.arange(cfg.width_px) + 0.5 - cfg.width_px / 2) / f
    v = (np.arange(cfg.height_px) + 0.5 - cfg.height_px / 2) / f
    dirs = axis + u[None, :, None] * right + v[:, None, None] * down
    return centre, dirs


def floor_z_depth(centre: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """z-depth of the plane z = 0 per pixel (inf where the ray does not go down)."""
    with np.errstate(divide="ignore"):
        t = np.where(dirs[..., 2] < 0, -centre[2] / dirs[..., 2], np.inf)
    return t


def expected(z: np.ndarray, cfg: CameraConfig = CFG) -> np.ndarray:
    return np.clip(np.where(np.isfinite(z), z, cfg.max_range_m), cfg.min_range_m, cfg.max_range_m)


def wall_spec() -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(str(scene_path("flat")))
    spec.worldbody.add_geom(
        name="wall",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.05, WALL_HALF_Y_M, WALL_TOP_Z_M / 2],
        pos=[WALL_FACE_X_M + 0.05, 0.0, WALL_TOP_Z_M / 2],
    )
    spec.worldbody.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.08], pos=[0.6, 0.15, 0.08])
    return spec


@pytest.fixture(scope="module")
def flat_model() -> mujoco.MjModel:
    return camera_model("flat", CFG)


@pytest.fixture(scope="module")
def wall_model() -> mujoco.MjModel:
    return camera_model(cfg=CFG, spec=wall_spec())


def gl_or_skip(model: mujoco.MjModel, cfg: CameraConfig = CFG) -> GLDepth:
    try:
        return GLDepth(model, cfg)
    except RuntimeError as e:
        pytest.skip(f"OpenGL unavailable here: {e}")


# -- geometry --------------------------------------------------------------------------------------

POSES = [
    ((0.0, 0.0, 0.062), (0.0, 0.0, 0.0)),  # home stance
    ((0.4, -0.3, 0.15), (0.08, -0.12, 0.9)),  # raised, rolled, nose up, yawed
    ((-1.0, 2.0, 0.09), (-0.1, 0.15, -2.5)),  # nose down, yawed the other way
]


@pytest.mark.maths
@pytest.mark.parametrize(("xyz", "rpy"), POSES)
def test_floor_depth_is_the_analytic_z_depth(flat_model: mujoco.MjModel, xyz, rpy) -> None:
    quat = quat_euler(*rpy)
    want = expected(floor_z_depth(*pixel_rays_world(xyz, quat)))
    with RaycastDepth(flat_model, CFG) as cam:
        got = cam.render_qpos(home_qpos(flat_model, xyz, quat))
    assert got.shape == (CFG.height_px, CFG.width_px) and got.dtype == np.float32
    assert np.abs(got - want).max() < 0.01
    assert (want < CFG.max_range_m).mean() > 0.5  # most of the image sees the floor
    assert np.isclose(got.max(), CFG.max_range_m)  # the horizon reads max range ("no hit")


@pytest.mark.maths
def test_wall_depth_is_the_distance_to_the_wall(wall_model: mujoco.MjModel) -> None:
    """Torso pitched nose-up by the camera's pitch: the optical axis is level, a wall ahead is one depth."""
    xyz, quat = (0.0, -0.3, 0.35), quat_euler(0.0, -math.radians(CFG.pitch_down_deg), 0.0)
    centre, dirs = pixel_rays_world(xyz, quat)
    assert np.allclose(dirs[..., 0], 1.0)  # level axis, no yaw: every pixel ray advances 1 m along x per m
    t_wall = (WALL_FACE_X_M - centre[0]) / dirs[..., 0]
    hit = centre + t_wall[..., None] * dirs
    on_wall = (np.abs(hit[..., 1]) < WALL_HALF_Y_M) & (hit[..., 2] > 0.0) & (hit[..., 2] < WALL_TOP_Z_M)
    want = expected(np.minimum(np.where(on_wall, t_wall, np.inf), floor_z_depth(centre, dirs)))
    wall_px = on_wall & (want < floor_z_depth(centre, dirs))
    assert wall_px.mean() > 0.5
    with RaycastDepth(wall_model, CFG) as cam:
        got = cam.render_qpos(home_qpos(wall_model, xyz, quat))
    assert np.abs(got - want).max() < 0.01
    assert np.abs(got[wall_px] - (WALL_FACE_X_M - centre[0])).max() < 0.01  # z-depth, not ray length
    with gl_or_skip(wall_model) as gl:
        got_gl = gl.render_qpos(home_qpos(wall_model, xyz, quat))
    assert np.abs(got_gl - want).max() < 0.01


@pytest.mark.maths
def test_gl_floor_depth_is_the_analytic_z_depth(flat_model: mujoco.MjModel) -> None:
    xyz, quat = POSES[1][0], quat_euler(*POSES[1][1])
    want = expected(floor_z_depth(*pixel_rays_world(xyz, quat)))
    with gl_or_skip(flat_model) as gl:
        got = gl.render_qpos(home_qpos(flat_model, xyz, quat))
    assert got.shape == (CFG.height_px, CFG.width_px) and got.dtype == np.float32
    assert np.abs(got - want).max() < 0.01


@pytest.mark.maths
def test_raycast_and_gl_agree_with_obstacles_and_legs_in_view(wall_model: mujoco.MjModel) -> None:
    rng = np.random.default_rng(7)
    idx = model_index(wall_model)
    qs = []
    for _ in range(4):
        q = home_qpos(wall_model, (rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 0.062), quat_euler(0, 0, 0))
        q[3:7] = quat_euler(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.4, 0.4))
        q[idx.joint_qpos[:3]] = [-1.3, 0.0, 0.0]  # LF leg swung forward across the view
        qs.append(q)
    qs = np.array(qs)
    with RaycastDepth(wall_model, CFG) as rc, gl_or_skip(wall_model) as gl:
        a, b = rc.render_batch(qs), gl.render_batch(qs)
    both = (a < CFG.max_range_m) & (b < CFG.max_range_m)
    assert both.mean() > 0.7
    assert (a < 0.1).any()  # the leg is in view, close to the lens
    # away from depth edges (where a pixel centre may fall either side of a silhouette) they agree
    edge = np.zeros_like(both)
    for k in range(len(qs)):
        gy, gx = np.gradient(a[k])
        edge[k] = (np.abs(gx) + np.abs(gy)) > 0.05
        edge[k] |= np.roll(edge[k], 1, 0) | np.roll(edge[k], -1, 0) | np.roll(edge[k], 1, 1) | np.roll(edge[k], -1, 1)
    diff = np.abs(a - b)
    assert diff[both & ~edge].max() < 0.02
    assert (diff[both] < 0.02).mean() > 0.98


@pytest.mark.maths
def test_legs_follow_the_joint_angles(flat_model: mujoco.MjModel) -> None:
    idx = model_index(flat_model)
    q = home_qpos(flat_model, (0.0, 0.0, 0.062), quat_euler(0, 0, 0))
    raised = q.copy()
    raised[idx.joint_qpos[:3]] = [-1.3, 0.0, 0.0]
    with RaycastDepth(flat_model, CFG) as cam:
        home, leg = cam.render_batch(np.stack([q, raised]))
    assert (np.abs(home - leg) > 0.05).sum() > 50
    right = slice(3 * CFG.width_px // 4, None)
    assert np.all(leg[:, right] == home[:, right])  # LF (left front) is seen on the left of the image


@pytest.mark.maths
def test_render_batch_matches_single_renders_and_threads(flat_model: mujoco.MjModel) -> None:
    rng = np.random.default_rng(1)
    qs = np.array(
        [home_qpos(flat_model, (*rng.uniform(-1, 1, 2), 0.062), quat_euler(0, 0, rng.uniform(-3, 3))) for _ in range(5)]
    )
    batch = render_batch(flat_model, qs, CFG)
    assert batch.shape == (5, CFG.height_px, CFG.width_px) and batch.dtype == np.float32
    with RaycastDepth(flat_model, CFG) as cam:
        singles = np.stack([cam.render_qpos(q) for q in qs])
    with make_renderer("raycast", flat_model, CFG, nthread=2) as cam2:
        threaded = cam2.render_batch(qs)
    assert np.array_equal(batch, singles) and np.array_equal(batch, threaded)
    with pytest.raises(ValueError, match="qpos must be"):
        render_batch(flat_model, qs[:, :5], CFG)


@pytest.mark.maths
def test_other_resolution_and_plain_sim_model() -> None:
    """Ray casting needs no camera in the model: the sim's own model works too, at any size."""
    from services.robot.model import load_model

    cfg = CameraConfig(width_px=32, height_px=24, fovy_deg=45.0)
    model = load_model()
    xyz, quat = POSES[0][0], quat_euler(*POSES[0][1])
    got = render_batch(model, home_qpos(model, xyz, quat)[None], cfg)[0]
    assert got.shape == (24, 32)
    assert np.abs(got - expected(floor_z_depth(*pixel_rays_world(xyz, quat, cfg)), cfg)).max() < 0.01
    with pytest.raises(KeyError, match="camera_model"):
        GLDepth(model, cfg)


@pytest.mark.maths
def test_bad_camera_configs_are_refused() -> None:
    with pytest.raises(ValueError):
        CameraConfig(min_range_m=3.0, max_range_m=1.0)
    with pytest.raises(ValueError):
        CameraConfig(fovy_deg=0.0)
    with pytest.raises(ValueError):
        NoiseConfig(blur_kernel_px=4)
    with pytest.raises(ValueError):
        NoiseConfig(dropout_fraction=1.5)


@pytest.mark.maths
def test_docs_state_the_camera_defaults() -> None:
    doc = (ROOT / "docs" / "camera.md").read_text()
    x, y, z = CFG.pos_torso_m
    for text in (
        f"({x:g}, {y:g}, {z:.3f}) m",
        f"pitched {CFG.pitch_down_deg:g}° down",
        f"{CFG.width_px} × {CFG.height_px} px",
        f"{CFG.fovy_deg:g}° vertical, {CFG.fovx_deg:.0f}° horizontal",
        f"f = (H/2) / tan(fovy/2) = {CFG.focal_px:.2f} px",
        f"{CFG.min_range_m:g} – {CFG.max_range_m:.1f} m",
        f"`{CFG.name}`",
    ):
        assert text in doc, f"docs/camera.md does not say {text!r}"


# -- noise -----------------------------------------------------------------------------------------


@pytest.mark.maths
def test_noise_is_off_by_default_and_seeded_when_on(flat_model: mujoco.MjModel) -> None:
    with RaycastDepth(flat_model, CFG) as cam:
        clean = cam.render_qpos(home_qpos(flat_model, (0.0, 0.0, 0.062), quat_euler(0, 0, 0)))
    assert not NoiseConfig().enabled
    assert np.array_equal(DepthNoise()(clean), clean)

    on = NoiseConfig(gaussian_std_m=0.01, dropout_fraction=0.05, blur_kernel_px=3, seed=3)
    a, b = DepthNoise(on, CFG)(clean), DepthNoise(on, CFG)(clean)
    assert np.array_equal(a, b)  # same seed, same noise
    assert not np.array_equal(a, clean)
    c = DepthNoise(NoiseConfig(gaussian_std_m=0.01, dropout_fraction=0.05, blur_kernel_px=3, seed=4), CFG)(clean)
    assert not np.array_equal(a, c)
    assert a.dtype == np.float32 and a.min() >= CFG.min_range_m and a.max() <= CFG.max_range_m

    gauss = DepthNoise(NoiseConfig(gaussian_std_m=0.01, seed=0), CFG)(clean)
    mid = (clean > 0.1) & (clean < 2.9)  # away from the clipping limits
    assert 0.007 < np.std(gauss[mid] - clean[mid]) < 0.013

    drop = DepthNoise(NoiseConfig(dropout_fraction=0.2, dropout_value="zero", seed=0), CFG)(np.stack([clean] * 8))
    assert drop.shape == (8, *clean.shape)
    assert 0.17 < (drop == 0.0).mean() < 0.23

    blurred = DepthNoise(NoiseConfig(blur_kernel_px=5), CFG)(clean)
    assert not np.array_equal(blurred, clean) and np.abs(blurred - clean).mean() < 0.1


@pytest.mark.maths
def test_the_service_takes_the_students_noise_preset() -> None:
    """``--noise student`` is ``STUDENT_NOISE`` (one source with the student's training); single flags override it."""
    from services.camera.__main__ import parse
    from services.camera.depth import STUDENT_NOISE

    assert parse([]).noise == NoiseConfig() and parse(["--noise", "student"]).noise == STUDENT_NOISE
    assert parse(["--noise", "student", "--seed", "7"]).noise == replace(STUDENT_NOISE, seed=7)


# -- the service -----------------------------------------------------------------------------------


def _body_state(tick: int, xyz, quat) -> BodyState:
    m = BodyState(position=list(xyz), orientation=list(quat), linear_velocity=[0.0] * 3, angular_velocity=[0.0] * 3)
    m.header.sim_tick = tick
    return m


def _proprioception(tick: int, joint_pos: np.ndarray, quat) -> Proprioception:
    m = Proprioception(
        joint_pos=list(joint_pos),
        imu_quat=list(quat),
        imu_gyro=[0.0] * 3,
        imu_accel=[0.0, 0.0, 9.81],
        foot_contact=[True] * 6,
        foot_force=[0.0] * 18,
    )
    m.header.sim_tick = tick
    return m


@pytest.mark.service
@pytest.mark.parametrize(("renderer", "stop_signal"), [("raycast", signal.SIGTERM), ("gl", signal.SIGINT)])
def test_service_publishes_depth_drops_garbage_and_exits_on_signal(
    flat_model: mujoco.MjModel, renderer: str, stop_signal: signal.Signals
) -> None:
    if renderer == "gl":
        gl_or_skip(flat_model).close()
    robot = f"camtest{os.getpid()}{renderer}"
    bus = BusConfig(robot=robot, hub=f"tcp/127.0.0.1:{free_port()}", is_hub=True)
    env = {**os.environ, "CNS_ZENOH_HUB": bus.hub, "CNS_ROBOT": robot, "PYTHONPATH": str(ROOT)}
    xyz, quat = (0.0, 0.0, 0.062), quat_euler(0, 0, 0)
    q = home_qpos(flat_model, xyz, quat)
    joints = q[model_index(flat_model).joint_qpos]
    want = expected(floor_z_depth(*pixel_rays_world(xyz, quat)))
    hub = Node("sim", bus)
    proc: subprocess.Popen[bytes] | None = None
    try:
        body_out, prop_out = hub.output("body_state"), hub.output("proprioception")
        raw_body = hub.session.declare_publisher(topic_key("body_state", robot))
        raw_prop = hub.session.declare_publisher(topic_key("proprioception", robot))
        depth_in = hub.input("depth")
        beat_in = hub.input("heartbeat", service="camera")
        proc = subprocess.Popen(
            [sys.executable, "-m", "services.camera", "--hz", "10", "--renderer", renderer],
            cwd=ROOT,
            env=env,
            start_new_session=True,
        )

        def beat():
            beat_in.poll()
            return beat_in.latest

        # no body state yet: it idles, beating, in WAITING, and publishes nothing
        wait_for(lambda: (b := beat()) is not None and b.state == ServiceState.SERVICE_STATE_WAITING, 30, "WAITING")
        hold_for(lambda: depth_in.poll() is None, 0.3, "no depth image while WAITING")
        assert proc.poll() is None

        tick = [100]

        def feed_and_get_depth():
            tick[0] += 1
            body_out.put(_body_state(tick[0], xyz, quat), tick[0])
            prop_out.put(_proprioception(tick[0], joints, quat), tick[0])
            return depth_in.poll()

        img = wait_for(feed_and_get_depth, 20, "a depth image")
        assert (img.width, img.height, img.encoding, img.step) == (CFG.width_px, CFG.height_px, ENCODING, 4 * 64)
        assert img.frame_id == "head_depth" and len(img.data) == img.height * img.step
        assert 100 < img.header.sim_tick <= tick[0]
        assert img.timestamp.seconds * 10**9 + img.timestamp.nanos == img.header.sim_tick * 5_000_000
        depth = decode_depth(img)
        assert np.isfinite(depth).all() and depth.min() >= CFG.min_range_m and depth.max() <= CFG.max_range_m
        assert np.abs(depth - want).max() < 0.01
        wait_for(lambda: (b := beat()) is not None and b.state == ServiceState.SERVICE_STATE_RUNNING, 5, "RUNNING")

        # garbage on both inputs is dropped and counted; it keeps publishing from the valid messages
        bad_body = [b"\xff\xfe not protobuf", _body_state(1, (math.nan, 0.0, 0.0), quat).SerializeToString()]
        bad_body.append(BodyState(position=[0.0, 0.0]).SerializeToString())  # no header, wrong size
        bad = [(raw_body, "body_state", p) for p in bad_body] + [(raw_prop, "proprioception", b"\x00\x01 garbage")]
        for pub, topic, payload in bad:
            # the input keeps the latest sample only: repeat one payload until the heartbeat counts it
            before = beat().dropped[topic]

            def counted(pub=pub, topic=topic, payload=payload, before=before) -> bool:
                pub.put(payload)
                b = beat()
                return b is not None and b.dropped[topic] > before

            wait_for(counted, 5, f"a dropped {topic}", step_s=0.03)
            assert proc.poll() is None
        seen = 0

        def more_images():
            nonlocal seen
            if feed_and_get_depth() is not None:
                seen += 1
            return seen >= 3

        wait_for(more_images, 10, "images after the garbage")
        assert proc.poll() is None
        b = beat()
        assert b is not None and b.received["body_state"] > 0 and robot in b.last_error  # the offending key

        # the sim goes silent: after stale_after_s (1 s) the camera idles in WAITING and publishes nothing
        wait_for(lambda: (b := beat()) is not None and b.state == ServiceState.SERVICE_STATE_WAITING, 5, "WAITING")
        while depth_in.poll() is not None:
            pass
        hold_for(lambda: depth_in.poll() is None, 0.3, "no depth image after the sim went silent")
        assert proc.poll() is None

        proc.send_signal(stop_signal)
        assert proc.wait(15) == 0
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(5)
        hub.close()


@pytest.mark.service
def test_realtime_service_renders_the_decision_tick_at_once(flat_model: mujoco.MjModel) -> None:
    """Realtime: the first body state of a high-level period near its decision tick (t % 120 == 0) gets its image at
    once, not at the next frame of ``--hz`` (here one every 5 s): the student waits for it."""
    import time

    from services.camera.node import DECISION_FRAME_TICKS

    robot = f"camdec{os.getpid()}"
    bus = BusConfig(robot=robot, hub=f"tcp/127.0.0.1:{free_port()}", is_hub=True)
    env = {**os.environ, "CNS_ZENOH_HUB": bus.hub, "CNS_ROBOT": robot, "PYTHONPATH": str(ROOT)}
    xyz, quat = (0.0, 0.0, 0.062), quat_euler(0, 0, 0)
    joints = home_qpos(flat_model, xyz, quat)[model_index(flat_model).joint_qpos]
    hub = Node("sim", bus)
    proc: subprocess.Popen[bytes] | None = None
    try:
        body_out, prop_out = hub.output("body_state"), hub.output("proprioception")
        depth_in = hub.input("depth")
        proc = subprocess.Popen(
            [sys.executable, "-m", "services.camera", "--hz", "0.2"], cwd=ROOT, env=env, start_new_session=True
        )
        tick = [100]

        def feed() -> None:
            body_out.put(_body_state(tick[0], xyz, quat), tick[0])
            prop_out.put(_proprioception(tick[0], joints, quat), tick[0])

        first = wait_for(lambda: (feed(), depth_in.poll())[1], 30, "the first (timer) frame")
        assert 100 <= first.header.sim_tick < 120
        images = []
        while tick[0] < 140:  # on through the decision tick 120 at 200 Hz
            tick[0] += 1
            feed()
            time.sleep(0.005)
            if (img := depth_in.poll()) is not None:
                images.append(img.header.sim_tick)
        end_s = time.monotonic() + 0.3  # and whatever was still under way
        while time.monotonic() < end_s:
            if (img := depth_in.poll()) is not None:
                images.append(img.header.sim_tick)
            time.sleep(0.01)
        assert len(images) == 1 and 120 <= images[0] < 120 + DECISION_FRAME_TICKS, images  # the timer's next is 5 s on
    finally:
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            proc.wait(15)
        hub.close()
