"""The unknown environments of Fig. 6 (rough ground, a curb, a cave, a bridge and a course of all of them), by
name: ``environment(name, seed)``. Built from the blocks of ``terrain``; docs/terrain.md has their pictures."""

from __future__ import annotations

import math

import numpy as np

from services.sim.terrain import (
    ENV_OBSTACLE_X0_M,
    ENV_RUNOUT_M,
    OBSTACLE_HALF_WIDTH_M,
    SLAB_HALF_WIDTH_M,
    Box,
    HeightField,
    Terrain,
    alley_boxes,
    block,
    ground_slabs,
    ramp,
    slope_boxes,
    stairs_boxes,
)

ROUGH_AMPLITUDE_M = 0.025
"""rough ground: standard deviation of the heights before the start/finish taper [m]"""
ROUGH_CORRELATION_M = 0.12
"""rough ground: Gaussian smoothing length of the white noise [m]"""
ROUGH_CELL_M = 0.02
"""rough ground: height-field cell size [m]"""
CURB_HEIGHT_M = 0.08
"""curb: height of the single step up [m] (between stairs level 4, 0.07 m, and level 5, 0.09 m)"""
CAVE_WIDTH_RANGE_M = (0.50, 0.62)
"""cave: clear width of each 0.25 m section, drawn uniformly [m]"""
CAVE_CEILING_RANGE_M = (0.17, 0.24)
"""cave: roof height of each section, drawn uniformly [m] (alley level 5 has 0.17 m, level 4 0.20 m)"""
BRIDGE_ANGLE_DEG = 30.0
"""bridge: angle of both ramps [deg], steeper than the hardest trained slope (25°)"""
BRIDGE_RISE_M = 0.25
"""bridge: deck height above the banks [m]"""
BRIDGE_HALF_WIDTH_M = 0.40
"""bridge: half-width [m]; on both sides is a 0.30 m deep ravine"""


def _course(name: str, description: str, boxes: tuple[Box, ...], x_end: float, holes=(), **kw: object) -> Terrain:
    x_range = (-1.0, x_end + ENV_RUNOUT_M)
    return Terrain(
        name,
        description,
        ground_slabs(x_range, holes) + boxes,
        obstacle_x_m=(ENV_OBSTACLE_X0_M, x_end),
        extent_x_m=x_range,
        **kw,  # type: ignore[arg-type]
    )


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], sigma_cells: float) -> np.ndarray:
    import cv2

    noise = rng.standard_normal(shape)
    k = int(2 * math.ceil(3 * sigma_cells) + 1)
    smooth = cv2.GaussianBlur(noise, (k, k), sigma_cells, borderType=cv2.BORDER_REFLECT)
    return smooth / max(float(smooth.std()), 1e-12)


def rough(seed: int = 0) -> Terrain:
    """Rough ground (Fig. 6 "dirt ground"): a seeded random height field 3.0 m long, tapered to z = 0 at both ends."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7200]))
    length, half_w = 3.0, SLAB_HALF_WIDTH_M
    cols, rows = round(length / ROUGH_CELL_M) + 1, round(2 * half_w / ROUGH_CELL_M) + 1
    z = ROUGH_AMPLITUDE_M * _smooth_noise(rng, (rows, cols), ROUGH_CORRELATION_M / ROUGH_CELL_M)
    x = np.linspace(0.0, length, cols)
    taper = np.clip(np.minimum(x, length - x) / 0.3, 0.0, 1.0)  # 0.3 m ramps in and out
    z = z * taper[None, :]
    x0 = ENV_OBSTACLE_X0_M
    field_ = HeightField("rough", (x0 + 0.5 * length, 0.0), (0.5 * length, half_w), z)
    x_range = (-1.0, x0 + length + ENV_RUNOUT_M)
    slabs = ground_slabs(x_range, ((x0, x0 + length),))
    return Terrain(
        "rough",
        f"random height field, std {ROUGH_AMPLITUDE_M} m, correlation {ROUGH_CORRELATION_M} m, "
        f"3.0 m long (seed {seed})",
        slabs,
        (field_,),
        obstacle_x_m=(x0, x0 + length),
        extent_x_m=x_range,
    )


def curb() -> Terrain:
    """A curb: one step up of ``CURB_HEIGHT_M`` onto a pavement that runs to the end (Fig. 6b)."""
    x0, edge = ENV_OBSTACLE_X0_M, 0.5
    pavement = block("curb", x0, x0 + edge + ENV_RUNOUT_M, CURB_HEIGHT_M, OBSTACLE_HALF_WIDTH_M)
    return _course("curb", f"one {CURB_HEIGHT_M} m step up onto a pavement", (pavement,), x0 + edge)


def cave(seed: int = 0) -> Terrain:
    """A cave: eight 0.25 m sections of random width and random low roof (seeded), walls 0.35 m high."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xCA7E]))
    x0, seg, n, top = ENV_OBSTACLE_X0_M, 0.25, 8, 0.35
    boxes: list[Box] = []
    widths = rng.uniform(*CAVE_WIDTH_RANGE_M, size=n)
    roofs = rng.uniform(*CAVE_CEILING_RANGE_M, size=n)
    shifts = rng.uniform(-0.03, 0.03, size=n)
    for k in range(n):
        cx = x0 + (k + 0.5) * seg
        left_in, right_in = shifts[k] + 0.5 * widths[k], shifts[k] - 0.5 * widths[k]
        hl = 0.5 * (SLAB_HALF_WIDTH_M - left_in)
        hr = 0.5 * (SLAB_HALF_WIDTH_M + right_in)
        boxes.append(Box(f"rock_left{k}", (cx, left_in + hl, 0.5 * top), (0.5 * seg, hl, 0.5 * top), role="wall"))
        boxes.append(Box(f"rock_right{k}", (cx, right_in - hr, 0.5 * top), (0.5 * seg, hr, 0.5 * top), role="wall"))
        t = 0.5 * (top - roofs[k])
        boxes.append(Box(f"roof{k}", (cx, shifts[k], roofs[k] + t), (0.5 * seg, 0.5 * widths[k], t), role="ceiling"))
    end = x0 + n * seg
    lo, hi = CAVE_CEILING_RANGE_M
    return _course(
        "cave",
        f"{n * seg:.1f} m cave, width {widths.min():.2f}-{widths.max():.2f} m, "
        f"roof {roofs.min():.3f}-{roofs.max():.3f} m"
        f" (drawn from {lo}-{hi} m, seed {seed})",
        tuple(boxes),
        end,
        target_half_width_m=0.05,
    )


def bridge() -> Terrain:
    """A stone bridge over a ravine: ramps at ``BRIDGE_ANGLE_DEG`` up to a deck ``BRIDGE_RISE_M`` high, 0.8 m wide."""
    x0 = ENV_OBSTACLE_X0_M
    run = BRIDGE_RISE_M / math.tan(math.radians(BRIDGE_ANGLE_DEG))
    deck = 0.5
    x1, x2, x3 = x0 + run, x0 + run + deck, x0 + 2 * run + deck
    hw = BRIDGE_HALF_WIDTH_M
    boxes = (
        ramp("bridge_up", x0, x1, 0.0, BRIDGE_RISE_M, hw),
        Box("bridge_deck", (0.5 * (x1 + x2), 0.0, 0.5 * BRIDGE_RISE_M), (0.5 * deck, hw, 0.5 * BRIDGE_RISE_M)),
        ramp("bridge_down", x2, x3, BRIDGE_RISE_M, 0.0, hw),
    )
    return _course(
        "bridge",
        f"bridge {2 * hw:.1f} m wide, ramps {BRIDGE_ANGLE_DEG:.0f}°, deck {BRIDGE_RISE_M} m high, over a ravine",
        boxes,
        x3,
        holes=((x0, x3),),
        target_half_width_m=0.10,
    )


def course(seed: int = 0) -> Terrain:
    """A combined course (Fig. 6 "multi-obstacle"): stairs, a gap, an alley and a slope, 0.8 m of flat between.

    Numbers (level-2-like, fixed): stairs 3 x 0.03 m, gap 0.10 m, alley 0.60 m wide, slope 10°; the seed
    only shuffles their order.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xC0DE]))
    order = [str(s) for s in rng.permutation(["stairs", "gap", "alley", "slope"])]
    x = ENV_OBSTACLE_X0_M
    boxes: list[Box] = []
    holes: list[tuple[float, float]] = []
    for part in order:
        if part == "stairs":
            bx, x_next = stairs_boxes(x, 0.03, 0.30, 3, 0.6, OBSTACLE_HALF_WIDTH_M)
        elif part == "gap":
            bx, x_next = (), x + 0.10
            holes.append((x, x_next))
        elif part == "alley":
            bx, x_next = alley_boxes(x, 0.60, 1.2, 0.30, None, SLAB_HALF_WIDTH_M - 0.30), x + 1.2
        else:
            bx, x_next = slope_boxes(x, math.radians(10.0), 0.8, 0.4, OBSTACLE_HALF_WIDTH_M)
        boxes += [Box(f"{part}/{b.name}", b.center_m, b.half_size_m, b.pitch_rad, b.yaw_rad, b.role) for b in bx]
        x = x_next + 0.8
    return _course(
        "course",
        f"{' -> '.join(order)}: stairs 3 x 0.03 m, gap 0.10 m, alley 0.60 m, slope 10° (seed {seed})",
        tuple(boxes),
        x - 0.8,
        holes=tuple(holes),
        target_half_width_m=0.10,
    )


ENVIRONMENTS: tuple[str, ...] = ("rough", "curb", "cave", "bridge", "course")
"""the unknown environments of Fig. 6, by name"""


def environment(name: str, seed: int = 0) -> Terrain:
    """An unknown environment by name (``ENVIRONMENTS``); seeded ones draw from ``seed``."""
    if name == "rough":
        return rough(seed)
    if name == "curb":
        return curb()
    if name == "cave":
        return cave(seed)
    if name == "bridge":
        return bridge()
    if name == "course":
        return course(seed)
    raise ValueError(f"unknown environment {name!r}; known: {', '.join(ENVIRONMENTS)}")
