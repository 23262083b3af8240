"""``cns plot skill RUN.mcap --out curb_skill.png``: the skill vector z over the decision steps (Fig. 6c).

Reads the ``skill`` channel (``cns/<robot>/high/skill``, ``Skill``, one per high-level decision, 1.67 Hz) of an
MCAP written by the recorder. A decision re-sent while a lockstep sim stands (``Output.repeat``) carries the same
tick and counts once. Left: each component of z and ‖z‖ against the decision step (the paper's Fig. 6c); right:
the path of z in the skill plane, coloured by step, inside the unit circle the mid policy was trained on.
Errors as ``cns plot morph``: one line, exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from services.clitools import standalone_main
from services.constants import CPG_HZ
from services.tools.recording import RecordingError, add_plot_command, pick_robot, read_topic

TOPIC = "skill"
KEY_SUFFIX = "/high/skill"


@dataclass(frozen=True)
class SkillTrace:
    """The high level's skill decisions of one robot."""

    robot: str
    time_s: np.ndarray
    """(K,) sim time of each decision since the recording's first [s]"""
    z: np.ndarray
    """(K, D) the skill vectors"""


def read_skill_trace(path: str | Path, robot: str | None = None) -> SkillTrace:
    """One row per decision tick; RecordingError (one line) when there is none."""
    from schemas.skill_pb2 import Skill

    hint = "a stack with a high level: `cns up` records them"
    name, msgs = pick_robot(read_topic(path, TOPIC, KEY_SUFFIX, Skill, hint), path, TOPIC, robot)
    by_tick = {int(m.header.sim_tick): list(m.z) for m in msgs if len(m.z) and np.all(np.isfinite(m.z))}
    if not by_tick:
        raise RecordingError(f"{path}: no skill messages ({hint})")
    ticks = np.array(sorted(by_tick), dtype=np.int64)  # a re-sent decision (same tick) counts once
    z = np.array([by_tick[int(t)] for t in ticks], dtype=np.float64)
    return SkillTrace(name, (ticks - ticks[0]) / CPG_HZ, z)


def plot_skill(path: str | Path, out: str | Path, robot: str | None = None) -> Path:
    """Fig. 6c from a recording (module docstring); returns the PNG's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trace = read_skill_trace(path, robot)
    steps = np.arange(len(trace.z))
    fig, (ax, ax_xy) = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [2, 1]})
    for k in range(trace.z.shape[1]):
        ax.step(steps, trace.z[:, k], where="post", lw=1.4, label=f"z{k + 1}")
    ax.step(steps, np.linalg.norm(trace.z, axis=1), where="post", color="k", lw=2.2, label="‖z‖")
    ax.set_xlabel("decision step (0.6 s each)")
    ax.set_ylabel("skill vector z")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if trace.z.shape[1] >= 2:
        circle = np.linspace(0.0, 2.0 * np.pi, 200)
        ax_xy.plot(np.cos(circle), np.sin(circle), color="0.6", lw=0.8, ls=":")
        ax_xy.plot(trace.z[:, 0], trace.z[:, 1], color="0.7", lw=0.8)
        sc = ax_xy.scatter(trace.z[:, 0], trace.z[:, 1], c=steps, cmap="viridis", s=18, zorder=3)
        fig.colorbar(sc, ax=ax_xy, label="decision step")
        ax_xy.set_aspect("equal")
        ax_xy.set_xlabel("z1")
        ax_xy.set_ylabel("z2")
        ax_xy.grid(alpha=0.3)
    else:
        ax_xy.set_axis_off()
    fig.suptitle(
        f"skill vector z, {Path(path).name} (robot {trace.robot}, {len(steps)} decisions in {trace.time_s[-1]:.1f} s)",
        fontsize=9,
    )
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``skill`` to the sub-commands of ``cns plot`` (sets ``func``)."""
    add_plot_command(
        subparsers,
        "skill",
        plot_skill,
        help="Fig. 6c: the high level's skill vector z over the decision steps, from a recording",
        description="Read the skill channel of an MCAP recording (cns up records it) and plot each component of z "
        "and ‖z‖ against the decision step, and z's path in the skill plane.",
    )


def main(argv: Sequence[str] | None = None) -> int:
    return standalone_main("python -m services.tools.skill_plot", __doc__.split("\n")[0], add_commands, argv)


if __name__ == "__main__":
    sys.exit(main())
