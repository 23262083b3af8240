"""``cns render RUN.mcap --out FILE.mp4``: a third-person video of a recorded run, the depth image inset.

From a recording of ``services.recorder`` (``cns up`` writes one per run):

- the world: the ``cns.world`` metadata record (``WORLD_ENV``: the task, level and seed of the targets, or a
  height map, and the broken legs) rebuilt with ``services.sim.tasks.scene_from_env``, the same function the sim
  and the camera build it with, so terrain and target markers are those of the run; none (an older recording, or
  ``cns record`` beside a sim started by hand): flat ground, or the course of ``--task/--level/--seed``;
- the body per frame: the torso pose of ``body_state`` (``cns/<robot>/sim/body_state``, 200 Hz) and the 18 joint
  angles of ``proprioception`` (the encoders; a broken leg reads its held angles), the latest of each at or before
  the frame's sim tick;
- the inset: the latest ``depth`` image (``DepthImage``, decoded by ``services.camera.image.decode_depth``) at or
  before the frame's tick, near = bright (``depth_inset``); no depth channel: no inset;
- a text line: sim time since the first body state, the course, the level;
- the view: ``COURSE_CAMERA`` follows the torso from behind, roofs drawn see-through (``see_through_roofs``).

Frames are every ``frame_stride_ticks(fps)`` sim ticks, so the video plays in sim time (a lockstep run too).
A sim restarted during the run starts its ticks again at 0; each stream's ticks are continued across the restart
(the inset may then lag the body by up to one camera period). The camera and the writer are ``TrackingVideo``'s,
the same as ``cns walk --video``'s.

A missing file, one that is not MCAP, or a recording without body states is a ``RecordingError``: one line,
``cns render`` exits with code 2. Headless GL: ``MUJOCO_GL=egl`` unless set; where EGL cannot open a context,
``cns render`` runs again in a fresh process with ``MUJOCO_GL=osmesa`` (``render_elsewhere``).
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco: it picks its GL backend then
import mujoco

from services.clitools import positive_float, standalone_main
from services.constants import CPG_DT_S, N_JOINTS, WORLD_ENV, WORLD_METADATA
from services.tools.video import (
    GLUnavailable,
    TrackingCamera,
    TrackingVideo,
    frame_stride_ticks,
    progress_ticks,
    video_fps,
)

TOPICS = ("body_state", "proprioception", "depth")
"""the channels read (schemas/topics.yaml names)"""
KEY_SUFFIX = {"body_state": "/sim/body_state", "proprioception": "/sim/proprioception", "depth": "/camera/depth"}
"""channel topic endings, for a channel without the ``cns.topic`` metadata"""
INSET_FRACTION = 0.36
"""inset height / video height"""
INSET_MARGIN_PX = 8
"""inset distance from the top-right corner [px]"""
ROOF_ALPHA = 0.25
"""opacity of roofs (alley levels 4–5, caves) in the video, so the robot under them stays in sight"""
COURSE_CAMERA = TrackingCamera(distance_m=2.0, azimuth_deg=20.0, elevation_deg=-35.0, lookat_z_m=0.1)
"""the third-person view: 2 m from the torso, from behind and a little to the right (courses run along +x),
looking down 35° (into the alley between its walls)"""


class RecordingError(ValueError):
    """A recording that cannot be rendered; one line."""


@dataclass(frozen=True)
class Stream:
    """One channel's messages in tick order: ticks (N,) and what each carries."""

    ticks: np.ndarray
    """(N,) sim ticks, increasing (continued across a sim restart)"""
    values: list[np.ndarray]
    """N arrays: the message's payload as numbers"""

    def at(self, tick: int) -> np.ndarray | None:
        """The latest value at or before ``tick``; None before the first."""
        k = int(np.searchsorted(self.ticks, tick, side="right")) - 1
        return self.values[k] if k >= 0 else None


@dataclass(frozen=True)
class RecordedRun:
    """What a recording holds of one robot's body and camera."""

    robot: str
    world: dict[str, str]
    """the ``WORLD_ENV`` variables of the run (empty: not recorded)"""
    pose: Stream
    """torso position (3) [m] and orientation (4, w x y z), world frame"""
    joints: Stream
    """18 joint angles [rad], ``JOINT_NAMES`` order"""
    depth: Stream
    """depth images (H, W) [m]"""

    @property
    def duration_s(self) -> float:
        return float(self.pose.ticks[-1] - self.pose.ticks[0]) * CPG_DT_S


def _robot_of(topic: str) -> str:
    parts = topic.split("/")
    return parts[1] if len(parts) >= 4 and parts[0] == "cns" else topic


def _name_of(channel: object) -> str | None:
    meta = getattr(channel, "metadata", {}) or {}
    name = meta.get("cns.topic")
    if name in TOPICS:
        return str(name)
    topic = str(getattr(channel, "topic", ""))
    return next((n for n, s in KEY_SUFFIX.items() if topic.endswith(s)), None)


def _continued(ticks: list[int]) -> np.ndarray:
    """Ticks in receive order made increasing: after a sim restart (a tick below the last one) the new run's
    ticks continue from the last; a tick seen again (tick 0 while the start gate holds) keeps its place."""
    out = np.empty(len(ticks), dtype=np.int64)
    offset, last = 0, None
    for i, t in enumerate(ticks):
        if last is not None and t + offset < last:
            offset = last + 1 - t
        out[i] = last = t + offset
    return out


def _stream(ticks: list[int], values: list[np.ndarray]) -> Stream:
    t = _continued(ticks)
    order = np.argsort(t, kind="stable")
    return Stream(t[order], [values[k] for k in order])


def read_run(path: str | Path, robot: str | None = None) -> RecordedRun:
    """Body states, joint angles and depth images of one robot of a recording (module docstring)."""
    from google.protobuf.message import DecodeError
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    from schemas.body_state_pb2 import BodyState
    from schemas.depth_image_pb2 import DepthImage
    from schemas.proprioception_pb2 import Proprioception
    from services.camera.image import decode_depth

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording file")
    ticks: dict[tuple[str, str], list[int]] = {}
    values: dict[tuple[str, str], list[np.ndarray]] = {}
    world: dict[str, str] = {}

    def add(name: str, who: str, tick: int, value: np.ndarray) -> None:
        ticks.setdefault((name, who), []).append(tick)
        values.setdefault((name, who), []).append(value)

    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()  # None without an index (a file cut short): read it all
            wanted = None if summary is None else [c.topic for c in summary.channels.values() if _name_of(c)]
            for m in reader.iter_metadata() if summary is not None else ():
                if m.name == WORLD_METADATA:
                    world = {k: v for k, v in m.metadata.items() if k in WORLD_ENV}
            for _schema, channel, message in reader.iter_messages(topics=wanted):
                name = _name_of(channel)
                if name is None:
                    continue
                who, data = _robot_of(channel.topic), message.data
                try:
                    if name == "body_state":
                        b = BodyState.FromString(data)
                        if len(b.position) == 3 and len(b.orientation) == 4:
                            add(name, who, b.header.sim_tick, np.array([*b.position, *b.orientation]))
                    elif name == "proprioception":
                        p = Proprioception.FromString(data)
                        if len(p.joint_pos) == N_JOINTS:
                            add(name, who, p.header.sim_tick, np.array(p.joint_pos))
                    else:
                        d = DepthImage.FromString(data)
                        add(name, who, d.header.sim_tick, decode_depth(d))
                except (DecodeError, ValueError):  # an undecodable payload is skipped, as the recorder skips it
                    continue
    except (McapError, OSError, ValueError, EOFError, struct.error) as e:  # mcap raises struct.error on short files
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise RecordingError(f"{path}: not a readable MCAP recording ({first})") from e
    robots = sorted(w for n, w in ticks if n == "body_state")
    if not robots:
        raise RecordingError(f"{path}: no body_state messages (record the sim: `cns up` or `cns record` beside it)")
    if robot is None:
        if len(robots) > 1:
            raise RecordingError(f"{path}: body states of several robots {robots}; choose one with --robot")
        robot = robots[0]
    if robot not in robots:
        raise RecordingError(f"{path}: no body_state of robot {robot!r} (has {robots})")
    if (("proprioception", robot)) not in ticks:
        raise RecordingError(f"{path}: no proprioception of robot {robot!r}: the joint angles are missing")

    def stream(name: str) -> Stream:
        key = (name, robot)
        return _stream(ticks.get(key, []), values.get(key, []))

    return RecordedRun(robot, world, stream("body_state"), stream("proprioception"), stream("depth"))


# -- the picture ---------------------------------------------------------------------------------------
def depth_inset(depth_m: np.ndarray, height_px: int) -> np.ndarray:
    """(h, w, 3) uint8 RGB of a depth image [m] scaled to ``height_px`` rows: near bright, far dark (colour map of
    1 - sqrt(d / the image's largest finite depth): the square root spreads the near ground, 0.2–1 m, over half the
    map), a 1 px white frame; non-finite pixels black."""
    import cv2

    d = np.asarray(depth_m, dtype=np.float32)
    finite = np.isfinite(d)
    far_m = float(d[finite].max()) if finite.any() else 1.0
    level = np.where(finite, 1.0 - np.sqrt(np.clip(d / max(far_m, 1e-6), 0.0, 1.0)), 0.0)
    grey = (255.0 * level).astype(np.uint8)
    bgr = cv2.applyColorMap(grey, cv2.COLORMAP_INFERNO)
    bgr[~finite] = 0
    width_px = max(1, round(height_px * d.shape[1] / d.shape[0]))
    big = cv2.resize(bgr, (width_px, height_px), interpolation=cv2.INTER_NEAREST)
    cv2.rectangle(big, (0, 0), (width_px - 1, height_px - 1), (255, 255, 255), 1)
    return np.ascontiguousarray(big[:, :, ::-1])


def _put_text(rgb: np.ndarray, text: str, xy: tuple[int, int], scale: float) -> None:
    """White text with its baseline at ``xy`` on a darkened band (reads on any background)."""
    import cv2

    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x, y = xy
    y0, y1, x1 = max(0, y - h - 3), min(rgb.shape[0], y + base + 1), min(rgb.shape[1], x + w + 3)
    band = rgb[y0:y1, max(0, x - 3) : x1]
    band[:] = band // 3
    cv2.putText(rgb, text, xy, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)


def course_label(world: Mapping[str, str]) -> str:
    """``alley, level 5, seed 0``, ``map.png``, ``flat course, seed 0`` or ``flat ground``, plus broken legs."""
    if world.get("CNS_TERRAIN"):
        label = Path(world["CNS_TERRAIN"]).name
    elif world.get("CNS_COURSE"):
        label = f"{world['CNS_COURSE']} course, seed {world.get('CNS_TASK_SEED', '0')}"
    elif world.get("CNS_TASK"):
        label = f"{world['CNS_TASK']}, level {world.get('CNS_TASK_LEVEL', '1')}, seed {world.get('CNS_TASK_SEED', '0')}"
    else:
        label = "flat ground"
    if world.get("CNS_BROKEN_LEGS"):
        label += f", broken {world['CNS_BROKEN_LEGS']}"
    return label


# -- rendering -----------------------------------------------------------------------------------------
def see_through_roofs(model: mujoco.MjModel) -> None:
    """Draw the roofs (``CEILING_GROUP``) in their colour at ``ROOF_ALPHA`` opacity; visual settings only."""
    from services.sim.terrain import CEILING_GROUP

    for g in np.flatnonzero(model.geom_group == CEILING_GROUP):
        mat = int(model.geom_matid[g])
        if mat >= 0:  # a material's colour wins over the geom's: take it over and drop the material
            model.geom_rgba[g] = model.mat_rgba[mat]
            model.geom_matid[g] = -1
        model.geom_rgba[g, 3] = ROOF_ALPHA


@dataclass(frozen=True)
class RenderConfig:
    """What ``render`` draws."""

    fps: float = 30.0
    """wanted frame rate [Hz]; the video's is the nearest that samples whole sim ticks"""
    width_px: int = 640
    """video width [px], a multiple of 8"""
    height_px: int = 480
    """video height [px], a multiple of 8"""
    start_s: float = 0.0
    """first frame [s of sim time since the first body state]"""
    end_s: float | None = None
    """last frame [s] (None: the end of the recording)"""
    robot: str | None = None
    """robot name of the keys (None: the only one)"""
    world: Mapping[str, str] | None = None
    """``WORLD_ENV`` variables that replace the recording's (None: the recording's own)"""
    progress: bool = True
    """a progress bar (lines off a terminal) on stderr"""


@dataclass(frozen=True)
class RenderResult:
    """What was written."""

    path: Path
    frames: int
    fps: int
    width_px: int
    height_px: int
    sim_s: float
    """sim time the video covers [s]"""
    course: str
    depth_frames: int
    """frames with a depth inset"""


def render(path: str | Path, out: str | Path, cfg: RenderConfig = RenderConfig()) -> RenderResult:
    """Render a recording to an mp4 (module docstring)."""
    from services.robot.model import load_model, model_index
    from services.sim.tasks import scene_from_env

    if cfg.end_s is not None and cfg.end_s <= cfg.start_s:
        raise RecordingError(f"--end {cfg.end_s:g} s must come after --start {cfg.start_s:g} s")
    run = read_run(path, cfg.robot)
    world = dict(run.world if cfg.world is None else cfg.world)
    try:
        scene = scene_from_env(world)
    except (ValueError, OSError) as e:
        raise RecordingError(f"{path}: cannot rebuild the run's world {world}: {e}") from e
    model = load_model("flat") if scene is None else scene.model()
    see_through_roofs(model)
    index = model_index(model)
    data = mujoco.MjData(model)

    first, last = int(run.pose.ticks[0]), int(run.pose.ticks[-1])
    begin = first + round(cfg.start_s / CPG_DT_S)
    end = last if cfg.end_s is None else min(last, first + round(cfg.end_s / CPG_DT_S))
    if begin > end:
        raise RecordingError(f"{path}: --start {cfg.start_s:g} s is past the end ({run.duration_s:.1f} s recorded)")
    stride = frame_stride_ticks(cfg.fps)
    fps = video_fps(stride)
    ticks = range(begin, end + 1, stride)
    course = course_label(world)
    inset_h = max(16, round(INSET_FRACTION * cfg.height_px))
    text_scale = max(0.35, cfg.height_px / 960.0)
    frame = {"tick": begin, "depth": 0}

    def decorate(rgb: np.ndarray) -> None:
        t_s = (frame["tick"] - first) * CPG_DT_S
        image = run.depth.at(frame["tick"])
        if image is not None:
            inset = depth_inset(image, inset_h)
            h, w = inset.shape[:2]
            x0 = max(0, rgb.shape[1] - w - INSET_MARGIN_PX)
            rgb[INSET_MARGIN_PX : INSET_MARGIN_PX + h, x0 : x0 + w] = inset[:, : rgb.shape[1] - x0]
            _put_text(rgb, "depth camera", (x0, INSET_MARGIN_PX + h + round(18 * text_scale)), 0.8 * text_scale)
            frame["depth"] += 1
        _put_text(rgb, f"t = {t_s:5.1f} s   {course}", (10, cfg.height_px - 12), text_scale)

    try:
        video = TrackingVideo(model, out, fps, cfg.width_px, cfg.height_px, decorate, COURSE_CAMERA)
    except ValueError as e:
        raise RecordingError(str(e)) from e
    with video:
        for tick in progress_ticks(ticks, "render", video.out, cfg.progress):
            pose, joints = run.pose.at(tick), run.joints.at(tick)
            assert pose is not None  # tick >= the first body state
            data.qpos[index.root_qpos] = pose
            if joints is not None:
                data.qpos[index.joint_qpos] = joints
            mujoco.mj_kinematics(model, data)
            frame["tick"] = tick
            video.add(data, pose[:2])
    return RenderResult(
        video.out,
        video.frames,
        fps,
        cfg.width_px,
        cfg.height_px,
        len(ticks) * stride * CPG_DT_S,
        course,
        frame["depth"],
    )


# -- the OSMesa fallback -------------------------------------------------------------------------------
def command_line(path: str | Path, out: str | Path, cfg: RenderConfig) -> list[str] | None:
    """``cns render`` arguments that render ``cfg`` (None where ``cfg.world`` is not a task's, which has no flags)."""
    argv = [str(path), "--out", str(out), "--fps", f"{cfg.fps:g}", "--width", str(cfg.width_px)]
    argv += ["--height", str(cfg.height_px), "--start", f"{cfg.start_s:g}"]
    if cfg.end_s is not None:
        argv += ["--end", f"{cfg.end_s:g}"]
    if cfg.robot is not None:
        argv += ["--robot", cfg.robot]
    if cfg.world is not None:
        if set(cfg.world) - {"CNS_TASK", "CNS_TASK_LEVEL", "CNS_TASK_SEED"} or "CNS_TASK" not in cfg.world:
            return None
        argv += ["--task", cfg.world["CNS_TASK"], "--level", cfg.world.get("CNS_TASK_LEVEL", "1")]
        argv += ["--seed", cfg.world.get("CNS_TASK_SEED", "0")]
    return [*argv, "--quiet"] if not cfg.progress else argv


def render_elsewhere(path: str | Path, out: str | Path, cfg: RenderConfig, why: GLUnavailable) -> int:
    """EGL failed: the same render in a fresh process with ``MUJOCO_GL=osmesa`` (MuJoCo and PyOpenGL choose their
    GL platform once per process); its exit code. Without EGL as the failed backend, or with a world that has no
    flags, ``why`` as a ``RecordingError``."""
    import subprocess

    argv = command_line(path, out, cfg)
    if os.environ.get("MUJOCO_GL", "egl") != "egl" or argv is None:
        raise RecordingError(str(why)) from why
    print(f"cns render: {why}; trying MUJOCO_GL=osmesa", file=sys.stderr, flush=True)
    env = {**os.environ, "MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "osmesa"}
    return subprocess.call([sys.executable, "-m", "services.tools.render", "render", *argv], env=env)


# -- command line ------------------------------------------------------------------------------------
def _size(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid size {text!r}") from None
    if v < 16 or v % 8:
        raise argparse.ArgumentTypeError(f"must be a multiple of 8 and at least 16 px, got {v}")
    return v


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid time {text!r}") from None
    if not v >= 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0 s, got {v:g}")
    return v


def run_render(args: argparse.Namespace) -> int:
    """``cns render`` entry: the video's path and what it shows; exit code 2 with one line for a bad recording."""
    world = None
    if args.task:
        world = {"CNS_TASK": args.task, "CNS_TASK_LEVEL": str(args.level), "CNS_TASK_SEED": str(args.seed)}
    cfg = RenderConfig(
        fps=args.fps,
        width_px=args.width,
        height_px=args.height,
        start_s=args.start,
        end_s=args.end,
        robot=args.robot,
        world=world,
        progress=not args.quiet,
    )
    try:
        try:
            r = render(args.recording, args.out, cfg)
        except GLUnavailable as e:
            return render_elsewhere(args.recording, args.out, cfg, e)
    except (RecordingError, OSError) as e:
        print(f"cns render: error: {e}", file=sys.stderr)
        return 2
    inset = f", depth inset in {r.depth_frames}" if r.depth_frames else ", no depth channel: no inset"
    size = f"{r.width_px}x{r.height_px}"
    print(f"{r.path}: {r.frames} frames {size} at {r.fps} fps, {r.sim_s:.1f} s of {r.course}{inset}")
    return 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``render`` to the ``cns`` sub-commands (sets ``func``)."""
    from services.sim.tasks import N_LEVELS, Task

    p = subparsers.add_parser(
        "render",
        help="a third-person video of a recorded run, the depth image inset (MUJOCO_GL=egl or osmesa)",
        description="Rebuild the world of an MCAP recording (cns up writes one per run), replay the robot's body "
        "states and joint angles in it, and write an mp4 seen by a camera that follows the torso, with the "
        "camera's latest depth image inset and the sim time, course and level as text. Plays in sim time.",
    )
    p.add_argument("recording", type=Path, help="an MCAP file written by the recorder (cns up, cns record)")
    p.add_argument("--out", type=Path, default=Path("run.mp4"), help="output mp4 (default run.mp4)")
    p.add_argument("--fps", type=positive_float, default=30.0, help="frame rate [Hz] (default 30)")
    p.add_argument("--width", type=_size, default=640, help="video width [px], a multiple of 8 (default 640)")
    p.add_argument("--height", type=_size, default=480, help="video height [px], a multiple of 8 (default 480)")
    p.add_argument("--start", type=_seconds, default=0.0, help="first frame [s of sim time] (default 0)")
    p.add_argument("--end", type=_seconds, default=None, help="last frame [s of sim time] (default: the end)")
    p.add_argument("--robot", default=None, help="robot name when the recording holds several")
    p.add_argument(
        "--task", choices=tuple(Task), help="render on this course instead of the recorded world (older recordings)"
    )
    p.add_argument("--level", type=int, choices=range(1, N_LEVELS + 1), default=1, metavar=f"1..{N_LEVELS}")
    p.add_argument("--seed", type=int, default=0, help="--task: seed of the targets (default 0)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run_render)


def main(argv: Sequence[str] | None = None) -> int:
    return standalone_main("python -m services.tools.render", __doc__.split("\n")[0], add_commands, argv)


if __name__ == "__main__":
    sys.exit(main())
