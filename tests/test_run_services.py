"""``cns run NAME`` starts every service the docs name (README, docs/bus.md): each one comes up on a private
loopback hub (scouting off) with its liveliness token and heartbeat, and exits with code 0 on SIGINT or SIGTERM."""

from __future__ import annotations

import importlib
import inspect
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from services.launcher.cli import SERVICES
from tests.stack import ROOT, Stack, free_port, wait_for

pytestmark = pytest.mark.service

MID = ROOT / "checkpoints" / "mid" / "policy.pt"
TEACHER = ROOT / "checkpoints" / "high" / "gap" / "policy.pt"

# (test id, service, its arguments, the stop signal): both signals are used, each service gets one
CASES = [
    ("sim", "sim", [], signal.SIGINT),
    ("cpg", "cpg", [], signal.SIGTERM),
    ("mid", "mid", ["--checkpoint", str(MID)], signal.SIGINT),
    ("high-teacher", "high", ["--checkpoint", str(TEACHER)], signal.SIGTERM),
    ("high-commander", "high", ["--commander", "--z", "0.5", "0"], signal.SIGINT),
    ("high-student", "high", ["--student", "{tmp}/student.pt"], signal.SIGTERM),  # random-init, written below
    ("camera", "camera", [], signal.SIGTERM),
    ("recorder", "recorder", ["{tmp}/run.mcap", "--topics", "heartbeat"], signal.SIGINT),
    ("foxglove", "foxglove", ["--port", "{port}"], signal.SIGTERM),
]


def test_every_service_has_a_case() -> None:
    assert {service for _, service, _, _ in CASES} == set(SERVICES)


@pytest.mark.parametrize("service", SERVICES)
def test_every_entry_point_has_the_one_shape(service: str) -> None:
    """``parse(argv) -> config`` and ``main(cfg, stop=None) -> int``, what ``cns run`` calls."""
    entry = importlib.import_module(f"services.{SERVICES[service]}.__main__")
    assert list(inspect.signature(entry.parse).parameters) == ["argv"]
    main = inspect.signature(entry.main)
    assert list(main.parameters) == ["cfg", "stop"] and main.parameters["stop"].default is None
    assert main.return_annotation in (int, "int")


@pytest.mark.parametrize(("service", "args", "sig"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_cns_run_comes_up_and_stops_cleanly(service: str, args: list[str], sig: signal.Signals, tmp_path: Path) -> None:
    for path in (MID, TEACHER):
        if str(path) in args and not path.exists():
            pytest.skip(f"no shipped checkpoint {path.relative_to(ROOT)}")
    if "--student" in args:
        from services.high.student import StudentNet, save_student

        save_student(tmp_path / "student.pt", StudentNet())
    argv = [a.replace("{tmp}", str(tmp_path)).replace("{port}", str(free_port())) for a in args]
    with Stack() as st:
        # the sim is the hub: a service alone listens on it; with a sim too, it connects to the sim
        env = {"CNS_ZENOH_LISTEN": st.hub} if service != "sim" else {}
        cmd = [sys.executable, "-m", "services.cli", "run", service, *argv]
        proc = subprocess.Popen(
            cmd, env={**st.env, **env}, cwd=ROOT, stderr=subprocess.PIPE, text=True, start_new_session=True
        )
        st.procs[service] = proc  # Stack.close() ends it if the test fails early
        wait_for(lambda: st.alive(service) or proc.poll() is not None, 60.0, f"{service} to be healthy")
        assert proc.poll() is None, f"cns run {service} exited with {proc.returncode}: {proc.stderr.read()[-2000:]}"
        st.signal(service, sig)
        try:
            _, err = proc.communicate(timeout=20.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
            pytest.fail(f"cns run {service} still running 20 s after {sig.name}: {err[-2000:]}")
        assert proc.returncode == 0, f"cns run {service} exited with {proc.returncode} after {sig.name}: {err[-2000:]}"
        assert "Traceback" not in err, err[-2000:]
    if service == "recorder":
        assert (tmp_path / "run.mcap").stat().st_size > 0
