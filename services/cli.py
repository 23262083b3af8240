"""The ``cns`` command line. Argument parsing lives here only; each command calls a library function.

Bad arguments give one readable line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence

# Headless by default: MuJoCo picks its GL backend when first imported, so this must come first.
os.environ.setdefault("MUJOCO_GL", "egl")

from services import __version__
from services.clitools import CliError, dispatch, positive_float
from services.constants import LEG_NAMES
from services.cpg.oscillator import CpgVariant
from services.sim.environments import ENVIRONMENTS
from services.sim.tasks import N_LEVELS, Task


def _fraction(text: str) -> float:
    v = float(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {v}")
    return v


def _positive_int(text: str) -> int:
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


# -- cns walk --------------------------------------------------------------------------------------
def _scene_from_args(args: argparse.Namespace):
    """The task course of --task/--level, --env or --terrain (None: flat ground)."""
    from services.sim import tasks
    from services.sim.targets import ON_AXIS

    chosen = [x for x in (args.task, args.env, args.terrain) if x]
    if len(chosen) > 1:
        raise CliError("choose one of --task, --env and --terrain")
    try:
        if args.task:  # the CPG alone cannot steer: both targets on the course axis (docs/terrain.md)
            return tasks.build_task(args.task, args.level, args.seed, ranges=ON_AXIS)
        if args.env:
            return tasks.build_environment(args.env, args.seed, ranges=ON_AXIS)
        if args.terrain:
            return tasks.build_user(args.terrain, args.scale_xy, args.scale_z, seed=args.seed, ranges=ON_AXIS)
    except ValueError as e:
        raise CliError(str(e)) from e
    return None


def _cmd_walk(args: argparse.Namespace) -> int:
    from services.cpg.morphology import morphology_from_kwargs
    from services.cpg.oscillator import CpgVariant
    from services.runtime.walk import WalkConfig, walk

    try:
        morph = morphology_from_kwargs(l=args.l, h=args.h, gp=args.gp, gc=args.gc, wy=args.wy)
    except ValueError as e:
        raise CliError(str(e)) from e
    scene = _scene_from_args(args)
    from services.sim.damage import leg_index

    for leg in args.broken_leg:
        try:
            leg_index(leg)
        except ValueError as e:
            raise CliError(str(e)) from e
    cfg = WalkConfig(
        scene=scene,
        broken_legs=tuple(args.broken_leg),
        seconds=args.seconds,
        morphology=morph,
        z_norm=args.z_norm,
        robots=args.robots,
        seed=args.seed,
        variant=CpgVariant(args.variant),
        record=bool(args.video or args.gait_plot),
        progress=not args.json,
    )
    metrics, rec, rt = walk(cfg)
    if rec is not None:
        qpos, contact, phase = rec.arrays()
        if args.gait_plot:
            from services.figures.gait import gait_plot

            metrics["gait_plot"] = str(gait_plot(contact, phase, args.gait_plot))
        if args.video:
            from services.tools.video import render_video

            metrics["video"] = str(render_video(rt.model, qpos, args.video, progress=not args.json))
    rt.close()
    if args.json:
        print(json.dumps(metrics))
    else:
        width = max(len(k) for k in metrics)
        for k, v in metrics.items():
            print(f"{k:<{width}}  {v}")
    return 0


# -- cns bench ---------------------------------------------------------------------------------------
def _cmd_damage(args: argparse.Namespace) -> int:
    import time

    from schemas.leg_damage_pb2 import LegDamage
    from services.bus.config import BusConfig
    from services.bus.node import Node
    from services.sim.damage import leg_index

    try:
        k = leg_index(args.leg)
    except ValueError as e:
        raise CliError(str(e)) from e
    with Node("cli", BusConfig.from_env()) as node:
        out, watch = node.output("leg_damage"), node.watch()
        end = time.monotonic() + args.timeout
        while not watch.alive("sim"):
            if time.monotonic() > end:
                raise CliError(f"no sim on the bus after {args.timeout} s (CNS_ZENOH_HUB={node.bus.hub})")
            watch.poll()
            time.sleep(0.05)
        time.sleep(0.2)  # let the subscription meet the sim
        out.put(LegDamage(leg_index=k, broken=not args.repair), 0)
        time.sleep(0.2)
    print(f"{'repaired' if args.repair else 'broke'} leg {args.leg.upper()}")
    return 0


def _cmd_topics(args: argparse.Namespace) -> int:
    from schemas.topics import load_topics, render_markdown

    if args.json:
        print(json.dumps([t.__dict__ for t in load_topics()], default=list))
    else:
        print(render_markdown(robot=args.robot))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="cns",
        description="cns: a CNS-inspired hierarchical controller for an 18-DOF hexapod "
        "(CPG spinal cord, skill cerebellum, task cortex) on MuJoCo and Zenoh.",
    )
    p.add_argument("--version", action="version", version=f"cns {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    w = sub.add_parser(
        "walk",
        help="headless CPG-only walk in-process; prints distance, heading, falls",
        description="Walk with the CPG alone (neutral mu, omega: the tripod gait from the independent phase "
        "alpha), in the vectorised in-process runtime. Morphology options use the paper's symbols "
        "(Table 1); unset ones keep the defaults of services/cpg/morphology.py.",
    )
    w.add_argument("--seconds", type=positive_float, default=20.0, help="simulated time [s] (default 20)")
    w.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    w.add_argument("--l", type=float, help="step length l [m], Table 1 range [-0.12, 0.12]; < 0 walks backward")
    w.add_argument("--h", type=float, help="body height h [m], [0.02, 0.08]")
    w.add_argument("--gp", type=float, help="ground penetration g_p [m], [0.03, 0.06]")
    w.add_argument("--gc", type=float, help="ground clearance g_c [m], [0.04, 0.08]")
    w.add_argument("--wy", type=float, help="width factor w_y [-], [1.1, 1.5]")
    w.add_argument(
        "--z-norm", type=_fraction, default=0.5, help="skill norm ||z|| in [0, 1]: sets omega_m (default 0.5)"
    )
    w.add_argument("--robots", type=_positive_int, default=1, help="robots walking side by side (metrics are means)")
    w.add_argument("--seed", type=int, default=0, help="seed of the initial-state noise")
    w.add_argument("--variant", choices=tuple(CpgVariant), default="paper", help="CPG variant (baselines of Fig. 4c)")
    w.add_argument("--task", choices=tuple(Task), help="walk a task course (docs/terrain.md)")
    w.add_argument(
        "--level",
        type=int,
        choices=range(1, N_LEVELS + 1),
        default=1,
        metavar=f"1..{N_LEVELS}",
        help="task level (default 1)",
    )
    w.add_argument("--env", choices=ENVIRONMENTS, help="an unknown environment (Fig. 6)")
    w.add_argument("--terrain", metavar="FILE", help="your height map (grayscale PNG or .npy)")
    w.add_argument("--scale-xy", type=positive_float, default=0.02, help="--terrain: metres per pixel")
    w.add_argument("--scale-z", type=positive_float, default=0.1, help="--terrain: metres for full white")
    w.add_argument("--broken-leg", action="append", default=[], choices=LEG_NAMES, help="break a leg (Fig. 5)")
    w.add_argument("--video", metavar="OUT.mp4", help="render robot 0 headless (MUJOCO_GL=egl or osmesa)")
    w.add_argument("--gait-plot", metavar="OUT.png", help="stance/swing diagram per leg like Fig. 2b")
    w.set_defaults(func=_cmd_walk)

    d = sub.add_parser(
        "damage",
        help="break (or --repair) one leg of the running sim (Fig. 5)",
        description="Send a LegDamage command to the sim on the bus: the leg's joints are held folded and its "
        "encoders read constants until repaired.",
    )
    d.add_argument("leg", choices=LEG_NAMES, help="the leg")
    d.add_argument("--repair", action="store_true", help="repair instead of break")
    d.add_argument("--timeout", type=positive_float, default=10.0, help="how long to look for the sim [s]")
    d.set_defaults(func=_cmd_damage)

    t = sub.add_parser("topics", help="the bus topic table (keys, messages, rates, publishers)")
    t.add_argument("--json", action="store_true", help="as JSON")
    t.add_argument("--robot", default="phage", help="robot name in the keys")
    t.set_defaults(func=_cmd_topics)

    from services.launcher.cli import add_commands as add_launcher_commands
    from services.recorder.cli import add_commands as add_recorder_commands

    add_launcher_commands(sub)
    add_recorder_commands(sub)
    from services.bus.certs_cli import add_commands as add_certs_command

    add_certs_command(sub)  # cns certs: the secure profile's certificates

    from services.sim.terrain_cli import add_commands as add_terrain_commands

    add_terrain_commands(sub)

    from services.high.train import add_commands as add_train_high
    from services.high.train_student import add_commands as add_train_student
    from services.mid.eval import add_commands as add_eval_skills
    from services.mid.train import add_commands as add_train_mid

    tr = sub.add_parser(
        "train", help="train a level's policy (mid: LSD + SAC skill discovery; high: a task's teacher, SAC)"
    )
    trs = tr.add_subparsers(dest="train", metavar="LEVEL")
    trs.required = True
    add_train_mid(trs)
    add_train_high(trs)
    add_train_student(trs)
    ev = sub.add_parser("eval", help="evaluate trained policies (skills: Fig. 3b; tasks: Fig. 4c; worlds: Fig. 6)")
    evs = ev.add_subparsers(dest="eval", metavar="WHAT")
    evs.required = True
    add_eval_skills(evs)
    from services.high.eval import add_commands as add_eval_tasks

    add_eval_tasks(evs)
    from services.high.worlds import add_commands as add_eval_worlds

    add_eval_worlds(evs)
    from services.tools.morph_plot import add_commands as add_plot_morph
    from services.tools.skill_plot import add_commands as add_plot_skill

    pl = sub.add_parser(
        "plot", help="figures from recordings (morph: m_p and ω_m, Fig. 4d / 6b; skill: z per decision, Fig. 6c)"
    )
    pls = pl.add_subparsers(dest="plot", metavar="WHAT")
    pls.required = True
    add_plot_morph(pls)
    add_plot_skill(pls)
    from services.tools.demo import add_commands as add_demo
    from services.tools.render import add_commands as add_render

    add_render(sub)
    add_demo(sub)
    from services.tools.report import add_commands as add_report_commands

    add_report_commands(sub)  # cns report, cns figure

    from services.bench.cli import add_commands as add_bench_commands

    add_bench_commands(sub)
    from services.soak.cli import add_commands as add_soak_commands

    add_soak_commands(sub)  # cns soak: the stack hurt at random, then checked
    return p


def main(argv: Sequence[str] | None = None) -> int:
    return dispatch("cns", build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
