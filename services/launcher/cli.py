"""``cns run | up | ps | kill | restart | down``: argument parsing of the launcher commands.

The main ``cns`` parser calls ``add_commands(subparsers)``; ``python -m services.launcher`` builds a
parser of its own with the same commands. Bad arguments or launch files raise ``CliError``
(one line on stderr, exit code 2).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from services.clitools import CliError, port_number, positive_float, standalone_main
from services.launcher.config import LOCAL_HOST, STUDENT_CHECKPOINT
from services.sim.environments import ENVIRONMENTS

if TYPE_CHECKING:
    from services.launcher.client import LauncherClient, ServiceStatus

SERVICES = {
    "sim": "sim",
    "cpg": "cpg",
    "mid": "mid",
    "high": "high",
    "camera": "camera",
    "recorder": "recorder",
    "foxglove": "viz",
}
"""what ``cns run NAME`` starts: ``services/<package>/__main__.py`` has ``parse(argv) -> config`` and
``main(config) -> int`` (the exit code), like every service"""


def _fail(message: str) -> NoReturn:
    raise CliError(message)


def _signal_name(text: str) -> str:
    from services.launcher.control import parse_signal

    try:
        return parse_signal(text).name
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


# -- cns run -----------------------------------------------------------------------------------------------
def cmd_run(args: argparse.Namespace) -> int:
    """One service in the foreground: its entry point's ``main(parse(argv))``."""
    import importlib

    try:
        entry = importlib.import_module(f"services.{SERVICES[args.service]}.__main__")
    except ModuleNotFoundError as e:
        _fail(f"service {args.service!r} is not available in this installation ({e})")
    return int(entry.main(entry.parse(args.args)))


# -- cns up ------------------------------------------------------------------------------------------------
def cmd_up(args: argparse.Namespace) -> int:
    from services.launcher.config import LaunchFileError, load_default, load_launch
    from services.launcher.supervisor import LauncherError, Supervisor, UpOptions

    if args.teacher and not args.task:
        _fail("--teacher needs --task: a privileged teacher is trained for one task (checkpoints/high/<task>)")
    if sum(bool(x) for x in (args.task, args.env, args.terrain)) > 1:
        _fail("choose one of --task, --env and --terrain")
    if args.task:  # the sim builds the course from these (services/sim/__main__.py)
        os.environ.update({"CNS_TASK": args.task, "CNS_TASK_LEVEL": str(args.level), "CNS_TASK_SEED": str(args.seed)})
    elif args.env:  # an unknown environment of Fig. 6 (sim and camera read it alike)
        os.environ.update({"CNS_ENV": args.env, "CNS_TASK_SEED": str(args.seed)})
    elif not args.terrain and not args.file:  # the default stack with no world asked for: the flat course, targets
        os.environ.update({"CNS_COURSE": "flat", "CNS_TASK_SEED": str(args.seed)})
    # the high level of the default launch file: the student (camera + proprioception), or the task's teacher
    os.environ["CNS_HIGH_POLICY"] = f"checkpoints/high/{args.task}/policy.pt" if args.teacher else STUDENT_CHECKPOINT
    if args.terrain:
        os.environ.update(
            {
                "CNS_TERRAIN": str(args.terrain),
                "CNS_TERRAIN_SCALE_XY": str(args.scale_xy),
                "CNS_TERRAIN_SCALE_Z": str(args.scale_z),
            }
        )
    if args.broken_leg:
        os.environ["CNS_BROKEN_LEGS"] = ",".join(args.broken_leg)
    if args.foxglove is not None:
        os.environ["CNS_FOXGLOVE_PORT"] = str(args.foxglove)
    # after the CNS_* variables: the launch file may use them (the high service picks the task's teacher)
    try:
        launch = load_launch(args.file) if args.file else load_default()
    except LaunchFileError as e:
        _fail(str(e))
    if args.host != LOCAL_HOST and args.host not in launch.hosts:
        _fail(f"{launch.path}: no host {args.host!r} in hosts (known: {', '.join([LOCAL_HOST, *launch.hosts])})")
    if args.secure:  # over the launch file's security: section
        launch = dataclasses.replace(launch, secure_dir=Path(args.secure).resolve())
    if launch.secure_dir is not None:
        from services.bus.security import Identity, SecurityError

        try:  # every identity of this host, before anything starts
            for name in ("launcher", *(s.bus_name for s in launch.services if s.host == args.host)):
                Identity.find(launch.secure_dir, args.host, name)
        except SecurityError as e:
            _fail(str(e))
    options = UpOptions(host=args.host, duration_s=args.duration, record=args.record, json=args.json)
    try:
        summary = Supervisor(launch, options).run()
    except LauncherError as e:
        _fail(str(e))
    if args.json:
        print(json.dumps(summary.to_json()), flush=True)
    else:
        print(summary.format(), flush=True)
    return 0


# -- cns ps | kill | restart | down -----------------------------------------------------------------------
def _client(args: argparse.Namespace) -> LauncherClient:
    from services.launcher.client import LauncherClient, LauncherUnreachable

    try:
        return LauncherClient(args.robot, args.hub, args.connect or None, args.host)
    except LauncherUnreachable as e:
        _fail(str(e))


def _call(args: argparse.Namespace, what: str) -> list[ServiceStatus]:
    from services.launcher.client import LauncherRefused, LauncherUnreachable

    client = _client(args)
    try:
        if what == "ps":
            return client.ps(args.timeout)
        if what == "kill":
            return client.kill(args.name, args.signal, args.timeout)
        if what == "restart":
            return client.restart(args.name, max(args.timeout, 60.0))
        return client.down(max(args.timeout, 120.0))
    except (LauncherUnreachable, LauncherRefused) as e:
        _fail(str(e))
    finally:
        client.close()


def _print_rows(rows: list[ServiceStatus], as_json: bool) -> None:
    if as_json:
        print(json.dumps([r.__dict__ for r in rows]))
        return
    if not rows:
        print("no services")
        return
    wh = max(4, *(len(r.host) for r in rows))
    wn = max(7, *(len(r.name) for r in rows))
    print(f"{'HOST':<{wh}}  {'SERVICE':<{wn}}  {'STATE':<12}  RESTARTS  {'PID':>7}  EXIT")
    for r in rows:
        code = "" if r.exit_code is None else str(r.exit_code)
        pid = str(r.pid) if r.pid else "-"
        print(f"{r.host:<{wh}}  {r.name:<{wn}}  {r.state:<12}  {r.restarts:>8}  {pid:>7}  {code}")


def cmd_ps(args: argparse.Namespace) -> int:
    _print_rows(_call(args, "ps"), args.json)
    return 0


def cmd_kill(args: argparse.Namespace) -> int:
    rows = [r for r in _call(args, "kill") if r.name == args.name]
    print(f"{args.signal} -> {args.name} on {', '.join(r.host for r in rows) or '?'}")
    return 0


def cmd_restart(args: argparse.Namespace) -> int:
    rows = [r for r in _call(args, "restart") if r.name == args.name]
    print(f"restarted {args.name} on {', '.join(f'{r.host} (pid {r.pid})' for r in rows) or '?'}")
    return 0


def cmd_down(args: argparse.Namespace) -> int:
    rows = _call(args, "down")
    hosts = sorted({r.host for r in rows})
    print(f"down: stopped {len(rows)} services on {', '.join(hosts) or 'no host'}")
    return 0


def _client_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", help="robot name in the keys (default: $CNS_ROBOT or phage)")
    p.add_argument("--hub", help="hub endpoint (default: $CNS_ZENOH_HUB or tcp/127.0.0.1:7447)")
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="endpoint to connect to, repeatable (default: $CNS_LAUNCHER_CONTROL or tcp/127.0.0.1:7446, "
        "and $CNS_ZENOH_CONNECT)",
    )
    p.add_argument("--host", default="*", help="ask only this host's launcher (default: all)")
    p.add_argument("--timeout", type=positive_float, default=5.0, metavar="S", help="wait for answers [s]")


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``run``, ``up``, ``ps``, ``kill``, ``restart`` and ``down`` to a ``cns`` sub-command parser."""
    run = subparsers.add_parser(
        "run",
        help="run one service in the foreground (same as python -m services.NAME)",
        description="Run one level of the stack as a process on the bus. Arguments after the name go to the "
        "service (see `cns run NAME --help`). Bus settings come from CNS_ZENOH_HUB, CNS_ZENOH_LISTEN, "
        "CNS_ZENOH_CONNECT and CNS_ROBOT (docs/bus.md).",
    )
    run.add_argument("service", choices=SERVICES, help="which service")
    run.add_argument("args", nargs=argparse.REMAINDER, help="arguments of the service")
    run.set_defaults(func=cmd_run)

    up = subparsers.add_parser(
        "up",
        help="start the services of a launch file and supervise them",
        description="Start the services of a launch file (default: services/launcher/default.yaml: sim, cpg, "
        "and mid, high, camera where their checkpoints exist, plus the recorder; the high level runs the "
        "depth-image student, on the task course of --task or else on a flat course with targets ahead) in "
        "dependency order, restart "
        "them by their policy, and stop them all in reverse order on Ctrl-C, `cns down` or --duration. "
        "Format: docs/launcher.md.",
    )
    up.add_argument("file", nargs="?", metavar="LAUNCH.yaml", help="launch file (default: the packaged default)")
    up.add_argument("--duration", type=positive_float, metavar="S", help="stop everything after S seconds")
    up.add_argument("--json", action="store_true", help="print one JSON object at exit; service output to stderr")
    up.add_argument(
        "--secure",
        metavar="DIR",
        help="the secure profile with the certificates of `cns certs --out DIR`: mutual TLS on every link, the topic "
        "table's access-control list (docs/security.md); overrides the launch file's security: section",
    )
    up.add_argument("--host", default=LOCAL_HOST, help="start the services of this host (default: local)")
    up.add_argument("--task", choices=["stairs", "gap", "alley", "slope"], help="the sim plays a task course")
    up.add_argument("--level", type=int, choices=range(1, 6), default=1, metavar="1..5", help="task level")
    up.add_argument("--seed", type=int, default=0, help="seed of the course's targets")
    up.add_argument(
        "--teacher",
        action="store_true",
        help="the high level runs the task's privileged teacher (checkpoints/high/<task>) instead of the "
        "depth-image student (checkpoints/student)",
    )
    up.add_argument(
        "--env", choices=ENVIRONMENTS, help="the sim plays an unknown environment of Fig. 6 (the student zero-shot)"
    )
    up.add_argument("--terrain", metavar="FILE", help="the sim plays your height map (grayscale PNG or .npy)")
    up.add_argument("--scale-xy", type=positive_float, default=0.02, help="--terrain: metres per pixel")
    up.add_argument("--scale-z", type=positive_float, default=0.1, help="--terrain: metres for full white")
    up.add_argument("--broken-leg", action="append", default=[], metavar="LEG", help="the sim breaks a leg (Fig. 5)")
    up.add_argument(
        "--foxglove",
        type=port_number,
        nargs="?",
        const=8765,
        metavar="PORT",
        help="serve the bus live to Foxglove on ws://127.0.0.1:PORT (default 8765): the robot and terrain in 3D, the "
        "depth image, joint states, service logs (docs/foxglove.md)",
    )
    up.add_argument(
        "--record",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="run the recorder (default: the launch file's record)",
    )
    up.set_defaults(func=cmd_up)

    ps = subparsers.add_parser("ps", help="services of the running launchers (over Zenoh)")
    ps.add_argument("--json", action="store_true", help="print a JSON list")
    _client_arguments(ps)
    ps.set_defaults(func=cmd_ps)

    kill = subparsers.add_parser(
        "kill",
        help="send a signal to a service; its restart policy then applies",
        description="Send a signal to a service's process group. STOP and CONT freeze and thaw it (shown "
        "unresponsive, not a failure); KILL, TERM and INT end it and its restart policy decides.",
    )
    kill.add_argument("name", help="service name from the launch file")
    kill.add_argument(
        "--signal", type=_signal_name, default="SIGTERM", help="TERM (default), KILL, INT, STOP, CONT, ..."
    )
    _client_arguments(kill)
    kill.set_defaults(func=cmd_kill)

    restart = subparsers.add_parser("restart", help="stop a service (TERM, then KILL) and start it again")
    restart.add_argument("name", help="service name from the launch file")
    _client_arguments(restart)
    restart.set_defaults(func=cmd_restart)

    down = subparsers.add_parser("down", help="stop every service in reverse dependency order; launchers exit")
    _client_arguments(down)
    down.set_defaults(func=cmd_down)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m services.launcher``; errors as ``cns`` prints them."""
    return standalone_main("cns", "cns launcher: run, up, ps, kill, restart, down", add_commands, argv)
