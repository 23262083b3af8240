"""The teacher's privileged senses of the terrain (Methods §3.4): height samples and roof clearances on a grid
around each robot, in its yaw frame, by ray casting against the terrain's geom groups."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from services.sim.terrain import CEILING_GROUP, TERRAIN_GROUP


@dataclass(frozen=True)
class HeightScanConfig:
    """The grid of the height samples around the robot, in its yaw frame (x along its heading, y to its left)."""

    nx: int = 11
    """samples along the heading"""
    ny: int = 11
    """samples across the heading"""
    spacing_m: float = 0.06
    """grid spacing [m]: the grid spans 0.60 x 0.60 m"""
    center_ahead_m: float = 0.10
    """grid centre ahead of the torso centre [m]: x from -0.20 to +0.40 m, y from -0.30 to +0.30 m"""
    ray_height_m: float = 1000.0
    """the rays start this far above (ground scan) or below (ceiling scan) the torso [m]: nearly parallel rays"""
    ground_clip_m: tuple[float, float] = (-1.0, 1.0)
    """ground heights relative to the torso are clipped to this range [m]; no hit reads the lower end"""
    ceiling_max_m: float = 1.0
    """ceiling clearance above the torso is clipped to [0, this] [m]; no roof reads this value"""

    def __post_init__(self) -> None:
        if self.nx < 1 or self.ny < 1 or not self.spacing_m > 0.0 or not self.ray_height_m > 10.0:
            raise ValueError(f"bad height scan grid {self}")

    def points_yaw_frame(self) -> np.ndarray:
        """(ny, nx, 2) sample positions [m], yaw frame: row i runs along y (rightmost first), column j along x
        (rearmost first)."""
        x = self.center_ahead_m + (np.arange(self.nx) - 0.5 * (self.nx - 1)) * self.spacing_m
        y = (np.arange(self.ny) - 0.5 * (self.ny - 1)) * self.spacing_m
        xx, yy = np.meshgrid(x, y)
        return np.stack([xx, yy], axis=-1)


class HeightScanner:
    """Height samples (ground) and roof clearances (ceiling) around N robots, by ray casting.

    Ground: for each sample point, the height of the terrain (geom group ``TERRAIN_GROUP``) straight below it,
    minus the torso height: ``heights(xyz, yaw)[n, i, j]`` = z_terrain - z_torso [m] (about -0.062 m on flat
    ground at the home stance; more negative over a pit; positive on a wall). Relative values make the input
    independent of where the course is. Ceiling: ``ceiling(xyz, yaw)[n, i, j]`` = z_roof_underside - z_torso [m]
    of ``CEILING_GROUP`` geoms straight above the point, ``ceiling_max_m`` where there is none.

    One ``mujoco.mj_multiRay`` call per robot and scan (a C loop over the 121 rays); the rays fan out from a
    point ``ray_height_m`` above (below) the torso through the sample points at torso height, so they are
    parallel to within 0.5 mrad: a hit 1 m below the torso lies at most 0.5 mm from the vertical through its
    sample point. Only static world geoms of the one group are tested, so neither the robot's legs nor its
    torso ever shadow the terrain. The scanner keeps its own ``MjData`` (static geoms do not move): it needs only
    the torso poses, not the robots' states.
    """

    def __init__(self, model: mujoco.MjModel, cfg: HeightScanConfig = HeightScanConfig()) -> None:
        self.model = model
        self.cfg = cfg
        self.data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, self.data)  # world geom poses
        self._points = cfg.points_yaw_frame().reshape(-1, 2)  # (R, 2)
        self._n = self._points.shape[0]
        self._ground_group = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        self._ground_group[TERRAIN_GROUP] = 1
        self._ceiling_group = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        self._ceiling_group[CEILING_GROUP] = 1
        self._geomid = np.empty(self._n, dtype=np.int32)
        self._dist = np.empty(self._n)
        self._vec = np.empty((self._n, 3))

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx) of one robot's scan."""
        return (self.cfg.ny, self.cfg.nx)

    def _world_points(self, xyz: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        px, py = self._points[None, :, 0], self._points[None, :, 1]
        return np.stack([xyz[:, :1] + c * px - s * py, xyz[:, 1:2] + s * px + c * py], axis=-1)  # (N, R, 2)

    def _cast(self, xyz: np.ndarray, yaw: np.ndarray, up: bool) -> np.ndarray:
        """Signed vertical distance (N, R) from torso height to the hit (nan: no hit)."""
        xyz = np.atleast_2d(np.asarray(xyz, dtype=np.float64))
        yaw = np.broadcast_to(np.asarray(yaw, dtype=np.float64), (xyz.shape[0],))
        pts = self._world_points(xyz, yaw)
        out = np.empty((xyz.shape[0], self._n))
        h = self.cfg.ray_height_m
        sign = -1.0 if up else 1.0  # origin above (ground scan) or below (ceiling scan) the torso
        group = self._ceiling_group if up else self._ground_group
        for n in range(xyz.shape[0]):
            origin = np.array([xyz[n, 0], xyz[n, 1], xyz[n, 2] + sign * h])
            self._vec[:, 0] = pts[n, :, 0] - origin[0]
            self._vec[:, 1] = pts[n, :, 1] - origin[1]
            self._vec[:, 2] = -sign * h
            self._vec /= np.linalg.norm(self._vec, axis=1, keepdims=True)
            mujoco.mj_multiRay(
                self.model,
                self.data,
                origin,
                self._vec.reshape(-1),
                group,
                1,  # flg_static: world geoms are static
                -1,  # bodyexclude: none (the group mask already leaves the robot out)
                self._geomid,
                self._dist,
                None,
                self._n,
                h + 100.0,
            )
            hit_z = origin[2] + self._dist * self._vec[:, 2]
            out[n] = np.where(self._dist >= 0.0, hit_z - xyz[n, 2], np.nan)
        return out

    def heights(self, xyz: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """Ground height minus torso height [m], (N, ny, nx), for torso positions (N, 3) and yaws (N,) [rad]."""
        lo, hi = self.cfg.ground_clip_m
        z = self._cast(xyz, yaw, up=False)
        return np.clip(np.nan_to_num(z, nan=lo), lo, hi).reshape(-1, *self.shape)

    def ceiling(self, xyz: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """Roof clearance above the torso [m], (N, ny, nx); ``ceiling_max_m`` where there is no roof."""
        top = self.cfg.ceiling_max_m
        z = self._cast(xyz, yaw, up=True)
        return np.clip(np.nan_to_num(z, nan=top), 0.0, top).reshape(-1, *self.shape)
