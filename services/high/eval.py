"""``cns eval tasks``: the task test of Fig. 4c on a high-level policy (Results §2.4, Methods §3.4).

Protocol (the paper's: "each baseline test uses 100 parallel robots to run for 60 seconds, and the average of 5
experiments is taken as the final success rate"): for every chosen task and level, ``robots`` robots run one
episode of ``seconds`` (the default 60 s = 100 decisions) in one ``HighTaskEnv`` (all tasks and levels side by
side in the arena), under the frozen mid policy; ``runs`` such experiments, run r with seed ``seed + r`` (its own
targets and initial-state noise). The high level is ``scripted`` (``services.high.scripted``: default morphology,
‖z‖ = 1, z steered towards the targets through a calibration of the mid policy) or a teacher checkpoint
(``load_policy(path, HIGH_SPEC)``, deterministic: tanh of the mean, as the high service acts), or a folder of
teachers, one per task, ``<folder>/<task>/policy.pt`` (the shipped ``checkpoints/high``, the default): each task's
robots are then driven by that task's teacher, as ``cns up --task T`` picks ``checkpoints/high/T/policy.pt``.
A folder of baseline policies (``checkpoints/baselines/<name>``, ``cns train high --baseline``) works the same: the
checkpoints' ``baseline`` tag picks the CPG, the action and the mid policy of that baseline
(``services.high.baselines``); all the policies of one evaluation must be of one method.

JSON (``tasks.json`` in ``out_dir``, also printed with ``--json``)::

    {"tasks": {TASK: {"levels": {"1": {"success_mean", "success_std", "time_to_goal_s", "fall_rate",
                                       "collisions_per_min"}, ...}}},
     "policy", "policy_note", "baseline", "mid_checkpoint", "mid_note", "robots", "seconds", "runs", "seed",
     "wall_s", "png", "json"}

- ``success_mean`` / ``success_std``: mean and standard deviation (ddof 0) over the runs of the fraction of the
  cell's robots that reached the final target;
- ``time_to_goal_s``: mean time of success over every successful robot of every run [s] (null: none);
- ``fall_rate``: fraction of all the cell's robots (all runs) that fell before success or time-up;
- ``collisions_per_min``: non-foot contacts with an obstacle begun (``HighTaskEnv``) over all the cell's robots
  and runs, divided by their summed episode time [min] (until success, fall or time-up);
- ``policy_note`` / ``mid_note``: the checkpoint's meta notes ("random init, not trained" for the plumbing
  policies of ``python -m services.tools.checkpoint random``), "" for scripted.

With ``--rest`` (off the protocol's path: it simulates the finished robots on) a robot that reached the goal rests
there until the episode's end (``HighEnvConfig.rest_after_success``), the numbers above unchanged, and each level
also reports ``fell_after_success`` (fraction of the successful robots that fell while resting; null: none
succeeded) and ``rest_drift_m`` (their mean horizontal distance at the end from where they reached the goal [m]);
the JSON then has ``"rest": true``.

With ``--heading-fov DEG`` (teachers only, off the protocol's path) the teachers read the target headings a head
camera of that field of view would show (``SightedHeadings``; ``--heading-memory``: the last sight out of view): how
much of the student's gap is in what its camera can see. The JSON then has ``heading_fov_deg`` and ``heading_memory``.

``tasks.png``: Fig. 4c's layout, one panel per task, success per level (bars, mean ± std over runs).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from services.constants import LEG_NAMES
from services.flags import ConfigCommand, Flag, apply_flags, one_line_errors
from services.learning import runs
from services.runtime.episode import mean_time_to_goal_s, rate
from services.sim.tasks import N_LEVELS, Task

# torch, mujoco and matplotlib are imported where they are used, so that registering the command keeps
# ``cns --help`` fast.

DEFAULT_MID_CHECKPOINT = "checkpoints/mid/policy.pt"  # where the launcher's default stack finds the mid policy
DEFAULT_TEACHERS = "checkpoints/high"  # <task>/policy.pt: the shipped teachers, as the launcher finds them
SCRIPTED = "scripted"
STUDENT = "student"
DEFAULT_STUDENT = "checkpoints/student/policy.pt"  # what --policy student runs
TASK_NAMES: tuple[str, ...] = tuple(t.value for t in Task)
LEVEL_NUMBERS: tuple[int, ...] = tuple(range(1, N_LEVELS + 1))


@dataclass(frozen=True)
class EvalTasksConfig:
    """The Fig. 4c test of a high-level policy."""

    policy: str = DEFAULT_TEACHERS
    """``scripted``, ``student`` (checkpoints/student/policy.pt, camera in the loop), a teacher or student checkpoint
    (docs/checkpoints.md) or a folder of ``<task>/policy.pt`` teachers"""
    mid_checkpoint: str = ""
    """the frozen mid policy underneath; empty: the method's own (checkpoints/mid/policy.pt; a NoAlpha baseline's:
    checkpoints/baselines/noalpha/mid/policy.pt; none for novpath and cpgrl)"""
    robots: int = 100
    """robots per task and level in each run"""
    seconds: float = 60.0
    """episode length [s]"""
    runs: int = 5
    """experiments, each with its own seed"""
    tasks: tuple[str, ...] = TASK_NAMES
    """tasks to test"""
    levels: tuple[int, ...] = LEVEL_NUMBERS
    """levels to test"""
    seed: int = 0
    """run r uses seed + r"""
    out_dir: str = ""
    """where tasks.json and tasks.png go; empty: runs/eval_tasks/<name of the policy's folder, or scripted>"""
    scripted_z_norm: float = 1.0
    """scripted: ‖z‖ commanded"""
    nthread: int = 2
    """physics threads"""
    progress: bool = True
    """tqdm progress bar (only where stderr is a terminal)"""
    rest: bool = False
    """robots that reached the goal rest there until the episode's end; reports falls and drift at rest"""
    broken_legs: tuple[str, ...] = ()
    """legs broken on every robot (Fig. 5; held folded)"""
    heading_fov_deg: float = 0.0
    """teachers only, a what-if for the student: the target headings as a head camera of this horizontal field of
    view [deg] and its range (``CameraConfig.max_range_m``) would show them (out of view: straight ahead, or the
    last sight with ``heading_memory``); 0: the true headings"""
    heading_memory: bool = False
    """with ``heading_fov_deg``: a target out of view reads its last sight, turned by the robot's yaw since"""
    env_overrides: dict[str, Any] = field(default_factory=dict)
    """extra ``HighEnvConfig`` fields (tests, experiments)"""

    def __post_init__(self) -> None:
        if self.robots < 1 or self.runs < 1:
            raise ValueError("robots and runs must be >= 1")
        if not self.seconds > 0.0:
            raise ValueError(f"seconds must be > 0, got {self.seconds}")
        bad = [t for t in self.tasks if t not in TASK_NAMES]
        if bad or not self.tasks:
            raise ValueError(f"unknown tasks {bad}; choose from {', '.join(TASK_NAMES)}")
        if not self.levels or any(k not in LEVEL_NUMBERS for k in self.levels):
            raise ValueError(f"levels must be among 1..5, got {list(self.levels)}")
        if not 0.0 < self.scripted_z_norm <= 1.0:
            raise ValueError(f"scripted_z_norm must be in (0, 1], got {self.scripted_z_norm}")
        if not 0.0 <= self.heading_fov_deg <= 360.0:
            raise ValueError(f"heading_fov_deg must be in [0, 360], got {self.heading_fov_deg}")
        if self.heading_memory and not self.heading_fov_deg:
            raise ValueError("heading_memory needs heading_fov_deg")
        if self.heading_fov_deg and self.policy in (SCRIPTED, STUDENT):
            raise ValueError(f"heading_fov_deg is for teachers: the {self.policy} policy reads no true headings")


class SightedHeadings:
    """Eq. (13)'s target headings [rad, yaw frame] as a camera would show them: ``heading_fov_deg`` of
    ``EvalTasksConfig`` (docs/student.md, "What a 60° camera allows"). No occlusion; one instance per episode."""

    def __init__(self, n_robots: int, fov_deg: float, range_m: float, memory: bool) -> None:
        self.half_fov_rad = 0.5 * np.radians(fov_deg)
        self.range_m = range_m
        self.memory = memory
        self.last_world_rad = np.full((n_robots, 2), np.nan)  # world heading of each target at its last sight

    def __call__(self, heading_rad: np.ndarray, distance_m: np.ndarray, yaw_rad: np.ndarray) -> np.ndarray:
        """(N, 2) shown headings from the true ones (N, 2), the distances to the targets (N, 2) [m], the yaws (N,)."""
        seen = (np.abs(heading_rad) <= self.half_fov_rad) & (distance_m <= self.range_m)
        world = heading_rad + yaw_rad[:, None]
        self.last_world_rad = np.where(seen, world, self.last_world_rad if self.memory else np.nan)
        shown = np.angle(np.exp(1j * (self.last_world_rad - yaw_rad[:, None])))
        return np.where(np.isnan(shown), 0.0, shown)


def _note(meta: dict[str, Any]) -> str:
    return str(meta.get("notes", "") or "")


def _teachers_note(notes: Sequence[str]) -> str:
    """One checkpoint's note as it is; for several, short enough for a title, keeping "not trained" warnings."""
    distinct = sorted(set(notes) - {""})
    if len(notes) <= 1 or len(distinct) <= 1:
        return distinct[0] if distinct else ""
    untrained = [n for n in distinct if "not trained" in n]
    return f"{len(notes)} teachers, one per task" + (f"; {untrained[0]}" if untrained else "")


def eval_tasks(cfg: EvalTasksConfig) -> dict[str, Any]:
    """Run the protocol of the module docstring; writes tasks.json and tasks.png and returns the JSON dict."""
    import torch
    from tqdm import tqdm

    from services.high.baselines import PROPOSED, pathways
    from services.high.env import HighEnvConfig, HighTaskEnv
    from services.high.policy_io import HIGH_ACT_DIM
    from services.high.scripted import ScriptedConfig, ScriptedController, calibration_for
    from services.learning.checkpoint import CheckpointError, load_policy, read_checkpoint

    torch.set_num_threads(1)  # small batches: more threads only spin against the physics threads
    from services.camera.depth import STUDENT_NOISE, CameraConfig
    from services.high.student import StudentPilot, load_student
    from services.runtime.observations import PROPRIO_DIM
    from services.sim.targets import target_distances

    student_path = student_checkpoint(cfg.policy)
    student = None if student_path is None else load_student(student_path)
    if student is not None and cfg.heading_fov_deg:
        raise ValueError(f"heading_fov_deg is for teachers: the student {student_path} reads no true headings")
    teachers = {} if cfg.policy == SCRIPTED or student is not None else teacher_paths(cfg.policy, cfg.tasks)
    tags = {path: read_checkpoint(path).get("baseline") for path in sorted(set(teachers.values()))}
    if len(set(tags.values())) > 1:
        raise ValueError(f"{cfg.policy}: policies of several methods in one evaluation: {tags}")
    pw = pathways(next(iter(tags.values()))) if tags else PROPOSED
    mid_path = cfg.mid_checkpoint or pw.default_mid_checkpoint
    mid_spec = pw.mid_spec
    if mid_spec is None and cfg.mid_checkpoint:
        raise ValueError(f"baseline {pw.baseline} has no mid level: --mid-checkpoint {cfg.mid_checkpoint} is not used")
    mid = None if mid_spec is None else load_policy(mid_path, mid_spec)
    loaded = {path: load_policy(path, pw.high_spec) for path in tags}
    high = {t: loaded[path] for t, path in teachers.items()}
    env_cfg_kw = dict(cfg.env_overrides)
    env_cfg_kw["baseline"] = pw.baseline
    env_cfg_kw["broken_legs"] = tuple(cfg.broken_legs)
    if cfg.rest:
        env_cfg_kw["rest_after_success"] = True
    from services.sim.scanner import HeightScanConfig

    scan = env_cfg_kw.get("scan", HeightScanConfig())
    for path, policy in loaded.items():
        n_heights = policy.field("heights").stop - policy.field("heights").start
        if n_heights != scan.nx * scan.ny:
            raise CheckpointError(path, f"has {n_heights} height samples, the env's grid has {scan.nx} x {scan.ny}")
    out_dir = Path(cfg.out_dir) if cfg.out_dir else _default_out(cfg.policy)
    out_dir.mkdir(parents=True, exist_ok=True)
    cells = [(t, k) for t in cfg.tasks for k in cfg.levels]
    n = cfg.robots * len(cells)
    task_of = np.repeat([cfg.tasks.index(t) for t, _ in cells], cfg.robots)
    level_of = np.repeat([k for _, k in cells], cfg.robots)
    scripted = ScriptedConfig(z_norm=cfg.scripted_z_norm)
    calibration = None
    if not high and student is None and mid is not None:
        calibration = calibration_for(mid, z_norm=scripted.z_norm)
    rows_of = {t: task_of == cfg.tasks.index(t) for t in cfg.tasks}
    hsl = next(iter(loaded.values())).field("target_heading") if loaded else slice(0, 0)
    per_run = []
    t0 = time.perf_counter()
    for r in range(cfg.runs):
        env_cfg = HighEnvConfig(
            n_robots=n, tasks=cfg.tasks, episode_s=cfg.seconds, seed=cfg.seed + r, nthread=cfg.nthread, **env_cfg_kw
        )
        with HighTaskEnv(mid, env_cfg, task_of=task_of, level=level_of) as env:
            controller = None if calibration is None else ScriptedController(calibration, n, scripted)
            cameras = None if student is None else env.cameras(noise=replace(STUDENT_NOISE, seed=cfg.seed + r))
            pilot = None if student is None else StudentPilot(student[0], n)  # one episode per robot: no resets
            sight = (
                SightedHeadings(n, cfg.heading_fov_deg, CameraConfig().max_range_m, cfg.heading_memory)
                if cfg.heading_fov_deg
                else None
            )
            obs = env.observation()
            bar = tqdm(
                range(env.max_decisions),
                desc=f"eval tasks run {r + 1}/{cfg.runs}",
                unit="decision",
                disable=None if cfg.progress else True,
            )
            for _ in bar:
                if controller is not None:
                    action = controller(env)
                elif pilot is not None and cameras is not None:  # the camera in the loop, no privileged input
                    action = np.zeros((n, HIGH_ACT_DIM), np.float64)
                    rows = np.flatnonzero(~env.done)
                    if rows.size:
                        depth = env.depth_images(cameras, ~env.done)[rows]
                        action[rows] = pilot(depth, obs[rows, :PROPRIO_DIM], rows)[0]
                else:
                    if sight is not None:  # what-if: the headings a camera would show (docs/student.md)
                        obs = obs.copy()
                        obs[:, hsl] = sight(obs[:, hsl], target_distances(env.torso_xy_m, env.targets_m), env.yaw_rad)
                    action = np.empty((n, env.act_dim), np.float32)
                    for t, rows in rows_of.items():
                        action[rows] = high[t](obs[rows])
                out = env.step(action)
                obs = out.obs
                if out.done.all() and not env.resting.any():
                    break
            bar.close()
            if cameras is not None:
                cameras.close()
            per_run.append(env.episode_stats())
    wall_s = time.perf_counter() - t0
    tasks_out: dict[str, Any] = {}
    for t in cfg.tasks:
        levels_out: dict[str, Any] = {}
        for k in cfg.levels:
            m = (task_of == cfg.tasks.index(t)) & (level_of == k)
            succ = np.array([s.success[m].mean() for s in per_run])
            goal = np.concatenate([s.time_to_goal_s[m][s.success[m]] for s in per_run])
            fell = np.concatenate([s.fell[m] for s in per_run])
            minutes = sum(float(s.time_s[m].sum()) for s in per_run) / 60.0
            coll = sum(int(s.collisions[m].sum()) for s in per_run)
            levels_out[str(k)] = {
                "success_mean": rate(succ),
                "success_std": round(float(succ.std()), 4),
                "time_to_goal_s": mean_time_to_goal_s(goal),
                "fall_rate": rate(fell),
                "collisions_per_min": round(coll / minutes, 3) if minutes > 0 else 0.0,
            }
            if cfg.rest:
                rested = np.concatenate([s.fell_at_rest[m][s.success[m]] for s in per_run])
                drift = np.concatenate([s.rest_drift_m[m][s.success[m]] for s in per_run])
                levels_out[str(k)]["fell_after_success"] = rate(rested) if rested.size else None
                levels_out[str(k)]["rest_drift_m"] = round(float(drift.mean()), 4) if drift.size else None
        tasks_out[t] = {"levels": levels_out}
    result: dict[str, Any] = {
        "tasks": tasks_out,
        "policy": cfg.policy,
        "policy_kind": SCRIPTED if calibration is not None else STUDENT if student is not None else "teachers",
        "policy_note": _note(student[1])
        if student is not None
        else _teachers_note([_note(p.meta) for p in loaded.values()]),
        "teachers": {t: str(path) for t, path in teachers.items()},
        "baseline": pw.baseline,
        "mid_checkpoint": str(mid_path),
        "mid_note": "" if mid is None else _note(mid.meta),
        "robots": cfg.robots,
        "seconds": cfg.seconds,
        "runs": cfg.runs,
        "seed": cfg.seed,
        "wall_s": round(wall_s, 2),
    }
    if calibration is not None:
        result["scripted_z_norm"] = scripted.z_norm
    if student_path is not None:
        result["student"] = str(student_path)
        result["camera_noise"] = runs.config_to_dict(STUDENT_NOISE)
    if cfg.rest:
        result["rest"] = True
    if cfg.heading_fov_deg:
        result["heading_fov_deg"] = cfg.heading_fov_deg
        result["heading_memory"] = cfg.heading_memory
    if cfg.broken_legs:
        result["broken_legs"] = list(cfg.broken_legs)
    result["png"] = str(plot_tasks(result, out_dir / "tasks.png"))
    result["json"] = str(out_dir / "tasks.json")
    (out_dir / "tasks.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def teacher_paths(policy: str, tasks: Sequence[str]) -> dict[str, str]:
    """task -> checkpoint path: one checkpoint file for every task, or ``<folder>/<task>/policy.pt`` per task.
    FileNotFoundError (one line) naming what is missing."""
    p = Path(policy)
    if p.is_file():
        return {t: str(p) for t in tasks}
    if p.is_dir():
        missing = [t for t in tasks if not (p / t / "policy.pt").is_file()]
        if missing:
            raise FileNotFoundError(
                f"{policy}: no teacher for {', '.join(missing)} (expected {policy}/<task>/policy.pt); "
                f"choose --tasks or --policy scripted"
            )
        return {t: str(p / t / "policy.pt") for t in tasks}
    raise FileNotFoundError(f"{policy}: no such checkpoint or folder of <task>/policy.pt teachers")


def student_checkpoint(policy: str) -> Path | None:
    """The student checkpoint ``policy`` names (``student``: the shipped one), None for scripted or teachers.
    FileNotFoundError (one line) for ``student`` without a shipped student."""
    if policy == STUDENT:
        if not Path(DEFAULT_STUDENT).is_file():
            raise FileNotFoundError(f"--policy student: no {DEFAULT_STUDENT}; train one with `cns train student`")
        return Path(DEFAULT_STUDENT)
    p = Path(policy)
    if p.is_file():
        from services.learning.checkpoint import read_checkpoint

        if read_checkpoint(p)["level"] == "student":
            return p
    return None


def _default_out(policy: str) -> Path:
    """runs/eval_tasks/<scripted, the folder of teachers, or the checkpoint's folder>: never into checkpoints/."""
    if policy in (SCRIPTED, STUDENT):
        return Path("runs") / "eval_tasks" / policy
    folder = Path(policy) if Path(policy).is_dir() else Path(policy).resolve().parent
    return Path("runs") / "eval_tasks" / folder.name


def policy_label(result: dict[str, Any]) -> str:
    """The policy as the PNG names it, with its note (e.g. "random init, not trained")."""
    label = str(result["policy"])
    if result.get("policy_note"):
        label += f" ({result['policy_note']})"
    if not result["mid_checkpoint"]:
        return f"{label}; no mid level"
    mid = f"mid {result['mid_checkpoint']}" + (f" ({result['mid_note']})" if result.get("mid_note") else "")
    return f"{label}; {mid}"


def plot_tasks(result: dict[str, Any], out: Path) -> Path:
    """Fig. 4c: success per level (mean ± std over runs), one panel per task."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(result["tasks"])
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.2 * len(tasks) + 0.6, 3.4), sharey=True, squeeze=False)
    for ax, t in zip(axes[0], tasks, strict=True):
        levels = result["tasks"][t]["levels"]
        ks = list(levels)
        mean = [levels[k]["success_mean"] for k in ks]
        std = [levels[k]["success_std"] for k in ks]
        x = np.arange(len(ks))
        ax.bar(x, mean, yerr=std, capsize=3, color="tab:blue", alpha=0.85)
        for xi, m, sd in zip(x, mean, std, strict=True):
            ax.text(xi, min(m + sd + 0.03, 1.08), f"{m:.2f}", ha="center", fontsize=7)
        ax.set_xticks(x, [f"{k}\nF {levels[k]['fall_rate']:.2f}" for k in ks], fontsize=7)
        ax.set_title(t)
        ax.set_xlabel("difficulty level (F = fall rate)")
        ax.set_ylim(0.0, 1.15)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("success rate")
    fig.suptitle(
        f"{policy_label(result)}\n{result['robots']} robots x {result['runs']} runs, {result['seconds']:g} s",
        fontsize=8,
    )
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


# -- command line ------------------------------------------------------------------------------------
FLAGS: tuple[Flag, ...] = (
    Flag(
        "policy",
        help=f"a folder of teachers <folder>/<task>/policy.pt ({DEFAULT_TEACHERS}: the shipped ones; "
        "checkpoints/baselines/<name>: a Fig. 4c baseline's), one high-level checkpoint for every task, or 'scripted' "
        "(the reference controller)",
    ),
    Flag("mid_checkpoint"),
    Flag("robots"),
    Flag("seconds"),
    Flag("runs"),
    Flag("tasks", choices=TASK_NAMES, unique=True),
    Flag("levels", choices=LEVEL_NUMBERS, unique=True),
    Flag("seed"),
    Flag("scripted_z_norm", "--z-norm"),
    Flag("out_dir", "--out"),
    Flag("nthread", "--physics-threads"),
    Flag("rest"),
    Flag("broken_legs", "--broken-leg", choices=LEG_NAMES, unique=True),
    Flag("heading_fov_deg", "--heading-fov"),
    Flag("heading_memory"),
)
"""the flags of ``cns eval tasks``, from ``EvalTasksConfig``"""


@one_line_errors("cns eval tasks")
def run_eval_tasks(args: argparse.Namespace) -> int:
    """``cns eval tasks`` entry: the exit code (2 with one line on stderr for a bad checkpoint or argument)."""
    result = eval_tasks(replace(apply_flags(EvalTasksConfig(), args, FLAGS), progress=not args.json))
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"policy  {policy_label(result)}")
    print(f"{'task':<8}{'level':>6}{'success':>16}{'t_goal [s]':>12}{'falls':>8}{'coll/min':>10}")
    for t, row in result["tasks"].items():
        for k, c in row["levels"].items():
            tg = "-" if c["time_to_goal_s"] is None else f"{c['time_to_goal_s']:.1f}"
            print(
                f"{t:<8}{k:>6}{c['success_mean']:>10.2f} ± {c['success_std']:.2f}{tg:>12}"
                f"{c['fall_rate']:>8.2f}{c['collisions_per_min']:>10.2f}"
            )
    print(f"wall_s  {result['wall_s']}\npng     {result['png']}\njson    {result['json']}")
    return 0


HELP = "Fig. 4c task test of a high-level policy (or the scripted one): success per task and level"
"""the one line ``cns eval --help`` shows"""
DESCRIPTION = """Every chosen task and level with --robots robots for --seconds, --runs times (seeds seed, seed + 1,
...), under the frozen mid policy. Writes tasks.json (success mean/std over runs, time to goal, fall
rate, collisions per minute per task and level) and tasks.png (Fig. 4c). The paper's protocol is the
default: 100 robots, 60 s, 5 runs."""
"""what ``cns eval tasks --help`` says above the flags"""
COMMAND = ConfigCommand("tasks", EvalTasksConfig, lambda: FLAGS, run_eval_tasks, HELP, DESCRIPTION)
"""``cns eval tasks``"""


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``tasks`` to the sub-commands of ``cns eval`` (sets ``func``)."""
    COMMAND.add_to(subparsers)
