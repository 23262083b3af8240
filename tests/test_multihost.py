"""Two hosts: sim in one network namespace, cpg in another, joined by a veth pair and explicit
Zenoh endpoints (brief §3: scouting off, nothing but the named endpoints)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

from tests.stack import ROOT, steady_mid_checkpoint

pytestmark = [
    pytest.mark.stack,
    pytest.mark.skipif(
        os.geteuid() != 0 or shutil.which("ip") is None, reason="needs root and iproute2 for network namespaces"
    ),
]

ADDR_A, ADDR_B = "10.77.0.1", "10.77.0.2"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True)


@pytest.fixture
def two_hosts():
    tag = f"{os.getpid() % 100000}"
    a, b = f"cnsA{tag}", f"cnsB{tag}"
    va, vb = f"va{tag}", f"vb{tag}"
    try:
        _ip("netns", "add", a)
        _ip("netns", "add", b)
        _ip("link", "add", va, "type", "veth", "peer", "name", vb)
        _ip("link", "set", va, "netns", a)
        _ip("link", "set", vb, "netns", b)
        for ns, dev, addr in ((a, va, ADDR_A), (b, vb, ADDR_B)):
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield a, b
    finally:
        subprocess.run(["ip", "netns", "del", a], capture_output=True)
        subprocess.run(["ip", "netns", "del", b], capture_output=True)


def test_sim_and_cpg_on_two_hosts_walk(two_hosts) -> None:
    ns_a, ns_b = two_hosts
    hub = f"tcp/{ADDR_A}:7447"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "CNS_ZENOH_HUB": hub}
    env_a = {**env, "CNS_ZENOH_LISTEN": f"tcp/{ADDR_A}:0", "CNS_HOST": "a"}
    env_b = {**env, "CNS_ZENOH_LISTEN": f"tcp/{ADDR_B}:0", "CNS_HOST": "b"}
    probe = textwrap.dedent(
        """
        import json, time
        from services.bus.config import BusConfig
        from services.bus.node import Node
        with Node("probe", BusConfig.from_env()) as node:
            body = node.input("body_state")
            first = last = None
            end = time.monotonic() + 60
            while time.monotonic() < end:
                m = body.wait(0.2)
                if m is None:
                    continue
                first = first or m
                last = m
                if m.header.sim_tick - first.header.sim_tick >= 800:
                    break
            print(json.dumps({"ticks": last.header.sim_tick - first.header.sim_tick,
                              "dx_m": last.position[0] - first.position[0]}))
        """
    )
    netns = ["ip", "netns", "exec"]
    sim = subprocess.Popen([*netns, ns_a, sys.executable, "-m", "services.sim"], env=env_a, cwd=ROOT)
    cpg = subprocess.Popen([*netns, ns_b, sys.executable, "-m", "services.cpg"], env=env_b, cwd=ROOT)
    try:
        out = subprocess.run(
            [*netns, ns_a, sys.executable, "-c", probe], env=env_a, cwd=ROOT, capture_output=True, text=True, timeout=90
        )
        assert out.returncode == 0, out.stderr
        r = json.loads(out.stdout.strip().splitlines()[-1])
        assert r["ticks"] >= 800
        assert r["dx_m"] > 0.3  # 4 s of walking, driven by a cpg on the other host
        assert cpg.poll() is None and sim.poll() is None
    finally:
        for p in (cpg, sim):
            p.terminate()
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.parametrize("secure", [False, True], ids=["tcp", "secure"])
def test_two_launchers_on_two_hosts(two_hosts, tmp_path, secure: bool) -> None:
    """The launch-file way: one launcher per namespace; sim + camera on 'body', cpg + mid + high on 'brain'; with
    ``secure`` every link over mutual TLS with the certificates of each host (docs/security.md)."""
    ns_a, ns_b = two_hosts
    mid = steady_mid_checkpoint(tmp_path)
    two_hosts_yaml = (ROOT / "services" / "launcher" / "two_hosts.yaml").read_text()
    head = two_hosts_yaml.split("services:")[0]  # robot, hub, hosts of the shipped file
    launch = tmp_path / "stack.yaml"
    launch.write_text(
        head
        + textwrap.dedent(
            f"""
            runs: {tmp_path / "runs"}
            services:
              sim: {{module: services.sim, host: body}}
              camera: {{module: services.camera, host: body, depends_on: {{sim: healthy}}}}
              cpg: {{module: services.cpg, host: brain, depends_on: {{sim: healthy}}}}
              mid: {{module: services.mid, args: [--checkpoint, "{mid}"], host: brain, depends_on: {{cpg: healthy}}}}
              high: {{module: services.high, args: [--commander, --z, "0.6", "0.0"], host: brain,
                      depends_on: {{mid: healthy}}}}
            """
        )
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    up = [sys.executable, "-m", "services.launcher", "up", str(launch), "--json", "--no-record"]
    if secure:
        certs = tmp_path / "certs"
        hosts = ["--host", f"body={ADDR_A}", "--host", f"brain={ADDR_B}"]
        subprocess.run(
            [sys.executable, "-m", "services.cli", "certs", "--out", str(certs), *hosts], env=env, check=True
        )
        up += ["--secure", str(certs)]
    netns = ["ip", "netns", "exec"]
    body = subprocess.Popen(
        [*netns, ns_a, *up, "--host", "body", "--duration", "25"],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        text=True,
    )
    brain = subprocess.Popen(
        [*netns, ns_b, *up, "--host", "brain", "--duration", "20"],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        out_brain, _ = brain.communicate(timeout=120)
        out_body, _ = body.communicate(timeout=120)
    finally:
        for p in (brain, body):
            if p.poll() is None:
                p.kill()
    assert body.returncode == 0 and brain.returncode == 0
    r_body, r_brain = json.loads(out_body.strip().splitlines()[-1]), json.loads(out_brain.strip().splitlines()[-1])
    assert set(r_body["services"]) >= {"sim", "camera"} and set(r_brain["services"]) >= {"cpg", "mid", "high"}
    for r in (r_body, r_brain):
        for name, s in r["services"].items():
            if name in ("sim", "camera", "cpg", "mid", "high"):
                assert s["restarts"] == 0, (name, s)
    # driven from the other host (a constant-output mid network: a steady tripod)
    assert r_body["distance_m"] is not None and r_body["distance_m"] > 0.5, r_body
    assert r_body["fell"] is False
