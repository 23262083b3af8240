"""``python -m services.camera [--hz 10] [--renderer raycast|gl] [--width 64 --height 64] [noise flags]``."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless GL for --renderer gl

import argparse
import sys
from collections.abc import Sequence

from services.bus.lifecycle import add_log_level, configure_logging
from services.camera.depth import RENDERERS, CameraConfig, NoiseConfig
from services.camera.node import CameraServiceConfig, main


def parse(argv: Sequence[str] | None = None) -> CameraServiceConfig:
    """The service's settings from its command line (logging is configured here too)."""
    d, dc, dn = CameraServiceConfig(), CameraConfig(), NoiseConfig()
    p = argparse.ArgumentParser(prog="python -m services.camera", description=__doc__)
    p.add_argument("--hz", type=float, default=d.hz, help="frame rate [Hz] of wall time")
    p.add_argument("--renderer", choices=RENDERERS, default=d.renderer, help="depth renderer")
    p.add_argument("--width", type=int, default=dc.width_px, help="image width [px]")
    p.add_argument("--height", type=int, default=dc.height_px, help="image height [px]")
    p.add_argument("--fovy-deg", type=float, default=dc.fovy_deg, help="vertical field of view [deg]")
    p.add_argument("--scene", default=d.scene, help="scene of the camera's copy of the world")
    p.add_argument("--stale-after-s", type=float, default=d.stale_after_s, help="body state older than this = sim lost")
    p.add_argument("--noise-std-m", type=float, default=dn.gaussian_std_m, help="Gaussian noise std [m]")
    p.add_argument("--dropout", type=float, default=dn.dropout_fraction, help="fraction of pixels dropped")
    p.add_argument("--blur-px", type=int, default=dn.blur_kernel_px, help="Gaussian blur kernel [px], odd")
    p.add_argument("--seed", type=int, default=dn.seed, help="noise seed")
    p.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    add_log_level(p)
    a = p.parse_args(argv)
    configure_logging(a.log_level)
    try:
        return CameraServiceConfig(
            hz=a.hz,
            renderer=a.renderer,
            camera=CameraConfig(width_px=a.width, height_px=a.height, fovy_deg=a.fovy_deg),
            noise=NoiseConfig(
                gaussian_std_m=a.noise_std_m, dropout_fraction=a.dropout, blur_kernel_px=a.blur_px, seed=a.seed
            ),
            scene=a.scene,
            stale_after_s=a.stale_after_s,
            max_frames=a.max_frames,
        )
    except ValueError as e:
        p.error(str(e))
        raise  # unreachable: p.error exits


if __name__ == "__main__":
    sys.exit(main(parse()))
