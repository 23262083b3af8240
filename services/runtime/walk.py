"""CPG-only walking in the in-process runtime (``cns walk``): no mid or high level, neutral μ, ω.

The metrics (distance, forward, lateral, heading change, falls; success and time to goal on a task
course) are those of ``services.runtime.episode``, shared with ``cns eval tasks`` and ``cns up --json``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from services.constants import CPG_DT_S, MID_PERIOD_TICKS
from services.cpg.oscillator import CpgVariant
from services.runtime.episode import Episode
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime
from services.sim.tasks import TaskScene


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
    n_blocks = int(np.ceil(cfg.seconds / (MID_PERIOD_TICKS * CPG_DT_S)))
    episode = Episode(rt.time_s, rt.torso_xyz(), rt.torso_quat(), None if cfg.scene is None else cfg.scene.targets_m)
    rec = WalkRecord() if cfg.record else None
    t0 = time.perf_counter()
    for _ in tqdm(range(n_blocks), desc="walk", unit="block", disable=None if cfg.progress else True):
        states, sensors, _ = rt.step_mid(None)
        episode.update(rt.time_s, rt.torso_xyz(), rt.torso_quat(), fell_now=rt.fallen())
        if rec is not None:
            rec.qpos.append(rt.qpos(states[0]).copy())
            rec.contact.append(rt.foot_contact(sensors[0]))
            rec.phase.append(rt.last_phase[0].copy())
        if cfg.scene is not None and episode.over.all():
            break  # every robot's episode is over
    wall = time.perf_counter() - t0
    m = episode.metrics()
    metrics: dict[str, object] = {k: m[k] for k in ("distance_m", "forward_m", "lateral_m", "heading_change_deg")}
    metrics["fell"] = m["fell"]
    metrics["mean_speed_m_s"] = round(float(episode.distance_m.mean() / rt.time_s), 4)
    metrics["sim_seconds"] = round(rt.time_s, 3)
    metrics["wall_seconds"] = round(wall, 3)
    if cfg.robots > 1:
        metrics["robots"] = cfg.robots
        metrics["fall_rate"] = m["fall_rate"]
    if cfg.scene is not None:
        metrics["task"] = cfg.scene.name
        metrics["level"] = cfg.scene.level
        metrics["success"] = m["success"]
        metrics["time_to_goal_s"] = m["time_to_goal_s"]
    return metrics, rec, rt
