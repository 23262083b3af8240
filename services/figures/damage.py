"""Fig. 5b/5c: the gait map and the feet's X coordinates of a robot crossing a gap, healthy and with a leg broken."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from services.constants import CPG_DT_S
from services.figures.gait import stance_bars
from services.figures.shapes import LEG_COLORS


def damage_plot(
    traces: Mapping[str, tuple[np.ndarray, np.ndarray]],
    runs: Mapping[str, dict[str, Any]],
    legs: Sequence[str],
    out: Path,
    title: str,
) -> Path:
    """One column per run: its gait map (stance (ticks, 6) bool, dark = stance) over its feet's X in the torso frame
    (ticks, 6) [m]; the broken leg's line dashed."""
    fig, axes = plt.subplots(2, len(traces), figsize=(6.2 * len(traces), 5.6), squeeze=False, sharey="row")
    for col, (name, (contact, foot_x)) in enumerate(traces.items()):
        r = runs[name]
        goal = f"goal in {r['time_to_goal_s']:.1f} s" if r["reached_goal"] else "goal not reached"
        head = f"{name}: {r['step_hz']:.2f} steps/s, duty {r['duty_factor']:.2f}, {goal}"
        stance_bars(axes[0][col], contact, head, 0.0)
        ax = axes[1][col]
        t = np.arange(len(foot_x)) * CPG_DT_S
        for k, leg in enumerate(legs):
            style = "--" if leg in r["broken_legs"] else "-"
            ax.plot(t, foot_x[:, k], style, lw=1.0, color=LEG_COLORS[k], label=leg)
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
        if col == 0:
            ax.set_ylabel("foot X, torso frame [m]")
    axes[1][0].legend(fontsize=7, ncol=6, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
