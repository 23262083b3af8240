"""The launcher (services/launcher): launch-file checks, and real launchers supervising real processes.

Every launcher here runs ``services.launcher.example_service`` processes on loopback, with a free hub
port and a free control port per stack; the hub is an example service started with ``--hub`` (as the
sim is). Tests wait on conditions with timeouts. After each stack, no process carrying its hub in
its environment may be left (the launcher, its children, their children).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from schemas.body_state_pb2 import BodyState
from services.bus.config import BusConfig
from services.bus.node import Node
from services.launcher.client import LauncherClient, ServiceStatus
from services.launcher.config import LaunchFileError, default_launch_text, parse_launch, plan
from services.launcher.summary import BodyTrack
from tests.stack import free_port, wait_for

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = "services.launcher.example_service"


# -- helpers ---------------------------------------------------------------------------------------------
def processes_with(marker: bytes) -> list[int]:
    """Pids of this user's processes whose environment contains ``marker``."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            if marker in (d / "environ").read_bytes().split(b"\0"):
                pids.append(int(d.name))
        except OSError:
            continue
    return pids


def reap(marker: bytes) -> list[int]:
    """SIGKILL every process of a stack that is still there; returns their pids (should be none)."""
    left = processes_with(marker)
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return left


class Stack:
    """A launcher subprocess on its own hub and control ports, and a client for it."""

    def __init__(self, tmp: Path, services: dict[str, Any], hosts: dict[str, Any] | None = None) -> None:
        self.tmp = tmp
        self.hub = f"tcp/127.0.0.1:{free_port()}"
        self.control = f"tcp/127.0.0.1:{free_port()}"
        self.marker = f"CNS_ZENOH_HUB={self.hub}".encode()
        doc: dict[str, Any] = {"hub": self.hub, "control": self.control, "root": str(tmp), "services": services}
        if hosts:
            doc["hosts"] = hosts
        self.file = tmp / "launch.yaml"
        self.file.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
        self.launchers: list[subprocess.Popen[bytes]] = []
        self.outs: list[Path] = []
        self._client: LauncherClient | None = None

    def env(self, control: str | None = None) -> dict[str, str]:
        env = {**os.environ, "CNS_ZENOH_HUB": self.hub, "CNS_LAUNCHER_CONTROL": control or self.control}
        env.pop("CNS_ZENOH_CONNECT", None)
        return env

    def up(self, *args: str, control: str | None = None) -> subprocess.Popen[bytes]:
        out = self.tmp / f"launcher{len(self.launchers)}.out"
        with out.open("wb") as f:
            p = subprocess.Popen(
                [sys.executable, "-m", "services.launcher", "up", str(self.file), *args],
                cwd=ROOT,
                env=self.env(control),
                stdout=f,
                stderr=subprocess.STDOUT,
            )
        self.launchers.append(p)
        self.outs.append(out)
        return p

    def output(self, i: int = 0) -> str:
        return self.outs[i].read_text(encoding="utf-8", errors="replace")

    @property
    def client(self) -> LauncherClient:
        if self._client is None:
            self._client = LauncherClient(hub=self.hub, connect=[self.control])
        return self._client

    def ps(self) -> dict[str, ServiceStatus]:
        return {s.name: s for s in self.client.ps(timeout_s=5.0)}

    def wait_state(self, name: str, state: str, timeout_s: float = 15.0, **match: Any) -> ServiceStatus:
        def ok() -> ServiceStatus | None:
            s = self.ps().get(name)
            good = s is not None and s.state == state and all(getattr(s, k) == v for k, v in match.items())
            return s if good else None

        return wait_for(ok, timeout_s, f"{name} {state} {match}")

    def close(self) -> list[int]:
        """Stop everything (client, launchers); the pids that had to be killed afterwards."""
        if self._client is not None:
            self._client.close()
            self._client = None
        for p in self.launchers:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.launchers:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        deadline = time.monotonic() + 5.0
        while processes_with(self.marker) and time.monotonic() < deadline:
            time.sleep(0.05)
        return reap(self.marker)


def example(*args: str, **spec: Any) -> dict[str, Any]:
    return {"module": EXAMPLE, "args": list(args), **spec}


def line_index(text: str, needle: str) -> int:
    for i, line in enumerate(text.splitlines()):
        if needle in line:
            return i
    raise AssertionError(f"{needle!r} not in the launcher output:\n{text}")


# -- launch files --------------------------------------------------------------------------------------
GOOD = {"services": {"a": {"module": EXAMPLE}, "b": {"module": EXAMPLE, "depends_on": {"a": "healthy"}}}}


@pytest.mark.maths
@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"colour": "red"}, "f.yaml: colour: unknown key"),
        ({"services": {"a": {"module": EXAMPLE, "restrat": "no"}}}, "f.yaml: services.a.restrat: unknown key"),
        ({"services": {"a": {"module": EXAMPLE, "restart": "sometimes"}}}, "services.a.restart: must be one of"),
        (
            {"services": {"a": {"module": EXAMPLE, "depends_on": {"z": "started"}}}},
            "services.a.depends_on.z: no service",
        ),
        ({"services": {"a": {"module": EXAMPLE, "depends_on": {"a": "ready"}}}}, "services.a.depends_on.a: must be"),
        (
            {
                "services": {
                    "a": {"module": EXAMPLE, "depends_on": {"c": "started"}},
                    "b": {"module": EXAMPLE, "depends_on": {"a": "healthy"}},
                    "c": {"module": EXAMPLE, "depends_on": {"b": "started"}},
                }
            },
            "depends_on: cycle a -> c -> b -> a",
        ),
        ({"services": {"a": {"module": EXAMPLE, "command": ["x"]}}}, "services.a: give exactly one of command"),
        ({"services": {"a": {"module": EXAMPLE, "host": "robot"}}}, "services.a.host: no host 'robot'"),
        ({"services": {"a": {"module": EXAMPLE, "backoff_s": -1}}}, "services.a.backoff_s: must be a number >= 0"),
        ({"services": {"a": {"module": EXAMPLE, "enabled_if": {"gpu": True}}}}, "services.a.enabled_if.gpu: unknown"),
        ({"services": {}}, "f.yaml: services: must be a non-empty mapping"),
        ({"hosts": {"r": {"listen": ["tcp/0.0.0.0:7448"]}}}, "hosts.r.listen[0]: 'tcp/0.0.0.0:7448': use port 0"),
    ],
)
def test_launch_file_errors_are_one_line_naming_file_and_key(change: dict[str, Any], needle: str) -> None:
    doc = {**GOOD, **change}
    with pytest.raises(LaunchFileError) as e:
        parse_launch(yaml.safe_dump(doc), "f.yaml")
    msg = str(e.value)
    assert needle in msg and "\n" not in msg and msg.startswith("f.yaml: ")


@pytest.mark.maths
@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("services:\n  a: {module: x\n", "f.yaml: line 3, column 1: YAML syntax"),
        ("services:\n  a: {module: x}\n  a: {module: y}\n", "duplicate key 'a'"),
        ("hub: ${NOT_SET_ANYWHERE_42}\nservices:\n  a: {module: x}\n", "hub: ${NOT_SET_ANYWHERE_42} is not set"),
        ("", "empty launch file"),
    ],
)
def test_yaml_problems_are_one_line(text: str, needle: str) -> None:
    with pytest.raises(LaunchFileError) as e:
        parse_launch(text, "f.yaml", environ={})
    assert needle in str(e.value) and "\n" not in str(e.value)


@pytest.mark.maths
def test_yaml_no_is_restart_no_and_env_defaults_expand() -> None:
    text = "robot: ${R:-r2}\nservices:\n  a: {module: x, restart: no, env: {N: '${N:-3}'}}\n"
    launch = parse_launch(text, "f.yaml", environ={})
    assert launch.robot == "r2" and launch.services[0].restart == "no" and launch.services[0].env["N"] == "3"


@pytest.mark.maths
def test_default_launch_file_enables_levels_by_checkpoint(tmp_path: Path) -> None:
    launch = parse_launch(default_launch_text() + f"\nroot: {tmp_path}\n", "default.yaml", environ={})
    assert launch.names == ("recorder", "sim", "cpg", "mid", "high", "camera", "foxglove")
    assert [s.name for s in launch.start_order()] == ["recorder", "sim", "cpg", "mid", "high", "camera", "foxglove"]

    def running(launch: Any = launch, record: bool | None = None) -> set[str]:
        return {p.name for p in plan(launch, run="r", record=record) if p.skip is None}

    assert {"sim", "cpg"} <= running() and not running() & {"mid", "high", "camera", "foxglove"}
    text = default_launch_text() + f"\nroot: {tmp_path}\n"
    live = parse_launch(text, "default.yaml", environ={"CNS_FOXGLOVE_PORT": "9001"})
    assert list({p.name: p for p in plan(live, run="r")}["foxglove"].argv[-2:]) == ["--port", "9001"]  # --foxglove 9001
    student = tmp_path / "checkpoints/student/policy.pt"
    student.parent.mkdir(parents=True)
    student.write_bytes(b"")
    assert not running() & {"mid", "high", "camera"}  # high needs mid; the camera goes with high
    high = {p.name: p for p in plan(launch, run="r")}["high"]
    assert high.skip is not None and "mid" in high.skip
    camera = {p.name: p for p in plan(launch, run="r")}["camera"]  # and the summary says why the camera is off
    assert camera.skip == f"depends on high, which is skipped: {high.skip}"
    (tmp_path / "checkpoints/mid").mkdir(parents=True)
    (tmp_path / "checkpoints/mid/policy.pt").write_bytes(b"")
    assert {"sim", "cpg", "mid", "high", "camera"} <= running()  # the student by default, task or not
    planned = {p.name: p for p in plan(launch, run="r")}
    assert list(planned["high"].argv[-2:]) == ["--policy", str(student)]
    assert list(planned["camera"].argv[-2:]) == ["--noise", "student"]
    teacher_env = {"CNS_TASK": "alley", "CNS_HIGH_POLICY": "checkpoints/high/alley/policy.pt"}  # cns up --teacher
    teacher = parse_launch(default_launch_text() + f"\nroot: {tmp_path}\n", "default.yaml", environ=teacher_env)
    assert not running(teacher) & {"high", "camera"}  # no such teacher here
    (tmp_path / "checkpoints/high/alley").mkdir(parents=True)
    (tmp_path / "checkpoints/high/alley/policy.pt").write_bytes(b"")
    assert {p.name: p for p in plan(teacher, run="r")}["high"].argv[-1] == str(
        tmp_path / "checkpoints/high/alley/policy.pt"
    )
    planned = {p.name: p for p in plan(launch, run="r", record=False)}
    assert planned["recorder"].skip == "recording is off"
    recorder = {p.name: p for p in plan(launch, run="r")}["recorder"]
    assert recorder.argv[-1] == str(tmp_path / "runs/r.mcap")
    assert recorder.skip is None or recorder.skip.startswith("optional: module services.recorder")


@pytest.mark.maths
def test_body_track_forward_along_initial_heading_and_falls() -> None:
    t = BodyTrack()
    yaw = math.radians(90)
    upright = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    t.update(BodyState(position=[1.0, 1.0, 0.05], orientation=upright))
    t.update(BodyState(position=[1.0, 1.5, 0.05], orientation=upright))
    m = t.metrics()
    assert m["distance_m"] == pytest.approx(0.5) and m["forward_m"] == pytest.approx(0.5) and m["fell"] is False
    t.update(BodyState(position=[1.0, 1.5, 0.05], orientation=[math.cos(0.6), math.sin(0.6), 0.0, 0.0]))  # 69° roll
    assert t.metrics()["fell"] is True
    assert BodyTrack().metrics() == {"distance_m": None, "forward_m": None, "fell": None}


@pytest.mark.maths
def test_body_track_on_a_task_reports_success_and_time_to_goal() -> None:
    from schemas.header_pb2 import Header

    targets = np.array([[1.5, 0.0], [3.0, 0.2]])
    t = BodyTrack(targets_m=targets)
    up = [1.0, 0.0, 0.0, 0.0]
    t.update(BodyState(header=Header(sim_tick=100), position=[0.0, 0.0, 0.06], orientation=up))
    t.update(BodyState(header=Header(sim_tick=2100), position=[2.0, 0.1, 0.06], orientation=up))
    assert t.metrics()["success"] is False and t.metrics()["time_to_goal_s"] is None
    t.update(BodyState(header=Header(sim_tick=3100), position=[2.9, 0.1, 0.06], orientation=up))  # 0.14 m off
    t.update(BodyState(header=Header(sim_tick=3200), position=[3.5, 0.1, 0.06], orientation=up))  # walked past
    m = t.metrics()
    assert m["success"] is True and m["time_to_goal_s"] == pytest.approx(15.0)
    fallen = BodyTrack(targets_m=targets)
    fallen.update(BodyState(header=Header(sim_tick=0), position=[1.0, 0.0, -0.2], orientation=up))  # in a pit
    fallen.update(BodyState(header=Header(sim_tick=10), position=[3.0, 0.2, -0.2], orientation=up))
    assert fallen.metrics()["fell"] is True and fallen.metrics()["success"] is False
    assert "success" not in BodyTrack().metrics()


@pytest.mark.service
def test_zenoh_query_can_be_replied_later_from_another_thread() -> None:
    """The launcher's design rests on this: queries are answered from its main loop, not Zenoh's thread."""
    from services.bus.config import BusConfig
    from services.bus.node import Node

    hub = f"tcp/127.0.0.1:{free_port()}"
    pending: list[Any] = []
    with Node("launcher", BusConfig(hub=hub, is_hub=True)) as server, Node("cli", BusConfig(hub=hub)) as cli:
        q = server.session.declare_queryable("cns/phage/launcher/t/control", lambda query: pending.append(query))

        def later() -> None:
            wait_for(lambda: pending, 10.0, "the query")
            query = pending.pop()
            time.sleep(0.2)  # the callback returned long ago
            query.reply("cns/phage/launcher/t/control", b"late")
            query.drop()

        th = threading.Thread(target=later)
        th.start()

        def ask() -> list[bytes]:
            return [
                r.ok.payload.to_bytes() for r in cli.session.get("cns/phage/launcher/*/control", timeout=5.0) if r.ok
            ]

        assert wait_for(ask, 10.0, "a reply") == [b"late"]
        th.join(timeout=5)
        q.undeclare()


# -- one stack, several checks (in file order) ----------------------------------------------------------
@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    s = Stack(
        tmp_path_factory.mktemp("stack"),
        {
            "hub": example("--hub"),
            "a": example(depends_on={"hub": "healthy"}, restart="on-failure", backoff_s=0.1, max_restarts=3),
            "b": example("--start-delay", "0.3", depends_on={"a": "healthy"}, restart="no", backoff_s=0.1),
            "c": example("--ignore-term", depends_on={"hub": "started"}, restart="always", stop_timeout_s=0.5),
            "slow": example("--start-delay", "60", healthy_timeout_s=1.0),
            "blocked": example(depends_on={"slow": "healthy"}),
            "flaky": example("--exit-after", "0", restart="on-failure", backoff_s=0.05, max_restarts=2),
        },
    )
    s.up()
    try:
        yield s
    finally:
        assert s.close() == [], "processes were left behind"


@pytest.mark.stack
def test_starts_in_dependency_order(stack: Stack) -> None:
    for name in ("hub", "a", "b", "c"):
        stack.wait_state(name, "healthy")
    out = stack.output()
    assert line_index(out, "launcher | hub healthy") < line_index(out, "launcher | started a ")
    assert line_index(out, "launcher | a healthy") < line_index(out, "launcher | started b ")
    assert line_index(out, "launcher | started hub ") < line_index(out, "launcher | started c ")
    assert "b        | b: up, pid" in out  # children's lines, prefixed with their name
    assert (stack.tmp / "runs").is_dir() and list((stack.tmp / "runs").glob("*/b.log"))


@pytest.mark.stack
def test_healthy_timeout_fails_the_dependent_with_a_clear_line(stack: Stack) -> None:
    stack.wait_state("blocked", "failed")
    assert stack.ps()["slow"].state == "starting"
    line = stack.output().splitlines()[line_index(stack.output(), "blocked not started")]
    assert "slow not healthy 1 s after its start (no liveliness token cns/phage/alive/slow)" in line


@pytest.mark.stack
def test_restarts_back_off_and_give_up_after_max_restarts(stack: Stack) -> None:
    flaky = stack.wait_state("flaky", "failed", timeout_s=30.0)
    assert flaky.restarts == 2 and flaky.exit_code == 1 and flaky.pid == 0
    out = stack.output()
    assert line_index(out, "flaky exited with code 1; restart 1 in 0.05 s") < line_index(
        out, "flaky exited with code 1; restart 2 in 0.1 s"
    )
    assert "flaky exited with code 1; gave up after 2 restarts" in out


@pytest.mark.stack
def test_ps_over_zenoh_from_a_separate_process(stack: Stack) -> None:
    cmd = [sys.executable, "-m", "services.launcher", "ps", "--json", "--hub", stack.hub, "--connect", stack.control]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=30, env=stack.env())
    assert out.returncode == 0, out.stderr
    rows = json.loads(out.stdout)
    assert [r["name"] for r in rows] == ["hub", "a", "b", "c", "slow", "blocked", "flaky"]
    assert all(r["host"] == "local" for r in rows) and all(r["pid"] > 0 for r in rows if r["state"] == "healthy")


@pytest.mark.stack
def test_kill_with_on_failure_restarts_and_counts(stack: Stack) -> None:
    before = stack.wait_state("a", "healthy")
    stack.client.kill("a", "KILL")
    after = wait_for(
        lambda: (s := stack.ps()["a"]).state == "healthy" and s.pid != before.pid and s, 15.0, "a restarted"
    )
    assert after.restarts == before.restarts + 1 and after.exit_code == -signal.SIGKILL


@pytest.mark.stack
def test_kill_with_policy_no_stays_down_until_restart(stack: Stack) -> None:
    stack.wait_state("b", "healthy")
    stack.client.kill("b", "KILL")
    stack.wait_state("b", "exited", exit_code=-signal.SIGKILL)
    seen = 0
    deadline = time.monotonic() + 1.0  # backoff_s is 0.1: a wrong restart would show by now
    while time.monotonic() < deadline:
        assert stack.ps()["b"].state == "exited"
        seen += 1
    assert seen >= 2
    stack.client.restart("b")
    assert stack.wait_state("b", "healthy").restarts == 1


@pytest.mark.stack
def test_stop_and_cont_are_not_failures(stack: Stack) -> None:
    before = stack.wait_state("a", "healthy")
    stack.client.kill("a", "STOP")
    try:
        stack.wait_state("a", "unresponsive", pid=before.pid)
        t0 = time.monotonic()  # a new cli (as `cns ps` is) meets the frozen peer through gossip
        with LauncherClient(hub=stack.hub, connect=[stack.control]) as fresh:
            assert {r.name: r for r in fresh.ps()}["a"].state == "unresponsive"
        assert time.monotonic() - t0 < 4.0
    finally:
        stack.client.kill("a", "CONT")
    after = stack.wait_state("a", "healthy", pid=before.pid)
    assert after.restarts == before.restarts


@pytest.mark.stack
def test_restart_escalates_to_kill_when_term_is_ignored(stack: Stack) -> None:
    before = stack.wait_state("c", "healthy")
    stack.client.restart("c")
    after = wait_for(lambda: (s := stack.ps()["c"]).state == "healthy" and s.pid != before.pid and s, 15.0, "c back")
    assert after.restarts == before.restarts + 1
    assert "c still running 0.5 s after SIGTERM: SIGKILL" in stack.output()


@pytest.mark.stack
def test_ps_still_answers_without_the_hub(stack: Stack) -> None:
    stack.client.kill("hub", "KILL")  # restart: no
    stack.wait_state("hub", "exited")
    assert stack.ps()["a"].state == "healthy"  # the launcher still sees its services


@pytest.mark.stack
def test_down_stops_everything_in_reverse_order_and_exits_0(stack: Stack) -> None:
    pids = [s.pid for s in stack.ps().values() if s.pid]
    rows = stack.client.down()
    assert {r.state for r in rows} <= {"exited", "failed"}
    assert stack.launchers[0].wait(timeout=20) == 0
    out = stack.output()
    out = out[out.index("down requested over the bus") :]
    order = [line_index(out, f"launcher | stopping {n} (") for n in ("slow", "c", "b", "a")]
    assert order == sorted(order)
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


# -- whole runs ----------------------------------------------------------------------------------------
@pytest.mark.stack
def test_duration_json_summary(tmp_path: Path) -> None:
    s = Stack(
        tmp_path,
        {
            "hub": example("--hub", "--walk", "0.2", "--yaw-deg", "90"),
            "rec": example("--touch", "{recording}", enabled_if={"record": True}),
            "mid": example(enabled_if={"checkpoint_exists": "checkpoints/mid/policy.pt"}),
            "extra": {"module": "services.no_such_service", "optional": True},
        },
    )
    out = tmp_path / "stdout.json"
    try:
        with out.open("wb") as f:
            p = subprocess.Popen(
                [sys.executable, "-m", "services.launcher", "up", str(s.file), "--duration", "3", "--json"],
                cwd=ROOT,
                env=s.env(),
                stdout=f,
                stderr=subprocess.PIPE,
            )
            s.launchers.append(p)
            _, err = p.communicate(timeout=30)
        assert p.returncode == 0, err.decode()
        text = out.read_text()
        assert text.count("\n") == 1
        summary = json.loads(text)
        assert set(summary) == {"distance_m", "forward_m", "fell", "services", "recording", "startup_s", "healthy_s"}
        assert summary["distance_m"] > 0.1 and summary["forward_m"] == pytest.approx(summary["distance_m"], abs=1e-3)
        assert summary["fell"] is False
        reasons = {n: row.pop("reason", "") for n, row in summary["services"].items()}
        assert summary["services"] == {
            "hub": {"state": "exited", "restarts": 0},
            "rec": {"state": "exited", "restarts": 0},
            "mid": {"state": "skipped", "restarts": 0},
            "extra": {"state": "skipped", "restarts": 0},
        }
        assert reasons["hub"] == reasons["rec"] == "" and "checkpoints/mid/policy.pt" in reasons["mid"]
        assert reasons["extra"].startswith("optional: module services.no_such_service")
        assert summary["recording"] and Path(summary["recording"]).exists()
        assert "skipping extra: optional: module services.no_such_service is not importable" in err.decode()
    finally:
        assert s.close() == []


@pytest.mark.stack
def test_cns_up_alone_runs_the_student_on_the_flat_course() -> None:
    """The default launch file with no task: every level and the camera run, the student (the default high level)
    walks toward the flat course's targets, and the summary reports the course (success, time to goal)."""
    env = {
        **os.environ,
        "CNS_ZENOH_HUB": f"tcp/127.0.0.1:{free_port()}",
        "CNS_LAUNCHER_CONTROL": f"tcp/127.0.0.1:{free_port()}",
    }
    for key in ("CNS_TASK", "CNS_ENV", "CNS_TERRAIN", "CNS_COURSE", "CNS_HIGH_POLICY"):
        env.pop(key, None)
    cmd = [sys.executable, "-m", "services.cli", "up", "--duration", "25", "--json", "--no-record"]
    p = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        out, err = p.communicate(timeout=240)
    finally:
        if p.poll() is None:  # Ctrl-C: the launcher stops its services (each in its own session) before it exits
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=60)
            except subprocess.TimeoutExpired:
                p.kill()
    assert p.returncode == 0, err.decode()[-2000:]
    summary = json.loads(out.decode().strip().splitlines()[-1])
    states = {n: row["state"] for n, row in summary["services"].items()}
    assert all(states[n] == "exited" for n in ("sim", "cpg", "mid", "high", "camera")), states
    assert "success" in summary and "time_to_goal_s" in summary  # the flat course has targets
    assert summary["fell"] is False and summary["forward_m"] > 0.5, summary


@pytest.mark.stack
def test_start_gate_holds_tick_0_until_every_service_is_healthy(tmp_path: Path) -> None:
    """The sim (``--start-gate``) publishes tick 0 and does not step until the slow service is healthy and the
    launcher opens the gate; then the tick advances. ``startup_s`` (launch to gate) is in the JSON."""
    s = Stack(
        tmp_path,
        {
            "sim": {"module": "services.sim", "args": ["--start-gate"], "healthy_timeout_s": 60},
            "slow": example("--start-delay", "3"),  # joins the bus 3 s after its start
        },
    )
    seen: list[tuple[float, int]] = []  # (monotonic time [s], sim tick) of each body_state
    try:
        with Node("probe", BusConfig(hub=s.hub, connect=(s.control,))) as probe:
            body = probe.input("body_state")
            launched_s = time.monotonic()
            p = s.up("--duration", "12", "--json")

            def moved() -> bool:
                if (m := body.poll()) is not None:
                    seen.append((time.monotonic(), int(m.header.sim_tick)))
                return any(tick > 0 for _, tick in seen)

            wait_for(moved, 40.0, "the sim's tick to advance", step_s=0.005)
        p.wait(timeout=60)
        assert p.returncode == 0, s.output()
        summary = json.loads([line for line in s.output().splitlines() if line.startswith("{")][-1])
        startup_s, healthy_s = summary["startup_s"], summary["healthy_s"]
        assert set(healthy_s) == {"sim", "slow"} and healthy_s["slow"] >= 3.0
        from services.launcher.supervisor import GATE_SETTLE_S  # tick 0 for the last one up to answer

        assert startup_s >= max(healthy_s.values()) + GATE_SETTLE_S - 0.05
        slack_s = 0.05  # the launcher's start time comes from /proc in 10 ms steps; startup_s is rounded
        moved_s = next(t for t, tick in seen if tick > 0) - launched_s
        assert moved_s >= startup_s - slack_s  # the launcher started after launched_s, opened the gate at startup_s
        held = [tick for t, tick in seen if t - launched_s < startup_s - slack_s]
        assert held and set(held) == {0}  # the sim was there, at tick 0, while the gate was closed
    finally:
        assert s.close() == []


@pytest.mark.stack
def test_one_launcher_per_host(tmp_path: Path) -> None:
    control_b = f"tcp/127.0.0.1:{free_port()}"
    s = Stack(
        tmp_path,
        {
            "hub": example("--hub", host="a"),
            "x": example(host="b", depends_on={"hub": "healthy"}),
        },
        hosts={"a": {}, "b": {"control": control_b}},
    )
    try:
        s.up("--host", "a")
        s.wait_state("hub", "healthy")
        s.up("--host", "b", control=control_b)

        def both() -> dict[str, str]:
            rows = {(r.host, r.name): r.state for r in s.client.ps()}
            return rows if rows == {("a", "hub"): "healthy", ("b", "x"): "healthy"} else {}

        wait_for(both, 20.0, "hub on a and x on b")
        assert "started x" not in s.output(0) and "started hub" not in s.output(1)
        rows = s.client.down()
        assert {r.host for r in rows} == {"a", "b"}
        assert [p.wait(timeout=20) for p in s.launchers] == [0, 0]
    finally:
        assert s.close() == []


def cns(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "services.launcher", *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=30, env=env)


@pytest.mark.service
def test_cli_errors_are_one_line_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("services:\n  a: {module: x, restart: sometimes}\n")
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(GOOD))
    free = f"tcp/127.0.0.1:{free_port()}"
    cases = [
        (["up", str(good), "--host", "nowhere"], "good.yaml: no host 'nowhere' in hosts (known: local)"),
        (["up", str(tmp_path / "missing.yaml")], "missing.yaml: cannot read"),
        (["up", str(bad)], "bad.yaml: services.a.restart: must be one of no, on-failure, always"),
        (["up", str(bad), "--duration", "0"], "must be > 0"),
        (["kill", "a", "--signal", "FOO"], "unknown signal 'FOO'"),
        (["ps", "--hub", free, "--connect", free, "--timeout", "1"], "no launcher on the bus after 1 s"),
    ]
    for args, needle in cases:
        out = cns(*args)
        assert out.returncode == 2, (args, out.stderr)
        last = out.stderr.strip().splitlines()[-1]  # argparse errors come after a usage text, ours alone
        assert needle in last and last.startswith(f"cns {args[0]}: error: "), (args, out.stderr)
        assert "Traceback" not in out.stderr and (len(out.stderr.strip().splitlines()) == 1 or "usage:" in out.stderr)
