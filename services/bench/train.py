"""``cns bench train``: what bounds mid-level training on this machine (docs/mid_training.md).

Measured in one run, each for ``seconds`` of wall time:
- ``env``: collection alone (the SAC actor samples actions, ``LsdTrainer`` before its first update) for
  N robots and 1 or 2 physics threads: mid steps/s (transitions) and physics steps/s (x 12);
- ``updates``: one LSD update (φ step, reward, SAC critics + actor + α) on random minibatches, for the
  network widths, batch sizes, critic layouts (fused batched-matmul twin vs two MLPs) and torch thread
  counts given;
- ``training``: the full loop of ``LsdTrainer.step`` with the default ``LsdConfig`` (collection and
  updates interleaved), transitions/s and updates/s, for each torch thread count;
- ``physics_ceiling``: ``services.bench.physics.bench_physics`` at N = 64 (runtime vs mujoco.rollout).
"""

from __future__ import annotations

import platform
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

from services.constants import MID_PERIOD_TICKS

if TYPE_CHECKING:
    from services.mid.lsd import LsdConfig

# torch and mujoco are imported where they are used, so that registering the command stays fast.


def _collect_rate(cfg: LsdConfig, seconds: float) -> dict[str, float]:
    """Transitions/s and physics steps/s of collection with the actor in the loop (no updates)."""
    from services.mid.lsd import LsdTrainer

    tr = LsdTrainer(replace(cfg, learning_starts=0, buffer_capacity=200_000, updates_per_step=0))
    try:
        for _ in range(3):
            tr.step()
        n0, t0 = tr.env_steps, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            tr.step()
        wall = time.perf_counter() - t0
        rate = (tr.env_steps - n0) / wall
    finally:
        tr.close()
    return {"mid_steps_s": round(rate, 1), "physics_steps_s": round(rate * MID_PERIOD_TICKS)}


def _update_rate(cfg: LsdConfig, seconds: float) -> float:
    """LSD updates/s (φ + SAC) on a buffer of random-action transitions."""
    from services.mid.lsd import LsdTrainer

    tr = LsdTrainer(replace(cfg, n_robots=64, learning_starts=0, buffer_capacity=20_000, updates_per_step=0))
    try:
        while len(tr.buffer) < 4 * cfg.batch_size:
            tr.step()
        for _ in range(5):
            tr.update()
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            tr.update()
            n += 1
        return round(n / (time.perf_counter() - t0), 1)
    finally:
        tr.close()


def _training_rate(cfg: LsdConfig, seconds: float) -> dict[str, float]:
    """The full loop (collection + updates) after the warm-up."""
    from services.mid.lsd import LsdTrainer

    tr = LsdTrainer(replace(cfg, learning_starts=2_000, buffer_capacity=200_000))
    try:
        while tr.sac.updates == 0:
            tr.step()
        n0, u0, t0 = tr.env_steps, tr.sac.updates, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            tr.step()
        wall = time.perf_counter() - t0
        steps_s = (tr.env_steps - n0) / wall
        return {
            "mid_steps_s": round(steps_s, 1),
            "physics_steps_s": round(steps_s * MID_PERIOD_TICKS),
            "updates_s": round((tr.sac.updates - u0) / wall, 1),
        }
    finally:
        tr.close()


def bench_train(
    seconds: float = 3.0,
    robots: Sequence[int] = (16, 32, 64),
    hidden: Sequence[int] = (128, 256),
    batch_sizes: Sequence[int] = (256, 512),
    threads: Sequence[int] = (1, 2),
    physics: bool = True,
) -> dict:
    """Speeds of collection, updates and the training loop (see the module docstring); a JSON-able dict."""
    import torch

    from services.bench.physics import bench_physics
    from services.mid.lsd import LsdConfig

    base = LsdConfig()
    old_threads = torch.get_num_threads()
    out: dict = {"env": {}, "updates": {}}
    try:
        torch.set_num_threads(1)
        for n in robots:
            for nthread in (1, 2):
                key = f"robots{n}_physics_threads{nthread}"
                out["env"][key] = _collect_rate(replace(base, n_robots=n, nthread=nthread), seconds)
        for h in hidden:
            for b in batch_sizes:
                for fused in (True, False):
                    for t in threads:
                        torch.set_num_threads(t)
                        sac = replace(base.sac, hidden=(h, h), fused_critic=fused)
                        key = f"hidden{h}x2_batch{b}_{'fused' if fused else 'twin'}_threads{t}"
                        out["updates"][key] = _update_rate(replace(base, sac=sac, batch_size=b), seconds)
        out["training"] = {}
        for t in threads:
            torch.set_num_threads(t)
            out["training"][f"threads{t}"] = _training_rate(base, 3.0 * seconds)
        out["training"]["config"] = {
            "n_robots": base.n_robots,
            "updates_per_step": base.updates_per_step,
            "batch_size": base.batch_size,
            "hidden": list(base.sac.hidden),
            "phi_hidden": list(base.phi_hidden),
            "fused_critic": base.sac.fused_critic,
            "physics_threads": base.nthread,
        }
    finally:
        torch.set_num_threads(old_threads)
    if physics:
        out["physics_ceiling"] = bench_physics(seconds=seconds, sizes=(64,))
    out["seconds_per_measurement"] = seconds
    out["machine"] = {"cpu": platform.processor() or platform.machine(), "torch": torch.__version__}
    return out
