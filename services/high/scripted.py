"""A scripted high level: the reference controller of ``cns eval tasks --policy scripted`` (no network).

What it commands every decision (1.67 Hz), per robot of a ``HighTaskEnv``:
- δm_p = 0: the morphology stays at the default the env resets to (``MORPH_DEFAULT``);
- ‖z‖ = ``ScriptedConfig.z_norm`` (1: the highest ω_m);
- the direction of z that makes the robot move towards its current target (the intermediate one until reached or
  passed, then the final one; ``HighTaskEnv.current_target_m``, privileged: it reads the env, not o).

The mid level's map from z to the direction of motion is LEARNED (Fig. 3b), so z cannot point at the target
directly. ``calibrate`` measures the map: K unit directions of z (default morphology, flat ground, home pose at
yaw 0), each run for a few seconds, give a table z angle β_k -> direction of motion ψ_k and speed.
``Calibration.z_angle_for`` inverts it: among the neighbouring pairs (β_k, β_k+1) whose motion directions bracket
the wanted direction (arcs under ``MAX_ARC_RAD``, no fall at either end), the fastest, linearly interpolated; with
none, the fastest entry within 45°, else the nearest. On top, an integral correction of the measured direction of
motion (gain ``ScriptedConfig.gain``, bounded by ``max_correction_rad``); the gain is small because every change
of z is a change of skill. Frame of the table: "world" (default), or "body" (relative to the torso's mean yaw).
docs/high.md, "The scripted controller", has the measurements behind these choices.

``calibration_for`` caches the calibration per checkpoint file (path, size, mtime) and settings in the process.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from typing import Literal

import numpy as np

from services.constants import CPG_HZ, MID_PERIOD_TICKS
from services.cpg.morphology import N_MORPH
from services.high.env import DECISION_S, HighTaskEnv
from services.learning.checkpoint import Policy
from services.mid.lsd import policy_observation
from services.robot.frames import yaw_from_quat
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime
from services.sim.targets import fallen

SkillFrame = Literal["body", "world"]

MAX_ARC_RAD = math.radians(120.0)
"""two neighbouring table entries whose motion directions differ by more than this are not interpolated"""
MOVING_M_S = 0.05
"""below this speed [m/s] over a decision the measured direction is not trusted (no correction update)"""


def _wrap(a: np.ndarray | float) -> np.ndarray:
    """Angles to (-π, π]."""
    return -((-np.asarray(a, dtype=np.float64) + np.pi) % (2.0 * np.pi) - np.pi)


@dataclass(frozen=True)
class Calibration:
    """The measured map z angle -> direction of motion of a mid policy (``calibrate``)."""

    z_angle_rad: np.ndarray
    """(K,) directions β_k of the unit skills z = ‖z‖ (cos β, sin β), increasing over [0, 2π)"""
    heading_rad: np.ndarray
    """(K,) direction of the mean motion, (-π, π]: relative to the torso's mean yaw over the window (frame "body")
    or in the world frame, where the robots start at yaw 0 (frame "world")"""
    speed_m_s: np.ndarray
    """(K,) mean speed over the measured window [m/s] (until a fall)"""
    fell: np.ndarray
    """(K,) the robot of that skill fell"""
    z_norm: float
    """‖z‖ of the calibration"""
    frame: SkillFrame = "world"
    """what ``heading_rad`` is relative to"""

    def z_angle_for(self, heading_rad: np.ndarray) -> np.ndarray:
        """β (N,) [rad] expected to move the robot towards world directions ``heading_rad`` (N,); see the module."""
        want = np.atleast_1d(np.asarray(heading_rad, dtype=np.float64))
        k = self.z_angle_rad.size
        nxt = (np.arange(k) + 1) % k
        psi0, psi1 = self.heading_rad, self.heading_rad[nxt]
        arc = _wrap(psi1 - psi0)  # (K,) signed arc from entry k to k + 1
        b0 = self.z_angle_rad
        db = _wrap(self.z_angle_rad[nxt] - b0) % (2.0 * np.pi)  # (K,) step in β, > 0
        ok = (np.abs(arc) < MAX_ARC_RAD) & (np.abs(arc) > 1e-6) & ~self.fell & ~self.fell[nxt]
        e = _wrap(want[:, None] - psi0[None, :])  # (N, K) from entry k to the wanted direction
        f = e / np.where(np.abs(arc) > 1e-6, arc, 1.0)[None, :]
        inside = ok[None, :] & (f >= 0.0) & (f <= 1.0)
        speed = (1.0 - f) * self.speed_m_s[None, :] + f * self.speed_m_s[nxt][None, :]
        score = np.where(inside, speed, -np.inf)
        best = np.argmax(score, axis=1)
        rows = np.arange(want.size)
        beta = b0[best] + np.clip(f[rows, best], 0.0, 1.0) * db[best]
        # no bracketing pair: the fastest standing entry within 45°, else the nearest entry
        none = ~np.isfinite(score[rows, best])
        if none.any():
            err = np.abs(_wrap(want[none, None] - self.heading_rad[None, :]))
            near = np.where((err < math.radians(45.0)) & ~self.fell[None, :], self.speed_m_s[None, :], -np.inf)
            pick = np.where(np.isfinite(near.max(axis=1)), np.argmax(near, axis=1), np.argmin(err, axis=1))
            beta[none] = b0[pick]
        return beta % (2.0 * np.pi)


def calibrate(
    mid_policy: Policy,
    directions: int = 16,
    seconds: float = 4.0,
    settle_s: float = 1.0,
    z_norm: float = 1.0,
    seed: int = 0,
    nthread: int = 2,
    frame: SkillFrame = "world",
) -> Calibration:
    """Run ``directions`` unit-direction skills of norm ``z_norm`` on flat ground (default morphology, home pose,
    yaw 0) for ``seconds``; measure the direction and speed of motion from ``settle_s`` (after the CPG's 1 s soft
    start) to the end, or to a fall; ``frame`` "body": relative to the torso's mean yaw over that window."""
    if directions < 3 or not seconds > settle_s >= 0.0:
        raise ValueError("calibration needs >= 3 directions and seconds > settle_s >= 0")
    mid_policy = copy.copy(mid_policy)
    mid_policy.batch_invariant = False  # one batched pass, as HighTaskEnv evaluates it by default
    beta = 2.0 * np.pi * np.arange(directions) / directions
    z = z_norm * np.stack([np.cos(beta), np.sin(beta)], axis=1)
    steps = round(seconds * CPG_HZ / MID_PERIOD_TICKS)
    settle = round(settle_s * CPG_HZ / MID_PERIOD_TICKS)
    with VecRuntime(RuntimeConfig(n_robots=directions, seed=seed, nthread=nthread)) as rt:
        rt.set_lateral(None, np.full(directions, z_norm))
        rt.reset()
        xy_start = rt.torso_xyz()[:, :2].copy()
        xy_end = xy_start.copy()
        t_end = np.full(directions, float(steps))
        down = np.zeros(directions, dtype=bool)
        yaw_sum = np.zeros(directions, dtype=np.complex128)  # circular mean of the yaw over the window
        for t in range(1, steps + 1):
            rt.step_mid(mid_policy(policy_observation(rt, z)))
            if t == settle:
                xy_start = rt.torso_xyz()[:, :2].copy()
            now = fallen(rt.torso_xyz(), rt.torso_quat()) & ~down
            t_end[now] = t
            down |= now
            xy_end[~down] = rt.torso_xyz()[~down, :2]
            if t >= settle:
                yaw_sum[~down] += np.exp(1j * yaw_from_quat(rt.torso_quat()[~down]))
    disp = xy_end - xy_start
    dt_s = np.maximum(t_end - settle, 1.0) * MID_PERIOD_TICKS / CPG_HZ
    heading = np.arctan2(disp[:, 1], disp[:, 0])
    if frame == "body":
        heading = _wrap(heading - np.angle(yaw_sum))
    return Calibration(beta, heading, np.linalg.norm(disp, axis=1) / dt_s, down, float(z_norm), frame)


_CACHE: dict[tuple[object, ...], Calibration] = {}


def calibration_for(
    mid_policy: Policy, z_norm: float = 1.0, directions: int = 16, seconds: float = 4.0, frame: SkillFrame = "world"
) -> Calibration:
    """``calibrate`` once per checkpoint file (path, size, mtime) and settings in this process."""
    key: tuple[object, ...] = (z_norm, directions, seconds, frame)
    if mid_policy.path is not None:
        st = os.stat(mid_policy.path)
        key = (str(mid_policy.path), st.st_size, st.st_mtime_ns, *key)
    else:
        key = (id(mid_policy), *key)
    if key not in _CACHE:
        _CACHE[key] = calibrate(mid_policy, directions, seconds, z_norm=z_norm, frame=frame)
    return _CACHE[key]


@dataclass(frozen=True)
class ScriptedConfig:
    """Settings of the scripted controller."""

    z_norm: float = 1.0
    """‖z‖ commanded (and calibrated) [-]"""
    gain: float = 0.1
    """integral gain of the direction correction [rad per rad of error per decision] (small: docs/high.md)"""
    leak: float = 1.0
    """the correction is multiplied by this every decision before the update (1: a pure integrator)"""
    max_correction_rad: float = math.radians(30.0)
    """bound of the direction correction [rad]"""
    moving_m_s: float = MOVING_M_S
    """below this speed over the last decision the measured direction is not trusted (no update) [m/s]"""

    def __post_init__(self) -> None:
        if not 0.0 < self.z_norm <= 1.0:
            raise ValueError(f"z_norm must be in (0, 1], got {self.z_norm}")


class ScriptedController:
    """δm_p = 0, ‖z‖ = const, z steered towards the current target through a ``Calibration``; see the module."""

    def __init__(self, calibration: Calibration, n_robots: int, cfg: ScriptedConfig = ScriptedConfig()) -> None:
        self.cal = calibration
        self.cfg = cfg
        self.correction_rad = np.zeros(n_robots)
        self.last_xy_m = np.full((n_robots, 2), np.nan)

    def wanted_heading_rad(self, env: HighTaskEnv) -> np.ndarray:
        """(N,) world direction from each torso to its current target (eq. (13) as an angle)."""
        d = env.current_target_m - env.torso_xy_m
        return np.arctan2(d[:, 1], d[:, 0])

    def __call__(self, env: HighTaskEnv) -> np.ndarray:
        """a^h (N, 7) for the env's current state."""
        xy = env.torso_xy_m
        fresh = (env.decision_step == 0) | np.isnan(self.last_xy_m[:, 0])  # a new episode: forget the loop state
        self.correction_rad[fresh] = 0.0
        self.last_xy_m[fresh] = xy[fresh]
        want = self.wanted_heading_rad(env)
        moved = xy - self.last_xy_m
        moving = ~fresh & (np.linalg.norm(moved, axis=1) / DECISION_S > self.cfg.moving_m_s)
        error = _wrap(want - np.arctan2(moved[:, 1], moved[:, 0]))
        lim = self.cfg.max_correction_rad
        c = self.cfg.leak * self.correction_rad
        self.correction_rad = np.where(moving, np.clip(c + self.cfg.gain * error, -lim, lim), c)
        self.last_xy_m = xy
        command = want + self.correction_rad  # world frame
        if self.cal.frame == "body":
            command = command - env.yaw_rad  # the skills move the body relative to its own heading
        beta = self.cal.z_angle_for(command)
        a = np.zeros((env.n, N_MORPH + 2))
        a[:, N_MORPH] = self.cfg.z_norm * np.cos(beta)
        a[:, N_MORPH + 1] = self.cfg.z_norm * np.sin(beta)
        return a
