"""Fig. 2d: the robot's shapes from m_p — a front view of each (where rendered) over its feet in the torso frame,
seen from the front (y, z: width and height) and from the side (x, z: stride and lift)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

LEG_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
"""one colour per leg, LF LM LH RF RM RH"""


def shapes_plot(
    shapes: Sequence[dict[str, Any]],
    feet_torso_m: Sequence[np.ndarray],
    images: Sequence[np.ndarray | None],
    legs: Sequence[str],
    out: Path,
    title: str,
) -> Path:
    """One column per shape; ``feet_torso_m[k]`` (ticks, 6, 3) [m]; rows: image (when every shape has one), front
    (y, z), side (x, z), on shared axes so that the shapes compare at a glance."""
    rendered = all(im is not None for im in images)
    rows = 3 if rendered else 2
    n = len(shapes)
    fig, axes = plt.subplots(rows, n, figsize=(2.5 * n, 2.3 * rows + 0.6), squeeze=False)
    every = np.concatenate([f.reshape(-1, 3) for f in feet_torso_m])
    pad = 0.01
    lim_y = (every[:, 1].min() - pad, every[:, 1].max() + pad)
    lim_x = (every[:, 0].min() - pad, every[:, 0].max() + pad)
    lim_z = (every[:, 2].min() - pad, max(every[:, 2].max(), 0.0) + pad)
    for col, (shape, feet) in enumerate(zip(shapes, feet_torso_m, strict=True)):
        m = shape["morphology"]
        head = f"{shape['name']}\nh {m['h']:.2f}  w_y {m['wy']:.2f}  g_c {m['gc']:.2f}"
        r = 0
        if rendered:
            ax = axes[r][col]
            ax.imshow(images[col])
            ax.set_axis_off()
            ax.set_title(head, fontsize=8)
            r += 1
        front, side = axes[r][col], axes[r + 1][col]
        for k, leg in enumerate(legs):
            front.plot(feet[:, k, 1], feet[:, k, 2], ".", ms=1.5, color=LEG_COLORS[k], label=leg)
            side.plot(feet[:, k, 0], feet[:, k, 2], "-", lw=0.8, color=LEG_COLORS[k])
        front.set_xlim(*lim_y[::-1])  # seen from ahead: the robot's left (+y) on the viewer's right
        side.set_xlim(*lim_x)
        for ax in (front, side):
            ax.set_ylim(*lim_z)
            ax.axhline(0.0, color="0.6", lw=0.5)  # the torso centre's height
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
        if not rendered:
            front.set_title(head, fontsize=8)
        front.set_xlabel(
            f"y [m]  width {shape['stance_width_m']:.3f} m, torso {shape['torso_height_m']:.3f} m up", fontsize=7
        )
        side.set_xlabel(f"x [m]  stride {shape['stride_m']:.3f} m, lift {shape['foot_lift_m']:.3f} m", fontsize=7)
        if col == 0:
            front.set_ylabel("front: z [m]", fontsize=8)
            side.set_ylabel("side: z [m]", fontsize=8)
    axes[rows - 2][0].legend(fontsize=6, markerscale=4, loc="lower left", ncol=2)
    fig.suptitle(f"{title}\nfeet in the torso frame (x forward, y left, z up)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
