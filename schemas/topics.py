"""The topic table of the bus (``schemas/topics.yaml``) as frozen dataclasses, key expressions and markdown.

    from schemas.topics import key, load_topics
    key("proprioception")                       # "cns/phage/sim/proprioception"
    key("heartbeat", service="mid")             # "cns/phage/mid/heartbeat"
    key("heartbeat", robot="r2", service="*")   # subscribe to every service's heartbeat
    load_topics()["clock"].rate_hz              # 200.0

The YAML file is the data; this module only reads, checks and formats it (it imports no generated
code, so it works before ``python -m schemas.generate`` has run).
"""

from __future__ import annotations

import re
import string
from dataclasses import dataclass, fields
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml

DEFAULT_ROBOT = "phage"
TOPICS_FILE = "topics.yaml"
Pattern = Literal["pub", "query"]
#: One chunk of a concrete key: no "/", no wildcard or Zenoh special character.
_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")


@dataclass(frozen=True)
class Topic:
    """One row of the topic table; ``key`` is the suffix after ``cns/<robot>/``."""

    name: str
    key: str
    message: str
    rate_hz: float | None
    period_ticks: int | None
    publisher: str
    subscribers: tuple[str, ...]
    latest: bool
    doc: str = ""
    pattern: Pattern = "pub"
    reply: str | None = None

    @property
    def placeholders(self) -> tuple[str, ...]:
        """Names of the ``{placeholders}`` in ``key``, in order."""
        return tuple(f for _, f, _, _ in string.Formatter().parse(self.key) if f)

    @property
    def owner(self) -> str:
        """The service chunk of the key (``{service}`` for per-service topics)."""
        return self.key.split("/", 1)[0]


@dataclass(frozen=True)
class TopicTable:
    """The whole table: key prefix, service names, liveliness key and the topics in file order."""

    version: int
    prefix: str
    liveliness: str
    services: tuple[str, ...]
    topics: tuple[Topic, ...]

    def __getitem__(self, name: str) -> Topic:
        for t in self.topics:
            if t.name == name:
                return t
        raise KeyError(f"unknown topic {name!r}; known: {', '.join(self.names)}")

    def __iter__(self):
        return iter(self.topics)

    def __len__(self) -> int:
        return len(self.topics)

    @property
    def names(self) -> tuple[str, ...]:
        """Topic names in file order."""
        return tuple(t.name for t in self.topics)

    def published_by(self, service: str) -> tuple[Topic, ...]:
        """Topics a service sends (``*`` topics included)."""
        return tuple(t for t in self.topics if t.publisher in (service, "*"))

    def subscribed_by(self, service: str) -> tuple[Topic, ...]:
        """Topics a service reads."""
        return tuple(t for t in self.topics if service in t.subscribers)


def _topic(row: dict[str, Any]) -> Topic:
    known = {f.name for f in fields(Topic)}
    unknown = set(row) - known
    if unknown:
        raise ValueError(f"topic {row.get('name')!r}: unknown fields {sorted(unknown)}")
    try:
        rate = row["rate_hz"]
        period = row["period_ticks"]
        return Topic(
            name=str(row["name"]),
            key=str(row["key"]),
            message=str(row["message"]),
            rate_hz=None if rate is None else float(rate),
            period_ticks=None if period is None else int(period),
            publisher=str(row["publisher"]),
            subscribers=tuple(str(s) for s in row["subscribers"]),
            latest=bool(row["latest"]),
            doc=str(row.get("doc", "")),
            pattern=row.get("pattern", "pub"),
            reply=None if row.get("reply") is None else str(row["reply"]),
        )
    except KeyError as e:
        raise ValueError(f"topic {row.get('name')!r}: missing field {e.args[0]!r}") from None


def parse_topics(text: str) -> TopicTable:
    """A ``TopicTable`` from YAML text; ValueError on a malformed table."""
    data = yaml.safe_load(text)
    topics = tuple(_topic(row) for row in data["topics"])
    names = [t.name for t in topics]
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate topic names in {names}")
    for t in topics:
        if t.pattern not in ("pub", "query"):
            raise ValueError(f"topic {t.name!r}: pattern must be pub or query, not {t.pattern!r}")
        if (t.pattern == "query") != (t.reply is not None):
            raise ValueError(f"topic {t.name!r}: a reply message is given exactly for query topics")
    return TopicTable(
        version=int(data["version"]),
        prefix=str(data["prefix"]),
        liveliness=str(data["liveliness"]),
        services=tuple(str(s) for s in data["services"]),
        topics=topics,
    )


@cache
def _default_table() -> TopicTable:
    return parse_topics((resources.files(__package__) / TOPICS_FILE).read_text(encoding="utf-8"))


def load_topics(path: str | Path | None = None) -> TopicTable:
    """The topic table: ``schemas/topics.yaml`` (cached), or another file."""
    if path is None:
        return _default_table()
    return parse_topics(Path(path).read_text(encoding="utf-8"))


def _check_chunk(what: str, value: str, wildcard: bool) -> None:
    if wildcard and value == "*":
        return
    if not _CHUNK.match(value):
        raise ValueError(f"{what}={value!r} is not one key chunk (letters, digits, _ . -)")


def _fill(template: str, params: dict[str, str], wildcard: bool = True) -> str:
    wanted = {f for _, f, _, _ in string.Formatter().parse(template) if f}
    missing, extra = wanted - set(params), set(params) - wanted
    if missing or extra:
        raise ValueError(f"key {template!r} needs {sorted(wanted)}; got {sorted(params)}")
    for k, v in params.items():
        _check_chunk(k, v, wildcard)
    return template.format(**params)


def key(topic_name: str, robot: str = DEFAULT_ROBOT, **params: str) -> str:
    """Full key expression ``cns/<robot>/<service>/<topic>`` of a topic.

    ``params`` fill the key's placeholders (``service`` for heartbeat, ``host`` for launcher
    control); ``"*"`` is allowed there, to subscribe to or query all of them.
    """
    table = load_topics()
    _check_chunk("robot", robot, wildcard=True)
    return f"{table.prefix}/{robot}/{_fill(table[topic_name].key, params)}"


def subscription_key(t: Topic, robot: str = DEFAULT_ROBOT) -> str:
    """The key expression that subscribes to a topic of every sender: ``*`` in every placeholder."""
    return key(t.name, robot, **dict.fromkeys(t.placeholders, "*"))


def liveliness_key(service: str, robot: str = DEFAULT_ROBOT) -> str:
    """Liveliness token key ``cns/<robot>/alive/<service>`` (``"*"`` for all services)."""
    table = load_topics()
    _check_chunk("robot", robot, wildcard=True)
    return f"{table.prefix}/{robot}/{_fill(table.liveliness, {'service': service})}"


def is_concrete_key(k: str) -> bool:
    """True for a key with non-empty chunks of letters, digits, ``_ . -`` only (no wildcards)."""
    return bool(k) and all(_CHUNK.match(c) for c in k.split("/"))


def _rate(t: Topic) -> str:
    if t.rate_hz is None:
        return "on demand"
    return f"{t.rate_hz:g}" + (f" (every {t.period_ticks} ticks)" if t.period_ticks and t.period_ticks > 1 else "")


def render_markdown(table: TopicTable | None = None, robot: str = DEFAULT_ROBOT) -> str:
    """The topic table as a GitHub markdown table (one row per topic), for the docs."""
    table = load_topics() if table is None else table
    rows = [
        "| key | message | rate [Hz] | publisher | subscribers | input | description |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in table.topics:
        full = f"{table.prefix}/{robot}/{t.key}".replace("{", "<").replace("}", ">")
        message = f"`{t.message}`" + (f" → `{t.reply}`" if t.reply else "")
        publisher = "every service" if t.publisher == "*" else t.publisher
        if t.pattern == "query":
            mode = "query"
        else:
            mode = "latest (ring 1)" if t.latest else "every message (FIFO)"
        doc = t.doc.replace("|", "\\|")
        rows.append(
            f"| `{full}` | {message} | {_rate(t)} | {publisher} | {', '.join(t.subscribers)} | {mode} | {doc} |"
        )
    alive = f"{table.prefix}/{robot}/{table.liveliness}".replace("{", "<").replace("}", ">")
    rows.append("")
    rows.append(f"Liveliness tokens: `{alive}`. Messages are in package `cns.v1` (`schemas/*.proto`).")
    return "\n".join(rows) + "\n"
