"""``cns demo`` (``make demo``): the whole stack on the bus crossing a task course, recorded, rendered, summarised.

1. ``cns up --task alley --level 5 --seed 0 --duration 120 --json`` as a subprocess: sim, cpg, mid, high (the
   launch file's high level: the depth-image student, ``checkpoints/student/``) and camera as processes on Zenoh,
   and the recorder writing ``runs/<run>.mcap``; the services' output goes to ``runs/demo.log``. The demo watches
   the bus (the sim's ``privileged_terrain.final_reached`` and ``clock``) and stops the stack (SIGINT, as Ctrl-C)
   ``REST_S`` of sim time after the final target, at the latest after ``--duration``;
2. ``cns render`` of that recording to ``runs/demo.mp4``, up to ``REST_S`` after the final target (all of it
   when the course was not crossed);
3. the summary: course crossed (yes / no, time to goal), fell, what ran, where the files are.

The course (README "Demo" has the numbers of the pick): alley level 5, walls 0.48 m apart under a 0.17 m roof
(docs/terrain.md), the one level-5 course the shipped student crossed in every bus run tried here. Exit code 0 when
the course was crossed without a fall, 1 otherwise (the video is written either way), 2 for a stack that did not
run.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from services.clitools import CliError, positive_float, standalone_main
from services.constants import CPG_DT_S
from services.tools.render import RecordingError, RenderConfig, render, render_elsewhere
from services.tools.video import GLUnavailable

REST_S = 3.0
"""the stack runs and the video goes on this long past the final target [s of sim time]: the robot at rest"""
DEMO_TASK, DEMO_LEVEL, DEMO_SEED = "alley", 5, 0
DEMO_DURATION_S = 120.0
"""``cns up --duration`` [s of wall time from launch], the longest the stack runs: start-up (10 s on a quiet
machine, 43 s on a 2-core one at load 21) + the crossing (25–42 s on the bus) with room to spare"""
DEMO_FPS = 20.0
"""the video's frame rate [Hz]: smooth enough, and a third fewer frames than 30 (software GL renders 3-6 frames/s
at 640 x 480 on a busy 2-core machine)"""
POLL_S = 0.1
"""how often the demo looks at the bus and the stack process [s]"""


@dataclass(frozen=True)
class DemoConfig:
    """What ``cns demo`` runs."""

    task: str = DEMO_TASK
    level: int = DEMO_LEVEL
    seed: int = DEMO_SEED
    """seed of the course's targets"""
    duration_s: float = DEMO_DURATION_S
    """the longest the stack runs [s of wall time from launch]"""
    out: Path = Path("runs/demo.mp4")
    """the video"""
    fps: float = DEMO_FPS
    """its frame rate [Hz]"""
    log: Path = Path("runs/demo.log")
    """the services' output"""


def run_stack(cfg: DemoConfig) -> dict[str, object]:
    """``cns up ... --json`` as a subprocess with a progress bar over its duration; its summary object."""
    cmd = [sys.executable, "-m", "services.cli", "up", "--task", cfg.task, "--level", str(cfg.level)]
    cmd += ["--seed", str(cfg.seed), "--duration", f"{cfg.duration_s:g}", "--json"]
    cfg.log.parent.mkdir(parents=True, exist_ok=True)
    print(f"demo: {' '.join(['cns', *cmd[3:]])} (services' output: {cfg.log})", file=sys.stderr, flush=True)
    with open(cfg.log, "wb") as log:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log)
        try:
            _until_rest(proc, cfg.duration_s)
        except BaseException:
            proc.send_signal(signal.SIGINT)  # Ctrl-C of the demo: the stack stops as after its own
            proc.wait()
            raise
        out = proc.stdout.read() if proc.stdout is not None else b""
    lines = out.decode(errors="replace").strip().splitlines()
    if proc.returncode != 0 or not lines:
        tail = cfg.log.read_text(errors="replace").strip().splitlines()[-1:] or ["no output"]
        raise CliError(f"cns up exited with code {proc.returncode}: {tail[0]}")
    try:
        summary = json.loads(lines[-1])
    except json.JSONDecodeError as e:
        raise CliError(f"cns up printed no summary ({e}); see {cfg.log}") from e
    if not isinstance(summary, dict):
        raise CliError(f"cns up printed {lines[-1]!r}, not a summary; see {cfg.log}")
    return summary


def _until_rest(proc: subprocess.Popen[bytes], duration_s: float) -> None:
    """Wait for the stack, with a progress bar over its longest duration; SIGINT to it ``REST_S`` of sim time
    after the sim said the final target was reached (``PrivilegedTerrain.final_reached``, latched)."""
    from services.bus.config import BusConfig
    from services.bus.node import Node

    start_s = time.monotonic()
    goal_tick: int | None = None
    stopping = False
    with (
        Node("cli", BusConfig.from_env()) as node,  # connects when the sim opens the hub
        tqdm(total=round(duration_s), desc="stack", unit="s", disable=None) as bar,
    ):
        terrain, clock = node.input("privileged_terrain"), node.input("clock")
        while proc.poll() is None:
            time.sleep(POLL_S)
            bar.update(min(round(time.monotonic() - start_s), bar.total) - bar.n)
            t, c = terrain.poll(), clock.poll()
            if goal_tick is None and t is not None and t.final_reached:
                goal_tick = int(t.header.sim_tick)
                bar.set_postfix_str("final target reached")
            if c is None or goal_tick is None or stopping:
                continue
            if (int(c.header.sim_tick) - goal_tick) * CPG_DT_S >= REST_S:
                proc.send_signal(signal.SIGINT)  # as Ctrl-C: the launcher stops every service, prints its summary
                stopping = True


def _relative(path: str) -> str:
    """``path`` relative to the working directory where it lies below it."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return path


def summary_lines(cfg: DemoConfig, up: dict[str, object], video: str) -> list[str]:
    """The demo's summary for people: course crossed, time to goal, falls, services, files."""
    crossed, fell = bool(up.get("success")), up.get("fell")
    when = f", final target after {up.get('time_to_goal_s')} s of sim time" if crossed else ""
    services = up.get("services")
    ran = {}
    if isinstance(services, dict):
        ran = {n: s.get("state", "?") for n, s in services.items() if isinstance(s, dict)}
    skipped = [n for n, s in ran.items() if s == "skipped"]
    return [
        f"demo: {cfg.task} level {cfg.level} (seed {cfg.seed}) on the bus",
        f"  course crossed: {'yes' if crossed else 'no'}{when}",
        f"  fell: {'yes' if fell else 'no' if fell is not None else 'unknown (no body state)'}",
        f"  distance: {up.get('distance_m')} m, forward {up.get('forward_m')} m",
        f"  start-up: {up.get('startup_s')} s from launch to the start gate",
        f"  services: {', '.join(n for n in ran if n not in skipped)}"
        + (f" (skipped: {', '.join(skipped)})" if skipped else ""),
        f"  recording: {_relative(str(up.get('recording')))}",
        f"  video: {video}",
    ]


def run_demo(cfg: DemoConfig) -> int:
    """The three steps of the module docstring; the exit code."""
    t0 = time.monotonic()
    up = run_stack(cfg)
    recording = up.get("recording")
    if not recording or not Path(str(recording)).is_file():
        raise CliError(f"cns up wrote no recording ({recording!r}); see {cfg.log}")
    ttg = up.get("time_to_goal_s")
    end_s = float(ttg) + REST_S if up.get("success") and isinstance(ttg, int | float) else None
    render_cfg = RenderConfig(fps=cfg.fps, end_s=end_s)
    try:
        try:
            r = render(str(recording), cfg.out, render_cfg)
            video = f"{r.path} ({r.frames} frames, {r.width_px}x{r.height_px} at {r.fps} fps, {r.sim_s:.1f} s)"
        except GLUnavailable as e:  # EGL failed: cns render with OSMesa in a fresh process
            if render_elsewhere(str(recording), cfg.out, render_cfg, e) != 0:
                raise CliError(f"the video could not be rendered; the recording is {recording}") from e
            video = f"{cfg.out} (MUJOCO_GL=osmesa)"
    except RecordingError as e:
        raise CliError(str(e)) from e
    lines = summary_lines(cfg, up, video)
    lines.append(f"  wall time: {time.monotonic() - t0:.0f} s")
    print("\n".join(lines), flush=True)
    return 0 if up.get("success") and up.get("fell") is False else 1


# -- command line ------------------------------------------------------------------------------------
def _cmd_demo(args: argparse.Namespace) -> int:
    cfg = DemoConfig(args.task, args.level, args.seed, args.duration, args.out, args.fps, args.log)
    return run_demo(cfg)


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``demo`` to the ``cns`` sub-commands (sets ``func``)."""
    from services.sim.tasks import N_LEVELS, Task

    p = subparsers.add_parser(
        "demo",
        help="the whole stack crossing a task course on the bus, recorded, rendered to a video, summarised",
        description="Run `cns up --task T --level L --duration S --json` (sim, cpg, mid, high, camera and the "
        f"recorder as processes on Zenoh) until {REST_S:g} s after the final target, render its recording with "
        "`cns render` (third-person view, the depth image inset) and print whether the course was crossed. Exit "
        "code 0: crossed without a fall.",
    )
    p.add_argument("--task", choices=tuple(Task), default=DEMO_TASK, help=f"the course (default {DEMO_TASK})")
    p.add_argument(
        "--level",
        type=int,
        choices=range(1, N_LEVELS + 1),
        default=DEMO_LEVEL,
        metavar=f"1..{N_LEVELS}",
        help=f"its level (default {DEMO_LEVEL})",
    )
    p.add_argument("--seed", type=int, default=DEMO_SEED, help=f"seed of the targets (default {DEMO_SEED})")
    p.add_argument(
        "--duration",
        type=positive_float,
        default=DEMO_DURATION_S,
        help=f"the longest the stack runs [s of wall time from launch] (default {DEMO_DURATION_S:g}); it stops "
        f"{REST_S:g} s of sim time after the final target",
    )
    p.add_argument("--out", type=Path, default=Path("runs/demo.mp4"), help="the video (default runs/demo.mp4)")
    p.add_argument("--fps", type=positive_float, default=DEMO_FPS, help=f"its frame rate [Hz] (default {DEMO_FPS:g})")
    p.add_argument("--log", type=Path, default=Path("runs/demo.log"), help="the services' output (runs/demo.log)")
    p.set_defaults(func=_cmd_demo)


def main(argv: Sequence[str] | None = None) -> int:
    return standalone_main("python -m services.tools.demo", __doc__.split("\n")[0], add_commands, argv)


if __name__ == "__main__":
    sys.exit(main())
