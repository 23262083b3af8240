"""CPG-only walking in the in-process runtime (``cns walk``): no mid or high level, neutral μ, ω.

Metrics are measured in the robot's initial frame: ``forward_m`` along its initial heading,
``lateral_m`` to its left, ``heading_change_deg`` the unwrapped yaw change. With several robots
the numbers are means over robots, ``fell`` is true if any robot fell, and ``fall_rate`` says how
many did. On a task course ``success`` says whether the final target was reached (the fraction of
robots with several) and ``time_to_goal_s`` when (mean over the robots that did).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from services.constants import CPG_DT_S, MID_PERIOD_TICKS
from services.cpg.oscillator import CpgVariant
from services.runtime.observations import quat_to_rpy
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime
from services.sim.tasks import TaskScene, episode_outcome


@dataclass(frozen=True)
class WalkConfig:
    seconds: float = 20.0
    """simulated time [s]"""
    morphology: np.ndarray | None = None
    """m_p = (l, h, g_p, g_c, w_y); None: the default of services.cpg.morphology"""
    z_norm: float = 0.5
    """‖z‖ on the lateral pathway, ω_m = u(‖z‖) Ω"""
    robots: int = 1
    seed: int = 0
    variant: CpgVariant = CpgVariant.PAPER
    record: bool = False
    """keep the per-tick states of robot 0 (for --video and --gait-plot)"""
    progress: bool = False
    scene: TaskScene | None = None
    """a task course with its targets (services.sim.tasks); None: flat ground, no targets"""
    broken_legs: tuple[str, ...] = ()
    """legs broken from the start (Fig. 5): joints held folded, feedback fixed"""


@dataclass
class WalkRecord:
    """Per-tick trace of robot 0."""

    qpos: list[np.ndarray] = field(default_factory=list)  # (ticks, nq) blocks
    contact: list[np.ndarray] = field(default_factory=list)  # (ticks, 6) measured stance
    phase: list[np.ndarray] = field(default_factory=list)  # (ticks, 6) mixed phase φ

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.concatenate(self.qpos), np.concatenate(self.contact), np.concatenate(self.phase)


def walk(cfg: WalkConfig) -> tuple[dict[str, object], WalkRecord | None, VecRuntime]:
    """Run the CPG alone for ``cfg.seconds``; returns the metrics, the trace and the runtime."""
    if cfg.seconds <= 0:
        raise ValueError(f"--seconds must be positive, got {cfg.seconds}")
    rt = VecRuntime(
        RuntimeConfig(n_robots=cfg.robots, seed=cfg.seed, variant=cfg.variant, z_norm=cfg.z_norm),
        morphology=cfg.morphology,
        model=None if cfg.scene is None else cfg.scene.model(),
    )
    for leg in cfg.broken_legs:
        rt.damage.set(leg)
    goal_s = np.full(rt.n, np.nan)  # sim time the final target was reached [s]
    n_blocks = int(np.ceil(cfg.seconds / (MID_PERIOD_TICKS * CPG_DT_S)))
    xy0 = rt.torso_xyz()[:, :2].copy()
    yaw0 = quat_to_rpy(rt.torso_quat())[:, 2].copy()
    yaw_prev, yaw_unwrapped = yaw0.copy(), np.zeros(rt.n)
    fell = np.zeros(rt.n, dtype=bool)
    rec = WalkRecord() if cfg.record else None
    t0 = time.perf_counter()
    for _ in tqdm(range(n_blocks), desc="walk", unit="block", disable=None if cfg.progress else True):
        states, sensors, _ = rt.step_mid(None)
        if cfg.scene is None:
            fell |= rt.fallen()
        else:  # an episode ends at success, a fall or time-out (docs/terrain.md); later falls don't count
            out = episode_outcome(rt.time_s, cfg.scene.start_xy_m, rt.torso_xyz(), rt.torso_quat(), cfg.scene.targets_m)
            fell |= out.fell & np.isnan(goal_s)
            goal_s[np.isnan(goal_s) & out.success & ~fell] = rt.time_s
        yaw = quat_to_rpy(rt.torso_quat())[:, 2]
        yaw_unwrapped += (yaw - yaw_prev + np.pi) % (2 * np.pi) - np.pi
        yaw_prev = yaw
        if rec is not None:
            rec.qpos.append(rt.qpos(states[0]).copy())
            rec.contact.append(rt.foot_contact(sensors[0]))
            rec.phase.append(rt.last_phase[0].copy())
        if cfg.scene is not None and np.all(~np.isnan(goal_s) | fell):
            break  # every robot's episode is over
    wall = time.perf_counter() - t0
    d = rt.torso_xyz()[:, :2] - xy0
    fwd = d[:, 0] * np.cos(yaw0) + d[:, 1] * np.sin(yaw0)
    lat = -d[:, 0] * np.sin(yaw0) + d[:, 1] * np.cos(yaw0)
    dist = np.hypot(d[:, 0], d[:, 1])
    sim_s = rt.time_s
    metrics: dict[str, object] = {
        "distance_m": round(float(dist.mean()), 4),
        "forward_m": round(float(fwd.mean()), 4),
        "lateral_m": round(float(lat.mean()), 4),
        "heading_change_deg": round(float(np.degrees(yaw_unwrapped).mean()), 3),
        "fell": bool(fell.any()),
        "mean_speed_m_s": round(float(dist.mean() / sim_s), 4),
        "sim_seconds": round(sim_s, 3),
        "wall_seconds": round(wall, 3),
    }
    if cfg.robots > 1:
        metrics["robots"] = cfg.robots
        metrics["fall_rate"] = round(float(fell.mean()), 4)
    if cfg.scene is not None:  # success: within the radius of the final target before 60 s (docs/terrain.md)
        reached = ~np.isnan(goal_s)
        metrics["task"] = cfg.scene.name
        metrics["level"] = cfg.scene.level
        metrics["success"] = bool(reached.all()) if cfg.robots == 1 else round(float(reached.mean()), 4)
        metrics["time_to_goal_s"] = round(float(np.nanmean(goal_s)), 3) if reached.any() else None
    return metrics, rec, rt
