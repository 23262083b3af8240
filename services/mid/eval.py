"""``cns eval skills``: the skill test of Fig. 3b/3c on a mid-level checkpoint (Results §2.3).

Protocol: 24 skills z = ‖z‖ (cos β, sin β) with ‖z‖ ∈ {1/3, 2/3, 1} and β ∈ {0°, 45°, ..., 315°}; ``robots``
robots with morphologies drawn uniformly from Table 1 are assigned to the skills round-robin (robot i
runs skill i mod 24); each runs 30 s (500 mid steps) from the home pose with the deterministic policy
(tanh of the mean, as the mid service acts) and ω_m = u(‖z‖) Ω on the lateral pathway. Four more robots
share one morphology (``MORPH_DEFAULT``) and run the unit skills at 0°, 90°, 180°, 270° (z1, z3, z5, z7 of
Fig. 3c) for the gait diagrams; they are not in the statistics.

Outputs (in ``out_dir``): ``skills.json`` (also returned), ``trajectories.png`` (Fig. 3b: XY paths,
colour = direction, line style and alpha = ‖z‖, x = a fall), ``gaits.png`` (Fig. 3c: measured stance per
leg over the last ``gait_window_s``, dark = stance).

JSON: per skill ``z``, ``norm``, ``direction_deg``, ``robots``, ``mean_displacement_m`` (mean over its robots of
‖xy_T − xy_0‖; a robot that fell counts with its position at the fall: flailing after it is not a skill),
``mean_final_xy_m`` (mean of xy_T − xy_0), ``heading_deg`` (direction of that mean), ``fall_rate``; and over all:
- ``direction_coverage_deg``: 360° minus the largest angular gap between the headings of the 8 unit skills;
- ``norm_ratio_min``: over the 8 directions, mean displacement at ‖z‖ = 1 over that at ‖z‖ = 1/3, the minimum;
- ``fall_rate``: fraction of the ``robots`` robots that fell (tilt over 60° or torso below 2 cm) at any time;
- ``cpg_variant``: the CPG the robots run, the one the checkpoint was trained on (its ``baseline`` tag: ``paper``,
  or ``no_alpha`` for the NoAlpha baseline's mid policy, docs/baselines.md).
Acceptance bars of the issue (with a trained policy, ``--robots 256``): coverage >= 270°, ratio >= 2,
fall rate <= 0.05.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from services.constants import CPG_DT_S, MID_PERIOD_TICKS
from services.cpg.morphology import MORPH_DEFAULT, sample_morphology
from services.flags import ConfigCommand, Flag, apply_flags, one_line_errors

# torch, mujoco and matplotlib are imported where they are used, so that registering the command
# (``add_commands``) keeps ``cns --help`` fast.

DEFAULT_CHECKPOINT = "checkpoints/mid/policy.pt"  # where the launcher's default stack finds the mid policy
SKILL_NORMS: tuple[float, ...] = (1.0 / 3.0, 2.0 / 3.0, 1.0)
SKILL_DIRECTIONS_DEG: tuple[float, ...] = tuple(45.0 * k for k in range(8))
GAIT_DIRECTIONS: tuple[int, ...] = (0, 2, 4, 6)  # z1, z3, z5, z7 of Fig. 3c: 0°, 90°, 180°, 270°
N_SKILLS = len(SKILL_NORMS) * len(SKILL_DIRECTIONS_DEG)


@dataclass(frozen=True)
class EvalSkillsConfig:
    """The Fig. 3b/3c test of a mid checkpoint."""

    checkpoint: str = DEFAULT_CHECKPOINT
    """mid policy checkpoint (docs/checkpoints.md)"""
    robots: int = 48
    """robots with random Table 1 morphology, assigned to the 24 skills round-robin (>= 24)"""
    seconds: float = 30.0
    """episode length [s]; 30 s = 500 mid steps, the paper's"""
    seed: int = 0
    """seed of the morphologies and the initial-state noise"""
    out_dir: str = ""
    """where the PNGs and skills.json go; empty: runs/eval_skills/<name of the checkpoint's folder>"""
    gait_window_s: float = 4.0
    """time shown in the gait diagrams (the end of the episode) [s]"""
    nthread: int = 2
    """physics threads"""
    progress: bool = True
    """tqdm progress bar"""

    def __post_init__(self) -> None:
        if self.robots < N_SKILLS:
            raise ValueError(f"robots must be >= {N_SKILLS} (one per skill), got {self.robots}")
        if not self.seconds > 0 or not self.gait_window_s > 0:
            raise ValueError("seconds and gait_window_s must be > 0")


def default_out(checkpoint: str) -> Path:
    """runs/eval_skills/<name of the checkpoint's folder>: an evaluation never writes into checkpoints/."""
    return Path("runs") / "eval_skills" / Path(checkpoint).resolve().parent.name


def skill_table() -> np.ndarray:
    """The 24 skills (24, 2): index 8 k + j has ‖z‖ = SKILL_NORMS[k] and direction SKILL_DIRECTIONS_DEG[j]."""
    out = []
    for n in SKILL_NORMS:
        for d in SKILL_DIRECTIONS_DEG:
            out.append((n * math.cos(math.radians(d)), n * math.sin(math.radians(d))))
    return np.array(out)


def eval_skills(cfg: EvalSkillsConfig) -> dict[str, Any]:
    """Run the protocol of the module docstring; writes the outputs and returns the JSON dict."""
    from tqdm import tqdm

    from services.cpg.oscillator import CpgVariant
    from services.learning.checkpoint import CheckpointError, load_policy, read_checkpoint
    from services.mid.lsd import direction_coverage_deg, policy_observation
    from services.mid.policy_io import mid_cpg_variant, mid_spec
    from services.runtime.vec_runtime import RuntimeConfig, VecRuntime

    try:  # the CPG the policy was trained on: the paper's, or the NoAlpha baseline's (docs/baselines.md)
        variant = mid_cpg_variant(read_checkpoint(cfg.checkpoint)["baseline"])
    except ValueError as e:
        raise CheckpointError(cfg.checkpoint, str(e)) from e
    policy = load_policy(cfg.checkpoint, mid_spec(variant))
    policy.batch_invariant = False  # one batched pass per step; bitwise batch invariance is not needed here
    out_dir = Path(cfg.out_dir) if cfg.out_dir else default_out(cfg.checkpoint)
    out_dir.mkdir(parents=True, exist_ok=True)
    skills = skill_table()
    n_main, n_gait = cfg.robots, len(GAIT_DIRECTIONS)
    unit0 = 2 * len(SKILL_DIRECTIONS_DEG)  # index of the first unit skill
    skill_of = np.r_[np.arange(n_main) % N_SKILLS, [unit0 + j for j in GAIT_DIRECTIONS]]
    z = skills[skill_of]
    rng = np.random.default_rng(cfg.seed)
    morph = np.vstack([sample_morphology(rng, n_main), np.tile(MORPH_DEFAULT, (n_gait, 1))])
    steps = round(cfg.seconds / (MID_PERIOD_TICKS * CPG_DT_S))
    gait_blocks = min(steps, math.ceil(cfg.gait_window_s / (MID_PERIOD_TICKS * CPG_DT_S)))
    n = n_main + n_gait
    t0 = time.perf_counter()
    runtime = RuntimeConfig(n_robots=n, seed=cfg.seed, nthread=cfg.nthread, variant=CpgVariant(variant))
    with VecRuntime(runtime, morphology=morph) as rt:
        rt.set_lateral(None, np.linalg.norm(z, axis=1))
        rt.reset()
        xy = np.empty((n, steps + 1, 2))
        xy[:, 0] = rt.torso_xyz()[:, :2]
        fell = np.zeros(n, dtype=bool)
        fell_at = np.full(n, -1)
        contacts = []
        for t in tqdm(range(steps), desc="eval skills", unit="step", disable=None if cfg.progress else True):
            _, sensors, _ = rt.step_mid(policy(policy_observation(rt, z)))
            now = rt.fallen()
            fell_at[now & ~fell] = t + 1
            xy[:, t + 1] = np.where(fell[:, None], xy[:, t], rt.torso_xyz()[:, :2])  # a fallen robot's path ends
            fell |= now
            if t >= steps - gait_blocks:
                contacts.append(rt.foot_contact(sensors[n_main:]))  # (4, 12, 6)
    wall_s = time.perf_counter() - t0
    disp = xy[:, -1] - xy[:, 0]
    dist = np.linalg.norm(disp, axis=1)
    per_skill: list[dict[str, Any]] = []
    for k in range(N_SKILLS):
        m = skill_of[:n_main] == k
        mean_xy = disp[:n_main][m].mean(axis=0)
        per_skill.append(
            {
                "z": [round(float(v), 4) for v in skills[k]],
                "norm": round(SKILL_NORMS[k // 8], 4),
                "direction_deg": SKILL_DIRECTIONS_DEG[k % 8],
                "robots": int(m.sum()),
                "mean_displacement_m": round(float(dist[:n_main][m].mean()), 4),
                "mean_final_xy_m": [round(float(v), 4) for v in mean_xy],
                "heading_deg": round(math.degrees(math.atan2(mean_xy[1], mean_xy[0])), 2),
                "fall_rate": round(float(fell[:n_main][m].mean()), 4),
            }
        )
    unit = [per_skill[16 + j] for j in range(8)]
    third = [per_skill[j] for j in range(8)]
    coverage = direction_coverage_deg(np.radians([s["heading_deg"] for s in unit]))
    ratios = [u["mean_displacement_m"] / max(t["mean_displacement_m"], 1e-9) for u, t in zip(unit, third, strict=True)]
    result: dict[str, Any] = {
        "checkpoint": str(cfg.checkpoint),
        "cpg_variant": variant,
        "robots": n_main,
        "seconds": round(steps * MID_PERIOD_TICKS * CPG_DT_S, 3),
        "seed": cfg.seed,
        "direction_coverage_deg": round(coverage, 2),
        "norm_ratio_min": round(float(min(ratios)), 4),
        "norm_ratios": [round(float(r), 4) for r in ratios],
        "fall_rate": round(float(fell[:n_main].mean()), 4),
        "mean_displacement_m": round(float(dist[:n_main].mean()), 4),
        "skills": per_skill,
        "wall_s": round(wall_s, 2),
    }
    result["trajectories_png"] = str(plot_trajectories(xy[:n_main], skill_of[:n_main], fell_at[:n_main], out_dir))
    gait = np.concatenate(contacts, axis=1) if contacts else np.zeros((n_gait, 0, 6), dtype=bool)
    fell_s = np.where(fell_at[n_main:] >= 0, fell_at[n_main:] * MID_PERIOD_TICKS * CPG_DT_S, np.nan)
    result["gaits_png"] = str(plot_gaits(gait, steps * MID_PERIOD_TICKS * CPG_DT_S, fell_s, out_dir))
    (out_dir / "skills.json").write_text(json.dumps(result, indent=2) + "\n")
    result["json"] = str(out_dir / "skills.json")
    return result


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


_NORM_STYLE = {0: (":", 0.45), 1: ("--", 0.65), 2: ("-", 0.9)}  # ‖z‖ index -> line style, alpha


def plot_trajectories(xy: np.ndarray, skill_of: np.ndarray, fell_at: np.ndarray, out_dir: Path) -> Path:
    """Fig. 3b: XY paths (robots, steps + 1, 2), colour by direction, style and alpha by ‖z‖, x at a fall."""
    plt = _pyplot()
    colours = plt.get_cmap("hsv")(np.arange(8) / 8.0)
    fig, ax = plt.subplots(figsize=(7.5, 7))
    for i in range(len(xy)):
        k = int(skill_of[i])
        style, alpha = _NORM_STYLE[k // 8]
        ax.plot(xy[i, :, 0], xy[i, :, 1], style, color=colours[k % 8], alpha=alpha, lw=0.9)
        if fell_at[i] >= 0:
            ax.plot(*xy[i, fell_at[i]], "x", color="k", ms=4, alpha=0.7)
    for j, d in enumerate(SKILL_DIRECTIONS_DEG):
        ax.plot([], [], "-", color=colours[j], label=f"β = {d:.0f}°")
    for k, nrm in enumerate(SKILL_NORMS):
        style, alpha = _NORM_STYLE[k]
        ax.plot([], [], style, color="0.3", alpha=alpha, label=f"‖z‖ = {nrm:.2f}")
    ax.plot(0, 0, "ko", ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="best")
    ax.set_title(f"24 skills, {len(xy)} robots with random Table 1 morphology (x = fall)")
    fig.tight_layout()
    out = out_dir / "trajectories.png"
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def plot_gaits(contact: np.ndarray, end_s: float, fell_s: np.ndarray, out_dir: Path) -> Path:
    """Fig. 3c: measured stance (4, ticks, 6) of the four unit skills at 0°, 90°, 180°, 270°; ``fell_s`` (4,)
    the time of a fall [s] (NaN: none), named in the panel title."""
    from services.figures.gait import stance_bars  # the stance-bar drawing of Fig. 2b

    plt = _pyplot()
    fig, axes = plt.subplots(len(GAIT_DIRECTIONS), 1, figsize=(9, 1.9 * len(GAIT_DIRECTIONS)), sharex=True)
    t0_s = end_s - contact.shape[1] * CPG_DT_S
    for ax, j, c, f in zip(np.atleast_1d(axes), GAIT_DIRECTIONS, contact, fell_s, strict=True):
        fall = "" if np.isnan(f) else f", fell at {f:.1f} s"
        if c.shape[0]:
            stance_bars(ax, c, f"z{j + 1}: ‖z‖ = 1, β = {SKILL_DIRECTIONS_DEG[j]:.0f}° (dark = stance{fall})", t0_s)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle("gaits of four unit skills, default morphology")
    fig.tight_layout()
    out = out_dir / "gaits.png"
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


# -- command line ------------------------------------------------------------------------------------
FLAGS: tuple[Flag, ...] = (
    Flag("checkpoint"),
    Flag("robots"),
    Flag("seconds"),
    Flag("seed"),
    Flag("out_dir", "--out"),
    Flag("nthread", "--physics-threads"),
)
"""the flags of ``cns eval skills``, from ``EvalSkillsConfig``"""


@one_line_errors("cns eval skills")
def run_eval_skills(args: argparse.Namespace) -> int:
    """``cns eval skills`` entry: the exit code (2 with one line on stderr for a bad checkpoint or argument)."""
    result = eval_skills(replace(apply_flags(EvalSkillsConfig(), args, FLAGS), progress=not args.json))
    if args.json:
        print(json.dumps(result))
    else:
        for k in ("direction_coverage_deg", "norm_ratio_min", "fall_rate", "mean_displacement_m", "wall_s"):
            print(f"{k:<24}  {result[k]}")
        for s in result["skills"]:
            print(
                f"  z = ({s['z'][0]:+.3f}, {s['z'][1]:+.3f})  disp {s['mean_displacement_m']:.3f} m  "
                f"heading {s['heading_deg']:+7.1f}°  falls {s['fall_rate']:.2f}"
            )
        print(f"{'json':<24}  {result['json']}")
    return 0


HELP = "Fig. 3b/3c skill test of a mid checkpoint: 24 skills, random morphologies, 30 s"
"""the one line ``cns eval --help`` shows"""
DESCRIPTION = """24 skills (‖z‖ = 1/3, 2/3, 1 in 8 directions) on robots with random Table 1 morphologies (round-
robin), 30 s each with the deterministic policy. Writes trajectories.png, gaits.png and skills.json
(direction_coverage_deg, norm_ratio_min, fall_rate, per-skill displacement and heading)."""
"""what ``cns eval skills --help`` says above the flags"""
COMMAND = ConfigCommand("skills", EvalSkillsConfig, lambda: FLAGS, run_eval_skills, HELP, DESCRIPTION)
"""``cns eval skills``"""


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``skills`` to the sub-commands of ``cns eval`` (sets ``func``)."""
    COMMAND.add_to(subparsers)
