"""``cns plot morph RUN.mcap --out alley.png``: the morphology curves of Fig. 4d from a recording.

Reads the ``cpg_state`` channel (``cns/<robot>/cpg/state``, ``CpgState``, 200 Hz) of an MCAP written by
``services.recorder`` and draws, against sim time (``header.sim_tick`` x 5 ms, from the first message):

- top: the five morphology parameters m_p = (l, h, g_p, g_c, w_y), each normalised to its Table 1 range
  (0 = min, 1 = max; Fig. 4d's "normalized result"), w_y drawn thick;
- bottom: ω_m = u(‖z‖) Ω [rad/s], between u = 0.2 and u = 1 (dotted lines).

A recording without a usable cpg_state channel, a missing file or one that is not MCAP gives ``RecordingError``
with a one-line message (``cns plot morph`` prints it and exits with code 2). With several robots in one
recording, ``robot`` picks one.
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
from services.cpg.morphology import MORPH_MAX, MORPH_MIN, MORPH_NAMES, N_MORPH
from services.tools.recording import RecordingError, add_plot_command, pick_robot, read_topic

TOPIC = "cpg_state"  # schemas/topics.yaml name of the channel
KEY_SUFFIX = "/cpg/state"
LABELS: dict[str, str] = {"l": "l (step length)", "h": "h (height)", "gp": "g_p", "gc": "g_c", "wy": "w_y (width)"}


@dataclass(frozen=True)
class MorphTrace:
    """The morphology and ω_m of one robot over a recording."""

    robot: str
    """robot name of the channel key (cns/<robot>/cpg/state)"""
    time_s: np.ndarray
    """(M,) sim time since the first message [s]"""
    morphology: np.ndarray
    """(M, 5) m_p = (l, h, g_p, g_c [m], w_y [-])"""
    omega_m_rad_s: np.ndarray
    """(M,) ω_m [rad/s]"""


def read_morph_trace(path: str | Path, robot: str | None = None) -> MorphTrace:
    """The cpg_state messages of a recording as arrays; RecordingError (one line) if there are none."""
    from schemas.cpg_state_pb2 import CpgState

    hint = "record the cpg: `cns record` with the stack running"
    by_robot = read_topic(path, TOPIC, KEY_SUFFIX, CpgState, hint)
    name, msgs = pick_robot(by_robot, path, TOPIC, robot)
    msgs = [m for m in msgs if len(m.morphology) == N_MORPH]
    if not msgs:
        raise RecordingError(f"{path}: no cpg_state messages ({hint})")
    t = np.asarray([int(m.header.sim_tick) for m in msgs], dtype=np.int64)
    order = np.argsort(t, kind="stable")
    t = t[order]
    return MorphTrace(
        name,
        (t - t[0]) / CPG_HZ,
        np.asarray([list(m.morphology) for m in msgs], dtype=np.float64)[order],
        np.asarray([float(m.omega_m) for m in msgs], dtype=np.float64)[order],
    )


def plot_morph(path: str | Path, out: str | Path, robot: str | None = None) -> Path:
    """Fig. 4d from a recording (see the module docstring); returns the PNG's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from services.cpg.oscillator import omega_max_from_z_norm

    trace = read_morph_trace(path, robot)
    norm = (trace.morphology - MORPH_MIN) / (MORPH_MAX - MORPH_MIN)
    fig, (ax, ax_w) = plt.subplots(2, 1, figsize=(8, 5), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    colours = plt.get_cmap("tab10")(np.arange(N_MORPH))
    for k, name in enumerate(MORPH_NAMES):
        thick = name == "wy"
        ax.plot(
            trace.time_s,
            norm[:, k],
            color="k" if thick else colours[k],
            lw=2.4 if thick else 1.0,
            alpha=1.0 if thick else 0.8,
            label=f"{LABELS[name]} [{MORPH_MIN[k]:g}, {MORPH_MAX[k]:g}]",
            zorder=3 if thick else 2,
        )
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("m_p, normalised to Table 1")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best", ncol=2)
    ax_w.plot(trace.time_s, trace.omega_m_rad_s, color="tab:red", lw=1.4)
    for u in (0.0, 1.0):
        ax_w.axhline(float(omega_max_from_z_norm(u)), color="0.5", ls=":", lw=0.8)
    ax_w.set_ylabel("ω_m [rad/s]")
    ax_w.set_xlabel("time [s]")
    ax_w.grid(alpha=0.3)
    fig.suptitle(f"morphology and ω_m, {Path(path).name} (robot {trace.robot}, {trace.time_s[-1]:.1f} s)", fontsize=9)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


# -- command line ------------------------------------------------------------------------------------
def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``morph`` to the sub-commands of ``cns plot`` (sets ``func``)."""
    add_plot_command(
        subparsers,
        "morph",
        plot_morph,
        help="Fig. 4d: the five morphology parameters and ω_m over time, from a recording's cpg_state",
        description="Read the cpg_state channel of an MCAP recording (cns record / cns up) and plot m_p = "
        "(l, h, g_p, g_c, w_y) normalised to Table 1 (w_y thick) and ω_m [rad/s] against sim time.",
    )


def main(argv: Sequence[str] | None = None) -> int:
    return standalone_main("python -m services.tools.morph_plot", __doc__.split("\n")[0], add_commands, argv)


if __name__ == "__main__":
    sys.exit(main())
