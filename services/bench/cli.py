"""``cns bench``: the speed measurements (speed is measured here, not in tests), flags from their configs."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass

from services.flags import ConfigCommand, Flag, apply_flags, one_line_errors, require


@dataclass(frozen=True)
class PhysicsBench:
    """``cns bench physics``: ``services.bench.physics.bench_physics``."""

    seconds: float = 3.0
    """wall time per measurement [s]"""
    threads: int = 2
    """physics threads"""
    layouts: bool = False
    """also time the one-MjData-per-robot Python loop"""

    def __post_init__(self) -> None:
        require(self, positive=("seconds",), at_least_one=("threads",))


@dataclass(frozen=True)
class TrainBench:
    """``cns bench train``: ``services.bench.train.bench_train``."""

    seconds: float = 3.0
    """wall time per measurement [s]"""
    robots: tuple[int, ...] = (16, 32, 64)
    """robot counts for collection"""
    hidden: tuple[int, ...] = (128, 256)
    """hidden widths (x 2 layers) to time"""
    batch_size: tuple[int, ...] = (256, 512)
    """minibatch sizes to time"""
    threads: tuple[int, ...] = (1, 2)
    """torch thread counts to time"""
    physics: bool = True
    """also measure the physics ceiling (``cns bench physics`` at N = 64)"""

    def __post_init__(self) -> None:
        require(self, positive=("seconds",), at_least_one=("robots", "hidden", "batch_size", "threads"))


@dataclass(frozen=True)
class CameraBench:
    """``cns bench camera``: ``services.bench.camera.bench_camera``."""

    seconds: float = 2.0
    """wall time per measurement [s]"""
    threads: int = 2
    """threads of the threaded ray caster"""

    def __post_init__(self) -> None:
        require(self, positive=("seconds",), at_least_one=("threads",))


@dataclass(frozen=True)
class StudentBench:
    """``cns bench student``: ``services.bench.student.bench_student``."""

    seconds: float = 3.0
    """wall time per layout and thread count [s]"""
    batch_size: int = 128
    """samples per update (``cns train student``'s default)"""
    threads: int = 2
    """torch threads of the second measurement (beside 1)"""

    def __post_init__(self) -> None:
        require(self, positive=("seconds",), at_least_one=("batch_size", "threads"))


@dataclass(frozen=True)
class BusBench:
    """``cns bench bus``: ``services.bench.bus.bench_bus``."""

    round_trips: int = 2000
    """round trips per measurement"""
    ticks: int = 2000
    """lockstep ticks for the real-time factor"""
    secure: bool = False
    """also the typed hop with the secure profile (mutual TLS + access control, docs/security.md) and its ratio"""
    clock: str = "lockstep"
    """lockstep: round trips and real-time factors; realtime: the jitter of the sim's 200 Hz loop with sim, cpg,
    mid, the student and the camera running"""
    seconds: float = 20.0
    """realtime: how long the tick periods are measured [s]"""

    def __post_init__(self) -> None:
        require(self, positive=("seconds",), at_least_one=("round_trips", "ticks"))


@dataclass(frozen=True)
class RecorderBench:
    """``cns bench recorder``: ``services.bench.recorder.bench_recorder``."""

    seconds: float = 10.0
    """sim time of ``cns up`` traffic written per measurement [s]"""
    batch: int = 200
    """catching up: samples per topic and pass (200: a recorder 1 s behind)"""

    def __post_init__(self) -> None:
        require(self, positive=("seconds",), at_least_one=("batch",))


def measure(name: str, cfg: PhysicsBench | TrainBench | CameraBench | StudentBench | BusBench | RecorderBench) -> dict:
    """Run the benchmark ``name`` with its config; the JSON-able result."""
    if isinstance(cfg, PhysicsBench):
        from services.bench.physics import bench_physics

        return bench_physics(seconds=cfg.seconds, nthread=cfg.threads, layouts=cfg.layouts)
    if isinstance(cfg, TrainBench):
        from services.bench.train import bench_train

        return bench_train(cfg.seconds, cfg.robots, cfg.hidden, cfg.batch_size, cfg.threads, cfg.physics)
    if isinstance(cfg, CameraBench):
        from services.bench.camera import bench_camera

        return bench_camera(seconds=cfg.seconds, sizes=(1, 64), nthread=cfg.threads)
    if isinstance(cfg, StudentBench):
        from services.bench.student import bench_student

        return bench_student(seconds=cfg.seconds, batch_size=cfg.batch_size, threads=cfg.threads)
    if isinstance(cfg, RecorderBench):
        from services.bench.recorder import bench_recorder

        return bench_recorder(seconds=cfg.seconds, batch=cfg.batch)
    from services.bench.bus import bench_bus, bench_realtime

    if cfg.clock == "realtime":
        return bench_realtime(cfg.seconds)
    return bench_bus(n=cfg.round_trips, ticks=cfg.ticks, secure=cfg.secure)


@one_line_errors("cns bench")
def _run(args: argparse.Namespace) -> int:
    cmd = next(c for c in COMMANDS if c.name == args.bench)
    result = measure(args.bench, apply_flags(cmd.config(), args, cmd.flags()))
    print(json.dumps(result) if args.json else json.dumps(result, indent=2))
    return 0


COMMANDS: tuple[ConfigCommand, ...] = (
    ConfigCommand(
        "physics",
        PhysicsBench,
        lambda: (Flag("seconds"), Flag("threads"), Flag("layouts")),
        _run,
        "in-process runtime steps/s vs the mujoco.rollout ceiling, N = 1 and 64",
        "Steps/s (robot x 5 ms physics step) of the in-process runtime with the CPG in the loop, against "
        "mujoco.rollout of the same model on the same threads, measured in the same run.",
        "one-line JSON",
    ),
    ConfigCommand(
        "train",
        TrainBench,
        lambda: (
            Flag("seconds"),
            Flag("robots"),
            Flag("hidden"),
            Flag("batch_size"),
            Flag("threads"),
            Flag("physics", "--no-physics", negate=True, help="skip the physics ceiling"),
        ),
        _run,
        "mid-level training speed: env steps/s, LSD+SAC updates/s, the training loop, physics ceiling",
        "Transitions/s of collection (N robots, 1 and 2 physics threads), LSD + SAC updates/s (network widths, "
        "batch sizes, fused vs two-MLP critics, torch threads), the default training loop, and the physics ceiling "
        "of `cns bench physics` at N = 64, all in one run.",
        "one-line JSON",
    ),
    ConfigCommand(
        "camera",
        CameraBench,
        lambda: (Flag("seconds"), Flag("threads")),
        _run,
        "depth camera frames/s, ray casting and GL, 1 and 64 robots",
        "Frames/s of the head depth camera (docs/camera.md) with both renderers, for 1 and 64 robots.",
        "one-line JSON",
    ),
    ConfigCommand(
        "student",
        StudentBench,
        lambda: (Flag("seconds"), Flag("batch_size"), Flag("threads")),
        _run,
        "depth-image student's learner updates/s, contiguous vs channels-last, 1 and N torch threads",
        "Gradient updates/s of cns train student's learner (the default student network, eq. (20) + the height "
        "term, Adam) on random batches, in PyTorch's default memory layout and in channels-last "
        "(--channels-last of cns train student), on 1 and --threads torch threads, taking turns, in one run.",
        "one-line JSON",
    ),
    ConfigCommand(
        "bus",
        BusBench,
        lambda: (
            Flag("round_trips"),
            Flag("ticks"),
            Flag("secure"),
            Flag("clock", choices=("lockstep", "realtime")),
            Flag("seconds"),
        ),
        _run,
        "Zenoh round trips (raw vs our sim->cpg->sim hop), lockstep vs in-process speed; --clock realtime: jitter",
        "Raw zenoh-python ping-pong, the same hop through cns's bus layer and through the real cpg service, the "
        "real-time factor of the lockstep sim + cpg + mid stack and of the same robot in one process, all in one run "
        "on loopback. --clock realtime: the tick period of the realtime sim (p50, p99, max) with every service of "
        "cns up running.",
        "one-line JSON",
    ),
    ConfigCommand(
        "recorder",
        RecorderBench,
        lambda: (Flag("seconds"), Flag("batch")),
        _run,
        "recorder messages/s into MCAP: in step, catching up (thinned views), without the Foxglove view",
        "Messages/s the recorder's sink writes into an unchunked MCAP file from cns up's traffic (real payloads): "
        "in step (every Foxglove view), catching up a backlog of --batch samples per topic (the 200 Hz views for the "
        "newest only) and without the view, each also over the stack's message rate, in one run.",
        "one-line JSON",
    ),
)
"""the ``cns bench`` commands"""


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``bench`` and its measurements to the sub-commands of ``cns`` (sets ``func``)."""
    b = subparsers.add_parser("bench", help="benchmarks (speed is measured here, not in tests)")
    sub = b.add_subparsers(dest="bench", metavar="WHAT")
    sub.required = True
    for cmd in COMMANDS:
        cmd.add_to(sub)
