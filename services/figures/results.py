"""Figures that ``cns report`` draws from recorded evaluation JSONs alone (no simulation).

- ``skill_map``: Fig. 3b in summary: for each of the 24 skills of ``cns eval skills``, an arrow from the start to the
  mean final displacement of its robots (colour = direction β, line style = ‖z‖);
- ``tasks_chart``: Fig. 4c: success per level, one panel per task, one bar per method (mean ± std over runs).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

_NORM_STYLE = ((":", 0.5), ("--", 0.7), ("-", 0.95))  # ‖z‖ = 1/3, 2/3, 1: line style, alpha


def skill_map(
    final_xy_m: np.ndarray, direction_deg: Sequence[float], norm_index: Sequence[int], out: str | Path, title: str
) -> Path:
    """Arrows from (0, 0) to each skill's mean final xy [m]: final_xy_m (K, 2); direction_deg (K,) β of each skill;
    norm_index (K,) 0, 1, 2 for ‖z‖ = 1/3, 2/3, 1."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    colours = plt.get_cmap("hsv")(np.arange(8) / 8.0)
    fig, ax = plt.subplots(figsize=(6.5, 6.2))
    for (x, y), d, k in zip(np.asarray(final_xy_m), direction_deg, norm_index, strict=True):
        style, alpha = _NORM_STYLE[int(k)]
        c = colours[round(d / 45.0) % 8]
        ax.plot([0.0, x], [0.0, y], style, color=c, alpha=alpha, lw=1.6)
        ax.plot(x, y, "o", color=c, alpha=alpha, ms=4)
    for j in range(8):
        ax.plot([], [], "-", color=colours[j], label=f"β = {45 * j}°")
    for k, name in enumerate(("1/3", "2/3", "1")):
        ax.plot([], [], _NORM_STYLE[k][0], color="0.3", label=f"‖z‖ = {name}")
    ax.plot(0, 0, "ko", ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("mean final x [m]")
    ax.set_ylabel("mean final y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="best")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def tasks_chart(
    methods: Mapping[str, Mapping[str, Mapping[str, tuple[float, float]]]], out: str | Path, title: str
) -> Path:
    """Fig. 4c: ``methods[label][task][level] = (success mean, std)``; one panel per task (in the first method's
    order), bars grouped by level, one colour per method."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    labels = list(methods)
    tasks = list(next(iter(methods.values()))) if methods else []
    fig, axes = plt.subplots(1, max(1, len(tasks)), figsize=(3.4 * max(1, len(tasks)) + 0.8, 3.6), squeeze=False)
    width = 0.8 / max(1, len(labels))
    colours = plt.get_cmap("tab10")(np.arange(len(labels)) % 10)
    for ax, task in zip(axes[0], tasks, strict=False):
        levels = sorted({lv for m in methods.values() for lv in m.get(task, {})}, key=int)
        x = np.arange(len(levels))
        for i, label in enumerate(labels):
            cells = methods[label].get(task, {})
            mean = [cells[lv][0] if lv in cells else np.nan for lv in levels]
            std = [cells[lv][1] if lv in cells else 0.0 for lv in levels]
            ax.bar(x + (i - (len(labels) - 1) / 2) * width, mean, width, yerr=std, capsize=2, color=colours[i],
                   label=label)  # fmt: skip
        ax.set_xticks(x, levels)
        ax.set_xlabel("difficulty level")
        ax.set_title(task)
        ax.set_ylim(0.0, 1.1)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("success rate")
    axes[0][-1].legend(fontsize=7, loc="lower left")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
