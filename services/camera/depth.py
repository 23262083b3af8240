"""Head-mounted pinhole depth camera of the hexapod: geometry, two renderers, N-robot batches, noise.

Camera (``CameraConfig`` defaults; docs/camera.md):

- mounted on the front face of the ``head`` box (hexapod.xml: centre x = 0.16 m, half-length 0.02 m),
  optical centre at (0.185, 0, 0.010) m in the torso frame, optical axis pitched 20° down from torso +x,
  no yaw or roll;
- pinhole with square pixels, 60° vertical field of view, 64 x 64 px (so 60° horizontal too), principal
  point at the image centre: f = (H / 2) / tan(fovy / 2) [px]; pixel (i, j) (row i from the top, column j
  from the left) looks through the optical-frame point ((j + 0.5 - W / 2) / f, (i + 0.5 - H / 2) / f, 1);
- pixel value: depth along the optical axis (z-depth, not ray length) [m], float32, range 0.05-3.0 m.
  A hit nearer than the minimum range reads the minimum range; no hit, or a hit beyond the maximum range,
  reads the maximum range (a robot-learning convention: "nothing within 3 m" is a valid, finite input).

Frames:

- torso: x forward, y left, z up (hexapod.xml);
- optical (``DepthImage.frame_id`` "head_depth", as ROS / Foxglove): x right, y down, z forward;
- MuJoCo camera: x right, y up, looking along -z (only used to place the GL camera).

Renderers (one interface, ``DepthRenderer``): ``RaycastDepth`` casts one ray per pixel with
``mujoco.mj_multiRay`` (no GL, works on any model with a ``torso`` body); ``GLDepth`` renders the depth
buffer of a camera added to the model with ``MjSpec`` (``camera_model``), with MuJoCo's offscreen OpenGL
(``MUJOCO_GL=egl`` or ``osmesa``). Both see the geoms of ``CameraConfig.geom_groups`` except the torso
body's own (torso plate, head); the legs are other bodies and are seen when they swing into view.
"""

from __future__ import annotations

import math
import os
from abc import ABC, abstractmethod
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Literal

import cv2
import mujoco
import numpy as np

from services.robot.model import scene_path

CAMERA_NAME = "head_depth"
"""Name of the camera added to the model, and ``DepthImage.frame_id``."""
TORSO_BODY = "torso"
RendererKind = Literal["raycast", "gl"]
RENDERERS: tuple[RendererKind, ...] = ("raycast", "gl")
_GL_FAILURE: str | None = None  # why the first GL context of this process failed, if it did
_HIDE_BEHIND_M = 1.0e4  # [m] where GLDepth moves the hidden torso geoms, behind the camera


@dataclass(frozen=True)
class CameraConfig:
    """Geometry, intrinsics and range of the head depth camera."""

    width_px: int = 64
    """image width [px]"""
    height_px: int = 64
    """image height [px]"""
    fovy_deg: float = 60.0
    """vertical field of view [deg]; the horizontal one follows from square pixels"""
    pos_torso_m: tuple[float, float, float] = (0.185, 0.0, 0.010)
    """optical centre in the torso frame [m]: 5 mm in front of the head box's front face"""
    pitch_down_deg: float = 20.0
    """optical axis below torso +x [deg], a rotation about torso +y"""
    min_range_m: float = 0.05
    """nearest valid depth [m]; nearer hits read this value"""
    max_range_m: float = 3.0
    """farthest valid depth [m]; farther hits and no hit read this value"""
    geom_groups: tuple[int, ...] = (0, 1, 2)
    """geom groups the camera sees (MuJoCo's default visible groups; 3-5 hold collision-only geoms by habit)"""
    name: str = CAMERA_NAME
    """camera name in the model and frame id of the published image"""

    def __post_init__(self) -> None:
        if self.width_px < 1 or self.height_px < 1:
            raise ValueError(f"image size must be positive, got {self.width_px} x {self.height_px}")
        if not 0.0 < self.fovy_deg < 180.0:
            raise ValueError(f"fovy_deg must be in (0, 180), got {self.fovy_deg}")
        if not 0.0 < self.min_range_m < self.max_range_m:
            raise ValueError(f"need 0 < min_range_m < max_range_m, got {self.min_range_m}, {self.max_range_m}")
        if len(self.pos_torso_m) != 3:
            raise ValueError("pos_torso_m needs 3 values")
        if not all(0 <= g < mujoco.mjNGROUP for g in self.geom_groups):
            raise ValueError(f"geom groups must be in [0, {mujoco.mjNGROUP}), got {self.geom_groups}")

    @property
    def focal_px(self) -> float:
        """Focal length [px] (same along x and y: square pixels)."""
        return 0.5 * self.height_px / math.tan(0.5 * math.radians(self.fovy_deg))

    @property
    def fovx_deg(self) -> float:
        """Horizontal field of view [deg]."""
        return math.degrees(2.0 * math.atan(0.5 * self.width_px / self.focal_px))

    def rot_torso_optical(self) -> np.ndarray:
        """(3, 3) rotation torso <- optical frame: columns are the optical x (right), y (down), z (forward)."""
        p = math.radians(self.pitch_down_deg)
        c, s = math.cos(p), math.sin(p)
        right, down, forward = (0.0, -1.0, 0.0), (-s, 0.0, -c), (c, 0.0, -s)
        return np.array([right, down, forward]).T

    def rot_torso_mjcam(self) -> np.ndarray:
        """(3, 3) rotation torso <- MuJoCo camera frame (x right, y up, z backward)."""
        return self.rot_torso_optical() * np.array([1.0, -1.0, -1.0])

    def rays_optical(self) -> np.ndarray:
        """(H * W, 3) pixel-centre directions in the optical frame, row-major from the top-left, with z = 1."""
        f = self.focal_px
        u = (np.arange(self.width_px) + 0.5 - 0.5 * self.width_px) / f
        v = (np.arange(self.height_px) + 0.5 - 0.5 * self.height_px) / f
        uu, vv = np.meshgrid(u, v)  # (H, W): row i is v[i], column j is u[j]
        return np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1)


# -- models ----------------------------------------------------------------------------------------


def add_head_camera(spec: mujoco.MjSpec, cfg: CameraConfig = CameraConfig()) -> mujoco.MjsCamera:
    """Add the head camera to the torso of a hexapod spec (and make the offscreen buffer big enough)."""
    torso = spec.body(TORSO_BODY)
    if torso is None:
        raise KeyError(f"the spec has no body named {TORSO_BODY!r}")
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, cfg.rot_torso_mjcam().ravel())
    cam = torso.add_camera(name=cfg.name, pos=list(cfg.pos_torso_m), quat=list(quat), fovy=cfg.fovy_deg)
    g = spec.visual.global_
    g.offwidth, g.offheight = max(g.offwidth, cfg.width_px), max(g.offheight, cfg.height_px)
    return cam


def camera_model(
    scene: str = "flat", cfg: CameraConfig = CameraConfig(), spec: mujoco.MjSpec | None = None
) -> mujoco.MjModel:
    """The scene (or ``spec``, e.g. with extra obstacles) compiled with the head camera on the torso.

    Cameras do not touch the dynamics: qpos of the sim's model (same scene) fits this model as it is.
    """
    if spec is None:
        spec = mujoco.MjSpec.from_file(str(scene_path(scene)))
    add_head_camera(spec, cfg)
    return spec.compile()


def pose_for_render(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Geom and camera poses from ``data.qpos`` (kinematics only, no collision or dynamics)."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)  # subtree centres of mass, read by tracking cameras in mj_camlight
    mujoco.mj_camlight(model, data)


# -- renderers -------------------------------------------------------------------------------------


class DepthRenderer(ABC):
    """Depth images [m] of the head camera, float32 (H, W), clipped to [min_range_m, max_range_m].

    ``render(data)`` takes an ``MjData`` whose qpos is set (it runs the kinematics itself);
    ``render_qpos`` / ``render_batch`` pose the renderer's own scratch ``MjData``.
    """

    def __init__(self, model: mujoco.MjModel, cfg: CameraConfig = CameraConfig()) -> None:
        self.model = model
        self.cfg = cfg
        self.data = mujoco.MjData(model)  # scratch state for render_qpos / render_batch
        self.torso_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TORSO_BODY)
        if self.torso_body < 0:
            raise KeyError(f"the model has no body named {TORSO_BODY!r}")

    @abstractmethod
    def _depth_posed(self, data: mujoco.MjData) -> np.ndarray:
        """Raw z-depth [m] (H, W) of a posed ``data``; no hit = inf."""

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """Depth image (H, W) float32 [m] of the robot in ``data`` (qpos set)."""
        pose_for_render(self.model, data)
        z = self._depth_posed(data)
        z = np.where(np.isfinite(z), z, self.cfg.max_range_m)
        return np.clip(z, self.cfg.min_range_m, self.cfg.max_range_m).astype(np.float32)

    def render_qpos(self, qpos: np.ndarray, mocap_pos_m: np.ndarray | None = None) -> np.ndarray:
        """Depth image (H, W) of the robot at ``qpos`` (nq,); ``mocap_pos_m`` (nmocap, 3) world [m] places the
        mocap bodies (the target markers, ``services.sim.markers``), None leaves them where they are."""
        self.data.qpos[:] = qpos
        if mocap_pos_m is not None:
            self.data.mocap_pos[:] = mocap_pos_m
        return self.render(self.data)

    def render_batch(self, qpos: np.ndarray, mocap_pos_m: np.ndarray | None = None) -> np.ndarray:
        """Depth images (N, H, W) of N robots at ``qpos`` (N, nq), one after the other in one scratch MjData;
        ``mocap_pos_m`` (N, nmocap, 3): each robot's own mocap poses (``render_qpos``)."""
        qpos = np.asarray(qpos, dtype=np.float64)
        if qpos.ndim != 2 or qpos.shape[1] != self.model.nq:
            raise ValueError(f"qpos must be (N, {self.model.nq}), got {qpos.shape}")
        if mocap_pos_m is not None and np.shape(mocap_pos_m) != (qpos.shape[0], self.model.nmocap, 3):
            want = (qpos.shape[0], self.model.nmocap, 3)
            raise ValueError(f"mocap_pos_m must be {want}, got {np.shape(mocap_pos_m)}")
        out = np.empty((qpos.shape[0], self.cfg.height_px, self.cfg.width_px), dtype=np.float32)
        for k in range(qpos.shape[0]):
            out[k] = self.render_qpos(qpos[k], None if mocap_pos_m is None else mocap_pos_m[k])
        return out

    def close(self) -> None:  # noqa: B027 (not abstract: a renderer without resources keeps this no-op)
        """Free what the renderer holds (GL context, threads); idempotent."""

    def __enter__(self) -> DepthRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RaycastDepth(DepthRenderer):
    """One ray per pixel centre with ``mujoco.mj_multiRay`` (vectorised in C, no GL).

    The torso body is excluded (``bodyexclude``), so the head and the torso plate are never hit;
    only geoms of ``cfg.geom_groups`` are hit (``geomgroup``), static world geoms included.
    """

    def __init__(self, model: mujoco.MjModel, cfg: CameraConfig = CameraConfig(), nthread: int = 1) -> None:
        super().__init__(model, cfg)
        if nthread < 1:
            raise ValueError(f"nthread must be >= 1, got {nthread}")
        self.nthread = nthread
        self._workers: list[RaycastDepth] = []  # one per extra thread: own MjData and buffers
        self._pool: ThreadPoolExecutor | None = None
        rays = cfg.rays_optical()
        length = np.linalg.norm(rays, axis=1)
        self._dir_optical = rays / length[:, None]  # unit directions, optical frame
        self._cos = 1.0 / length  # z of the unit direction: z-depth = ray distance * cos
        self._cutoff_m = float(cfg.max_range_m * length.max())  # longest ray that can still be in range
        self._geomgroup = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        self._geomgroup[list(cfg.geom_groups)] = 1
        self._rot_torso_optical = cfg.rot_torso_optical()
        self._pos_torso_m = np.asarray(cfg.pos_torso_m, dtype=np.float64)
        n = rays.shape[0]
        self._vec_world = np.empty((n, 3))
        self._geomid = np.empty(n, dtype=np.int32)
        self._dist_m = np.empty(n)

    def camera_pose_world(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Optical centre (3,) [m] and rotation world <- optical (3, 3) of a posed ``data``."""
        xmat = data.xmat[self.torso_body].reshape(3, 3)
        return data.xpos[self.torso_body] + xmat @ self._pos_torso_m, xmat @ self._rot_torso_optical

    def _depth_posed(self, data: mujoco.MjData) -> np.ndarray:
        pnt, rot = self.camera_pose_world(data)
        np.matmul(self._dir_optical, rot.T, out=self._vec_world)
        mujoco.mj_multiRay(
            self.model,
            data,
            pnt,
            self._vec_world.reshape(-1),
            self._geomgroup,
            1,  # flg_static: static (world) geoms, i.e. the terrain, are seen
            self.torso_body,  # bodyexclude: the camera's own body
            self._geomid,
            self._dist_m,
            None,
            self._dist_m.size,
            self._cutoff_m,
        )
        z = np.where(self._dist_m >= 0.0, self._dist_m * self._cos, np.inf)  # -1 = no hit
        return z.reshape(self.cfg.height_px, self.cfg.width_px)

    def render_batch(self, qpos: np.ndarray, mocap_pos_m: np.ndarray | None = None) -> np.ndarray:
        """As ``DepthRenderer.render_batch``, split over ``nthread`` threads (mj_multiRay releases the GIL)."""
        qpos = np.asarray(qpos, dtype=np.float64)
        if self.nthread == 1 or qpos.ndim != 2 or qpos.shape[0] < 2:
            return super().render_batch(qpos, mocap_pos_m)
        if self._pool is None:
            self._workers = [RaycastDepth(self.model, self.cfg) for _ in range(self.nthread - 1)]
            self._pool = ThreadPoolExecutor(self.nthread - 1, thread_name_prefix="raycast")
        chunks = np.array_split(np.arange(qpos.shape[0]), self.nthread)

        def mocap(c: np.ndarray) -> np.ndarray | None:
            return None if mocap_pos_m is None else np.asarray(mocap_pos_m)[c]

        futures = [
            self._pool.submit(DepthRenderer.render_batch, w, qpos[c], mocap(c))
            for w, c in zip(self._workers, chunks[1:], strict=True)
        ]
        first = DepthRenderer.render_batch(self, qpos[chunks[0]], mocap(chunks[0]))
        return np.concatenate([first, *(f.result() for f in futures)])

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


class GLDepth(DepthRenderer):
    """Depth buffer of the model's head camera through ``mujoco.Renderer`` (offscreen OpenGL).

    The model must carry the camera (``camera_model``). Sites, shadows, reflections and the skybox are
    off; the torso body's geoms are hidden (the same as the ray caster's ``bodyexclude``).
    """

    def __init__(self, model: mujoco.MjModel, cfg: CameraConfig = CameraConfig()) -> None:
        super().__init__(model, cfg)
        self._renderer: mujoco.Renderer | None = None
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cfg.name)
        if cam < 0:
            raise KeyError(f"the model has no camera {cfg.name!r}: build it with services.camera.depth.camera_model()")
        if (
            model.cam_bodyid[cam] != self.torso_body
            or not np.allclose(model.cam_pos[cam], cfg.pos_torso_m)
            or not math.isclose(float(model.cam_fovy[cam]), cfg.fovy_deg)
        ):
            raise ValueError(f"camera {cfg.name!r} of the model does not match {cfg}")
        far_m = model.vis.map.zfar * model.stat.extent
        if far_m <= cfg.max_range_m:
            raise ValueError(f"GL far plane {far_m:.2f} m must lie beyond max_range_m {cfg.max_range_m} m")
        global _GL_FAILURE
        if _GL_FAILURE is not None:  # MuJoCo aborts the process on a second failed GL context: never retry
            raise RuntimeError(_GL_FAILURE)
        try:
            self._renderer = mujoco.Renderer(model, cfg.height_px, cfg.width_px, max_geom=model.ngeom + 64)
        except Exception as e:  # no display / no EGL: say what to do
            backend = getattr(getattr(mujoco, "GLContext", None), "__module__", "none")
            _GL_FAILURE = (
                f"GL depth rendering is unavailable (GL backend {backend}, picked from MUJOCO_GL when mujoco was "
                f"imported; MUJOCO_GL is now {os.environ.get('MUJOCO_GL')!r}): {e}. "
                "Set MUJOCO_GL=egl (or osmesa) before mujoco is imported, or use the 'raycast' renderer."
            )
            raise RuntimeError(_GL_FAILURE) from e
        self._renderer.enable_depth_rendering()
        flags = self._renderer.scene.flags
        for flag in (
            mujoco.mjtRndFlag.mjRND_SHADOW,
            mujoco.mjtRndFlag.mjRND_REFLECTION,
            mujoco.mjtRndFlag.mjRND_SKYBOX,
        ):
            flags[flag] = 0
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        self._option.geomgroup[list(cfg.geom_groups)] = 1
        self._option.sitegroup[:] = 0
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = cam
        self._far_m = far_m
        self._buffer = np.empty((cfg.height_px, cfg.width_px), dtype=np.float32)
        self._hidden = {int(g) for g in np.flatnonzero(model.geom_bodyid == self.torso_body)}

    def _depth_posed(self, data: mujoco.MjData) -> np.ndarray:
        assert self._renderer is not None, "render after close"
        self._renderer.update_scene(data, self._camera, self._option)
        scene = self._renderer.scene
        behind = scene.camera[0].pos - _HIDE_BEHIND_M * np.asarray(scene.camera[0].forward)
        for g in scene.geoms[: scene.ngeom]:  # hide the torso body (the ray caster's bodyexclude):
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid in self._hidden:
                g.pos[:] = behind  # far behind the camera, clipped (transparency is ignored in depth mode)
        z = self._renderer.render(out=self._buffer).astype(np.float64)
        z[z >= 0.999 * self._far_m] = np.inf  # background: nothing drawn
        return z

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def make_renderer(
    kind: RendererKind, model: mujoco.MjModel, cfg: CameraConfig = CameraConfig(), nthread: int = 1
) -> DepthRenderer:
    """A renderer by name: ``raycast`` (the default; ``nthread`` threads for batches) or ``gl`` (one thread)."""
    if kind == "raycast":
        return RaycastDepth(model, cfg, nthread)
    if kind == "gl":
        return GLDepth(model, cfg)
    raise ValueError(f"unknown renderer {kind!r}; known: {', '.join(RENDERERS)}")


def render_batch(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    cfg: CameraConfig = CameraConfig(),
    renderer: RendererKind = "raycast",
    nthread: int = 1,
) -> np.ndarray:
    """Depth images (N, H, W) float32 [m] of N robots at ``qpos`` (N, nq), in-process.

    Builds one renderer (one scratch MjData, one GL context) for the call; a caller that renders every
    step should keep a renderer from ``make_renderer`` and call its ``render_batch`` instead.
    """
    with make_renderer(renderer, model, cfg, nthread) as r:
        return r.render_batch(qpos)


# -- noise -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NoiseConfig:
    """Sensor noise applied to clean depth images (all off by default)."""

    gaussian_std_m: float = 0.0
    """standard deviation of additive Gaussian noise per pixel [m]; 0 = off"""
    dropout_fraction: float = 0.0
    """fraction of pixels lost per image [-], drawn independently per pixel; 0 = off"""
    dropout_value: Literal["max_range", "zero"] = "max_range"
    """what a lost pixel reads: the max range (as "no hit") or 0 (an invalid-pixel marker)"""
    blur_kernel_px: int = 0
    """Gaussian blur kernel size [px], odd; 0 or 1 = off"""
    blur_sigma_px: float = 0.0
    """Gaussian blur sigma [px]; 0 = OpenCV's default for the kernel size"""
    seed: int = 0
    """seed of the noise generator: the same seed gives the same noise sequence"""

    def __post_init__(self) -> None:
        if self.gaussian_std_m < 0.0:
            raise ValueError(f"gaussian_std_m must be >= 0, got {self.gaussian_std_m}")
        if not 0.0 <= self.dropout_fraction <= 1.0:
            raise ValueError(f"dropout_fraction must be in [0, 1], got {self.dropout_fraction}")
        if self.dropout_value not in ("max_range", "zero"):
            raise ValueError(f"dropout_value must be 'max_range' or 'zero', got {self.dropout_value!r}")
        if self.blur_kernel_px < 0 or (self.blur_kernel_px > 1 and self.blur_kernel_px % 2 == 0):
            raise ValueError(f"blur_kernel_px must be 0, 1 or odd, got {self.blur_kernel_px}")
        if self.blur_sigma_px < 0.0:
            raise ValueError(f"blur_sigma_px must be >= 0, got {self.blur_sigma_px}")

    @property
    def enabled(self) -> bool:
        return self.gaussian_std_m > 0.0 or self.dropout_fraction > 0.0 or self.blur_kernel_px > 1


STUDENT_NOISE = NoiseConfig(gaussian_std_m=0.01, dropout_fraction=0.01, blur_kernel_px=3)
"""the noise the depth-image student is trained, evaluated and run with (blur 3 px, 1 cm, 1 % dropouts)"""
NOISE_PRESETS: dict[str, NoiseConfig] = {"off": NoiseConfig(), "student": STUDENT_NOISE}
"""named noise settings (``python -m services.camera --noise NAME``): one source for every consumer"""


class DepthNoise:
    """Blur, then additive Gaussian noise (clipped to the range), then dropouts; seeded, stateful.

    ``noise(depth)`` takes (H, W) or (N, H, W) float32 [m] and returns a new array; with the default
    ``NoiseConfig`` it returns an unchanged copy.
    """

    def __init__(self, cfg: NoiseConfig = NoiseConfig(), camera: CameraConfig = CameraConfig()) -> None:
        self.cfg = cfg
        self.camera = camera
        self.rng = np.random.default_rng(cfg.seed)

    def __call__(self, depth_m: np.ndarray) -> np.ndarray:
        out = np.array(depth_m, dtype=np.float32, copy=True)
        if not self.cfg.enabled:
            return out
        images = out.reshape(-1, *out.shape[-2:])  # view: (N, H, W)
        c = self.cfg
        if c.blur_kernel_px > 1:
            k = (c.blur_kernel_px, c.blur_kernel_px)
            for img in images:
                img[:] = cv2.GaussianBlur(img, k, c.blur_sigma_px, borderType=cv2.BORDER_REPLICATE)
        if c.gaussian_std_m > 0.0:
            images += self.rng.normal(0.0, c.gaussian_std_m, images.shape).astype(np.float32)
            np.clip(images, self.camera.min_range_m, self.camera.max_range_m, out=images)
        if c.dropout_fraction > 0.0:
            lost = self.rng.random(images.shape) < c.dropout_fraction
            images[lost] = self.camera.max_range_m if c.dropout_value == "max_range" else 0.0
        return out
