"""``cns certs --out DIR``: the CA and the certificates of the secure profile (services.bus.security)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from services.bus.security import CA_FILE, CA_KEY_FILE, LOCAL_HOST, VALID_DAYS, SecurityError, make_certs, parse_host
from services.clitools import CliError


def _host(text: str) -> tuple[str, tuple[str, ...]]:
    try:
        return parse_host(text)
    except SecurityError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid whole number {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def _cmd_certs(args: argparse.Namespace) -> int:
    hosts = dict(args.host) if args.host else {LOCAL_HOST: ()}
    try:
        written = make_certs(args.out, hosts=hosts, days=args.days)
    except SecurityError as e:
        raise CliError(str(e)) from None
    except OSError as e:
        raise CliError(f"cannot write {e.filename or args.out}: {e.strerror or e}") from None
    out = Path(args.out)
    if args.json:
        print(
            json.dumps(
                {"dir": str(out), "hosts": {h: list(a) for h, a in hosts.items()}, "files": [str(p) for p in written]}
            )
        )
        return 0
    kept = "new" if out / CA_FILE in written else "kept (already there)"
    n = sum(1 for p in written if p.suffix == ".crt" and p.name != CA_FILE)
    print(f"{out}: CA {kept}; {n} certificates with their keys, hosts {', '.join(hosts)}")
    print(f"  copy {out}/<host>/ and {out}/{CA_FILE} to each machine; keep {out}/{CA_KEY_FILE} off the robots")
    print(f"  run: cns up --secure {out}   (docs/security.md)")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``cns certs`` on the main parser."""
    p = sub.add_parser(
        "certs",
        help="make a CA and one certificate per service and host for the secure profile (mutual TLS + access control)",
        description=(
            "Writes DIR/ca.crt and DIR/ca.key (kept if DIR already has them, so new hosts join the same trust) and "
            "DIR/<host>/<service>.crt|.key for every service of the topic table. A certificate's common name is its "
            "service: the identity the bus's access-control list names. Its addresses are the host's and 127.0.0.1, "
            "which a connecting peer checks. See docs/security.md."
        ),
    )
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write (created if missing)")
    p.add_argument(
        "--host",
        action="append",
        type=_host,
        metavar="NAME=IP[,IP]",
        help=f"a machine and its addresses, once per machine (default: {LOCAL_HOST}, loopback only); NAME is the "
        "launch file's host (cns up --host NAME)",
    )
    p.add_argument("--days", type=_positive_int, default=VALID_DAYS, help=f"validity [days] (default {VALID_DAYS})")
    p.add_argument("--json", action="store_true", help="print the files written as JSON")
    p.set_defaults(func=_cmd_certs)
