"""The secure profile of the bus: mutual TLS on every link and an access-control list from the topic table.

``make_certs`` (``cns certs --out DIR``) writes one certificate authority and, per host, one certificate per
service of the topic table, its common name the service (the identity the ACL names), its IP addresses the
host's, so a connecting peer also checks it reached the machine it meant. ``tls_config`` and
``access_control`` are the Zenoh settings a process of the profile runs with (``BusConfig.secure``):

- every endpoint is ``tls/``; a peer must show a certificate of the same CA (``enable_mtls``);
- default deny; a remote identity may put only the keys its service publishes, subscribe only to its
  inputs, declare only its own liveliness token; only the cli may query the launchers' control, only a
  launcher may answer it (so only the cpg's identity may put joint targets);
- every process enforces the list on its own links, so an honest receiver refuses what a foreign identity
  sends, and an honest publisher never sends a topic to an identity that does not read it.

Layout of DIR: ``ca.crt`` (give it to every host), ``ca.key`` (keep it off the robots: it signs new
certificates), ``<host>/<service>.crt`` and ``<host>/<service>.key`` (copy ``<host>/`` and ``ca.crt`` to that host).
docs/security.md says what is protected and what is not.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from schemas.topics import TopicTable, load_topics
from services.clitools import CliError

LOCAL_HOST = "local"
"""host name of a one-machine stack (the launcher's default ``--host``)"""
LOCAL_ADDRESSES = ("127.0.0.1",)
"""addresses every certificate carries besides its host's: loopback links stay checkable"""
CA_FILE, CA_KEY_FILE = "ca.crt", "ca.key"
VALID_DAYS = 365
"""lifetime of the certificates ``make_certs`` writes [days]"""
OBSERVERS = ("recorder", "foxglove")
"""the services that read every key of their robot (``cns/<robot>/**``): the recorder and the Foxglove server"""


class SecurityError(CliError):
    """A secure-profile setting that cannot work (missing file, unknown identity); one readable line (a ``cns``
    command prints it as its error)."""


@dataclass(frozen=True)
class Identity:
    """The files one process of the secure profile presents: the CA it trusts, its certificate and key."""

    ca: Path
    cert: Path
    key: Path

    @classmethod
    def find(cls, certs_dir: str | os.PathLike[str], host: str, service: str) -> Identity:
        """``DIR/ca.crt`` and ``DIR/<host>/<service>.{crt,key}``; SecurityError naming the missing file."""
        root = Path(certs_dir)
        ident = cls(root / CA_FILE, root / host / f"{service}.crt", root / host / f"{service}.key")
        for p in (ident.ca, ident.cert, ident.key):
            if not p.is_file():
                raise SecurityError(
                    f"secure profile: no {p} (identity {service!r}, host {host!r}; make them: cns certs --out {root})"
                )
        return ident


def _name(common_name: str) -> x509.Name:
    return x509.Name(
        [x509.NameAttribute(NameOID.ORGANIZATION_NAME, "cns"), x509.NameAttribute(NameOID.COMMON_NAME, common_name)]
    )


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)  # readable by its owner only
    with os.fdopen(fd, "wb") as f:
        f.write(pem)


def _write_cert(path: Path, cert: x509.Certificate) -> None:
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def _load_ca(root: Path) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey] | None:
    if not (root / CA_FILE).is_file() or not (root / CA_KEY_FILE).is_file():
        return None
    cert = x509.load_pem_x509_certificate((root / CA_FILE).read_bytes())
    key = serialization.load_pem_private_key((root / CA_KEY_FILE).read_bytes(), password=None)
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise SecurityError(f"{root / CA_KEY_FILE}: not an EC key written by cns certs")
    return cert, key


def _new_ca(
    root: Path, name: str, now: datetime.datetime, days: int
) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(name))
        .issuer_name(_name(name))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(False, False, False, False, False, True, True, False, False), critical=True
        )  # key_cert_sign, crl_sign
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    _write_key(root / CA_KEY_FILE, key)
    _write_cert(root / CA_FILE, cert)
    return cert, key


def _leaf(
    ca: x509.Certificate,
    ca_key: ec.EllipticCurvePrivateKey,
    service: str,
    addresses: Sequence[str],
    now: datetime.datetime,
    days: int,
) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    key = ec.generate_private_key(ec.SECP256R1())
    sans: list[x509.GeneralName] = [x509.DNSName("localhost")]
    sans += [x509.IPAddress(ipaddress.ip_address(a)) for a in dict.fromkeys(addresses)]
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(service))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.SubjectAlternativeName(sans), critical=False)
        # a peer both listens (server) and connects (client) with the same certificate
        .add_extension(
            x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False
        )
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    return cert, key


def parse_host(text: str) -> tuple[str, tuple[str, ...]]:
    """``NAME=IP[,IP...]`` of ``cns certs --host``; SecurityError on a bad name or address."""
    name, sep, addrs = text.partition("=")
    name = name.strip()
    if not sep or not name or "/" in name:
        raise SecurityError(f"--host {text!r}: write NAME=IP[,IP...], e.g. body=10.77.0.1")
    out = []
    for a in addrs.split(","):
        try:
            out.append(str(ipaddress.ip_address(a.strip())))
        except ValueError:
            raise SecurityError(f"--host {text!r}: {a.strip()!r} is not an IP address") from None
    return name, tuple(out)


def make_certs(
    out: str | os.PathLike[str],
    hosts: Mapping[str, Sequence[str]] | None = None,
    services: Sequence[str] | None = None,
    days: int = VALID_DAYS,
    ca_name: str = "cns bus CA",
) -> list[Path]:
    """Write the CA (kept when ``out`` already has one: new hosts join the same trust) and one certificate per
    host and service; returns the files written. ``hosts``: name → IP addresses (default ``local``: loopback);
    ``services``: default every service of the topic table."""
    if days < 1:
        raise SecurityError(f"--days must be >= 1, got {days}")
    root = Path(out)
    hosts = dict(hosts) if hosts else {LOCAL_HOST: ()}
    services = tuple(services) if services else load_topics().services
    now = datetime.datetime.now(datetime.UTC)
    root.mkdir(parents=True, exist_ok=True)
    written = []
    loaded = _load_ca(root)
    if loaded is None:
        loaded = _new_ca(root, ca_name, now, days)
        written += [root / CA_FILE, root / CA_KEY_FILE]
    ca, ca_key = loaded
    for host, addresses in hosts.items():
        (root / host).mkdir(exist_ok=True)
        for service in services:
            cert, key = _leaf(ca, ca_key, service, (*LOCAL_ADDRESSES, *addresses), now, days)
            _write_cert(root / host / f"{service}.crt", cert)
            _write_key(root / host / f"{service}.key", key)
            written += [root / host / f"{service}.crt", root / host / f"{service}.key"]
    return written


# -- Zenoh settings --------------------------------------------------------------------------------------------
def tls_config(ident: Identity) -> dict[str, Any]:
    """``transport/link/tls`` of a process: its certificate on both sides of a link, the peer's required."""
    return {
        "root_ca_certificate": str(ident.ca),
        "listen_certificate": str(ident.cert),
        "listen_private_key": str(ident.key),
        "connect_certificate": str(ident.cert),
        "connect_private_key": str(ident.key),
        "enable_mtls": True,
        "verify_name_on_connect": True,
    }


def tls_endpoint(endpoint: str) -> str:
    """The endpoint over TLS: ``tcp/A:P`` → ``tls/A:P``; a ``tls/`` one as it is; any other refused."""
    proto, sep, rest = endpoint.partition("/")
    if sep and proto in ("tcp", "tls"):
        return f"tls/{rest}"
    raise SecurityError(f"secure profile: endpoint {endpoint!r} is not tcp/ or tls/ (every link runs over mutual TLS)")


def publishes(table: TopicTable, robot: str, service: str) -> list[str]:
    """Keys ``service`` puts (pub topics it owns, its own heartbeat)."""
    prefix = f"{table.prefix}/{robot}"
    return [f"{prefix}/{t.key.format(service=service)}" for t in table.published_by(service) if t.pattern == "pub"]


def reads(table: TopicTable, robot: str, service: str) -> list[str]:
    """Keys ``service`` subscribes to (its inputs; every key of the robot for the observers)."""
    prefix = f"{table.prefix}/{robot}"
    if service in OBSERVERS:
        return [f"{prefix}/**"]
    return [f"{prefix}/{t.key.format(service='*')}" for t in table.subscribed_by(service) if t.pattern == "pub"]


def _rule(rid: str, messages: list[str], flows: list[str], keys: list[str]) -> dict[str, Any]:
    return {"id": rid, "messages": messages, "flows": flows, "permission": "allow", "key_exprs": keys}


def access_control(robot: str, table: TopicTable | None = None) -> dict[str, Any]:
    """Zenoh's ``access_control`` for robot ``robot``, generated from the topic table (default deny).

    Rules are written from this process's side of a link with a remote identity X: *ingress* is what X may
    send here, *egress* what this process may send to X. Declaring a subscription toward anyone is allowed
    (it carries no data, and a publisher only sends once it knows a matching subscriber)."""
    table = table or load_topics()
    prefix = f"{table.prefix}/{robot}"
    alive = f"{prefix}/{table.liveliness.format(service='*')}"
    rules: list[dict[str, Any]] = [
        _rule(
            "declare-any-subscription",
            ["declare_subscriber", "declare_liveliness_subscriber"],
            ["egress"],
            [f"{prefix}/**"],
        ),
        _rule(
            "see-liveliness",  # who is alive: anyone may ask and be told; a token is declared by its own service only
            ["liveliness_query", "declare_liveliness_subscriber", "reply"],
            ["ingress", "egress"],
            [alive],
        ),
        _rule("tell-liveliness", ["liveliness_token"], ["egress"], [alive]),
    ]
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for service in table.services:
        own: list[str] = []
        if keys := publishes(table, robot, service):
            rules.append(_rule(f"{service}-puts", ["put", "delete"], ["ingress"], keys))
            own.append(f"{service}-puts")
        if keys := reads(table, robot, service):
            rules.append(_rule(f"{service}-subscribes", ["declare_subscriber"], ["ingress"], keys))
            rules.append(_rule(f"{service}-receives", ["put", "delete"], ["egress"], keys))
            own += [f"{service}-subscribes", f"{service}-receives"]
        rules.append(_rule(f"{service}-token", ["liveliness_token"], ["ingress"], [alive.replace("*", service)]))
        own.append(f"{service}-token")
        for t in table:
            if t.pattern != "query":
                continue
            key = f"{prefix}/{t.key.format(host='*')}"
            if t.publisher == service:  # asks
                rules.append(_rule(f"{service}-asks-{t.name}", ["query"], ["ingress"], [key]))
                rules.append(_rule(f"{service}-hears-{t.name}", ["reply", "declare_queryable"], ["egress"], [key]))
                own += [f"{service}-asks-{t.name}", f"{service}-hears-{t.name}"]
            if service in t.subscribers:  # answers
                rules.append(_rule(f"{service}-answers-{t.name}", ["declare_queryable", "reply"], ["ingress"], [key]))
                rules.append(_rule(f"{service}-is-asked-{t.name}", ["query"], ["egress"], [key]))
                own += [f"{service}-answers-{t.name}", f"{service}-is-asked-{t.name}"]
        subjects.append({"id": service, "cert_common_names": [service]})
        policies.append(
            {
                "id": service,
                "rules": ["declare-any-subscription", "see-liveliness", "tell-liveliness", *own],
                "subjects": [service],
            }
        )
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def render_markdown(robot: str = "phage", table: TopicTable | None = None) -> str:
    """The list of ``access_control`` as a markdown table, one row per identity (docs/security.md)."""
    table = table or load_topics()
    rows = ["| identity | may put | may subscribe to | may query | answers |", "|---|---|---|---|---|"]
    for service in table.services:
        asks = [t for t in table if t.pattern == "query" and t.publisher == service]
        answers = [t for t in table if t.pattern == "query" and service in t.subscribers]
        cells = [
            publishes(table, robot, service),
            reads(table, robot, service),
            [f"{table.prefix}/{robot}/{t.key.format(host='*')}" for t in asks],
            [f"{table.prefix}/{robot}/{t.key.format(host='*')}" for t in answers],
        ]
        rows.append(f"| {service} | " + " | ".join(", ".join(f"`{k}`" for k in c) or "—" for c in cells) + " |")
    return "\n".join(rows) + "\n"
