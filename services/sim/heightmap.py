"""User terrains: a grayscale PNG or a .npy height map turned into a ``terrain.Terrain``
(``user_terrain``; ``cns walk --terrain FILE``, ``cns terrain preview --terrain FILE``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from services.sim.terrain import ENV_RUNOUT_M, FLOOR_Z_M, Box, HeightField, Terrain, ground_slabs

USER_MAX_SIDE_PX = 2048
"""largest height map side [px] accepted by ``user_terrain``"""
USER_MAP_X0_M = 0.5
"""world x where a user height map begins [m]; the robot starts on flat ground before it"""


def _read_height_map(path: Path) -> np.ndarray:
    """The map as float64 (rows, cols): PNG pixels scaled to [0, 1] by the bit depth, .npy values as they are."""
    suffix = path.suffix.lower()
    if suffix not in (".png", ".npy"):
        raise ValueError(f"height map {path}: expected a grayscale .png or a .npy array, got {suffix or 'no suffix'!r}")
    if not path.is_file():
        raise ValueError(f"height map {path}: no such file")
    if suffix == ".npy":
        try:
            a = np.load(path, allow_pickle=False)
        except Exception as e:
            raise ValueError(f"height map {path}: not a readable .npy array ({type(e).__name__})") from None
        if not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.complexfloating):
            raise ValueError(f"height map {path}: array of {a.dtype}, expected real numbers")
        a = a.astype(np.float64)
    else:
        import cv2

        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ValueError(f"height map {path}: not a readable PNG image")
        if img.ndim == 3:
            raise ValueError(f"height map {path}: image has {img.shape[2]} channels, expected a grayscale PNG")
        if img.dtype not in (np.uint8, np.uint16):
            raise ValueError(f"height map {path}: {img.dtype} pixels, expected 8 or 16 bit grayscale")
        a = img.astype(np.float64) / float(np.iinfo(img.dtype).max)  # type: ignore[type-var]  # uint8/16: checked
    if a.ndim != 2:
        raise ValueError(f"height map {path}: array of shape {a.shape}, expected 2-D (rows, cols)")
    if min(a.shape) < 2 or max(a.shape) > USER_MAX_SIDE_PX:
        raise ValueError(f"height map {path}: {a.shape[0]} x {a.shape[1]} px, expected 2..{USER_MAX_SIDE_PX} per side")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"height map {path}: contains NaN or infinite values")
    return a


def user_terrain(path: str | Path, scale_xy_m: float, scale_z_m: float) -> Terrain:
    """A terrain from a height map: a grayscale PNG (8 or 16 bit) or a 2-D .npy array.

    - ``scale_xy_m``: horizontal size of one pixel [m/px];
    - ``scale_z_m``: vertical scale [m]: height = pixel / max pixel value (255 or 65535) x scale for a PNG,
      height = value x scale for a .npy array;
    - layout: a top view with image columns along world +x (the robot walks left to right) and the image's top
      row at the largest y; the map begins at x = ``USER_MAP_X0_M`` after flat start ground, and flat ground
      follows it; the map is shifted vertically so that the median of its first three columns is at z = 0
      (the robot walks onto it without a step); the exit ground is at the median of its last three columns.

    Any problem with the file or the scales raises ``ValueError`` with a one-line message.
    """
    path = Path(path)
    if not (np.isfinite(scale_xy_m) and scale_xy_m > 0.0) or not (np.isfinite(scale_z_m) and scale_z_m > 0.0):
        raise ValueError(f"height map {path}: scales must be positive, got xy {scale_xy_m} m/px, z {scale_z_m} m")
    a = _read_height_map(path) * scale_z_m
    z = a[::-1, :]  # image row 0 is the top of the map (+y); MuJoCo's hfield row 0 is at -y
    z = z - float(np.median(z[:, :3]))
    rows, cols = z.shape
    lx, ly = (cols - 1) * scale_xy_m, (rows - 1) * scale_xy_m
    if lx > 200.0 or ly > 200.0:
        raise ValueError(f"height map {path}: {lx:.0f} x {ly:.0f} m is too large (at most 200 m per side)")
    x0 = USER_MAP_X0_M
    hw = 0.5 * ly
    exit_z = float(np.median(z[:, -3:]))
    field_ = HeightField("user", (x0 + 0.5 * lx, 0.0), (0.5 * lx, hw), z, base_depth_m=max(0.1, float(np.ptp(z))))
    x_end = x0 + lx
    half_w = max(hw, 0.5)
    exit_box = Box(
        "exit",
        (x_end + 0.5 * ENV_RUNOUT_M, 0.0, 0.5 * (exit_z + FLOOR_Z_M)),
        (0.5 * ENV_RUNOUT_M, half_w, 0.5 * (exit_z - FLOOR_Z_M)),
        role="ground",
    )
    return Terrain(
        "user",
        f"{path.name}: {cols} x {rows} px at {scale_xy_m} m/px ({lx:.2f} x {ly:.2f} m), heights "
        f"{float(z.min()):+.3f}..{float(z.max()):+.3f} m",
        (*ground_slabs((-1.0, x0), half_width_m=half_w), exit_box),
        (field_,),
        obstacle_x_m=(x0, x_end),
        extent_x_m=(-1.0, x_end + ENV_RUNOUT_M),
        extent_y_m=(-half_w, half_w),
        target_half_width_m=min(0.2, 0.5 * hw),
    )
