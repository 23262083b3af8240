"""Launch files: the YAML format of ``cns up`` as frozen dataclasses, with validation (docs/launcher.md).

    launch = load_launch("stack.yaml")          # or load_default()
    for p in plan(launch, host="local", run="20250101-120000"):
        print(p.name, p.argv, p.skip)

Every problem of a file is one ``LaunchFileError`` line naming the file and the key
(``stack.yaml: services.cpg.restart: must be one of no, on-failure, always, not 'sometimes'``).
``load_*`` checks the file itself; ``plan`` decides, for one host and one run, which services run
(``enabled_if``, ``optional``) and fills the placeholders of their arguments.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import shutil
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import yaml

from services.bus.config import DEFAULT_HUB, DEFAULT_ROBOT

Condition = Literal["started", "healthy"]
Restart = Literal["no", "on-failure", "always"]
CONDITIONS: tuple[str, ...] = ("started", "healthy")
RESTARTS: tuple[str, ...] = ("no", "on-failure", "always")
LOCAL_HOST = "local"
#: Where the launcher of a host listens (``cns ps`` etc. connect here too, so they work while the sim is down).
DEFAULT_CONTROL = "tcp/127.0.0.1:7446"
DEFAULT_FILE = "default.yaml"
#: Repository root: the directory holding the ``services`` package (default ``root`` of a launch file).
PACKAGE_ROOT = Path(__file__).resolve().parents[2]
#: Placeholders filled in ``command``, ``args``, ``env`` values and ``recording`` at launch.
STUDENT_CHECKPOINT = "checkpoints/student/policy.pt"
"""the depth-image student, relative to the repository root: the high level ``cns up`` runs unless --teacher"""
PLACEHOLDERS = ("run", "run_dir", "root", "robot", "host", "recording", "python")

_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")
_VAR = re.compile(r"\$\$|\$\{([A-Za-z_][A-Za-z0-9_]*)(:-([^}]*))?\}")
_PLACEHOLDER = re.compile(r"\{(" + "|".join(PLACEHOLDERS) + r")\}")


class LaunchFileError(ValueError):
    """A launch file that cannot be used; the message is one line: ``FILE: KEY: problem``."""


@dataclass(frozen=True)
class HostSpec:
    """Network settings of one machine (``hosts.NAME``): every process started there gets them."""

    listen: tuple[str, ...] = ()
    """endpoints each process of the host listens on (port 0: each picks its own); default loopback"""
    connect: tuple[str, ...] = ()
    """extra endpoints each process of the host connects to (besides the hub and its launcher)"""
    control: str | None = None
    """endpoint the host's launcher listens on; default: the file's ``control``"""


@dataclass(frozen=True)
class EnabledIf:
    """Conditions under which a service runs at all (all given ones must hold)."""

    checkpoint_exists: tuple[str, ...] = ()
    """files that must exist, relative to ``root`` (a policy checkpoint)"""
    record: bool | None = None
    """run only when recording is on (true) or off (false): ``record`` / ``cns up --record/--no-record``"""
    env_set: tuple[str, ...] = ()
    """environment variables that must be set and non-empty (``CNS_TASK``: ``cns up --task``)"""
    env_unset: tuple[str, ...] = ()
    """those of ``env_set`` that were not, in the environment the file was read with"""


@dataclass(frozen=True)
class ServiceSpec:
    """One entry of ``services``: a process and how the launcher treats it."""

    name: str
    """service name (a key chunk), used by ``cns ps|kill|restart`` and as the log prefix"""
    command: tuple[str, ...] = ()
    """argv of the process (``command`` in the file); empty when ``module`` is given"""
    module: str | None = None
    """Python module run as ``<python> -m MODULE`` (the launcher's interpreter)"""
    args: tuple[str, ...] = ()
    """arguments appended to the command"""
    env: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    """environment of the process, on top of the launcher's and the file's ``env``"""
    host: str = LOCAL_HOST
    """machine whose launcher starts it (``cns up --host NAME``)"""
    node: str = ""
    """bus name of its Node: liveliness token ``cns/<robot>/alive/<node>``; default: the service name"""
    depends_on: Mapping[str, Condition] = field(default_factory=lambda: MappingProxyType({}))
    """services to wait for before starting: started (process spawned) or healthy (on the bus)"""
    restart: Restart = "no"
    """what to do when it exits: no, on-failure (exit code != 0 or a signal), always"""
    backoff_s: float = 1.0
    """delay before an automatic restart [s]; doubles with each automatic restart, at most 30 s"""
    max_restarts: int | None = 5
    """automatic restarts before giving up (state failed); null: no limit"""
    optional: bool = False
    """skip with a warning when its module is not importable (or its command not on PATH)"""
    enabled_if: EnabledIf = field(default_factory=EnabledIf)
    """run only when these conditions hold; otherwise skipped, and so is every service depending on it"""
    stop_timeout_s: float = 5.0
    """grace between SIGTERM and SIGKILL when the launcher stops it (down, restart) [s]"""
    healthy_timeout_s: float = 30.0
    """how long dependents wait for it to become healthy after its start [s] before failing"""
    nice: int = 0
    """scheduling niceness of its process (-20..19, as nice(1)); below 0 needs root, else it runs at 0 with a
    warning. The soak's recorder runs at -5: on a busy 2-core machine a starved recorder's link drops messages"""

    @property
    def bus_name(self) -> str:
        """Name of its liveliness token and heartbeat (``node``, else ``name``)."""
        return self.node or self.name


@dataclass(frozen=True)
class LaunchFile:
    """A whole launch file, checked: names unique, dependencies known and acyclic, values typed."""

    path: str
    """where it was read from (in error messages)"""
    services: tuple[ServiceSpec, ...]
    """services in file order"""
    robot: str = DEFAULT_ROBOT
    """robot name in the keys ``cns/<robot>/...``"""
    hub: str = DEFAULT_HUB
    """the hub endpoint: the sim listens on it, every other process connects to it"""
    control: str = DEFAULT_CONTROL
    """endpoint the launcher listens on (hosts may override); services and ``cns ps`` connect to it"""
    root: Path = PACKAGE_ROOT
    """directory for relative paths (checkpoints, runs, recording) and the services' working directory"""
    runs: str = "runs"
    """directory of run directories, relative to ``root``: logs go to ``<runs>/<run>/<service>.log``"""
    record: bool = True
    """recording on by default (services with ``enabled_if: {record: true}`` run)"""
    recording: str = "runs/{run}.mcap"
    """path of the recording, relative to ``root``; ``{recording}`` in a service's args"""
    env: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    """environment of every service"""
    hosts: Mapping[str, HostSpec] = field(default_factory=lambda: MappingProxyType({}))
    """machines and their network settings; ``local`` needs no entry"""
    secure_dir: Path | None = None
    """``security: {certs: DIR}`` (relative to ``root``), or ``cns up --secure DIR``: the folder of ``cns certs``; every
    link of every process then runs over mutual TLS with the topic table's access-control list (docs/security.md)"""

    def service(self, name: str) -> ServiceSpec:
        for s in self.services:
            if s.name == name:
                return s
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.services)

    def host_spec(self, host: str) -> HostSpec:
        """Settings of a host (empty for an undeclared ``local``)."""
        return self.hosts.get(host, HostSpec())

    def control_of(self, host: str) -> str:
        """Endpoint of a host's launcher."""
        return self.host_spec(host).control or self.control

    def start_order(self) -> tuple[ServiceSpec, ...]:
        """Services in dependency order (dependencies first, file order otherwise)."""
        done: dict[str, ServiceSpec] = {}

        def visit(s: ServiceSpec) -> None:
            if s.name in done:
                return
            for dep in s.depends_on:
                visit(self.service(dep))
            done[s.name] = s

        for s in self.services:
            visit(s)
        return tuple(done.values())


# -- reading ---------------------------------------------------------------------------------------------
class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys (a second ``cpg:`` would silently win)."""


def _mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
    seen: set[Any] = set()
    for k, _ in node.value:
        key = loader.construct_object(k, deep=deep)
        if key in seen:
            m = k.start_mark
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", m)
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def expand_env(text: str, environ: Mapping[str, str] | None = None) -> str:
    """``${VAR}`` and ``${VAR:-default}`` from the environment; ``$$`` is a literal ``$``. KeyError if unset."""
    env = os.environ if environ is None else environ

    def sub(m: re.Match[str]) -> str:
        if m.group(0) == "$$":
            return "$"
        name, has_default, default = m.group(1), m.group(2) is not None, m.group(3) or ""
        value = env.get(name)
        if value is None or (value == "" and has_default):
            if not has_default:
                raise KeyError(name)
            return default
        return value

    return _VAR.sub(sub, text)


class _Reader:
    """Typed access to the raw YAML with errors that name the file and the key path."""

    def __init__(self, path: str, environ: Mapping[str, str]) -> None:
        self.path = path
        self.environ = environ

    def fail(self, where: str, problem: str) -> LaunchFileError:
        return LaunchFileError(f"{self.path}: {where}: {problem}" if where else f"{self.path}: {problem}")

    def keys(self, where: str, raw: Any, known: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(raw, dict):
            raise self.fail(where, f"must be a mapping, not {_kind(raw)}")
        for k in raw:
            if k not in known:
                raise self.fail(f"{where}.{k}" if where else str(k), f"unknown key (known: {', '.join(known)})")
        return raw

    def string(self, where: str, raw: Any, chunk: bool = False) -> str:
        if isinstance(raw, bool) or not isinstance(raw, str | int | float):
            raise self.fail(where, f"must be a string, not {_kind(raw)}")
        try:
            text = expand_env(str(raw), self.environ)
        except KeyError as e:
            raise self.fail(where, f"${{{e.args[0]}}} is not set (write ${{{e.args[0]}:-default}})") from None
        if chunk and not _CHUNK.match(text):
            raise self.fail(where, f"{text!r} must be one key chunk (letters, digits, _ . -)")
        return text

    def strings(self, where: str, raw: Any, split: bool = False) -> tuple[str, ...]:
        if split and isinstance(raw, str):
            try:
                return tuple(shlex.split(self.string(where, raw)))
            except ValueError as e:
                raise self.fail(where, f"cannot split into arguments: {e}") from None
        if not isinstance(raw, list):
            raise self.fail(where, f"must be a list of strings, not {_kind(raw)}")
        return tuple(self.string(f"{where}[{i}]", v) for i, v in enumerate(raw))

    def boolean(self, where: str, raw: Any) -> bool:
        if not isinstance(raw, bool):
            raise self.fail(where, f"must be true or false, not {raw!r}")
        return raw

    def number(self, where: str, raw: Any, minimum: float = 0.0) -> float:
        if isinstance(raw, bool) or not isinstance(raw, int | float) or not raw >= minimum:
            raise self.fail(where, f"must be a number >= {minimum:g}, not {raw!r}")
        return float(raw)

    def choice(self, where: str, raw: Any, choices: tuple[str, ...]) -> str:
        if raw is False and "no" in choices:  # YAML 1.1 reads an unquoted `no` as false
            return "no"
        if not isinstance(raw, str) or raw not in choices:
            raise self.fail(where, f"must be one of {', '.join(choices)}, not {raw!r}")
        return raw

    def env(self, where: str, raw: Any) -> Mapping[str, str]:
        if not isinstance(raw, dict):
            raise self.fail(where, f"must be a mapping of NAME: value, not {_kind(raw)}")
        out: dict[str, str] = {}
        for k, v in raw.items():
            if not isinstance(k, str) or not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", k):
                raise self.fail(f"{where}.{k}", "not an environment variable name")
            if isinstance(v, bool):
                raise self.fail(f"{where}.{k}", f"quote the value ({v!r} is a YAML boolean)")
            out[k] = self.string(f"{where}.{k}", "" if v is None else v)
        return MappingProxyType(out)


def _kind(raw: Any) -> str:
    return {dict: "a mapping", list: "a list", type(None): "empty"}.get(type(raw), f"{type(raw).__name__} {raw!r}")


_TOP_KEYS = ("robot", "hub", "control", "root", "runs", "record", "recording", "env", "hosts", "security", "services")
_HOST_KEYS = ("listen", "connect", "control")
_SERVICE_KEYS = (
    "command",
    "module",
    "args",
    "env",
    "host",
    "node",
    "depends_on",
    "restart",
    "backoff_s",
    "max_restarts",
    "optional",
    "enabled_if",
    "stop_timeout_s",
    "healthy_timeout_s",
    "nice",
)
_ENABLED_KEYS = ("checkpoint_exists", "record", "env_set")
SET_BY = {
    "CNS_TASK": "cns up --task",
    "CNS_TERRAIN": "cns up --terrain",
    "CNS_BROKEN_LEGS": "cns up --broken-leg",
    "CNS_FOXGLOVE_PORT": "cns up --foxglove",
}
"""the ``cns up`` options that set an environment variable, named when an ``env_set`` condition fails"""


def _host(r: _Reader, where: str, raw: Any) -> HostSpec:
    d = r.keys(where, {} if raw is None else raw, _HOST_KEYS)
    listen = r.strings(f"{where}.listen", d.get("listen", []))
    for i, ep in enumerate(listen):
        if not ep.endswith(":0"):
            raise r.fail(f"{where}.listen[{i}]", f"{ep!r}: use port 0 (every process of the host listens on it)")
    control = r.string(f"{where}.control", d["control"]) if "control" in d else None
    return HostSpec(listen=listen, connect=r.strings(f"{where}.connect", d.get("connect", [])), control=control)


def _enabled_if(r: _Reader, where: str, raw: Any) -> EnabledIf:
    d = r.keys(where, raw, _ENABLED_KEYS)
    paths: tuple[str, ...] = ()
    if "checkpoint_exists" in d:
        v = d["checkpoint_exists"]
        paths = (
            (r.string(f"{where}.checkpoint_exists", v),)
            if isinstance(v, str)
            else r.strings(f"{where}.checkpoint_exists", v)
        )
    record = r.boolean(f"{where}.record", d["record"]) if "record" in d else None
    env_set: tuple[str, ...] = ()
    if "env_set" in d:
        v = d["env_set"]
        env_set = (r.string(f"{where}.env_set", v),) if isinstance(v, str) else r.strings(f"{where}.env_set", v)
    unset = tuple(v for v in env_set if not r.environ.get(v))
    return EnabledIf(checkpoint_exists=paths, record=record, env_set=env_set, env_unset=unset)


def _service(r: _Reader, name: Any, raw: Any, hosts: Mapping[str, HostSpec]) -> ServiceSpec:
    where = f"services.{name}"
    if not isinstance(name, str) or not _CHUNK.match(name):
        raise r.fail(where, "a service name must be one key chunk (letters, digits, _ . -)")
    d = r.keys(where, raw, _SERVICE_KEYS)
    if ("command" in d) == ("module" in d):
        raise r.fail(where, "give exactly one of command (argv) or module (python -m MODULE)")
    command = r.strings(f"{where}.command", d["command"], split=True) if "command" in d else ()
    if "command" in d and not command:
        raise r.fail(f"{where}.command", "is empty")
    module = r.string(f"{where}.module", d["module"]) if "module" in d else None
    if module is not None and not re.match(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$", module):
        raise r.fail(f"{where}.module", f"{module!r} is not a module name")
    host = r.string(f"{where}.host", d.get("host", LOCAL_HOST), chunk=True)
    if host != LOCAL_HOST and host not in hosts:
        known = ", ".join([LOCAL_HOST, *hosts])
        raise r.fail(f"{where}.host", f"no host {host!r} in hosts (known: {known})")
    deps_raw = d.get("depends_on", {})
    if isinstance(deps_raw, list):  # short form: a list of names, condition started
        deps_raw = {n: "started" for n in deps_raw}
    if not isinstance(deps_raw, dict):
        raise r.fail(f"{where}.depends_on", f"must be a mapping NAME: started|healthy, not {_kind(deps_raw)}")
    deps = {str(k): r.choice(f"{where}.depends_on.{k}", v, CONDITIONS) for k, v in deps_raw.items()}
    max_restarts = d.get("max_restarts", 5)
    if max_restarts is not None and (isinstance(max_restarts, bool) or not isinstance(max_restarts, int)):
        raise r.fail(f"{where}.max_restarts", f"must be an integer >= 0 or null, not {max_restarts!r}")
    if max_restarts is not None and max_restarts < 0:
        raise r.fail(f"{where}.max_restarts", f"must be an integer >= 0 or null, not {max_restarts!r}")
    nice = d.get("nice", 0)
    if isinstance(nice, bool) or not isinstance(nice, int) or not -20 <= nice <= 19:
        raise r.fail(f"{where}.nice", f"must be an integer in -20..19, not {nice!r}")
    return ServiceSpec(
        name=name,
        command=command,
        module=module,
        args=r.strings(f"{where}.args", d.get("args", [])),
        env=r.env(f"{where}.env", d.get("env", {})),
        host=host,
        node=r.string(f"{where}.node", d["node"], chunk=True) if "node" in d else "",
        depends_on=MappingProxyType(deps),  # type: ignore[arg-type]
        restart=r.choice(f"{where}.restart", d.get("restart", "no"), RESTARTS),  # type: ignore[arg-type]
        backoff_s=r.number(f"{where}.backoff_s", d.get("backoff_s", 1.0)),
        max_restarts=max_restarts,
        optional=r.boolean(f"{where}.optional", d.get("optional", False)),
        enabled_if=_enabled_if(r, f"{where}.enabled_if", d["enabled_if"]) if "enabled_if" in d else EnabledIf(),
        stop_timeout_s=r.number(f"{where}.stop_timeout_s", d.get("stop_timeout_s", 5.0)),
        healthy_timeout_s=r.number(f"{where}.healthy_timeout_s", d.get("healthy_timeout_s", 30.0), minimum=0.1),
        nice=nice,
    )


def _check_graph(r: _Reader, services: tuple[ServiceSpec, ...]) -> None:
    names = [s.name for s in services]
    by_name = {s.name: s for s in services}
    for s in services:
        for dep in s.depends_on:
            if dep not in by_name:
                raise r.fail(
                    f"services.{s.name}.depends_on.{dep}", f"no service {dep!r} (services: {', '.join(names)})"
                )
            if dep == s.name:
                raise r.fail(f"services.{s.name}.depends_on", "a service cannot depend on itself")
    state: dict[str, int] = {}  # 1 visiting, 2 done

    def visit(name: str, path: list[str]) -> None:
        if state.get(name) == 2:
            return
        if state.get(name) == 1:
            cycle = [*path[path.index(name) :], name]
            raise r.fail(f"services.{cycle[0]}.depends_on", f"cycle {' -> '.join(cycle)}")
        state[name] = 1
        for dep in by_name[name].depends_on:
            visit(dep, [*path, name])
        state[name] = 2

    for n in names:
        visit(n, [])
    nodes = [s.bus_name for s in services]
    for s in services:
        if nodes.count(s.bus_name) > 1:
            raise r.fail(f"services.{s.name}", f"bus name {s.bus_name!r} is used by two services (set node:)")


def parse_launch(text: str, path: str = "<launch>", environ: Mapping[str, str] | None = None) -> LaunchFile:
    """A checked ``LaunchFile`` from YAML text; ``LaunchFileError`` (one line) if it is not usable."""
    env = os.environ if environ is None else environ
    r = _Reader(path, env)
    try:
        raw = yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader subclass
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise r.fail(where, f"YAML syntax: {problem}") from None
    if raw is None:
        raise r.fail("", "empty launch file (expected robot, hub, services)")
    d = r.keys("", raw, _TOP_KEYS)
    hosts_raw = d.get("hosts", {}) or {}
    if not isinstance(hosts_raw, dict):
        raise r.fail("hosts", f"must be a mapping NAME: {{listen, connect, control}}, not {_kind(hosts_raw)}")
    hosts = {}
    for name, h in hosts_raw.items():
        if not isinstance(name, str) or not _CHUNK.match(name):
            raise r.fail(f"hosts.{name}", "a host name must be one key chunk (letters, digits, _ . -)")
        hosts[name] = _host(r, f"hosts.{name}", h)
    services_raw = d.get("services")
    if not isinstance(services_raw, dict) or not services_raw:
        raise r.fail("services", "must be a non-empty mapping NAME: {module or command, ...}")
    services = tuple(_service(r, n, s, hosts) for n, s in services_raw.items())
    _check_graph(r, services)
    base = Path(path).resolve().parent if not path.startswith("<") else Path.cwd()
    root = PACKAGE_ROOT
    if d.get("root") not in (None, ""):
        root = (base / r.string("root", d["root"])).resolve()
    secure_dir = None
    if d.get("security") is not None:
        sec = r.keys("security", d["security"], ("certs",))
        if "certs" not in sec:
            raise r.fail("security", "needs certs: the folder of cns certs --out DIR")
        secure_dir = (root / r.string("security.certs", sec["certs"])).resolve()
    return LaunchFile(
        path=path,
        services=services,
        robot=r.string("robot", d.get("robot", env.get("CNS_ROBOT", DEFAULT_ROBOT)), chunk=True),
        hub=r.string("hub", d.get("hub", env.get("CNS_ZENOH_HUB", DEFAULT_HUB))),
        control=r.string("control", d.get("control", env.get("CNS_LAUNCHER_CONTROL", DEFAULT_CONTROL))),
        root=root,
        runs=r.string("runs", d.get("runs", "runs")),
        record=r.boolean("record", d.get("record", True)),
        recording=r.string("recording", d.get("recording", "runs/{run}.mcap")),
        env=r.env("env", d.get("env", {}) or {}),
        hosts=MappingProxyType(hosts),
        secure_dir=secure_dir,
    )


def load_launch(path: str | Path, environ: Mapping[str, str] | None = None) -> LaunchFile:
    """Read and check a launch file; ``LaunchFileError`` (one line) if missing or invalid."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise LaunchFileError(f"{path}: cannot read: {e.strerror or e}") from None
    return parse_launch(text, str(path), environ)


def default_launch_text() -> str:
    """Text of the launch file shipped in the package (``services/launcher/default.yaml``)."""
    return (resources.files(__package__) / DEFAULT_FILE).read_text(encoding="utf-8")


def load_default(environ: Mapping[str, str] | None = None) -> LaunchFile:
    """The default launch file: sim and cpg, mid/high/camera where checkpoints exist, the recorder."""
    return parse_launch(default_launch_text(), str(Path(__file__).with_name(DEFAULT_FILE)), environ)


# -- planning one run ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Planned:
    """One service of this host for one run: its final argv and environment, or why it is skipped."""

    spec: ServiceSpec
    """the launch-file entry"""
    argv: tuple[str, ...]
    """command line with placeholders filled"""
    env: Mapping[str, str]
    """variables the launcher sets on top of its own environment (file env, service env)"""
    skip: str | None = None
    """why it does not run (enabled_if, optional module missing, a skipped dependency); None: it runs"""

    @property
    def name(self) -> str:
        return self.spec.name


def fill(text: str, values: Mapping[str, str]) -> str:
    """Replace ``{run}``, ``{run_dir}``, ... (``PLACEHOLDERS``); other braces are left alone."""
    return _PLACEHOLDER.sub(lambda m: values[m.group(1)], text)


def _runnable(spec: ServiceSpec) -> str | None:
    """None if the module can be run / the command found, else why not."""
    if spec.module is not None:
        try:
            found = importlib.util.find_spec(spec.module)
            if found is not None and found.submodule_search_locations is not None:
                found = importlib.util.find_spec(f"{spec.module}.__main__")
        except (ImportError, ValueError):
            found = None
        return None if found is not None else f"module {spec.module} is not importable"
    exe = spec.command[0]
    return None if (os.sep in exe or shutil.which(exe)) else f"command {exe!r} not found on PATH"


def run_values(launch: LaunchFile, host: str, run: str, python: str = sys.executable) -> dict[str, str]:
    """Values of the placeholders (``PLACEHOLDERS``) for one run of one host."""
    values = {
        "run": run,
        "run_dir": str((launch.root / launch.runs / run).resolve()),
        "root": str(launch.root),
        "robot": launch.robot,
        "host": host,
        "python": python,
        "recording": "",
    }
    values["recording"] = str((launch.root / fill(launch.recording, values)).resolve())
    return values


def plan(
    launch: LaunchFile,
    host: str = LOCAL_HOST,
    run: str = "run",
    record: bool | None = None,
    python: str = sys.executable,
) -> tuple[Planned, ...]:
    """This host's services for one run, in file order: argv, env and skip reason of each.

    ``checkpoint_exists`` and ``env_set`` are checked on this machine for this host's services only (another
    host's files and environment are its launcher's business); ``record`` and skipped dependencies count for all.
    """
    record_on = launch.record if record is None else record
    values = run_values(launch, host, run, python)
    skipped: dict[str, str] = {}
    for s in launch.start_order():  # dependencies first, so a skip cascades
        reason = None
        if s.enabled_if.env_unset and s.host == host:  # another host's environment is its launcher's business
            unset = s.enabled_if.env_unset[0]
            by = f" ({SET_BY[unset]} sets it)" if unset in SET_BY else ""
            reason = f"enabled_if: {unset} is not set{by}"
        if reason is None and s.host == host:
            for p in s.enabled_if.checkpoint_exists:
                if not (launch.root / fill(p, values)).exists():
                    reason = f"enabled_if: {p} does not exist (under {launch.root})"
                    break
        if reason is None and s.enabled_if.record is not None and s.enabled_if.record != record_on:
            reason = "recording is off" if s.enabled_if.record else "recording is on"
        if reason is None:
            dep = next((d for d in s.depends_on if d in skipped), None)
            if dep is not None:
                reason = f"depends on {dep}, which is skipped: {skipped[dep]}"
        if reason is None and s.optional and s.host == host:
            why = _runnable(s)
            reason = None if why is None else f"optional: {why}"
        if reason is not None:
            skipped[s.name] = reason
    out = []
    for s in launch.services:
        if s.host != host:
            continue
        base = (python, "-m", s.module) if s.module is not None else s.command
        argv = tuple(fill(a, values) for a in (*base, *s.args))
        env = {k: fill(v, values) for k, v in {**launch.env, **s.env}.items()}
        out.append(Planned(spec=s, argv=argv, env=MappingProxyType(env), skip=skipped.get(s.name)))
    return tuple(out)


__all__ = [
    "DEFAULT_CONTROL",
    "LOCAL_HOST",
    "PACKAGE_ROOT",
    "EnabledIf",
    "HostSpec",
    "LaunchFile",
    "LaunchFileError",
    "Planned",
    "ServiceSpec",
    "expand_env",
    "fill",
    "load_default",
    "load_launch",
    "parse_launch",
    "plan",
    "run_values",
]
