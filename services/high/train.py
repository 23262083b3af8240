"""``cns train high``: train a high-level teacher η(a^h | s, s^e) for one task (``services.high.teacher``), §3.4.

The loop of ``train_high`` is the whole algorithm's schedule: collect one decision of every robot (the
curriculum moves finished robots), update SAC once warm, log a row of ``LOG_COLUMNS`` every
``log_every_decisions``, checkpoint every ``checkpoint_every_s``. A run lives in ``runs/high/<name>/`` (the files
of ``services.learning.run_dir``; the snapshots are ``checkpoints/policy_<decisions>.pt``; the train state holds
networks, optimisers, obs_norm, curriculum levels, counters and RNG states).

``policy.pt`` is what ``python -m services.high --checkpoint`` and ``cns eval tasks --policy`` load. Its meta
holds the exact commands, the seed, the wall time, the counters, the task, the mid checkpoint (path and sha256)
and the teacher config. ``--resume`` continues a run from its ``train_state.pt`` (and ``replay.pt``) with the
stored config; only the budget and bookkeeping fields (``RESUME_OVERRIDABLE``) may change, and the mid checkpoint
must be the same file content (its path may change). Ctrl-C saves a checkpoint.

``--baseline NAME`` trains a Fig. 4c baseline (``services.high.baselines``, docs/baselines.md) by the same recipe:
its CPG, its action, its mid policy (none for novpath and cpgrl); its checkpoint carries the baseline's name.
"""

from __future__ import annotations

import argparse
import datetime as dt
import hashlib
import math
import typing
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from services.constants import HIGH_PERIOD_TICKS, LEG_NAMES
from services.flags import ConfigCommand, Flag, one_line_errors, print_summary, run_config
from services.learning import runs
from services.learning.run_dir import Curves, PolicyToSave, RunDir, RunSettings, Speed, StateFormat, load_state

if TYPE_CHECKING:
    from services.high.teacher import EpisodeRecord, HighSacConfig, TeacherTrainer

# torch, mujoco, matplotlib and the trainer are imported where they are used, so that registering the
# command (``add_commands``) keeps ``cns --help`` fast.

STATE_FORMAT = StateFormat("cns-high-train-state", 1)
DEFAULT_MID_CHECKPOINT = "checkpoints/mid/policy.pt"
"""the proposed method's shipped mid policy (``baselines.PROPOSED_MID_CHECKPOINT``)"""
#: Fields of TrainHighConfig that a resumed run may change (everything in ``teacher`` must stay).
RESUME_OVERRIDABLE = (
    *RunSettings.RESUME_OVERRIDABLE,
    "total_decisions",
    "log_every_decisions",
    "mid_checkpoint",  # the path may change; the file's content (sha256) must not
)
LOG_COLUMNS: tuple[str, ...] = (
    "decisions",  # transitions collected (robot x high-level decision of 0.6 s)
    "updates",  # SAC gradient updates
    "episodes",  # episodes finished
    "wall_s",  # training wall time so far, over resumes [s]
    "decisions_per_s",  # transitions per wall second since the last row
    "physics_steps_per_s",  # robot x 5 ms physics steps per wall second (120 per decision)
    "updates_per_s",  # updates per wall second since the last row
    "level_mean",  # mean curriculum level of the robots now (d_l of eq. (12))
    "level_max",  # highest curriculum level of a robot now
    "ep_level",  # mean level of the window's episodes
    "success_rate",  # fraction of the window's episodes that reached the final target
    "fall_rate",  # ... that fell
    "timeout_rate",  # ... that ran out of time
    "time_to_goal_s",  # mean time of success over the window's successful episodes [s]
    "ep_return",  # mean Σ r^h (eq. (12)) of the window's episodes
    "ep_len",  # mean episode length [decisions]
    "progress",  # mean targets.progress at the end of the window's episodes
    "collisions_per_min",  # non-foot contacts begun per episode minute, over the window
    "reward",  # mean r^h per decision since the last row
    "r_v",  # mean unweighted terms per decision since the last row (eq. (14)–(18))
    "r_d",
    "r_b",
    "r_s",
    "r_T",
    "critic_loss",
    "actor_loss",
    "alpha",
    "entropy",
    "q_mean",
)
#: Columns taken from the last update's metrics (``Sac.update``).
UPDATE_COLUMNS: tuple[str, ...] = LOG_COLUMNS[LOG_COLUMNS.index("critic_loss") :]
#: Columns of the reward terms (``TeacherTrainer.pop_terms``).
TERM_COLUMNS: tuple[str, ...] = ("reward", "r_v", "r_d", "r_b", "r_s", "r_T")


@dataclass(frozen=True)
class TrainHighConfig(RunSettings):
    """A teacher's training run: the algorithm's hyperparameters (``teacher``), the mid policy underneath, its
    budget, and the bookkeeping of ``RunSettings`` with the high level's defaults."""

    runs_dir: str = "runs/high"
    mid_checkpoint: str = ""
    """the frozen mid policy underneath (a "mid" checkpoint); its sha256 is kept: a resume needs the same content.
    Empty: the method's own shipped one (checkpoints/mid/policy.pt; NoAlpha: checkpoints/baselines/noalpha/mid/
    policy.pt; none for novpath and cpgrl), written into the run's config"""
    total_decisions: int = 500_000
    """budget [transitions = robots x decisions]; ``max_wall_s`` ends slower runs"""
    log_every_decisions: int = 3_200
    """transitions between two rows of log.csv (100 vector decisions of 32 robots)"""
    teacher: HighSacConfig = field(default_factory=lambda: _default_teacher())
    """the algorithm's hyperparameters (task, robots, SAC, step conditioning, ...)"""

    def __post_init__(self) -> None:
        self.check("total_decisions", "log_every_decisions")


def _default_teacher() -> HighSacConfig:
    from services.high.teacher import HighSacConfig

    return HighSacConfig()


# -- config <-> plain dicts ----------------------------------------------------------------------------
def config_to_dict(cfg: TrainHighConfig) -> dict[str, Any]:
    """Plain types only (tuples as lists), for config.json, the train state and the policy meta."""
    return runs.config_to_dict(cfg)


def config_from_dict(d: dict[str, Any]) -> TrainHighConfig:
    """Inverse of ``config_to_dict``; an unknown key is an error (STYLE.md item 5)."""
    from services.high.teacher import HighSacConfig
    from services.learning.sac import SacConfig

    return runs.build_config(TrainHighConfig, d, {"teacher": HighSacConfig, "sac": SacConfig})


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# -- statistics ------------------------------------------------------------------------------------------
def episode_metrics(window: Sequence[EpisodeRecord]) -> dict[str, float]:
    """The episode columns of a log row from finished episodes."""
    nan = float("nan")
    keys = ("ep_level", "success_rate", "fall_rate", "timeout_rate", "time_to_goal_s", "ep_return", "ep_len")
    if not window:
        return {k: nan for k in (*keys, "progress", "collisions_per_min")}
    success = np.array([e.success for e in window])
    fell = np.array([e.fell for e in window])
    goal = np.array([e.time_to_goal_s for e in window])[success]
    minutes = sum(e.time_s for e in window) / 60.0
    return {
        "ep_level": float(np.mean([e.level for e in window])),
        "success_rate": float(success.mean()),
        "fall_rate": float(fell.mean()),
        "timeout_rate": float((~success & ~fell).mean()),
        "time_to_goal_s": float(goal.mean()) if goal.size else nan,
        "ep_return": float(np.mean([e.ep_return for e in window])),
        "ep_len": float(np.mean([e.decisions for e in window])),
        "progress": float(np.mean([e.progress for e in window])),
        "collisions_per_min": sum(e.collisions for e in window) / minutes if minutes > 0 else nan,
    }


CURVES = Curves(
    title="high-level teacher, SAC with a step-conditioned critic",
    x_column="decisions",
    x_scale=1e3,
    x_label="decisions [k]",
    panels=(
        ("success / fall / time-out rate", ("success_rate", "fall_rate", "timeout_rate")),
        ("curriculum level (robots now, episodes)", ("level_mean", "level_max", "ep_level")),
        ("episode return Σ r^h", ("ep_return",)),
        ("time to goal [s] and episode length [decisions]", ("time_to_goal_s", "ep_len")),
        ("progress to the final target", ("progress",)),
        ("reward terms per decision (unweighted)", ("r_v", "r_d", "r_b", "r_s")),
        ("r^h per decision", ("reward",)),
        ("losses and Q", ("critic_loss", "actor_loss", "q_mean")),
        ("α and entropy/7", ("alpha", "entropy")),
    ),
    divide={"entropy": 7.0},
)
"""the learning curves of curves.png"""


def log_row(tr: TeacherTrainer, window: Sequence[EpisodeRecord], wall_s: float, speed: Speed) -> dict[str, float]:
    """One row of log.csv (``LOG_COLUMNS``); takes the reward terms summed since the last row."""
    rates = speed.rates(tr.decisions, tr.sac.updates)
    return {
        "decisions": tr.decisions,
        "updates": tr.sac.updates,
        "episodes": tr.episodes,
        "wall_s": round(wall_s, 2),
        "decisions_per_s": round(rates.transitions_per_s, 1),
        "physics_steps_per_s": round(rates.transitions_per_s * HIGH_PERIOD_TICKS, 0),
        "updates_per_s": round(rates.updates_per_s, 1),
        "level_mean": float(tr.curriculum.levels.mean()),
        "level_max": int(tr.curriculum.levels.max()),
        **episode_metrics(window),
        **tr.pop_terms(),
        **{k: tr.last_metrics.get(k, float("nan")) for k in UPDATE_COLUMNS},
    }


def save(run: RunDir, tr: TeacherTrainer, mid: MidInfo, last: dict[str, float]) -> Path:
    """Policy (latest + snapshot), train state and (optionally) the replay buffer."""
    from services.high.baselines import pathways

    cfg: TrainHighConfig = run.cfg

    def num(v: float) -> float | None:
        return None if not math.isfinite(v) else round(float(v), 4)

    meta = {
        "task": cfg.teacher.task,
        "baseline": cfg.teacher.baseline,
        "decisions": tr.decisions,
        "updates": tr.sac.updates,
        "episodes": tr.episodes,
        "level_mean": round(float(tr.curriculum.levels.mean()), 3),
        "success_rate": num(last.get("success_rate", float("nan"))),
        "mid_checkpoint": cfg.mid_checkpoint,
        "mid_sha256": mid.sha256,
        "mid_notes": mid.notes,
        "teacher_config": config_to_dict(cfg)["teacher"],
    }
    what = "teacher" if cfg.teacher.baseline is None else f"{cfg.teacher.baseline} baseline"
    note = (
        f"high-level {what} for {cfg.teacher.task}, SAC with a step-conditioned critic (services/high/train.py), "
        f"run {run.path.name}"
    )
    spec = pathways(cfg.teacher.baseline).high_spec
    policy = PolicyToSave(tr.sac.actor, spec, tr.layout, tr.normalise.frozen(), cfg.teacher.seed, note, meta)
    snapshot = f"policy_{tr.decisions:09d}.pt"
    return run.save(tr, policy, snapshot, cfg.save_replay, extra_state={"mid_sha256": mid.sha256})


def stored_config(run_dir: Path) -> TrainHighConfig:
    """The config a run was started with (from its train state)."""
    return config_from_dict(load_state(run_dir, STATE_FORMAT)["config"])


# -- the run -----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MidInfo:
    """The frozen mid policy a teacher stands on, as its checkpoint and train state record it ("none" and "" for
    the baselines without a mid level)."""

    sha256: str
    notes: str


NO_MID = MidInfo("none", "")
"""what NoVpath and CPG-RL stand on"""


def with_mid_checkpoint(cfg: TrainHighConfig) -> TrainHighConfig:
    """``cfg`` with an empty ``mid_checkpoint`` set to the method's own shipped mid policy (``Pathways``); ValueError
    (one line) for a mid checkpoint named for a baseline without a mid level."""
    from services.high.baselines import pathways

    pw = pathways(cfg.teacher.baseline)
    if not pw.uses_mid and cfg.mid_checkpoint:
        raise ValueError(f"baseline {pw.baseline} has no mid level: --mid-checkpoint {cfg.mid_checkpoint} is not used")
    return cfg if cfg.mid_checkpoint else replace(cfg, mid_checkpoint=pw.default_mid_checkpoint)


def train_high(cfg: TrainHighConfig, command: str | None = None) -> dict[str, Any]:
    """Run (or resume) a teacher's training; returns a summary (paths, counters, last log row).

    ValueError / FileExistsError / FileNotFoundError / CheckpointError for a config that cannot run."""
    import torch

    from services.high.baselines import pathways
    from services.high.teacher import TeacherTrainer
    from services.learning.checkpoint import invocation, load_policy

    base = f"{cfg.teacher.baseline}-" if cfg.teacher.baseline else ""
    name = cfg.name or f"{base}{cfg.teacher.task}-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    cfg = with_mid_checkpoint(replace(cfg, name=name))
    run_path = Path(cfg.runs_dir) / name
    torch.set_num_threads(cfg.torch_threads)
    mid_spec = pathways(cfg.teacher.baseline).mid_spec
    mid_policy, mid = None, NO_MID
    if mid_spec is not None:
        mid_policy = load_policy(cfg.mid_checkpoint, mid_spec)  # CheckpointError (one line) if it cannot serve
        mid = MidInfo(file_sha256(cfg.mid_checkpoint), str(mid_policy.meta.get("notes", "") or ""))

    def same_mid(state: dict[str, Any]) -> None:
        if state["mid_sha256"] != mid.sha256:
            raise ValueError(
                f"{run_path}: --resume with another mid policy: {cfg.mid_checkpoint} has sha256 {mid.sha256[:12]}…, "
                f"the run was trained on {state['mid_sha256'][:12]}…"
            )

    run = RunDir.open(
        run_path,
        cfg,
        fmt=STATE_FORMAT,
        resume=cfg.resume,
        from_dict=config_from_dict,
        overridable=RESUME_OVERRIDABLE,
        columns=LOG_COLUMNS,
        curves=CURVES,
        command=invocation() if command is None else command,
        check_state=same_mid,
    )
    tr = TeacherTrainer(cfg.teacher, mid_policy)
    run.restore(tr)
    episodes: deque[EpisodeRecord] = deque(maxlen=cfg.stats_window_episodes)
    speed = Speed(tr.decisions, tr.sac.updates)
    next_log = (tr.decisions // cfg.log_every_decisions + 1) * cfg.log_every_decisions
    bar = run.progress_bar(cfg.total_decisions, tr.decisions, f"train high {name}", "dec", cfg.progress)
    stopped, row = "budget", {}
    try:
        while tr.decisions < cfg.total_decisions:
            before = tr.decisions
            episodes.extend(tr.collect())  # one decision of every robot into the buffer; the curriculum moves
            tr.learn()  # SAC updates, once the warm-up is done
            bar.update(tr.decisions - before)
            if tr.decisions >= next_log:
                next_log += cfg.log_every_decisions
                row = log_row(tr, list(episodes), run.wall_s(), speed)
                run.log(row)
                bar.set_postfix(
                    succ=f"{row['success_rate']:.2f}",
                    fall=f"{row['fall_rate']:.2f}",
                    lvl=f"{row['level_mean']:.2f}",
                    ret=f"{row['ep_return']:.1f}",
                    ups=f"{row['updates_per_s']:.0f}",
                )
            if run.checkpoint_due(cfg.checkpoint_every_s):
                save(run, tr, mid, row)
            if cfg.max_wall_s and run.elapsed_s() >= cfg.max_wall_s:
                stopped = "max_wall_s"
                break
    finally:
        bar.close()
        run.close()
        try:
            policy = save(run, tr, mid, row)  # also after Ctrl-C
        finally:
            tr.close()
    return {
        "run_dir": str(run.path),
        "policy": str(policy),
        "stopped": stopped,
        "task": cfg.teacher.task,
        "baseline": cfg.teacher.baseline,
        "decisions": tr.decisions,
        "updates": tr.sac.updates,
        "episodes": tr.episodes,
        "level_mean": round(float(tr.curriculum.levels.mean()), 3),
        "wall_s": round(run.wall_s(), 1),
        "last_log": row,
    }


# -- command line ------------------------------------------------------------------------------------
def flags() -> tuple[Flag, ...]:
    """The flags of ``cns train high``: help and type from the fields, defaults from the config (or the run's own
    with --resume)."""
    from services.high.baselines import BASELINE_NAMES
    from services.high.env import COLLISION_FORCES, HeadingSource
    from services.high.teacher import WARMUP_ACTIONS
    from services.sim.tasks import N_LEVELS, Task

    return (
        Flag("teacher.task", choices=tuple(Task)),
        Flag("teacher.baseline", choices=BASELINE_NAMES),
        Flag("name"),
        Flag("runs_dir"),
        Flag("mid_checkpoint"),
        Flag("total_decisions"),
        Flag("max_wall_s"),
        Flag("teacher.n_robots", "--robots"),
        Flag("teacher.episode_s"),
        Flag("teacher.initial_level", choices=tuple(range(1, N_LEVELS + 1))),
        Flag("teacher.curriculum_keep_top"),
        Flag("teacher.curriculum_random_share"),
        Flag("teacher.heading", choices=typing.get_args(HeadingSource)),
        Flag("teacher.collision_force", choices=COLLISION_FORCES),
        Flag("teacher.batch_size"),
        Flag("teacher.updates_per_step"),
        Flag("teacher.buffer_capacity", "--buffer"),
        Flag("teacher.learning_starts"),
        Flag("teacher.warmup_actions", choices=WARMUP_ACTIONS),
        Flag("teacher.reward_scale"),
        Flag("teacher.step_conditioned", "--no-step-critic", negate=True, help="critics without the decision step"),
        Flag("teacher.critic_sees_level", "--no-level-critic", negate=True, help="critics without the level d_l"),
        Flag("teacher.timeout_bootstraps"),
        Flag("teacher.success_bootstraps", "--success-terminates", negate=True, help="no bootstrap after a success"),
        Flag("teacher.success_pays_best"),
        Flag("teacher.nthread", "--physics-threads"),
        Flag("teacher.seed"),
        Flag("teacher.sac.hidden"),
        Flag(
            "teacher.sac.actor_lr",
            "--lr",
            also=("teacher.sac.critic_lr",),
            help="Adam learning rate of actor and critics",
        ),
        Flag("teacher.sac.gamma"),
        Flag("teacher.sac.tau"),
        Flag("teacher.sac.init_alpha", "--alpha"),
        Flag("teacher.sac.actor_delay_updates"),
        Flag("teacher.broken_legs", "--broken-leg", choices=LEG_NAMES, unique=True),
        Flag("teacher.init_from"),
        Flag("torch_threads"),
        Flag("checkpoint_every_s"),
        Flag("log_every_decisions", "--log-every"),
        Flag("stats_window_episodes"),
        Flag("resume"),
        Flag("save_replay", "--no-replay-save", negate=True, help="do not store the replay buffer at checkpoints"),
        Flag("progress", "--no-progress", negate=True, help="no progress bar"),
    )


def config_from_args(args: argparse.Namespace) -> TrainHighConfig:
    """The run's config: the stored one with --resume (else the defaults, and --task is required), with the
    given flags applied. ValueError (one line) for a bad value."""
    if not vars(args).get("resume") and "task" not in vars(args):
        from services.sim.tasks import Task

        raise ValueError(f"--task is required: one of {', '.join(Task)}")
    return run_config(args, TrainHighConfig(), stored_config, flags())


@one_line_errors("cns train high")
def run_train_high(args: argparse.Namespace) -> int:
    """``cns train high`` entry: the exit code (2 with one line on stderr for a bad config)."""
    summary = train_high(config_from_args(args))
    print_summary(summary, args.json)
    if not args.json and (last := summary["last_log"]):
        print(
            f"last log   success {last['success_rate']:.2f}, falls {last['fall_rate']:.2f}, "
            f"level {last['level_mean']:.2f}, return {last['ep_return']:.1f}"
        )
    return 0


JSON_HELP = "print the summary as one JSON line (no progress bar)"
"""what ``--json`` does"""
HELP = "train a high-level teacher for one task (SAC, step-conditioned critic, Methods §3.4)"
"""the one line ``cns train --help`` shows"""
DESCRIPTION = """SAC with a step-conditioned critic for the teacher η(a^h | s, s^e) of one task on N robots in
process, over the task's 5 curriculum levels, the frozen mid policy underneath; reward eq. (12)–(18)
with the task's weights. Writes runs/high/<name>/ (policy.pt for `python -m services.high
--checkpoint` and `cns eval tasks --policy`, train_state.pt for --resume, log.csv, curves.png).
Flags not given keep the defaults of services/high/teacher.py and services/high/train.py
(docs/high_training.md), or the run's own with --resume."""
"""what ``cns train high --help`` says above the flags"""
COMMAND = ConfigCommand("high", TrainHighConfig, flags, run_train_high, HELP, DESCRIPTION, JSON_HELP)
"""``cns train high``"""


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``high`` to the sub-commands of ``cns train`` (sets ``func``)."""
    COMMAND.add_to(subparsers)
