"""Headless video of a recorded trajectory (qpos per tick), rendered with MuJoCo's offscreen GL.

Works on a CPU-only machine with ``MUJOCO_GL=egl`` (Mesa) or ``MUJOCO_GL=osmesa``.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path

import mujoco
import numpy as np
from tqdm import tqdm

from services.constants import CPG_DT_S

PROGRESS_LINES = 10
"""off a terminal (``make demo`` in a log, CI): this many plain progress lines instead of a bar"""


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
    os.environ.setdefault("MUJOCO_GL", "egl")
    import imageio.v2 as imageio  # deferred: pulls ffmpeg only when a video is asked for

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    data = mujoco.MjData(model)
    stride = max(1, round(1.0 / (fps * CPG_DT_S)))
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = 0.9, -135.0, -25.0
    with (
        mujoco.Renderer(model, height, width) as renderer,
        imageio.get_writer(
            out, fps=round(1.0 / (stride * CPG_DT_S)), codec="libx264", quality=7, macro_block_size=8
        ) as writer,
    ):
        for k in _progress(range(0, len(qpos), stride), out, progress):
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            cam.lookat[:] = [data.qpos[0], data.qpos[1], 0.05]
            renderer.update_scene(data, cam)
            writer.append_data(renderer.render())  # type: ignore[attr-defined]  # imageio types the base class
    return out


def _progress(ticks: range, out: Path, shown: bool) -> Iterable[int]:
    """The ticks to render, with a tqdm bar on a terminal and ``PROGRESS_LINES`` lines on stderr elsewhere."""
    if not shown:
        return ticks
    if sys.stderr.isatty():
        return tqdm(ticks, desc="video", unit="frame")
    return _lines(ticks, out)


def _lines(ticks: range, out: Path) -> Iterator[int]:
    n = len(ticks)
    print(f"video: rendering {n} frames to {out}", file=sys.stderr, flush=True)
    step = max(1, -(-n // PROGRESS_LINES))
    for i, k in enumerate(ticks, 1):
        yield k
        if i % step == 0 or i == n:
            print(f"video: {i}/{n} frames ({100 * i // n} %)", file=sys.stderr, flush=True)
