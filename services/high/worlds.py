"""``cns eval worlds``: the learned hierarchy zero-shot in the unknown environments of Fig. 6 (Results §2.6).

Worlds: the five unknown environments of ``services.sim.environments`` (rough ground, a curb, a cave, a stone bridge,
the combined course), the combined course with a leg broken (``course-broken``: ``broken_leg``, held folded as in
Fig. 5), and any user height map (``--terrain FILE``, as ``cns walk --terrain``). None of them was trained on.

Policy: the depth-image student (``student``: the shipped ``checkpoints/student/policy.pt``, or a student checkpoint)
with the camera in the loop (``RobotCameras``, the student's noise), or one teacher checkpoint, which reads the
privileged height samples of the world (``HeightScanner``) and the target headings: the teachers were trained on one
task each, so in an unknown world no teacher is "its" teacher; the student is the method's answer there.

Protocol: per world and run, ``robots`` robots on the same world (run r: world and targets drawn from seed + r, its
own initial-state noise), ``seconds`` long (``course_seconds`` on the combined course: four obstacles in one), the
high level every 120 ticks, the mid policy every 12, the outcome after every mid step (``targets.episode_outcome``,
latched at the first success or fall: the one rule ``cns eval tasks`` uses); a robot that reached the goal rests
there (the rest command, as on the bus).

JSON (``worlds.json`` in ``out_dir``, printed with ``--json``)::

    {"worlds": {NAME: {"success_mean", "success_std", "progress_mean", "fall_rate", "time_to_goal_s",
                       "broken_legs", "seconds", "description"}},
     "policy", "policy_kind", "policy_note", "robots", "seconds", "course_seconds", "runs", "seed", "wall_s",
     "png", "json"}

- ``progress_mean``: mean over every robot of every run of the way made to the final target at the end of its
  episode (``targets.progress``: 0 at the start, 1 on the target, latched at success or fall).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from services.constants import CPG_DT_S, HIGH_PERIOD_TICKS, LEG_NAMES, MID_PERIOD_TICKS
from services.flags import ConfigCommand, Flag, apply_flags, one_line_errors
from services.high.eval import DEFAULT_MID_CHECKPOINT, STUDENT, student_checkpoint
from services.runtime.episode import mean_time_to_goal_s, rate
from services.sim.environments import ENVIRONMENTS

BROKEN_COURSE = "course-broken"
"""the combined course with ``broken_leg`` broken"""
WORLDS: tuple[str, ...] = (*ENVIRONMENTS, BROKEN_COURSE)
"""every built-in world, in Fig. 6's order"""


@dataclass(frozen=True)
class EvalWorldsConfig:
    """The Fig. 6 test of a high-level policy in worlds it never saw."""

    policy: str = STUDENT
    """``student`` (the shipped one), a student checkpoint, or one teacher checkpoint (privileged heights)"""
    worlds: tuple[str, ...] = WORLDS
    """built-in worlds to test"""
    terrains: tuple[str, ...] = ()
    """user height maps (grayscale PNG or .npy), each one more world"""
    scale_xy_m: float = 0.02
    """user maps: metres per pixel"""
    scale_z_m: float = 0.1
    """user maps: metres for full white"""
    broken_leg: str = "LM"
    """the leg broken on ``course-broken``"""
    robots: int = 20
    """robots per world and run"""
    seconds: float = 60.0
    """episode length [s] (Fig. 4c's, for worlds with one obstacle, 2.5-5.3 m of way as the tasks' 2.2-4.4 m)"""
    course_seconds: float = 150.0
    """episode length on the combined course and course-broken [s]: four obstacles over 10.2-10.4 m of way, the
    stairs task's 60 s for its 4.4 m scaled to that length (141 s), rounded up"""
    runs: int = 1
    """experiments, each with its own seed"""
    seed: int = 0
    """run r uses seed + r (world, targets, initial noise, camera noise)"""
    mid_checkpoint: str = DEFAULT_MID_CHECKPOINT
    """the frozen mid policy underneath"""
    out_dir: str = "runs/eval_worlds"
    """where worlds.json and worlds.png go"""
    nthread: int = 2
    """physics threads"""
    progress: bool = True
    """tqdm progress bar (only where stderr is a terminal)"""

    def __post_init__(self) -> None:
        if self.robots < 1 or self.runs < 1:
            raise ValueError("robots and runs must be >= 1")
        if not (self.seconds > 0.0 and self.course_seconds > 0.0):
            raise ValueError(f"seconds and course_seconds must be > 0, got {self.seconds}, {self.course_seconds}")
        bad = [w for w in self.worlds if w not in WORLDS]
        if bad:
            raise ValueError(f"unknown worlds {bad}; choose from {', '.join(WORLDS)}")
        if not self.worlds and not self.terrains:
            raise ValueError("no world to test: name --worlds or give --terrain FILE")
        if self.broken_leg not in LEG_NAMES:
            raise ValueError(f"broken_leg must be one of {', '.join(LEG_NAMES)}, got {self.broken_leg!r}")
        missing = [t for t in self.terrains if not Path(t).is_file()]
        if missing:
            raise ValueError(f"no such height map: {', '.join(missing)}")


def _scene(cfg: EvalWorldsConfig, world: str, seed: int) -> Any:
    from services.sim import tasks

    if world in ENVIRONMENTS:
        return tasks.build_environment(world, seed)
    if world == BROKEN_COURSE:
        return tasks.build_environment("course", seed)
    return tasks.build_user(world, cfg.scale_xy_m, cfg.scale_z_m, seed=seed)


def world_seconds(cfg: EvalWorldsConfig, world: str) -> float:
    """Episode length [s] on ``world``: ``course_seconds`` on the combined course (with or without a leg broken)."""
    return cfg.course_seconds if world in ("course", BROKEN_COURSE) else cfg.seconds


def _run_world(cfg: EvalWorldsConfig, world: str, seed: int, decide: Any, mid: Any, student: bool) -> dict[str, Any]:
    """One run on one world: (success, fell, progress, time to goal) per robot."""
    from services.camera.depth import STUDENT_NOISE
    from services.camera.robots import RobotCameras
    from services.high.policy_io import REST_ACTION, decode_action
    from services.mid.lsd import policy_observation
    from services.runtime.vec_runtime import RuntimeConfig, VecRuntime
    from services.sim.scanner import HeightScanner
    from services.sim.targets import episode_outcome

    scene = _scene(cfg, world, seed)
    model = scene.model()
    n = cfg.robots
    targets = np.broadcast_to(scene.targets_m, (n, 2, 2)).copy()
    success, fell = np.zeros(n, bool), np.zeros(n, bool)
    progress, t_goal = np.zeros(n), np.full(n, np.nan)
    seconds = world_seconds(cfg, world)
    ticks = round(seconds / CPG_DT_S)
    cams = RobotCameras.for_terrain(scene.terrain, noise=replace(STUDENT_NOISE, seed=seed)) if student else None
    try:
        with VecRuntime(RuntimeConfig(n_robots=n, seed=seed, nthread=cfg.nthread), model=model) as rt:
            if world == BROKEN_COURSE:
                rt.damage.set(cfg.broken_leg, True)
            scanner = None if student else HeightScanner(model)
            start_xy = rt.torso_xyz()[:, :2].copy()
            z = np.zeros((n, 2))
            while rt.tick < ticks:
                if rt.tick % HIGH_PERIOD_TICKS == 0:
                    done = success | fell
                    action = np.broadcast_to(REST_ACTION, (n, REST_ACTION.size)).astype(np.float64)
                    live = ~done
                    if live.any():
                        action[live] = decide(rt, scanner, cams, targets, live)
                    delta, z, z_norm = decode_action(action)
                    rt.set_lateral(delta, z_norm, rest=success.copy())
                rt.cpg.set_action(np.asarray(mid(policy_observation(rt, z)), dtype=np.float64))
                rt.step_ticks(min(MID_PERIOD_TICKS, ticks - rt.tick))
                time_s = rt.tick * CPG_DT_S  # [s]
                out = episode_outcome(time_s, start_xy, rt.torso_xyz(), rt.torso_quat(), targets, seconds)
                new = ~(success | fell)
                progress[new] = out.progress[new]
                t_goal[new & out.success] = time_s
                success |= new & out.success
                fell |= new & out.fell
    finally:
        if cams is not None:
            cams.close()
    return {"success": success, "fell": fell, "progress": progress, "time_to_goal_s": t_goal,
            "description": scene.terrain.description}  # fmt: skip


def eval_worlds(cfg: EvalWorldsConfig) -> dict[str, Any]:
    """Run the protocol of the module docstring; writes worlds.json and worlds.png and returns the JSON dict."""
    import torch
    from tqdm import tqdm

    from services.high.policy_io import HIGH_SPEC, high_observation_vector, privileged_terrain_arrays
    from services.high.student import StudentPilot, load_student
    from services.learning.checkpoint import load_policy
    from services.mid.policy_io import MID_SPEC, clip_proprio
    from services.robot.frames import yaw_from_quat

    torch.set_num_threads(1)
    mid = load_policy(cfg.mid_checkpoint, MID_SPEC)
    student_path = student_checkpoint(cfg.policy)
    if student_path is not None:
        net, meta = load_student(student_path)
        pilot = StudentPilot(net, cfg.robots)

        def decide(rt: Any, scanner: Any, cams: Any, targets: np.ndarray, live: np.ndarray) -> np.ndarray:
            if rt.tick == 0:  # a new run
                pilot.reset()
            depth = cams.render(rt.qpos(), targets, live)[live]
            s = clip_proprio(rt.proprioception()[live]).astype(np.float32)
            return pilot(depth, s, np.flatnonzero(live))[0]

        note, kind = str(meta.get("notes", "") or ""), STUDENT
    else:
        teacher = load_policy(cfg.policy, HIGH_SPEC)

        def decide(rt: Any, scanner: Any, cams: Any, targets: np.ndarray, live: np.ndarray) -> np.ndarray:
            h, d = privileged_terrain_arrays(scanner, rt.torso_xyz(), yaw_from_quat(rt.torso_quat()), targets)
            o = high_observation_vector(rt.proprioception(), h, d)[live]
            return np.asarray(teacher(o), dtype=np.float64).reshape(int(live.sum()), -1)

        note, kind = str(teacher.meta.get("notes", "") or ""), "teacher"
    worlds = (*cfg.worlds, *cfg.terrains)
    t0 = time.perf_counter()
    out_worlds: dict[str, Any] = {}
    bar = tqdm(total=len(worlds) * cfg.runs, desc="eval worlds", unit="run", disable=None if cfg.progress else True)
    for w in worlds:
        per_run = []
        for r in range(cfg.runs):
            per_run.append(_run_world(cfg, w, cfg.seed + r, decide, mid, student_path is not None))
            bar.update(1)
        succ = np.array([p["success"].mean() for p in per_run])
        goal = np.concatenate([p["time_to_goal_s"][p["success"]] for p in per_run])
        out_worlds[Path(w).name if w in cfg.terrains else w] = {
            "success_mean": rate(succ),
            "success_std": round(float(succ.std()), 4),
            "progress_mean": round(float(np.concatenate([p["progress"] for p in per_run]).mean()), 4),
            "fall_rate": rate(np.concatenate([p["fell"] for p in per_run])),
            "time_to_goal_s": mean_time_to_goal_s(goal),
            "broken_legs": [cfg.broken_leg] if w == BROKEN_COURSE else [],
            "seconds": world_seconds(cfg, w),
            "description": per_run[0]["description"],
        }
    bar.close()
    out_dir = Path(cfg.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {
        "worlds": out_worlds,
        "policy": str(student_path) if student_path is not None else cfg.policy,
        "policy_kind": kind,
        "policy_note": note,
        "mid_checkpoint": cfg.mid_checkpoint,
        "robots": cfg.robots,
        "seconds": cfg.seconds,
        "course_seconds": cfg.course_seconds,
        "runs": cfg.runs,
        "seed": cfg.seed,
        "wall_s": round(time.perf_counter() - t0, 2),
    }
    result["png"] = str(plot_worlds(result, out_dir / "worlds.png"))
    result["json"] = str(out_dir / "worlds.json")
    (out_dir / "worlds.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def plot_worlds(result: dict[str, Any], out: Path) -> Path:
    """Fig. 6a's reading: success and progress per world (bars), fall rate under each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(result["worlds"])
    rows = [result["worlds"][w] for w in names]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(1.3 * len(names) + 1.5, 3.4))
    ax.bar(x - 0.2, [r["success_mean"] for r in rows], 0.4, yerr=[r["success_std"] for r in rows], capsize=3,
           label="success", color="tab:blue")  # fmt: skip
    ax.bar(x + 0.2, [r["progress_mean"] for r in rows], 0.4, label="progress to target", color="tab:green")
    ax.set_xticks(x, [f"{w}\nF {r['fall_rate']:.2f}" for w, r in zip(names, rows, strict=True)], fontsize=7)
    ax.set_ylim(0.0, 1.15)
    ax.set_ylabel("fraction")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(
        f"{result['policy_kind']} {Path(result['policy']).parent.name}, zero-shot (F = fall rate)\n"
        f"{result['robots']} robots x {result['runs']} runs, {result['seconds']:g} s"
        + (f" (course {result['course_seconds']:g} s)" if "course_seconds" in result else ""),
        fontsize=8,
    )
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


# -- command line ------------------------------------------------------------------------------------
FLAGS: tuple[Flag, ...] = (
    Flag("policy"),
    Flag("worlds", choices=WORLDS, unique=True),
    Flag("terrains", "--terrain"),
    Flag("scale_xy_m", "--scale-xy"),
    Flag("scale_z_m", "--scale-z"),
    Flag("broken_leg", choices=LEG_NAMES),
    Flag("robots"),
    Flag("seconds"),
    Flag("course_seconds"),
    Flag("runs"),
    Flag("seed"),
    Flag("mid_checkpoint"),
    Flag("out_dir", "--out"),
    Flag("nthread", "--physics-threads"),
)
"""the flags of ``cns eval worlds``, from ``EvalWorldsConfig``"""


@one_line_errors("cns eval worlds")
def run_eval_worlds(args: argparse.Namespace) -> int:
    """``cns eval worlds`` entry: the exit code (2 with one line on stderr for a bad checkpoint or argument)."""
    result = eval_worlds(replace(apply_flags(EvalWorldsConfig(), args, FLAGS), progress=not args.json))
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"policy  {result['policy_kind']} {result['policy']}")
    print(f"{'world':<16}{'success':>16}{'progress':>10}{'t_goal [s]':>12}{'falls':>8}{'episode [s]':>13}")
    for w, c in result["worlds"].items():
        tg = "-" if c["time_to_goal_s"] is None else f"{c['time_to_goal_s']:.1f}"
        print(f"{w:<16}{c['success_mean']:>10.2f} ± {c['success_std']:.2f}{c['progress_mean']:>10.2f}{tg:>12}"
              f"{c['fall_rate']:>8.2f}{c['seconds']:>13g}")  # fmt: skip
    print(f"wall_s  {result['wall_s']}\npng     {result['png']}\njson    {result['json']}")
    return 0


HELP = "Fig. 6 zero-shot test in unknown worlds (rough, curb, cave, bridge, course, course with a broken leg)"
"""the one line ``cns eval --help`` shows"""
DESCRIPTION = """The student (default; the camera in the loop) or one teacher checkpoint, zero-shot, in the five
unknown environments of Fig. 6, the combined course with a leg broken, and any --terrain height map: --robots robots
per world for --seconds (the combined course: --course-seconds), --runs times. Writes worlds.json (success, progress
to the final target, falls, time to goal per world) and worlds.png."""
"""what ``cns eval worlds --help`` says above the flags"""
COMMAND = ConfigCommand("worlds", EvalWorldsConfig, lambda: FLAGS, run_eval_worlds, HELP, DESCRIPTION)
"""``cns eval worlds``"""


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``worlds`` to the sub-commands of ``cns eval`` (sets ``func``)."""
    COMMAND.add_to(subparsers)
