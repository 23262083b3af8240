"""``cns train mid``: train the mid-level skill policy with LSD + SAC (``services.mid.lsd``), Methods §3.3.

The loop of ``train_mid`` is the whole algorithm's schedule: collect one mid step of every robot, update φ and
SAC once warm, log a row of ``LOG_COLUMNS`` every ``log_every_env_steps``, checkpoint every
``checkpoint_every_s``. A run lives in ``runs/mid/<name>/`` (the files of ``services.learning.run_dir``; the
snapshots are ``checkpoints/policy_<env_steps>.pt``; the train state holds networks, optimisers, φ, obs_norm,
counters and RNG states).

The policy meta holds the exact command, the seed, the wall time, the step counts and the LSD config.
``--resume`` continues a run from its ``train_state.pt`` (and ``replay.pt``) with the stored config;
only the budget and bookkeeping fields (``RESUME_OVERRIDABLE``) may change. Ctrl-C saves a checkpoint.
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from services.flags import ConfigCommand, Flag, one_line_errors, print_summary, run_config
from services.learning import runs
from services.learning.run_dir import Curves, PolicyToSave, RunDir, RunSettings, Speed, StateFormat, load_state

if TYPE_CHECKING:
    from services.mid.lsd import EpisodeStats, LsdConfig, LsdTrainer

# torch, mujoco, matplotlib and the trainer are imported where they are used, so that registering the
# command (``add_commands``) keeps ``cns --help`` fast.

STATE_FORMAT = StateFormat("cns-mid-train-state", 1)
#: Fields of TrainMidConfig that a resumed run may change (everything in ``lsd`` must stay).
RESUME_OVERRIDABLE = (*RunSettings.RESUME_OVERRIDABLE, "total_env_steps", "log_every_env_steps")
LOG_COLUMNS: tuple[str, ...] = (
    "env_steps",  # transitions collected (robot x mid step)
    "updates",  # gradient updates of φ and SAC
    "episodes",  # episodes finished
    "wall_s",  # training wall time so far, over resumes [s]
    "env_steps_per_s",  # transitions per wall second since the last row
    "updates_per_s",  # updates per wall second since the last row
    "ep_lsd_return",  # mean (φ(s_T) − φ(s_0))ᵀ z of the window's episodes, = Σ r^lsd [-]
    "ep_phi_dist",  # mean ‖φ(s_T) − φ(s_0)‖
    "ep_phi_align",  # mean cos(φ(s_T) − φ(s_0), z) over ‖z‖ >= 0.5
    "ep_motion_return",  # mean Σ −w_z v_z² (eq. (7))
    "ep_xy_dist_m",  # mean torso displacement over an episode [m]
    "ep_len",  # mean episode length [mid steps]
    "fall_rate",  # fraction of the window's episodes that ended by a fall
    "dir_coverage_deg",  # 360 − largest gap of the mean-displacement headings of 8 z sectors (‖z‖ >= 0.5)
    "norm_ratio",  # mean displacement at ‖z‖ >= 0.8 over that at ‖z‖ <= 0.45
    "critic_loss",
    "actor_loss",
    "alpha",
    "entropy",
    "q_mean",
    "phi_loss",
    "reward_lsd",  # mean r^lsd of the last minibatch [-]
    "reward_motion",  # mean r^m of the last minibatch [-]
)
#: Columns taken from the last update's metrics (``LsdTrainer.update``).
UPDATE_COLUMNS: tuple[str, ...] = LOG_COLUMNS[LOG_COLUMNS.index("critic_loss") :]


@dataclass(frozen=True)
class TrainMidConfig(RunSettings):
    """A training run: the algorithm's hyperparameters (``lsd``), its budget, and the bookkeeping of
    ``RunSettings`` with the mid level's defaults."""

    runs_dir: str = "runs/mid"
    max_wall_s: float = 6000.0
    checkpoint_every_s: float = 600.0
    stats_window_episodes: int = 256
    total_env_steps: int = 6_000_000
    """budget [transitions = robots x mid steps]"""
    log_every_env_steps: int = 20_000
    """transitions between two rows of log.csv"""
    lsd: LsdConfig = field(default_factory=lambda: _default_lsd())
    """the algorithm's hyperparameters"""

    def __post_init__(self) -> None:
        self.check("total_env_steps", "log_every_env_steps")


def _default_lsd() -> LsdConfig:
    from services.mid.lsd import LsdConfig

    return LsdConfig()


# -- config <-> plain dicts ----------------------------------------------------------------------------
def config_to_dict(cfg: TrainMidConfig) -> dict[str, Any]:
    """Plain types only (tuples as lists), for config.json, the train state and the policy meta."""
    return runs.config_to_dict(cfg)


def _build(cls: type, d: dict[str, Any]) -> Any:
    from services.learning.sac import SacConfig
    from services.mid.lsd import LsdConfig

    return runs.build_config(cls, d, {"lsd": LsdConfig, "sac": SacConfig})


def config_from_dict(d: dict[str, Any]) -> TrainMidConfig:
    """Inverse of ``config_to_dict``; an unknown key is an error (STYLE.md item 5)."""
    return _build(TrainMidConfig, d)


# -- statistics ------------------------------------------------------------------------------------------
def episode_metrics(window: Sequence[EpisodeStats]) -> dict[str, float]:
    """The ``ep_*`` and skill columns of a log row from finished episodes."""
    from services.mid.lsd import direction_coverage_deg

    nan = float("nan")
    if not window:
        return {
            k: nan for k in LOG_COLUMNS if k.startswith("ep_") or k in ("fall_rate", "dir_coverage_deg", "norm_ratio")
        }
    z = np.array([e.z for e in window])
    dphi = np.array([e.dphi for e in window])
    xy = np.array([e.xy_m for e in window])
    zn = np.linalg.norm(z, axis=1)
    xy_dist = np.linalg.norm(xy, axis=1)
    big = zn >= 0.5
    cos = (dphi * z).sum(1) / np.maximum(np.linalg.norm(dphi, axis=1) * zn, 1e-9)
    sector = np.floor(np.mod(np.arctan2(z[:, 1], z[:, 0]), 2 * math.pi) / (math.pi / 4)).astype(int) % 8
    headings = []
    for s in range(8):
        m = big & (sector == s)
        if m.any():
            mean_xy = xy[m].mean(0)
            headings.append(math.atan2(mean_xy[1], mean_xy[0]))
    lo, hi = zn <= 0.45, zn >= 0.8
    ratio = xy_dist[hi].mean() / max(xy_dist[lo].mean(), 1e-9) if lo.any() and hi.any() else nan
    return {
        "ep_lsd_return": float((dphi * z).sum(1).mean()),
        "ep_phi_dist": float(np.linalg.norm(dphi, axis=1).mean()),
        "ep_phi_align": float(cos[big].mean()) if big.any() else nan,
        "ep_motion_return": float(np.mean([e.motion_return for e in window])),
        "ep_xy_dist_m": float(xy_dist.mean()),
        "ep_len": float(np.mean([e.steps for e in window])),
        "fall_rate": float(np.mean([e.fell for e in window])),
        "dir_coverage_deg": direction_coverage_deg(np.array(headings)),
        "norm_ratio": float(ratio),
    }


CURVES = Curves(
    title="mid-level LSD + SAC",
    x_column="env_steps",
    x_scale=1e6,
    x_label="transitions [M]",
    panels=(
        ("LSD return (φ_T − φ_0)ᵀz", ("ep_lsd_return",)),
        ("‖φ_T − φ_0‖ and xy distance [m]", ("ep_phi_dist", "ep_xy_dist_m")),
        ("alignment cos(Δφ, z)", ("ep_phi_align",)),
        ("direction coverage [deg]", ("dir_coverage_deg",)),
        ("norm ratio (‖z‖≥0.8 / ≤0.45)", ("norm_ratio",)),
        ("fall rate", ("fall_rate",)),
        ("motion return Σ −w_z v_z²", ("ep_motion_return",)),
        ("losses", ("critic_loss", "actor_loss", "phi_loss")),
        ("α and entropy/12", ("alpha", "entropy")),
    ),
    divide={"entropy": 12.0},
)
"""the learning curves of curves.png"""


def log_row(tr: LsdTrainer, window: Sequence[EpisodeStats], wall_s: float, speed: Speed) -> dict[str, float]:
    """One row of log.csv (``LOG_COLUMNS``)."""
    rates = speed.rates(tr.env_steps, tr.sac.updates)
    return {
        "env_steps": tr.env_steps,
        "updates": tr.sac.updates,
        "episodes": tr.episodes,
        "wall_s": round(wall_s, 2),
        "env_steps_per_s": round(rates.transitions_per_s, 1),
        "updates_per_s": round(rates.updates_per_s, 1),
        **episode_metrics(window),
        **{k: tr.last_metrics.get(k, float("nan")) for k in UPDATE_COLUMNS},
    }


def save(run: RunDir, tr: LsdTrainer) -> Path:
    """Policy (latest + snapshot), train state and (optionally) the replay buffer."""
    from services.mid.policy_io import MID_OBS_LAYOUT, mid_spec

    cfg: TrainMidConfig = run.cfg
    spec = mid_spec(cfg.lsd.cpg_variant)
    meta = {
        "cpg_variant": cfg.lsd.cpg_variant,
        "env_steps": tr.env_steps,
        "updates": tr.sac.updates,
        "episodes": tr.episodes,
        "phi_input": cfg.lsd.phi_input,
        "lsd_config": config_to_dict(cfg)["lsd"],
    }
    notes = f"LSD + SAC skill policy (services/mid/train.py), run {run.path.name}"
    policy = PolicyToSave(tr.sac.actor, spec, MID_OBS_LAYOUT, tr.normalise.frozen(), cfg.lsd.seed, notes, meta)
    return run.save(tr, policy, f"policy_{tr.env_steps:010d}.pt", cfg.save_replay)


def stored_config(run_dir: Path) -> TrainMidConfig:
    """The config a run was started with (from its train state)."""
    return config_from_dict(load_state(run_dir, STATE_FORMAT)["config"])


# -- the run -----------------------------------------------------------------------------------------
def train_mid(cfg: TrainMidConfig, command: str | None = None) -> dict[str, Any]:
    """Run (or resume) a training run; returns a summary (paths, counters, last log row)."""
    import torch

    from services.learning.checkpoint import invocation
    from services.mid.lsd import LsdTrainer

    name = cfg.name or dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    cfg = replace(cfg, name=name)
    torch.set_num_threads(cfg.torch_threads)
    run = RunDir.open(
        Path(cfg.runs_dir) / name,
        cfg,
        fmt=STATE_FORMAT,
        resume=cfg.resume,
        from_dict=config_from_dict,
        overridable=RESUME_OVERRIDABLE,
        columns=LOG_COLUMNS,
        curves=CURVES,
        command=invocation() if command is None else command,
    )
    tr = LsdTrainer(cfg.lsd)
    run.restore(tr)
    episodes: deque[EpisodeStats] = deque(maxlen=cfg.stats_window_episodes)
    speed = Speed(tr.env_steps, tr.sac.updates)
    next_log = (tr.env_steps // cfg.log_every_env_steps + 1) * cfg.log_every_env_steps
    bar = run.progress_bar(cfg.total_env_steps, tr.env_steps, f"train mid {name}", "step", cfg.progress)
    stopped, row = "budget", {}
    try:
        while tr.env_steps < cfg.total_env_steps:
            before = tr.env_steps
            episodes.extend(tr.collect())  # one mid step of every robot into the buffer
            tr.learn()  # φ and SAC updates, once the warm-up is done
            bar.update(tr.env_steps - before)
            if tr.env_steps >= next_log:
                next_log += cfg.log_every_env_steps
                row = log_row(tr, list(episodes), run.wall_s(), speed)
                run.log(row)
                bar.set_postfix(
                    ret=f"{row['ep_lsd_return']:.3f}",
                    xy=f"{row['ep_xy_dist_m']:.2f}m",
                    cov=f"{row['dir_coverage_deg']:.0f}",
                    fall=f"{row['fall_rate']:.2f}",
                    ups=f"{row['updates_per_s']:.0f}",
                )
            if run.checkpoint_due(cfg.checkpoint_every_s):
                save(run, tr)
            if cfg.max_wall_s and run.elapsed_s() >= cfg.max_wall_s:
                stopped = "max_wall_s"
                break
    finally:
        bar.close()
        run.close()
        try:
            policy = save(run, tr)  # also after Ctrl-C
        finally:
            tr.close()
    return {
        "run_dir": str(run.path),
        "policy": str(policy),
        "stopped": stopped,
        "env_steps": tr.env_steps,
        "updates": tr.sac.updates,
        "episodes": tr.episodes,
        "wall_s": round(run.wall_s(), 1),
        "last_log": row,
    }


# -- command line ------------------------------------------------------------------------------------
def flags() -> tuple[Flag, ...]:
    """The flags of ``cns train mid``: help and type from the fields, defaults from the config (or the run's own
    with --resume)."""
    from services.mid.lsd import MID_CPG_VARIANTS, PHI_INPUTS, WARMUP_ACTIONS

    return (
        Flag("name"),
        Flag("runs_dir"),
        Flag("total_env_steps", "--total-steps"),
        Flag("max_wall_s"),
        Flag("lsd.n_robots", "--robots"),
        Flag("lsd.episode_steps"),
        Flag("lsd.phi_input", choices=tuple(PHI_INPUTS)),
        Flag("lsd.phi_hidden"),
        Flag("lsd.phi_lr"),
        Flag("lsd.reward_scale"),
        Flag("lsd.w_z"),
        Flag("lsd.fall_penalty"),
        Flag("lsd.batch_size"),
        Flag("lsd.updates_per_step"),
        Flag("lsd.buffer_capacity", "--buffer"),
        Flag("lsd.learning_starts"),
        Flag("lsd.warmup_actions", choices=WARMUP_ACTIONS),
        Flag("lsd.warmup_noise"),
        Flag("lsd.init_std"),
        Flag("lsd.init_mu"),
        Flag("lsd.init_omega"),
        Flag("lsd.stagger_start", "--episode-stagger"),
        Flag("lsd.nthread", "--physics-threads"),
        Flag("lsd.seed"),
        Flag("lsd.cpg_variant", choices=MID_CPG_VARIANTS),
        Flag("lsd.sac.hidden"),
        Flag("lsd.sac.actor_lr", "--lr", also=("lsd.sac.critic_lr",), help="Adam learning rate of actor and critics"),
        Flag("lsd.sac.gamma"),
        Flag("lsd.sac.tau"),
        Flag("lsd.sac.init_alpha", "--alpha"),
        Flag("lsd.sac.autotune_alpha", "--fixed-alpha", negate=True, help="keep α fixed (LSD's choice), not tuned"),
        Flag("torch_threads"),
        Flag("checkpoint_every_s"),
        Flag("log_every_env_steps", "--log-every"),
        Flag("stats_window_episodes"),
        Flag("resume"),
        Flag("save_replay", "--no-replay-save", negate=True, help="do not store the replay buffer at checkpoints"),
        Flag("progress", "--no-progress", negate=True, help="no progress bar"),
    )


def config_from_args(args: argparse.Namespace) -> TrainMidConfig:
    """The run's config: the stored one with --resume (else the defaults), with the given flags applied."""
    return run_config(args, TrainMidConfig(), stored_config, flags())


@one_line_errors("cns train mid")
def run_train_mid(args: argparse.Namespace) -> int:
    """``cns train mid`` entry: the exit code (2 with one line on stderr for a bad config)."""
    print_summary(train_mid(config_from_args(args)), args.json, width=10)
    return 0


JSON_HELP = "print the summary as one JSON line (no progress bar)"
"""what ``--json`` does"""
HELP = "train the mid-level skill policy (LSD + SAC, Methods §3.3) on N robots in process"
"""the one line ``cns train --help`` shows"""
DESCRIPTION = """LSD + SAC skill discovery of the mid level on the vectorised runtime: eq. (10) skills, Table 1
morphologies, reward eq. (8). Writes runs/mid/<name>/ (policy.pt for `python -m services.mid`,
train_state.pt for --resume, log.csv, curves.png). Flags not given keep the defaults of
services/mid/lsd.py and services/mid/train.py (docs/mid_training.md), or the run's own with
--resume."""
"""what ``cns train mid --help`` says above the flags"""
COMMAND = ConfigCommand("mid", TrainMidConfig, flags, run_train_mid, HELP, DESCRIPTION, JSON_HELP)
"""``cns train mid``"""


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``mid`` to the sub-commands of ``cns train`` (sets ``func``)."""
    COMMAND.add_to(subparsers)
