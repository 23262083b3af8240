"""What one episode measured, in one place for ``cns walk``, ``cns eval tasks`` and ``cns up --json``.

Measured in each robot's initial frame: ``distance_m`` straight-line from the start, ``forward_m`` along the
initial heading, ``lateral_m`` to its left, ``heading_change_deg`` the unwrapped yaw change. A fall:

- on a task course, what ``targets.episode_outcome`` says (tipped over or in a pit); the episode ends at
  success, a fall or time-out, so a fall after the success does not count (docs/terrain.md);
- off a course, ``falls.FallDetector`` (tilted over 60°, or lying on its belly for 0.5 s);
- with ``ends=False`` (``cns up``: the sim plays on after the goal, where a high level rests the robot,
  docs/high.md "Rest at the goal") every sample counts, by ``falls.FallDetector`` and on a course also by
  ``targets.fallen``: walking on past the target and off the course (the CPG alone) reports a success and a fall.

Success (on a course only): within ``targets.SUCCESS_RADIUS_M`` of the final target before the episode's
time (``targets.EPISODE_S``); ``time_to_goal_s`` is when, counted from the episode's first sample. With
several robots the numbers are means, ``fell`` is true if any robot fell and ``fall_rate`` says how many did.
"""

from __future__ import annotations

import numpy as np

from services.runtime.falls import FallDetector
from services.runtime.observations import quat_to_rpy, up_z
from services.sim.targets import EPISODE_S, episode_outcome, fallen


def yaw_rad(quat_wxyz: np.ndarray) -> np.ndarray:
    """(N,) yaw [rad] (ZYX convention) of torso orientations (N, 4) given as w, x, y, z."""
    return quat_to_rpy(np.atleast_2d(np.asarray(quat_wxyz, dtype=float)))[:, 2]


def rate(flags: np.ndarray) -> float:
    """Mean of per-robot flags or fractions (success rate, fall rate) [-], rounded to 4 places."""
    return round(float(np.asarray(flags).mean()), 4)


def mean_time_to_goal_s(goal_s: np.ndarray, digits: int = 3) -> float | None:
    """Mean time to goal [s] over the robots that reached it (NaN: did not), rounded to ``digits`` places; None
    if none did."""
    goal_s = np.asarray(goal_s, dtype=float)
    reached = goal_s[~np.isnan(goal_s)]
    return round(float(reached.mean()), digits) if reached.size else None


class Episode:
    """The measurements of N robots from their torso poses, sampled over one episode (``update`` per sample)."""

    def __init__(
        self,
        time_s: float,
        torso_xyz_m: np.ndarray,
        torso_quat_wxyz: np.ndarray,
        targets_m: np.ndarray | None = None,
        episode_s: float = EPISODE_S,
        ends: bool = True,
    ) -> None:
        """Start at the first sample; ``targets_m``: the course's (2, 2) intermediate and final target, world xy
        [m] (``TaskScene.targets_m``), or None off a course; ``ends``: the episode ends at success or a fall
        (see the module docstring)."""
        xyz = np.atleast_2d(np.asarray(torso_xyz_m, dtype=float))
        self.n = xyz.shape[0]
        self.targets_m = None if targets_m is None else np.asarray(targets_m, dtype=float)
        self.episode_s = episode_s
        self.ends = ends
        self.t0_s = float(time_s)
        self.time_s = float(time_s)
        self.xy0_m = xyz[:, :2].copy()
        self.yaw0_rad = yaw_rad(torso_quat_wxyz)
        self.xy_m = self.xy0_m.copy()
        self._yaw_prev = self.yaw0_rad.copy()
        self.heading_change_rad = np.zeros(self.n)
        """unwrapped yaw change since the start [rad]"""
        self.fell = np.zeros(self.n, dtype=bool)
        self.goal_s = np.full(self.n, np.nan)
        """time from the first sample to the success [s]; NaN: not (yet) reached"""
        self._falls = FallDetector(self.n)

    @property
    def distance_m(self) -> np.ndarray:
        """(N,) straight-line distance from the start [m]"""
        d = self.xy_m - self.xy0_m
        return np.hypot(d[:, 0], d[:, 1])

    @property
    def elapsed_s(self) -> float:
        """time since the first sample [s]"""
        return self.time_s - self.t0_s

    @property
    def over(self) -> np.ndarray:
        """(N,) success or a fall so far (on a course with ``ends``: the episode is over)"""
        return ~np.isnan(self.goal_s) | self.fell

    def update(
        self,
        time_s: float,
        torso_xyz_m: np.ndarray,
        torso_quat_wxyz: np.ndarray,
        fell_now: np.ndarray | None = None,
    ) -> None:
        """Take one sample; ``fell_now``: the caller's own (N,) ``FallDetector`` flags (default: this
        episode's, which needs samples closer than ``falls.LYING_S``)."""
        xyz = np.atleast_2d(np.asarray(torso_xyz_m, dtype=float))
        quat = np.atleast_2d(np.asarray(torso_quat_wxyz, dtype=float))
        self.time_s = float(time_s)
        self.xy_m = xyz[:, :2].copy()
        yaw = yaw_rad(quat)
        self.heading_change_rad += (yaw - self._yaw_prev + np.pi) % (2 * np.pi) - np.pi
        self._yaw_prev = yaw
        if self.targets_m is None or not self.ends:
            self.fell |= fell_now if fell_now is not None else self._falls.update(time_s, up_z(quat), xyz[:, 2])
        if self.targets_m is None:
            return
        out = episode_outcome(self.elapsed_s, self.xy0_m, xyz, quat, self.targets_m, episode_s=self.episode_s)
        running = np.isnan(self.goal_s)
        self.fell |= out.fell & running if self.ends else fallen(xyz, quat)
        self.goal_s[running & out.success & ~self.fell] = self.elapsed_s

    def metrics(self, goal_digits: int = 3) -> dict[str, object]:
        """distance_m, forward_m, lateral_m, heading_change_deg, fell (+ fall_rate with several robots) and, on
        a course, success (a bool for one robot, the fraction for several) and time_to_goal_s (``goal_digits``
        places)."""
        d = self.xy_m - self.xy0_m
        c, s = np.cos(self.yaw0_rad), np.sin(self.yaw0_rad)
        out: dict[str, object] = {
            "distance_m": round(float(self.distance_m.mean()), 4),
            "forward_m": round(float((d[:, 0] * c + d[:, 1] * s).mean()), 4),
            "lateral_m": round(float((-d[:, 0] * s + d[:, 1] * c).mean()), 4),
            "heading_change_deg": round(float(np.degrees(self.heading_change_rad).mean()), 3),
            "fell": bool(self.fell.any()),
        }
        if self.n > 1:
            out["fall_rate"] = rate(self.fell)
        if self.targets_m is not None:
            reached = ~np.isnan(self.goal_s)
            out["success"] = bool(reached.all()) if self.n == 1 else rate(reached)
            out["time_to_goal_s"] = mean_time_to_goal_s(self.goal_s, goal_digits)
        return out
