"""``python -m services.camera [--hz 10] [--renderer raycast|gl] [--width 64 --height 64] [--noise off|student]
[noise flags]``: ``--noise`` picks a preset of ``NOISE_PRESETS`` (student: the noise the student is trained with),
the single noise flags override its values."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless GL for --renderer gl

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace

from services.bus.lifecycle import add_log_level, configure_logging
from services.camera.depth import NOISE_PRESETS, RENDERERS, CameraConfig
from services.camera.node import CameraServiceConfig, main


def parse(argv: Sequence[str] | None = None) -> CameraServiceConfig:
    """The service's settings from its command line (logging is configured here too)."""
    d, dc = CameraServiceConfig(), CameraConfig()
    p = argparse.ArgumentParser(prog="python -m services.camera", description=__doc__)
    p.add_argument("--hz", type=float, default=d.hz, help="frame rate [Hz] of wall time")
    p.add_argument("--renderer", choices=RENDERERS, default=d.renderer, help="depth renderer")
    p.add_argument("--width", type=int, default=dc.width_px, help="image width [px]")
    p.add_argument("--height", type=int, default=dc.height_px, help="image height [px]")
    p.add_argument("--fovy-deg", type=float, default=dc.fovy_deg, help="vertical field of view [deg]")
    p.add_argument("--scene", default=d.scene, help="scene of the camera's copy of the world")
    p.add_argument("--stale-after-s", type=float, default=d.stale_after_s, help="body state older than this = sim lost")
    p.add_argument("--noise", choices=NOISE_PRESETS, default="off", help="noise preset (student: the student's)")
    p.add_argument("--noise-std-m", type=float, default=None, help="Gaussian noise std [m] (default: the preset's)")
    p.add_argument("--dropout", type=float, default=None, help="fraction of pixels dropped (default: the preset's)")
    p.add_argument("--blur-px", type=int, default=None, help="Gaussian blur kernel [px], odd (default: the preset's)")
    p.add_argument("--seed", type=int, default=None, help="noise seed (default: the preset's)")
    p.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    add_log_level(p)
    a = p.parse_args(argv)
    configure_logging(a.log_level)
    overrides = dict(gaussian_std_m=a.noise_std_m, dropout_fraction=a.dropout, blur_kernel_px=a.blur_px, seed=a.seed)
    try:
        return CameraServiceConfig(
            hz=a.hz,
            renderer=a.renderer,
            camera=CameraConfig(width_px=a.width, height_px=a.height, fovy_deg=a.fovy_deg),
            noise=replace(NOISE_PRESETS[a.noise], **{k: v for k, v in overrides.items() if v is not None}),
            scene=a.scene,
            stale_after_s=a.stale_after_s,
            max_frames=a.max_frames,
        )
    except ValueError as e:
        p.error(str(e))
        raise  # unreachable: p.error exits


if __name__ == "__main__":
    sys.exit(main(parse()))
