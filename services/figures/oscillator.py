"""Fig. 2e: the rhythm (RG) and pattern (PF) layers of the CPG over time, with ω_m falling.

Panels against time [s]: ω_m [rad/s]; amplitude r (eq. (1)); the independent tripod phase α and the adjustable
phase θ (eq. (1)), each wrapped to [0, 2π); the foot X and Z of eq. (4) [m] (leg frame: X along the torso's forward
axis, Z up, from the coxa joint) and the joint targets [rad] the IK sends to the servos, these three in a zoom before
and one after the fall. One curve per leg, labelled with its constant (μ_i, ω_i).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from services.constants import LEG_NAMES

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def oscillator_plot(
    time_s: np.ndarray,
    omega_m_rad_s: np.ndarray,
    r: np.ndarray,
    alpha_rad: np.ndarray,
    theta_rad: np.ndarray,
    foot_x_m: np.ndarray,
    foot_z_m: np.ndarray,
    joint_targets_rad: np.ndarray,
    mu: np.ndarray,
    omega: np.ndarray,
    out: str | Path,
    title: str = "",
    window: tuple[float, float] | None = None,
    zooms: tuple[tuple[float, float], tuple[float, float]] = ((10.0, 12.0), (26.0, 28.0)),
    foot_legs: tuple[int, ...] = (0, 5),
) -> Path:
    """Write the Fig. 2e panels. time_s, omega_m_rad_s: (T,); r, alpha_rad, theta_rad, foot_x_m, foot_z_m: (T, 6);
    joint_targets_rad: (T, 18); mu, omega: (6,) the legs' constant commands in [-1, 1]; ``window`` (start, end) [s]
    is shaded (where ω_m falls). ω_m, r, α and θ span the whole run; foot X, Z and the joints of ``foot_legs`` are
    drawn in the two ``zooms`` (start, end) [s], before and after the fall (over the whole run they are a solid band).
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    mosaic = [["w", "w"], ["r", "r"], ["a", "a"], ["t", "t"], ["x0", "x1"], ["z0", "z1"], ["j0", "j1"]]
    fig, ax = plt.subplot_mosaic(cast(Any, mosaic), figsize=(10, 14))  # the stub wants its own HashableList
    ax["w"].plot(time_s, omega_m_rad_s, color="k")
    ax["w"].set_ylabel("ω_m [rad/s]")
    two_pi = 2.0 * np.pi
    for key, y, label, wrapped in (
        ("r", r, "r [-]", False),
        ("a", np.mod(alpha_rad, two_pi), "α mod 2π [rad]", True),
        ("t", np.mod(theta_rad, two_pi), "θ mod 2π [rad]", True),
    ):
        for k, leg in enumerate(LEG_NAMES):
            yk = y[:, k].astype(float).copy()
            if wrapped:  # no vertical line where the phase wraps
                yk[1:][np.abs(np.diff(yk)) > np.pi] = np.nan
            ax[key].plot(time_s, yk, color=_COLOURS[k], lw=0.8, label=f"{leg}: μ = {mu[k]:+.1f}, ω = {omega[k]:+.1f}")
        ax[key].set_ylabel(label)
    ax["r"].legend(fontsize=7, ncol=3, loc="upper right")
    for col, (t0, t1) in enumerate(zooms):
        m = (time_s >= t0) & (time_s <= t1)
        for k in foot_legs:
            lab = f"{LEG_NAMES[k]}: μ = {mu[k]:+.1f}, ω = {omega[k]:+.1f}"
            ax[f"x{col}"].plot(time_s[m], foot_x_m[m, k], color=_COLOURS[k], label=lab)
            ax[f"z{col}"].plot(time_s[m], foot_z_m[m, k], color=_COLOURS[k])
            for j in range(3 * k, 3 * k + 3):
                ax[f"j{col}"].plot(time_s[m], joint_targets_rad[m, j], color=_COLOURS[k], lw=0.9)
        ax[f"x{col}"].set_title(f"{t0:g}–{t1:g} s (ω_m = {omega_m_rad_s[m].mean():.1f} rad/s)", fontsize=9)
        ax[f"j{col}"].set_xlabel("time [s]")
        for key in ("x", "z"):
            ax[f"{key}{col}"].tick_params(labelbottom=False)
    ax["x0"].set_ylabel("foot X [m]")
    ax["z0"].set_ylabel("foot Z [m]")
    ax["j0"].set_ylabel("joint targets [rad]\n(coxa, femur, tibia)")
    ax["x1"].legend(fontsize=7, loc="upper right")
    ax["t"].set_xlabel("time [s]")
    for key in ("w", "r", "a"):
        ax[key].tick_params(labelbottom=False)
    for name, a in ax.items():
        a.grid(alpha=0.3)
        if window is not None and name in ("w", "r", "a", "t"):
            a.axvspan(window[0], window[1], color="0.85", alpha=0.5, lw=0)
        for z0, z1 in zooms if name in ("w", "r", "a", "t") else ():
            a.axvspan(z0, z1, color="tab:olive", alpha=0.15, lw=0)
    fig.suptitle(title or "CPG: rhythm (r, α, θ) and pattern (foot X, Z, joints), ω_m falling", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
