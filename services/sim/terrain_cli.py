"""``cns terrain``: pictures of the tasks and environments (``preview``, ``sheet``) and the level table (``table``).

The main ``cns`` parser calls ``add_commands(subparsers)``; ``python -m services.sim.terrain_cli`` builds a
stand-alone parser with the same commands. Pictures come from MuJoCo's offscreen renderer (``MUJOCO_GL=egl``
is set when unset, before mujoco is imported): a free camera that frames the obstacle with the robot at its
start, the intermediate target as an orange and the final target as a green marker. Errors (unknown task,
bad level, unreadable height map) are one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from services.clitools import positive_float, standalone_main

if TYPE_CHECKING:
    import mujoco
    import numpy as np

    from services.sim.tasks import TaskScene

TASK_NAMES = ("stairs", "gap", "alley", "slope")
ENV_NAMES = ("rough", "curb", "cave", "bridge", "course")
INTERMEDIATE_RGBA = (1.0, 0.55, 0.0, 1.0)
FINAL_RGBA = (0.1, 0.85, 0.2, 1.0)
MARKER_RADIUS_M = 0.035
POLE_HEIGHT_M = 0.25


@dataclass(frozen=True)
class View:
    """A free camera for a scene picture."""

    lookat_m: tuple[float, float, float]
    """point the camera looks at, world [m]"""
    distance_m: float
    """camera distance from ``lookat_m`` [m]"""
    azimuth_deg: float
    """MuJoCo free-camera azimuth [deg] (90: looking along +y)"""
    elevation_deg: float
    """MuJoCo free-camera elevation [deg] (negative: looking down)"""


def _error(message: str) -> int:
    print(f"cns terrain: error: {message}", file=sys.stderr)
    return 2


def _gl() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")


def view_for(scene: TaskScene, fovy_deg: float = 45.0, aspect: float = 1.6) -> View:
    """A camera behind-left of the start, high enough to look into alleys, framing start, obstacle and targets."""
    import math

    import numpy as np

    t = scene.terrain
    x_lo = t.start_xy_m[0] - 0.4
    x_hi = float(max(scene.targets_m[:, 0].max(), t.obstacle_x_m[1])) + 0.3
    top = max([b.top_z_m() for b in t.boxes if b.role != "ground"] + [0.0])
    if t.hfields:
        top = max(top, max(float(f.heights_m.max()) for f in t.hfields))
    walled = any(b.role in ("wall", "ceiling") for b in t.boxes)
    elevation = -50.0 if walled else -32.0
    azimuth = 62.0
    # distance so that the course length fits the horizontal field of view (with margin)
    length = x_hi - x_lo
    half_fov_x = math.atan(aspect * math.tan(math.radians(0.5 * fovy_deg)))
    dist = 0.62 * length / math.tan(half_fov_x) + 0.4
    lookat = (0.5 * (x_lo + x_hi), float(np.mean(scene.targets_m[:, 1])) * 0.5, 0.4 * top)
    return View(lookat, dist, azimuth, elevation)


def _ground_z(model: mujoco.MjModel, data: mujoco.MjData, xy: Sequence[float]) -> float:
    import mujoco
    import numpy as np

    from services.sim.terrain import TERRAIN_GROUP

    group = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
    group[TERRAIN_GROUP] = 1
    dist = mujoco.mj_ray(model, data, np.array([xy[0], xy[1], 10.0]), np.array([0.0, 0.0, -1.0]), group, 1, -1, None)
    return 10.0 - dist if dist >= 0 else 0.0


def _add_marker(scene: mujoco.MjvScene, pos: Sequence[float], rgba: Sequence[float]) -> None:
    import mujoco
    import numpy as np

    eye = np.eye(3).ravel()
    for kind, size, z in (
        (mujoco.mjtGeom.mjGEOM_CYLINDER, (0.006, 0.5 * POLE_HEIGHT_M, 0.0), pos[2] + 0.5 * POLE_HEIGHT_M),
        (mujoco.mjtGeom.mjGEOM_SPHERE, (MARKER_RADIUS_M, 0.0, 0.0), pos[2] + POLE_HEIGHT_M),
        (mujoco.mjtGeom.mjGEOM_CYLINDER, (0.09, 0.002, 0.0), pos[2] + 0.003),
    ):
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            g, kind, np.array(size, dtype=np.float64), np.array([pos[0], pos[1], z]), eye, np.array(rgba, np.float32)
        )
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        scene.ngeom += 1


def render_scene(scene: TaskScene, width: int = 960, height: int = 600, label: str | None = None) -> np.ndarray:
    """An RGB picture (height, width, 3) uint8 of a scene: the robot at its start and both targets marked."""
    _gl()
    import mujoco

    from services.robot.initial import reset_to_home
    from services.sim.terrain import build_spec

    spec = build_spec(scene.terrain)
    g = spec.visual.global_
    g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
    spec.visual.quality.shadowsize = 4096
    model = spec.compile()
    data = mujoco.MjData(model)
    reset_to_home(model, data)
    mujoco.mj_forward(model, data)
    view = view_for(scene, float(model.vis.global_.fovy), width / height)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = view.lookat_m
    cam.distance, cam.azimuth, cam.elevation = view.distance_m, view.azimuth_deg, view.elevation_deg
    with mujoco.Renderer(model, height, width, max_geom=model.ngeom + 200) as r:
        r.update_scene(data, cam)
        for k, rgba in ((0, INTERMEDIATE_RGBA), (1, FINAL_RGBA)):
            xy = scene.targets_m[k]
            _add_marker(r.scene, (float(xy[0]), float(xy[1]), _ground_z(model, data, xy)), rgba)
        img = r.render().copy()
    if label:
        _caption(img, label)
    return img


def _caption(img: np.ndarray, text: str) -> None:
    """White text at the top left, scaled down until it fits the picture's width."""
    import cv2

    h, w = img.shape[:2]
    font, thick = cv2.FONT_HERSHEY_SIMPLEX, max(1, round(h / 300))
    scale = 0.8 * h / 600.0
    while scale > 0.2 and cv2.getTextSize(text, font, scale, thick)[0][0] > w - 28:
        scale *= 0.95
    (_, th), _ = cv2.getTextSize(text, font, scale, thick)
    cv2.putText(img, text, (14, 12 + th), font, scale, (255, 255, 255), thick, cv2.LINE_AA)


def _save(img: np.ndarray, out: Path) -> Path:
    import cv2

    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), img[:, :, ::-1]):
        raise ValueError(f"could not write {out}")
    return out


def scene_from_args(args: argparse.Namespace) -> TaskScene:
    """The scene named by --task/--level, --env or --terrain (ValueError with one line otherwise)."""
    from services.sim import tasks

    chosen = [x for x in (args.task, args.env, args.terrain) if x]
    if len(chosen) > 1:
        raise ValueError("give one of --task, --env or --terrain")
    if args.env:
        return tasks.build_environment(args.env, args.seed)
    if args.terrain:
        return tasks.build_user(args.terrain, args.scale_xy, args.scale_z, args.seed)
    return tasks.build_task(args.task or "stairs", args.level, args.seed)


def label_for(scene: TaskScene) -> str:
    if scene.level:
        return f"{scene.name} level {scene.level}: {scene.terrain.description}"
    return f"{scene.name}: {scene.terrain.description}"


def run_preview(args: argparse.Namespace) -> int:
    """Handler of ``cns terrain preview``."""
    _gl()
    try:
        scene = scene_from_args(args)
        img = render_scene(scene, args.width, args.height, None if args.no_label else label_for(scene))
        out = _save(img, Path(args.out))
    except ValueError as e:
        return _error(str(e))
    t = scene.targets_m
    print(f"{out}  {label_for(scene)}; targets ({t[0, 0]:.2f}, {t[0, 1]:.2f}) and ({t[1, 0]:.2f}, {t[1, 1]:.2f}) m")
    return 0


def render_sheet(seed: int = 0, tile: tuple[int, int] = (480, 300), environments: bool = True) -> np.ndarray:
    """Every task x level (rows x columns), and the unknown environments as a last row, in one RGB image."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from services.sim import tasks

    rows: list[list[tuple[str, np.ndarray]]] = []
    for t in tasks.TASKS:
        row = []
        for level in range(1, tasks.N_LEVELS + 1):
            sc = tasks.build_task(t, level, seed)
            p = tasks.level_params(t, level)
            row.append((f"{t.value} {level}: {_short(p)}", render_scene(sc, *tile)))
        rows.append(row)
    if environments:
        rows.append([(name, render_scene(tasks.build_environment(name, seed), *tile)) for name in ENV_NAMES])
    ncol = max(len(r) for r in rows)
    fig, axes = plt.subplots(len(rows), ncol, figsize=(3.2 * ncol, 2.2 * len(rows)), dpi=150)
    for i, row in enumerate(rows):
        for j in range(ncol):
            ax = axes[i, j]
            ax.axis("off")
            if j < len(row):
                title, img = row[j]
                ax.imshow(img)
                ax.set_title(title, fontsize=7)
    fig.suptitle("cns tasks x levels (rows: stairs, gap, alley, slope; last row: unknown environments)", fontsize=9)
    fig.tight_layout()
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()  # type: ignore[attr-defined]  # the Agg canvas
    plt.close(fig)
    return img


def _short(p: object) -> str:
    from services.sim import tasks

    if isinstance(p, tasks.StairsLevel):
        return f"steps {p.step_height_m * 100:g} cm"
    if isinstance(p, tasks.GapLevel):
        return f"gap {p.width_m * 100:g} cm"
    if isinstance(p, tasks.AlleyLevel):
        roof = "" if p.ceiling_m is None else f", roof {p.ceiling_m * 100:g} cm"
        return f"width {p.width_m * 100:g} cm{roof}"
    if isinstance(p, tasks.SlopeLevel):
        return f"{p.angle_deg:g}°"
    return str(p)


def run_sheet(args: argparse.Namespace) -> int:
    """Handler of ``cns terrain sheet``."""
    _gl()
    try:
        out = _save(render_sheet(args.seed, environments=not args.tasks_only), Path(args.out))
    except ValueError as e:
        return _error(str(e))
    print(out)
    return 0


def run_table(args: argparse.Namespace) -> int:
    """Handler of ``cns terrain table``: the level table (Markdown), as in docs/terrain.md."""
    from services.sim.tasks import level_table_markdown

    print(level_table_markdown())
    return 0


def _level(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid level {text!r}") from None
    if not 1 <= v <= 5:
        raise argparse.ArgumentTypeError(f"must be 1..5, got {v}")
    return v


def _pixels(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid size {text!r}") from None
    if not 16 <= v <= 4096:
        raise argparse.ArgumentTypeError(f"must be 16..4096, got {v}")
    return v


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``terrain`` (with ``preview``, ``sheet``, ``table``) to the ``cns`` sub-commands (each sets ``func``)."""
    p = subparsers.add_parser(
        "terrain",
        help="pictures of the tasks, levels and unknown environments; the level table",
        description="The world (docs/terrain.md): four tasks x five levels, the unknown environments of Fig. 6 "
        "and user height maps. Pictures are rendered offscreen (MUJOCO_GL=egl).",
    )
    sub = p.add_subparsers(dest="terrain_command", metavar="WHAT")
    sub.required = True
    pv = sub.add_parser(
        "preview",
        help="render one task level, environment or height map with the robot at its start and the two targets",
        description="Render a scene: --task/--level (default stairs 1), --env NAME, or --terrain FILE (a grayscale "
        "PNG or a .npy array, with --scale-xy and --scale-z). Orange marker: intermediate target; green: final.",
    )
    pv.add_argument("--task", choices=TASK_NAMES, help="task (default stairs)")
    pv.add_argument("--level", type=_level, default=1, help="difficulty 1..5 (default 1)")
    pv.add_argument("--env", choices=ENV_NAMES, help="an unknown environment of Fig. 6 instead of a task")
    pv.add_argument("--terrain", metavar="FILE", help="a user height map (.png grayscale or .npy) instead of a task")
    pv.add_argument("--scale-xy", type=positive_float, default=0.02, help="--terrain: metres per pixel (default 0.02)")
    pv.add_argument("--scale-z", type=positive_float, default=0.1, help="--terrain: metres of full scale (default 0.1)")
    pv.add_argument("--seed", type=int, default=0, help="seed of the targets and of random geometry (default 0)")
    pv.add_argument("--out", default="terrain.png", metavar="OUT.png", help="output picture (default terrain.png)")
    pv.add_argument("--width", type=_pixels, default=960, help="picture width [px] (default 960)")
    pv.add_argument("--height", type=_pixels, default=600, help="picture height [px] (default 600)")
    pv.add_argument("--no-label", action="store_true", help="no caption in the picture")
    pv.set_defaults(func=run_preview)
    sh = sub.add_parser("sheet", help="every task and level (and the unknown environments) in one grid picture")
    sh.add_argument("--seed", type=int, default=0, help="seed of the targets (default 0)")
    sh.add_argument("--out", default="terrain_sheet.png", metavar="OUT.png", help="output (default terrain_sheet.png)")
    sh.add_argument("--tasks-only", action="store_true", help="leave out the row of unknown environments")
    sh.set_defaults(func=run_sheet)
    tb = sub.add_parser("table", help="print the level table (Markdown)")
    tb.set_defaults(func=run_table)


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry point with the commands of ``add_commands``."""
    return standalone_main("cns", "Pictures of the cns world.", add_commands, argv)


if __name__ == "__main__":
    sys.exit(main())
