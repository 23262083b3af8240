"""Headless video of a trajectory, rendered with MuJoCo's offscreen GL: one tracking camera and one mp4 writer
for ``cns walk --video`` (qpos per tick, ``render_video``) and ``cns render`` (a recording, ``services.tools.render``).

Works on a CPU-only machine with ``MUJOCO_GL=egl`` (Mesa) or ``MUJOCO_GL=osmesa``. Shadows and multisampling are
off: with software GL they cost most of a frame (640 × 480 on a task course, measured here on a busy 2-core machine:
2–3 frames/s with shadows, 2 without shadows but with 4× multisampling, 4 with neither; 11–15 on a quieter one).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import mujoco
import numpy as np
from tqdm import tqdm

from services.constants import CPG_DT_S

PROGRESS_LINES = 10
"""off a terminal (``make demo`` in a log, CI): this many plain progress lines instead of a bar"""


@dataclass(frozen=True)
class TrackingCamera:
    """A free camera that looks at the torso's xy from a fixed direction (MuJoCo ``MjvCamera`` angles)."""

    distance_m: float = 0.9
    """distance from the point it looks at [m]"""
    azimuth_deg: float = -135.0
    """direction it looks along [deg], about world z from +x (-135: towards -x, -y, from ahead on the left)"""
    elevation_deg: float = -25.0
    """[deg], negative: looking down"""
    lookat_z_m: float = 0.05
    """height of the point it looks at [m] (world z)"""


WALK_CAMERA = TrackingCamera()
"""``cns walk --video``: close, from ahead on the left (the robot walks towards the viewer)"""
MACRO_BLOCK_PX = 8
"""frame width and height are multiples of this (libx264's macro blocks; imageio would rescale otherwise)"""


class GLUnavailable(RuntimeError):
    """MuJoCo could not open an offscreen GL context with the chosen backend (one line)."""


def frame_stride_ticks(fps: float) -> int:
    """Sim ticks between two frames for a wanted frame rate [Hz] (at least 1); the video's rate is
    ``video_fps(stride)``, the nearest one that samples whole ticks."""
    return max(1, round(1.0 / (fps * CPG_DT_S)))


def video_fps(stride_ticks: int) -> int:
    """Frame rate [Hz] of a video with a frame every ``stride_ticks`` sim ticks, so it plays in sim time."""
    return max(1, round(1.0 / (stride_ticks * CPG_DT_S)))


class TrackingVideo:
    """An mp4 of a MuJoCo model seen by a free camera that follows the torso; frames go in as posed ``MjData``.

    ``decorate`` (optional) draws on each RGB frame (H, W, 3) uint8 in place before it is written.
    The writer is imageio's ffmpeg (libx264), the frame rate ``fps`` [Hz].
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        out: str | Path,
        fps: int,
        width: int = 640,
        height: int = 480,
        decorate: Callable[[np.ndarray], None] | None = None,
        camera: TrackingCamera = WALK_CAMERA,
    ) -> None:
        if width % MACRO_BLOCK_PX or height % MACRO_BLOCK_PX or width < 16 or height < 16:
            raise ValueError(f"video size must be multiples of {MACRO_BLOCK_PX} px, >= 16, got {width} x {height}")
        os.environ.setdefault("MUJOCO_GL", "egl")
        import imageio.v2 as imageio  # deferred: pulls ffmpeg only when a video is asked for

        self.out = Path(out)
        self.out.parent.mkdir(parents=True, exist_ok=True)
        self.model = model
        g = model.vis.global_
        g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
        model.vis.quality.offsamples = 0  # no multisampling (module docstring); the model's visual settings only
        self.view = camera
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = camera.distance_m
        self.camera.azimuth, self.camera.elevation = camera.azimuth_deg, camera.elevation_deg
        self.decorate = decorate
        self.frames = 0
        try:  # before the writer: no empty file is left behind
            self._renderer = mujoco.Renderer(model, height, width)
        except Exception as e:  # by backend: ImportError, RuntimeError or mujoco.FatalError
            first = (str(e).splitlines() or [type(e).__name__])[0]
            backend = os.environ.get("MUJOCO_GL", "")
            raise GLUnavailable(f"no offscreen GL with MUJOCO_GL={backend} ({type(e).__name__}: {first})") from e
        self._writer = imageio.get_writer(
            self.out, fps=fps, codec="libx264", quality=7, macro_block_size=MACRO_BLOCK_PX
        )

    def add(self, data: mujoco.MjData, torso_xy_m: np.ndarray) -> np.ndarray:
        """Render ``data`` (kinematics done) with the camera on ``torso_xy_m`` (2,) world [m]; write; the frame."""
        self.camera.lookat[:] = [float(torso_xy_m[0]), float(torso_xy_m[1]), self.view.lookat_z_m]
        self._renderer.update_scene(data, self.camera)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0  # module docstring: software GL
        rgb = self._renderer.render()
        if self.decorate is not None:
            self.decorate(rgb)
        self._writer.append_data(rgb)
        self.frames += 1
        return rgb

    def close(self) -> None:
        self._writer.close()
        self._renderer.close()

    def __enter__(self) -> TrackingVideo:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def render_video(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    out: str | Path,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    progress: bool = True,
) -> Path:
    """Render qpos (ticks, nq), sampled at 1 / CPG_DT_S, to an mp4 with a camera following the torso."""
    data = mujoco.MjData(model)
    stride = frame_stride_ticks(fps)
    ticks = range(0, len(qpos), stride)
    with TrackingVideo(model, out, video_fps(stride), width, height) as video:
        for k in progress_ticks(ticks, "video", video.out, progress):
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            video.add(data, data.qpos[:2])
    return video.out


def progress_ticks(ticks: range, what: str, out: Path, shown: bool) -> Iterable[int]:
    """The ticks to render, with a tqdm bar on a terminal and ``PROGRESS_LINES`` lines on stderr elsewhere."""
    if not shown:
        return ticks
    if sys.stderr.isatty():
        return tqdm(ticks, desc=what, unit="frame")
    return _lines(ticks, what, out)


def _lines(ticks: range, what: str, out: Path) -> Iterator[int]:
    n = len(ticks)
    print(f"{what}: rendering {n} frames to {out}", file=sys.stderr, flush=True)
    step = max(1, -(-n // PROGRESS_LINES))
    for i, k in enumerate(ticks, 1):
        yield k
        if i % step == 0 or i == n:
            print(f"{what}: {i}/{n} frames ({100 * i // n} %)", file=sys.stderr, flush=True)
