"""schemas/: generated code current, every message round-trips, topic table consistent, MCAP-ready descriptors."""

from __future__ import annotations

import dataclasses
import importlib.util
import io
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from google.protobuf import __version__ as protobuf_version
from google.protobuf import descriptor_pool, message_factory
from google.protobuf.descriptor import Descriptor, FieldDescriptor
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from google.protobuf.message import Message
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import schemas
from schemas import topics as tp
from services import constants

pytestmark = pytest.mark.maths

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = ROOT / "schemas"
REGISTRY = schemas.registry()
HEADER_FILE = "schemas/header.proto"
#: Every message the bus contract asks for (a missing one fails here, not only by its absence).
EXPECTED = {
    "Header",
    "Proprioception",
    "BodyState",
    "Clock",
    "JointTargets",
    "CpgCommand",
    "CpgState",
    "Skill",
    "LateralCommand",
    "DepthImage",
    "PrivilegedTerrain",
    "Heartbeat",
    "LegDamage",
    "LauncherRequest",
    "LauncherReply",
}

# -- generated code -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def generate():
    """schemas.generate, with grpc_tools present (skips otherwise)."""
    if importlib.util.find_spec("grpc_tools") is None:
        pytest.skip("grpc_tools (grpcio-tools, dev extra) is not installed: cannot regenerate to compare")
    from schemas import generate

    return generate


@pytest.fixture(scope="module")
def fresh(generate) -> dict[str, bytes]:
    return generate.fresh()


def test_generated_code_is_current(generate, fresh):
    problems = generate.stale(fresh)
    assert not problems, "run `python -m schemas.generate`:\n" + "\n".join(problems)
    assert set(fresh) == {f"{p.stem}_pb2{s}" for p in generate.proto_files() for s in (".py", ".pyi")}


def test_check_reports_stale_and_missing_files(generate, fresh):
    changed = {**fresh, "header_pb2.py": fresh["header_pb2.py"] + b"# edited\n", "extra_pb2.py": b""}
    problems = generate.stale(changed)
    assert any(p.startswith("schemas/header_pb2.py: stale") for p in problems)
    assert any(p.startswith("schemas/extra_pb2.py: missing") for p in problems)
    assert len(problems) == 2


def test_check_cli_exit_code(generate, capsys):
    assert generate.main(["--check"]) == 0
    assert "current" in capsys.readouterr().out


def test_imports_as_package_without_warnings():
    """Fresh interpreter, warnings as errors: package imports resolve and the gencode/runtime check passes."""
    code = "import schemas; from schemas import proprioception_pb2; print(len(schemas.registry()))"
    proc = subprocess.run(
        [sys.executable, "-W", "error", "-c", code], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout) == len(REGISTRY)


def test_runtime_not_older_than_gencode():
    runtime = tuple(int(x) for x in protobuf_version.split(".")[:3])
    for path in SCHEMAS.glob("*_pb2.py"):
        m = re.search(r"^# Protobuf Python Version: (\d+)\.(\d+)\.(\d+)", path.read_text(), re.MULTILINE)
        assert m, path
        gencode = tuple(int(x) for x in m.groups())
        assert gencode[0] == runtime[0] and gencode <= runtime, (path.name, gencode, runtime)


# -- messages -------------------------------------------------------------------------------------


def test_registry_has_every_message():
    assert set(REGISTRY) == EXPECTED
    for name, cls in REGISTRY.items():
        assert cls.DESCRIPTOR.full_name == f"cns.v1.{name}"
        assert schemas.message_class(f"cns.v1.{name}") is cls
    with pytest.raises(KeyError):
        schemas.message_class("NoSuchMessage")


@pytest.mark.parametrize("name", sorted(EXPECTED - {"Header"}))
def test_header_is_field_1(name):
    fd = REGISTRY[name].DESCRIPTOR.fields_by_number[1]
    assert fd.name == "header" and fd.message_type.full_name == "cns.v1.Header"


def test_header_fields():
    h = REGISTRY["Header"].DESCRIPTOR.fields_by_name
    assert set(h) == {"sim_tick", "send_time_ns", "seq", "source_id"}
    assert all(f.type == FieldDescriptor.TYPE_UINT64 for f in h.values())


def _all_fields(desc: Descriptor) -> Iterator[FieldDescriptor]:
    yield from desc.fields
    for nested in desc.nested_types:
        yield from _all_fields(nested)


def test_repeated_numbers_are_packed():
    numeric = {FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT, FieldDescriptor.TYPE_BOOL}
    for cls in REGISTRY.values():
        for fd in _all_fields(cls.DESCRIPTOR):
            if fd.is_repeated and fd.type in numeric:
                assert fd.is_packed, fd.full_name


#: A field (``[optional|repeated] type name = N;``, maps included) or an enum value (``NAME = N;``).
_DECL = re.compile(r"^\s*(?:(?:optional|repeated)\s+)?(?:map<[^>]+>\s+|[\w.]+\s+)?\w+\s*=\s*\d+\s*;")


@pytest.mark.parametrize("proto", sorted(p.name for p in SCHEMAS.glob("*.proto")))
def test_every_field_is_documented(proto):
    """Each field and enum value has a comment line above it (units and frames live there)."""
    lines = (SCHEMAS / proto).read_text().splitlines()
    for i, line in enumerate(lines):
        if _DECL.match(line):
            assert lines[i - 1].strip().startswith("//"), f"{proto}:{i + 1}: {line.strip()} has no comment"


_T = FieldDescriptor
_INTS = {
    _T.TYPE_INT32: (-(2**31), 2**31 - 1),
    _T.TYPE_SINT32: (-(2**31), 2**31 - 1),
    _T.TYPE_SFIXED32: (-(2**31), 2**31 - 1),
    _T.TYPE_UINT32: (0, 2**32 - 1),
    _T.TYPE_FIXED32: (0, 2**32 - 1),
    _T.TYPE_INT64: (-(2**63), 2**63 - 1),
    _T.TYPE_SINT64: (-(2**63), 2**63 - 1),
    _T.TYPE_SFIXED64: (-(2**63), 2**63 - 1),
    _T.TYPE_UINT64: (0, 2**64 - 1),
    _T.TYPE_FIXED64: (0, 2**64 - 1),
}


def _value(fd: FieldDescriptor, depth: int = 0) -> st.SearchStrategy:
    """Values of one (non-repeated) field; ``depth``: of the message that holds it, in rows of its own type."""
    if fd.type in _INTS:
        return st.integers(*_INTS[fd.type])
    if fd.type == _T.TYPE_DOUBLE:
        return st.floats(allow_nan=False)
    if fd.type == _T.TYPE_FLOAT:
        return st.floats(allow_nan=False, width=32)
    if fd.type == _T.TYPE_BOOL:
        return st.booleans()
    if fd.type == _T.TYPE_STRING:
        return st.text(max_size=16)
    if fd.type == _T.TYPE_BYTES:
        return st.binary(max_size=64)
    if fd.type == _T.TYPE_ENUM:
        return st.sampled_from([v.number for v in fd.enum_type.values])
    if fd.type == _T.TYPE_MESSAGE:
        return messages(fd.message_type, depth + (fd.message_type is fd.containing_type))
    raise NotImplementedError(fd.full_name)


def _is_map(fd: FieldDescriptor) -> bool:
    return fd.type == _T.TYPE_MESSAGE and fd.message_type.GetOptions().map_entry


def _synthetic_oneof(fd: FieldDescriptor) -> bool:
    """A proto3 ``optional`` field (its oneof exists for presence only)."""
    o = fd.containing_oneof
    return o is not None and len(o.fields) == 1 and o.name == f"_{fd.name}"


def messages(desc: Descriptor, depth: int = 0) -> st.SearchStrategy[Message]:
    """Messages of any type, from its descriptor: every field optional, one member per oneof; rows of the message's
    own type (a lockstep block's ``earlier``) one level deep."""
    cls = message_factory.GetMessageClass(desc)
    optional: dict[str, st.SearchStrategy] = {}
    oneofs: list[st.SearchStrategy[dict]] = []
    for o in desc.oneofs:
        if not _synthetic_oneof(o.fields[0]):
            members = [st.fixed_dictionaries({f.name: _value(f)}) for f in o.fields]
            oneofs.append(st.one_of(st.just({}), *members))
    for fd in desc.fields:
        if _is_map(fd):
            k, v = fd.message_type.fields_by_name["key"], fd.message_type.fields_by_name["value"]
            optional[fd.name] = st.dictionaries(_value(k), _value(v), max_size=4)
        elif fd.is_repeated and fd.message_type is desc:  # rows of its own type: a few, one level deep
            optional[fd.name] = st.just([]) if depth else st.lists(_value(fd, depth), max_size=3)
        elif fd.is_repeated:
            optional[fd.name] = st.lists(_value(fd, depth), max_size=20)
        elif fd.containing_oneof is None or _synthetic_oneof(fd):
            optional[fd.name] = _value(fd)
    parts = st.tuples(st.fixed_dictionaries({}, optional=optional), *oneofs)
    return parts.map(lambda ds: cls(**{k: v for d in ds for k, v in d.items()}))


@pytest.mark.parametrize("name", sorted(EXPECTED))
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_round_trip(name, data):
    cls = REGISTRY[name]
    msg = data.draw(messages(cls.DESCRIPTOR))
    wire = msg.SerializeToString()
    back = cls.FromString(wire)
    assert back == msg
    assert back.SerializeToString(deterministic=True) == msg.SerializeToString(deterministic=True)


def test_round_trip_of_a_realistic_proprioception():
    p = REGISTRY["Proprioception"](
        header=REGISTRY["Header"](sim_tick=1234, send_time_ns=987654321),
        joint_pos=[0.1 * i for i in range(constants.N_JOINTS)],
        imu_quat=[1.0, 0.0, 0.0, 0.0],
        imu_gyro=[0.01, -0.02, 0.03],
        imu_accel=[0.0, 0.0, 9.81],
        foot_contact=[True, False, True, False, True, False],
        foot_force=[float(i) for i in range(3 * constants.N_LEGS)],
    )
    back = type(p).FromString(p.SerializeToString())
    assert back == p and list(back.joint_pos) == list(p.joint_pos) and back.header.sim_tick == 1234


def test_presence_of_optional_and_oneof_fields():
    lat = REGISTRY["LateralCommand"](z_norm=0.5)
    assert not type(lat).FromString(lat.SerializeToString()).HasField("omega_m")
    lat.omega_m = 0.0
    assert type(lat).FromString(lat.SerializeToString()).HasField("omega_m")
    dmg = REGISTRY["LegDamage"](leg_index=0, broken=True)
    assert type(dmg).FromString(dmg.SerializeToString()).WhichOneof("leg") == "leg_index"


# -- FileDescriptorSet (MCAP schemas) -------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_file_descriptor_set_is_self_contained(name):
    cls = REGISTRY[name]
    fds = FileDescriptorSet.FromString(schemas.file_descriptor_set(cls))
    files = [f.name for f in fds.file]
    assert len(files) == len(set(files))
    assert HEADER_FILE in files and files[-1] == cls.DESCRIPTOR.file.name
    for i, f in enumerate(fds.file):
        assert set(f.dependency) <= set(files[:i]), f"{f.name}: dependencies must come first"
    if name == "DepthImage":
        assert "google/protobuf/timestamp.proto" in files
    # A fresh pool built from the bytes alone decodes the message.
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    other = message_factory.GetMessageClass(pool.FindMessageTypeByName(cls.DESCRIPTOR.full_name))
    msg = cls(header=REGISTRY["Header"](sim_tick=42, send_time_ns=7)) if name != "Header" else cls(sim_tick=42)
    assert other.FromString(msg.SerializeToString()).SerializeToString() == msg.SerializeToString()
    assert schemas.file_descriptor_set(name) == schemas.file_descriptor_set(cls)


def test_mcap_round_trip():
    """Schemas embedded as the MCAP protobuf profile expects; mcap-protobuf-support decodes them."""
    pytest.importorskip("mcap_protobuf")
    from mcap.reader import make_reader
    from mcap.writer import Writer
    from mcap_protobuf.decoder import DecoderFactory

    buf = io.BytesIO()
    w = Writer(buf)
    w.start()
    sent = {}
    for i, (name, cls) in enumerate(REGISTRY.items()):
        sid = w.register_schema(cls.DESCRIPTOR.full_name, "protobuf", schemas.file_descriptor_set(cls))
        cid = w.register_channel(f"t/{name}", "protobuf", sid)
        msg = cls(header=REGISTRY["Header"](sim_tick=i)) if name != "Header" else cls(sim_tick=i)
        w.add_message(cid, log_time=i, data=msg.SerializeToString(), publish_time=i)
        sent[f"t/{name}"] = msg.SerializeToString()
    w.finish()
    buf.seek(0)
    got = {
        ch.topic: m.SerializeToString()
        for _, ch, _, m in make_reader(buf, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
    }
    assert got == sent


# -- topic table ----------------------------------------------------------------------------------

TABLE = tp.load_topics()


def test_topic_messages_exist_and_carry_the_header():
    for t in TABLE:
        for m in (t.message, t.reply):
            if m is not None:
                assert m in REGISTRY, f"{t.name}: unknown message {m}"
                assert REGISTRY[m].DESCRIPTOR.fields_by_number[1].name == "header"


def test_every_message_but_the_header_is_on_a_topic():
    used = {t.message for t in TABLE} | {t.reply for t in TABLE if t.reply}
    assert used == set(REGISTRY) - {"Header"}


def test_topic_services_and_owners():
    services = set(TABLE.services)
    assert "alive" not in services and "launcher" in services
    for t in TABLE:
        assert t.publisher == "*" or t.publisher in services, t.name
        assert set(t.subscribers) <= services, t.name
        assert t.publisher not in t.subscribers, t.name
        if t.publisher == "*":
            assert t.owner == "{service}", t.name
        else:
            assert t.owner in (t.publisher, *t.subscribers), t.name
        if t.pattern == "query":
            assert not t.latest and t.reply


def test_topic_rates_match_constants():
    for t in TABLE:
        if t.period_ticks is not None:
            assert t.rate_hz == pytest.approx(constants.CPG_HZ / t.period_ticks, abs=0.01), t.name
        if t.rate_hz is None:
            assert t.period_ticks is None and not t.latest, t.name
    assert TABLE["cpg_command"].period_ticks == constants.MID_PERIOD_TICKS
    for name in ("skill", "lateral_command", "privileged_terrain"):
        assert TABLE[name].period_ticks == constants.HIGH_PERIOD_TICKS
    for name in ("proprioception", "body_state", "clock", "joint_targets"):
        assert TABLE[name].rate_hz == constants.CPG_HZ
    assert TABLE["depth"].rate_hz == 10 and TABLE["heartbeat"].rate_hz == 10


def _examples(t: tp.Topic, value: str) -> str:
    return tp.key(t.name, **dict.fromkeys(t.placeholders, value))


def test_keys_are_well_formed():
    assert tp.key("proprioception") == "cns/phage/sim/proprioception"
    assert tp.key("heartbeat", service="mid") == "cns/phage/mid/heartbeat"
    assert tp.key("launcher_control", robot="r2", host="pc-1") == "cns/r2/launcher/pc-1/control"
    assert tp.liveliness_key("cpg") == "cns/phage/alive/cpg"
    concrete = [_examples(t, "x1") for t in TABLE]
    assert len(set(concrete)) == len(concrete)
    for t, k in zip(TABLE, concrete, strict=True):
        assert tp.is_concrete_key(k), k
        assert k.startswith(f"cns/{tp.DEFAULT_ROBOT}/") and len(k.split("/")) >= 4, k
        assert re.fullmatch(r"[a-z_]+", t.name), t.name


def test_keys_are_valid_zenoh_key_expressions_and_disjoint():
    zenoh = pytest.importorskip("zenoh")
    patterns = [zenoh.KeyExpr(_examples(t, "*")) for t in TABLE]
    for t in TABLE:
        k = _examples(t, "x1")
        assert str(zenoh.KeyExpr.autocanonize(k)) == k
    for i, a in enumerate(patterns):
        for b in patterns[i + 1 :]:
            assert not a.intersects(b), (str(a), str(b))


def test_key_rejects_bad_input():
    with pytest.raises(KeyError):
        tp.key("no_such_topic")
    with pytest.raises(ValueError):
        tp.key("heartbeat")  # {service} not given
    with pytest.raises(ValueError):
        tp.key("clock", service="mid")  # no such placeholder
    for bad in ("a/b", "", "a b", "**"):
        with pytest.raises(ValueError):
            tp.key("clock", robot=bad)
        with pytest.raises(ValueError):
            tp.key("heartbeat", service=bad)


def test_topics_are_frozen_and_typed():
    t = TABLE["clock"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.rate_hz = 1.0  # type: ignore[misc]
    assert isinstance(t.subscribers, tuple) and isinstance(t.rate_hz, float)
    assert TABLE["skill"].latest and not TABLE["leg_damage"].latest


def test_parse_rejects_malformed_tables():
    with pytest.raises(ValueError, match="unknown fields"):
        tp.parse_topics(
            "version: 1\nprefix: cns\nliveliness: a/{service}\nservices: []\ntopics:\n  - {name: x, colour: red}\n"
        )
    with pytest.raises(ValueError, match="missing field"):
        tp.parse_topics("version: 1\nprefix: cns\nliveliness: a/{service}\nservices: []\ntopics:\n  - {name: x}\n")


def test_markdown_lists_every_topic():
    md = tp.render_markdown()
    rows = [line for line in md.splitlines() if line.startswith("| `cns/")]
    assert len(rows) == len(TABLE)
    assert "| `cns/phage/<service>/heartbeat` |" in md
    assert "`LauncherRequest` → `LauncherReply`" in md
    assert tp.render_markdown(robot="r2").count("cns/r2/") == len(TABLE) + 1


def test_docs_bus_md_shows_the_current_topic_table() -> None:
    from pathlib import Path

    from schemas.topics import render_markdown

    doc = (Path(__file__).resolve().parents[1] / "docs" / "bus.md").read_text()
    assert render_markdown() in doc, "docs/bus.md is stale: regenerate its table with `cns topics`"
