"""Gait diagram like Fig. 2b / 3c: per leg, dark where the foot is in stance, white in swing."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from services.constants import CPG_DT_S, LEG_NAMES


def stance_bars(ax: plt.Axes, stance: np.ndarray, title: str, t0_s: float) -> None:
    """stance (ticks, 6) bool; one row per leg, LF on top."""
    t = t0_s + np.arange(stance.shape[0]) * CPG_DT_S
    for k in range(stance.shape[1]):
        on = stance[:, k].astype(np.int8)
        edges = np.flatnonzero(np.diff(np.r_[0, on, 0]))
        spans = [(t[a], (t[b - 1] - t[a]) + CPG_DT_S) for a, b in zip(edges[::2], edges[1::2], strict=True)]
        ax.broken_barh(spans, (k - 0.4, 0.8), facecolors="0.15")
    ax.set_yticks(range(len(LEG_NAMES)), LEG_NAMES)
    ax.set_ylim(len(LEG_NAMES) - 0.5, -0.5)
    ax.set_xlim(t[0], t[-1] + CPG_DT_S)
    ax.set_title(title, fontsize=10)


def gait_plot(
    contact: np.ndarray, phase: np.ndarray, out: str | Path, window_s: float = 4.0, title: str = "CPG-only tripod gait"
) -> Path:
    """Two panels over the last ``window_s`` seconds: measured foot contact and the CPG's commanded
    stance (sin φ <= 0 in eq. (4)). contact, phase: (ticks, 6)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    n = min(len(contact), round(window_s / CPG_DT_S))
    start = len(contact) - n
    t0 = start * CPG_DT_S
    fig, axes = plt.subplots(2, 1, figsize=(9, 4.2), sharex=True)
    stance_bars(axes[0], contact[start:], "measured foot contact (dark = stance)", t0)
    stance_bars(axes[1], np.sin(phase[start:]) <= 0.0, "CPG command: stance when sin φ ≤ 0 (eq. (4))", t0)
    axes[1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
