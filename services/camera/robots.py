"""The head depth cameras of N robots of one in-process model, rendered when the high level decides.

``RobotCameras`` renders, for the robots asked (a mask), each robot alone in the model's world at its own qpos
with the two marker posts at its own episode's targets (``services.sim.markers``): robots that share a lane of
the curriculum arena never see each other nor each other's targets. The images go through the camera
service's noise (``DepthNoise``: one noise model for the bus and in process). The renderer's model is the
course plus the markers (``camera_scene_model``), compiled apart from the physics model, whose qpos it takes
as they are (markers and cameras add no joints): the physics in process stays the model it was.
"""

from __future__ import annotations

import mujoco
import numpy as np

from services.camera.depth import (
    CameraConfig,
    DepthNoise,
    NoiseConfig,
    RendererKind,
    camera_model,
    make_renderer,
)
from services.sim.markers import SurfaceProbe, add_target_markers, marker_mocap_ids
from services.sim.terrain import Terrain, build_spec

DEFAULT_CAMERA = CameraConfig()
"""the head camera of the bus's camera service (``CameraConfig`` defaults)"""
NO_NOISE = NoiseConfig()
"""clean images (``NoiseConfig`` defaults: every noise off)"""


def camera_scene_model(terrain: Terrain, cfg: CameraConfig = DEFAULT_CAMERA) -> mujoco.MjModel:
    """The course with the two target markers (parked) and the head camera, compiled for rendering."""
    spec = build_spec(terrain)
    add_target_markers(spec)
    return camera_model(cfg=cfg, spec=spec)


class RobotCameras:
    """Depth images (N, H, W) float32 [m] of N robots at qpos (N, nq) with their targets (N, 2, 2); see the module
    docstring. ``renderer`` "raycast" (no GL, the default; ``nthread`` threads) or "gl"."""

    def __init__(
        self,
        model: mujoco.MjModel,
        cfg: CameraConfig = DEFAULT_CAMERA,
        noise: NoiseConfig = NO_NOISE,
        renderer: RendererKind = "raycast",
        nthread: int = 1,
    ) -> None:
        """``model``: a scene with the target markers (``camera_scene_model``)."""
        self.model = model
        self.cfg = cfg
        self.renderer = make_renderer(renderer, model, cfg, nthread)
        self.noise = DepthNoise(noise, cfg)
        self._marker_ids = marker_mocap_ids(model)
        self._probe = SurfaceProbe(model)
        self._mocap_home = mujoco.MjData(model).mocap_pos.copy()  # (nmocap, 3) of any other mocap body

    @classmethod
    def for_terrain(
        cls,
        terrain: Terrain,
        cfg: CameraConfig = DEFAULT_CAMERA,
        noise: NoiseConfig = NO_NOISE,
        renderer: RendererKind = "raycast",
        nthread: int = 1,
    ) -> RobotCameras:
        """Cameras over a course (or an arena's merged lanes, ``tasks.Arena.terrain``)."""
        return cls(camera_scene_model(terrain, cfg), cfg, noise, renderer, nthread)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of one image [px]."""
        return (self.cfg.height_px, self.cfg.width_px)

    def render(self, qpos: np.ndarray, targets_m: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """(N, H, W) float32 depth [m] of the robots at ``qpos`` (N, nq) whose targets are ``targets_m`` (N, 2, 2)
        world xy, noise applied; rows of robots not in ``mask`` (N,) bool (None: all) are NaN, and cost nothing."""
        q = np.atleast_2d(np.asarray(qpos, dtype=np.float64))
        n = q.shape[0]
        t = np.asarray(targets_m, dtype=np.float64).reshape(n, 2, 2)
        on = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if on.shape != (n,):
            raise ValueError(f"mask must have shape ({n},), got {on.shape}")
        out = np.full((n, *self.shape), np.nan, dtype=np.float32)
        if not on.any():
            return out
        mocap = np.repeat(self._mocap_home[None], int(on.sum()), axis=0)
        mocap[:, self._marker_ids] = self._probe.marker_positions(t[on])
        out[on] = self.noise(self.renderer.render_batch(q[on], mocap))
        return out

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> RobotCameras:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
