"""The secure profile (services.bus.security, docs/security.md): certificates, the generated access-control list,
and what real Zenoh peers on loopback can and cannot do with it.

The intruders are bare Zenoh sessions that load no access-control list of their own (an attacker's process obeys
none): what keeps them out is the honest processes' TLS and ACL.
"""

from __future__ import annotations

import json
import os
import stat
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import zenoh
from cryptography import x509
from cryptography.x509.oid import NameOID

from schemas.depth_image_pb2 import DepthImage
from schemas.joint_targets_pb2 import JointTargets
from schemas.topics import key as topic_key
from schemas.topics import load_topics
from services.bus.config import BusConfig
from services.bus.node import Input, Node
from services.bus.security import (
    Identity,
    SecurityError,
    access_control,
    make_certs,
    parse_host,
    publishes,
    reads,
    tls_config,
)
from tests.stack import free_port, hold_for, wait_for

ROBOT = "phage"


def _cn(cert: x509.Certificate) -> str:
    return str(cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value)


# -- certificates and the list (no network) --------------------------------------------------------------------
@pytest.mark.maths
def test_certs_one_per_host_and_service_signed_by_the_ca(tmp_path: Path) -> None:
    make_certs(tmp_path, hosts={"body": ("10.77.0.1",), "brain": ("10.77.0.2",)})
    ca = x509.load_pem_x509_certificate((tmp_path / "ca.crt").read_bytes())
    for host, addr in (("body", "10.77.0.1"), ("brain", "10.77.0.2")):
        for service in load_topics().services:
            cert = x509.load_pem_x509_certificate((tmp_path / host / f"{service}.crt").read_bytes())
            cert.verify_directly_issued_by(ca)
            assert _cn(cert) == service
            ips = {
                str(a)
                for a in cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value.get_values_for_type(
                    x509.IPAddress
                )
            }
            assert ips == {addr, "127.0.0.1"}
            mode = stat.S_IMODE(os.stat(tmp_path / host / f"{service}.key").st_mode)
            assert mode == 0o600, f"{host}/{service}.key is readable by others: {oct(mode)}"
    assert stat.S_IMODE(os.stat(tmp_path / "ca.key").st_mode) == 0o600


@pytest.mark.maths
def test_certs_for_a_new_host_keep_the_ca(tmp_path: Path) -> None:
    make_certs(tmp_path)
    ca_before = (tmp_path / "ca.crt").read_bytes()
    written = make_certs(tmp_path, hosts={"arm": ("10.0.0.9",)})
    assert (tmp_path / "ca.crt").read_bytes() == ca_before
    assert tmp_path / "ca.crt" not in written
    ca = x509.load_pem_x509_certificate(ca_before)
    x509.load_pem_x509_certificate((tmp_path / "arm" / "cpg.crt").read_bytes()).verify_directly_issued_by(ca)


@pytest.mark.maths
@pytest.mark.parametrize("text", ["body", "=10.0.0.1", "body=10.0.0", "body=10.0.0.1,nope", "a/b=10.0.0.1"])
def test_bad_host_is_one_line(text: str) -> None:
    with pytest.raises(SecurityError, match="--host"):
        parse_host(text)


@pytest.mark.maths
def test_missing_certificate_names_the_file(tmp_path: Path) -> None:
    make_certs(tmp_path)
    with pytest.raises(SecurityError, match=r"brain.*cns certs"):
        Identity.find(tmp_path, "brain", "cpg")
    bus = BusConfig(secure_dir=str(tmp_path), identity="nobody")
    with pytest.raises(SecurityError, match="nobody"):
        bus.zenoh_config()


@pytest.mark.service
def test_cns_certs_command(tmp_path: Path) -> None:
    import subprocess
    import sys

    from tests.stack import ROOT

    cns = [sys.executable, "-m", "services.cli", "certs", "--out", str(tmp_path / "c")]
    ok = subprocess.run([*cns, "--host", "body=10.77.0.1", "--json"], cwd=ROOT, capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    out = json.loads(ok.stdout)
    assert out["hosts"] == {"body": ["10.77.0.1"]}
    assert len(out["files"]) == 2 + 2 * len(load_topics().services)
    assert all(Path(f).is_file() for f in out["files"])
    bad = subprocess.run([*cns, "--host", "body=10.77.0"], cwd=ROOT, capture_output=True, text=True)
    assert bad.returncode == 2 and "is not an IP address" in bad.stderr and "Traceback" not in bad.stderr


def _allowed(acl: dict, service: str, message: str, flow: str) -> list[str]:
    """Key expressions a subject may use for one message type and flow."""
    rules = {r["id"]: r for r in acl["rules"]}
    (policy,) = [p for p in acl["policies"] if service in p["subjects"]]
    return [
        k
        for rid in policy["rules"]
        for k in rules[rid]["key_exprs"]
        if message in rules[rid]["messages"] and flow in rules[rid]["flows"]
    ]


@pytest.mark.maths
def test_acl_from_the_topic_table() -> None:
    acl = access_control(ROBOT)
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    targets, depth = topic_key("joint_targets", ROBOT), topic_key("depth", ROBOT)
    control = topic_key("launcher_control", ROBOT, host="*")
    table = load_topics()
    for service in table.services:
        puts = _allowed(acl, service, "put", "ingress")
        assert puts == publishes(table, ROBOT, service)
        assert (targets in puts) == (service == "cpg"), f"{service} may put joint targets: {puts}"
        assert topic_key("heartbeat", ROBOT, service=service) in puts or service == "cli"
        sent_to = _allowed(acl, service, "put", "egress")
        assert sent_to == reads(table, ROBOT, service)
        reads_depth = depth in sent_to or f"cns/{ROBOT}/**" in sent_to
        assert reads_depth == (service in ("high", "recorder", "foxglove")), f"{service} may read the depth image"
        assert (control in _allowed(acl, service, "query", "ingress")) == (service == "cli")
        assert (control in _allowed(acl, service, "reply", "ingress")) == (service == "launcher")
    json.dumps(acl)  # what Zenoh is given


@pytest.mark.maths
@pytest.mark.parametrize("service", ["sim", "cpg", "mid", "high", "camera"])
def test_every_input_in_the_code_is_in_the_topic_table(service: str) -> None:
    """The ACL delivers a service only what the table lists as its inputs: an input read in the code but missing
    there would go silent with the secure profile on."""
    import re

    from tests.stack import ROOT

    code = "\n".join(p.read_text() for p in (ROOT / "services" / service).rglob("*.py"))
    inputs = set(re.findall(r"\.input\(\s*\"([a-z_]+)\"", code))
    assert inputs, f"no node.input(...) found under services/{service}"
    missing = sorted(t for t in inputs if service not in load_topics()[t].subscribers)
    assert not missing, f"services/{service} reads {missing}, not listed for it in schemas/topics.yaml"


@pytest.mark.maths
def test_docs_show_the_generated_list() -> None:
    from services.bus.security import render_markdown
    from tests.stack import ROOT

    doc = (ROOT / "docs" / "security.md").read_text()
    assert render_markdown() in doc, "docs/security.md is stale: paste services.bus.security.render_markdown()"


# -- real peers on loopback ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("certs")
    make_certs(d)
    return d


@pytest.fixture
def hub(certs: Path) -> Iterator[tuple[Node, str]]:
    """The sim of a secure bus on a free port, and that port's endpoint."""
    endpoint = f"tls/127.0.0.1:{free_port()}"
    with Node("sim", BusConfig(hub=endpoint, is_hub=True, secure_dir=str(certs))) as sim:
        yield sim, endpoint


def _intruder(endpoint: str, tls: dict | None) -> zenoh.Session:
    """A bare peer that connects to ``endpoint`` with the given TLS settings and no access-control list."""
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps("peer"))
    c.insert_json5("listen/endpoints", "[]")
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    if tls is not None:
        c.insert_json5("transport/link/tls", json.dumps(tls))
    return zenoh.open(c)


def _peers(session: zenoh.Session) -> list:
    return list(session.info.peers_zid())


def _targets(tick: int) -> JointTargets:
    m = JointTargets()
    m.header.sim_tick = tick
    m.position.extend([0.0] * 18)
    return m


def _ticks_seen(inp: Input, seen: list[int]) -> list[int]:
    if (m := inp.poll()) is not None:
        seen.append(m.header.sim_tick)
    return seen


@pytest.mark.service
@pytest.mark.parametrize("how", ["no certificate", "plain tcp"])
def test_peer_without_a_certificate_cannot_connect(hub: tuple[Node, str], certs: Path, how: str) -> None:
    sim, endpoint = hub
    if how == "plain tcp":
        session = _intruder(endpoint.replace("tls/", "tcp/"), None)
    else:  # trusts our CA, shows nothing
        session = _intruder(endpoint, {"root_ca_certificate": str(certs / "ca.crt"), "verify_name_on_connect": True})
    try:
        hold_for(lambda: not _peers(session) and not _peers(sim.session), 1.5, f"a link with {how}")
    finally:
        session.close()


@pytest.mark.service
def test_certificate_from_another_ca_is_refused(hub: tuple[Node, str], tmp_path: Path) -> None:
    sim, endpoint = hub
    make_certs(tmp_path)  # same names, same layout, another CA
    other = tls_config(Identity.find(tmp_path, "local", "cpg"))
    session = _intruder(endpoint, other)
    targets = sim.input("joint_targets")
    pub = session.declare_publisher(topic_key("joint_targets", ROBOT))
    try:
        seen: list[int] = []
        hold_for(lambda: not _peers(sim.session) and not _ticks_seen(targets, seen), 1.5, "a link or a message")
        pub.put(_targets(7).SerializeToString())
        hold_for(lambda: not _ticks_seen(targets, seen), 0.5, "joint targets from another CA")
    finally:
        pub.undeclare()
        session.close()


@pytest.mark.service
def test_another_services_certificate_cannot_put_joint_targets(hub: tuple[Node, str], certs: Path) -> None:
    sim, endpoint = hub
    targets = sim.input("joint_targets")
    intruder = _intruder(endpoint, tls_config(Identity.find(certs, "local", "mid")))
    rogue = intruder.declare_publisher(topic_key("joint_targets", ROBOT))
    with Node("cpg", BusConfig(hub=endpoint, secure_dir=str(certs))) as cpg:
        honest = cpg.output("joint_targets")
        try:
            wait_for(lambda: _peers(intruder), 5.0, "the mid certificate's link (it is valid)")
            seen: list[int] = []
            # the cpg's targets arrive (control), the mid identity's never do
            wait_for(
                lambda: 5 in _ticks_seen(targets, seen),
                5.0,
                "the cpg's joint targets",
                every=lambda: honest.put(_targets(5)),
            )
            seen.clear()
            for i in range(50):
                rogue.put(_targets(1000 + i).SerializeToString())
                time.sleep(0.01)
                _ticks_seen(targets, seen)
            honest.put(_targets(6))
            wait_for(lambda: 6 in _ticks_seen(targets, seen), 5.0, "the cpg's joint targets after the rogue ones")
            assert not [t for t in seen if t >= 1000], f"the sim took joint targets from the mid identity: {seen}"
        finally:
            rogue.undeclare()
            intruder.close()


def _depth(tick: int) -> DepthImage:
    m = DepthImage(width=4, height=2, encoding="32FC1", step=16, frame_id="camera")
    m.data = np.ones(8, "<f4").tobytes()
    m.header.sim_tick = tick
    return m


@pytest.mark.service
def test_another_services_certificate_cannot_read_the_depth_image(hub: tuple[Node, str], certs: Path) -> None:
    _, endpoint = hub
    intruder = _intruder(endpoint, tls_config(Identity.find(certs, "local", "mid")))
    stolen = intruder.declare_subscriber(topic_key("depth", ROBOT), zenoh.handlers.FifoChannel(256))
    bus = BusConfig(hub=endpoint, secure_dir=str(certs))
    with Node("camera", bus) as camera, Node("high", bus) as high:
        out, depth_in = camera.output("depth"), high.input("depth")
        try:
            wait_for(lambda: _peers(intruder), 5.0, "the mid certificate's link (it is valid)")
            wait_for(
                lambda: depth_in.poll() is not None,
                5.0,
                "the depth image at high (its input)",
                every=lambda: out.put(_depth(1), sim_tick=1),
            )
            for i in range(20):
                out.put(_depth(2 + i), sim_tick=2 + i)
                time.sleep(0.01)
            assert stolen.try_recv() is None, "the mid identity read the depth image"
        finally:
            stolen.undeclare()
            intruder.close()


@pytest.mark.service
def test_only_the_cli_may_query_the_launchers_control(hub: tuple[Node, str], certs: Path) -> None:
    _, endpoint = hub
    key = topic_key("launcher_control", ROBOT, host="local")
    bus = BusConfig(hub=endpoint, secure_dir=str(certs))
    intruder = _intruder(endpoint, tls_config(Identity.find(certs, "local", "mid")))
    with Node("launcher", bus) as launcher, Node("cli", bus) as cli:
        answers = launcher.session.declare_queryable(key, lambda q: q.reply(key, b"ok"))
        try:
            wait_for(lambda: _peers(intruder), 5.0, "the mid certificate's link (it is valid)")
            wait_for(
                lambda: [r for r in cli.session.get(key, timeout=1.0) if r.ok is not None],
                10.0,
                "the launcher's answer to the cli",
            )
            replies = list(intruder.get(topic_key("launcher_control", ROBOT, host="*"), timeout=1.0))
            assert not [r for r in replies if r.ok is not None], "the launcher answered the mid identity"
        finally:
            answers.undeclare()
            intruder.close()


@pytest.mark.service
def test_another_services_certificate_cannot_pose_as_a_live_service(hub: tuple[Node, str], certs: Path) -> None:
    sim, endpoint = hub
    intruder = _intruder(endpoint, tls_config(Identity.find(certs, "local", "mid")))
    alive = sim.session.liveliness().declare_subscriber(
        f"cns/{ROBOT}/alive/*", zenoh.handlers.FifoChannel(64), history=True
    )
    try:
        wait_for(lambda: _peers(intruder), 5.0, "the mid certificate's link (it is valid)")
        own = intruder.liveliness().declare_token(f"cns/{ROBOT}/alive/mid")
        fake = intruder.liveliness().declare_token(f"cns/{ROBOT}/alive/cpg")
        seen: set[str] = set()

        def tokens() -> set[str]:
            while (s := alive.try_recv()) is not None:
                seen.add(str(s.key_expr).rsplit("/", 1)[-1])
            return seen

        wait_for(lambda: "mid" in tokens(), 5.0, "the mid identity's own token")
        hold_for(lambda: "cpg" not in tokens(), 0.5, "a cpg token declared by the mid identity")
        own.undeclare()
        fake.undeclare()
    finally:
        alive.undeclare()
        intruder.close()


# -- the launch file's security: section -----------------------------------------------------------------------
_LAUNCH = "services:\n  sim:\n    module: services.sim\n"


@pytest.mark.maths
def test_launch_file_security_section(tmp_path: Path) -> None:
    from services.launcher.config import parse_launch

    assert parse_launch(_LAUNCH).secure_dir is None
    launch = parse_launch(f"root: {tmp_path}\nsecurity:\n  certs: certs\n" + _LAUNCH)
    assert launch.secure_dir == tmp_path / "certs"


@pytest.mark.maths
@pytest.mark.parametrize(
    ("section", "why"), [("security: {}\n", "needs certs"), ("security: {certs: a, ca: b}\n", "unknown key")]
)
def test_launch_file_security_section_errors(section: str, why: str) -> None:
    from services.launcher.config import LaunchFileError, parse_launch

    with pytest.raises(LaunchFileError, match=why):
        parse_launch(section + _LAUNCH)


# -- the whole stack ---------------------------------------------------------------------------------------------
@pytest.mark.stack
def test_the_stack_walks_with_the_profile_on(tmp_path: Path) -> None:
    """`cns up --secure DIR` with the default launch file (sim, cpg, mid, the student, camera, recorder): it walks,
    nothing fails, the recorder (the identity that reads everything) got the joint targets and the depth, and
    `cns ps` reaches the launcher with the cli's certificate and not without one."""
    import subprocess
    import sys

    from mcap.reader import make_reader

    from tests.stack import ROOT

    certs = tmp_path / "certs"
    made = subprocess.run(
        [sys.executable, "-m", "services.cli", "certs", "--out", str(certs)], cwd=ROOT, capture_output=True, text=True
    )
    assert made.returncode == 0, made.stderr
    env = {
        **os.environ,
        "CNS_ROBOT": f"sec{os.getpid()}",
        "CNS_ZENOH_HUB": f"tcp/127.0.0.1:{free_port()}",
        "CNS_LAUNCHER_CONTROL": f"tcp/127.0.0.1:{free_port()}",
        "PYTHONPATH": str(ROOT),
    }
    env.pop("CNS_SECURE_DIR", None)
    cns = [sys.executable, "-m", "services.cli"]
    # the duration counts from the launch: on a loaded 2-core machine the learned levels take 20-40 s to be healthy
    up = subprocess.Popen(
        [*cns, "up", "--secure", str(certs), "--duration", "60", "--json"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # while it runs: the cli identity reaches the launcher's control, no certificate does not
        for _ in range(4):  # each try waits 5 s for a launcher: the first may come before it is up
            ps = subprocess.run(
                [*cns, "ps", "--json"],
                cwd=ROOT,
                env={**env, "CNS_SECURE_DIR": str(certs)},
                capture_output=True,
                text=True,
            )
            if ps.returncode == 0:
                break
        assert ps.returncode == 0, ps.stderr
        assert {row["name"] for row in json.loads(ps.stdout)} >= {"sim", "cpg", "mid", "high", "camera"}
        plain = subprocess.run([*cns, "ps", "--json"], cwd=ROOT, env=env, capture_output=True, text=True)
        assert plain.returncode != 0 and "no launcher on the bus" in plain.stderr, plain
        stdout, stderr = up.communicate(timeout=240)
    finally:
        if up.poll() is None:  # SIGTERM: the launcher stops its services (a SIGKILL would orphan them)
            up.terminate()
            try:
                up.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                up.kill()
                up.communicate()
    assert up.returncode == 0, stderr[-3000:]
    summary = json.loads(stdout)
    assert summary["startup_s"] is not None, f"the start gate never opened: {summary}"
    assert summary["forward_m"] >= 1.0 and summary["fell"] is False, summary
    states = {n: (row["state"], row["restarts"]) for n, row in summary["services"].items()}
    ran = {"recorder", "sim", "cpg", "mid", "high", "camera"}
    assert states == {n: ("exited", 0) for n in ran} | {"foxglove": ("skipped", 0)}, states  # no --foxglove
    robot = env["CNS_ROBOT"]
    counts: dict[str, int] = {}
    with open(summary["recording"], "rb") as f:
        for _, channel, _ in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    for topic in ("joint_targets", "depth", "skill", "cpg_command"):
        assert counts.get(topic_key(topic, robot), 0) > 0, f"nothing recorded on {topic}: {counts}"
    Path(summary["recording"]).unlink()
