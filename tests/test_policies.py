"""Policy checkpoints, the mid and high policy IO, and the mid / high services as subprocesses on a
loopback bus (design brief §3, §4, §7; docs/checkpoints.md).

Each bus test starts its own hub on a free loopback port under a robot name of its own, so it
meets no other stack on this machine. Waits are on conditions, with timeouts.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
import zenoh

from schemas.clock_pb2 import Clock, ClockMode
from schemas.cpg_state_pb2 import CpgState
from schemas.heartbeat_pb2 import Heartbeat, ServiceState
from schemas.privileged_terrain_pb2 import PrivilegedTerrain
from schemas.proprioception_pb2 import Proprioception
from schemas.skill_pb2 import Skill
from schemas.topics import key as topic_key
from services.bus.config import BusConfig
from services.bus.node import Input, Node, stamp
from services.cpg.cpg import Cpg
from services.cpg.morphology import MORPH_DEFAULT, N_MORPH
from services.cpg.oscillator import omega_max_from_z_norm
from services.high.commander import CommanderConfig, Teleop, split_keys
from services.high.node import HIGH_OBS_LAYOUT, command_messages, high_observation
from services.learning.checkpoint import (
    FORMAT_VERSION,
    RANDOM_INIT_NOTE,
    CheckpointError,
    ObsNorm,
    load_policy,
    random_policy_checkpoint,
    save_policy,
)
from services.learning.networks import TanhGaussianActor, TwinQCritic, mlp
from services.mid.policy_io import (
    MID_OBS_DIM,
    MID_OBS_LAYOUT,
    DecisionGate,
    action_to_cpg_command,
    mid_observation,
    proprio_vector,
)
from services.robot.model import default_leg_geometry, load_model, model_index
from services.runtime import observations as obs

REPO = Path(__file__).resolve().parents[1]
WAIT_S = 10.0  # longest wait for one condition [s]


# -- checkpoints -------------------------------------------------------------------------------------


def _actor(seed: int = 0, obs_dim: int = MID_OBS_DIM, act_dim: int = 12) -> TanhGaussianActor:
    torch.manual_seed(seed)
    return TanhGaussianActor(obs_dim, act_dim, hidden=(64, 32))


def test_round_trip_gives_the_torch_module_outputs(tmp_path: Path) -> None:
    actor = _actor(1)
    path = save_policy(tmp_path / "mid.pt", actor, "mid", MID_OBS_LAYOUT, command="pytest", seed=1, notes="test")
    policy = load_policy(path, "mid")
    o = np.random.default_rng(0).normal(size=(5, MID_OBS_DIM)).astype(np.float32)
    expected = np.stack([actor.act(torch.from_numpy(row), deterministic=True).numpy() for row in o]).astype(float)
    assert np.array_equal(policy(o), expected)  # row by row: independent of the batch size
    assert np.array_equal(policy(o[2]), expected[2]) and np.array_equal(policy(o[1:3]), expected[1:3])
    fast = actor.act(torch.from_numpy(o)).numpy()  # one batched product: equal up to float32 rounding
    assert np.allclose(fast, expected, rtol=0, atol=1e-6)
    assert np.array_equal(expected[0], torch.tanh(actor(torch.from_numpy(o[0]))[0]).detach().numpy())
    assert policy.meta["command"] == "pytest" and policy.meta["seed"] == 1 and policy.meta["notes"] == "test"
    assert policy.obs_layout == MID_OBS_LAYOUT and policy.field("z") == slice(34, 36)
    assert np.all(np.abs(load_policy(path, "mid", deterministic=False)(o)) <= 1.0)


def test_obs_norm_round_trip(tmp_path: Path) -> None:
    actor = _actor(2)
    rng = np.random.default_rng(1)
    mean, std = rng.normal(size=MID_OBS_DIM), rng.uniform(0.5, 2.0, size=MID_OBS_DIM)
    path = save_policy(tmp_path / "n.pt", actor, "mid", MID_OBS_LAYOUT, obs_norm=ObsNorm(mean, std, clip=3.0))
    o = rng.normal(size=(4, MID_OBS_DIM)).astype(np.float32)
    x = (
        (torch.from_numpy(o) - torch.tensor(mean, dtype=torch.float32)) / torch.tensor(std, dtype=torch.float32)
    ).clamp(-3.0, 3.0)
    assert np.array_equal(load_policy(path, "mid")(o), np.stack([actor.act(r).numpy() for r in x]).astype(float))


def test_random_init_checkpoint(tmp_path: Path) -> None:
    a = load_policy(random_policy_checkpoint(tmp_path / "a.pt", "mid", seed=7), "mid")
    b = load_policy(random_policy_checkpoint(tmp_path / "b.pt", "mid", seed=7), "mid")
    c = load_policy(random_policy_checkpoint(tmp_path / "c.pt", "mid", seed=8), "mid")
    o = np.random.default_rng(2).normal(size=MID_OBS_DIM)
    assert a.meta["notes"] == RANDOM_INIT_NOTE and a.meta["seed"] == 7
    assert np.array_equal(a(o), b(o)) and not np.array_equal(a(o), c(o))
    high = load_policy(random_policy_checkpoint(tmp_path / "h.pt", "high", seed=0, n_heights=6), "high")
    assert high.obs_dim == 34 + 6 + 2 and high.act_dim == 7
    with pytest.raises(ValueError, match="n_heights"):
        random_policy_checkpoint(tmp_path / "h2.pt", "high")


def test_save_refuses_what_load_would_refuse(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="obs layout does not match"):
        save_policy(tmp_path / "x.pt", _actor(), "mid", MID_OBS_LAYOUT[:-1])
    with pytest.raises(ValueError, match="needs 36 -> 12"):
        save_policy(tmp_path / "x.pt", _actor(act_dim=7), "mid", MID_OBS_LAYOUT)
    assert not (tmp_path / "x.pt").exists()


def test_networks_shapes_and_log_prob() -> None:
    actor = _actor(3)
    o = torch.randn(8, MID_OBS_DIM)
    a, logp, mean_action = actor.sample(o)
    assert a.shape == (8, 12) and logp.shape == (8, 1) and torch.all(a.abs() < 1)
    assert torch.equal(mean_action, actor.act(o))
    # tanh correction: a 1-D actor's density integrates to ~1 over (-1, 1)
    one = TanhGaussianActor(1, 1, hidden=(8,))
    mean, log_std = one(torch.zeros(1, 1))
    u = torch.linspace(-6, 6, 20001)[:, None]
    a1 = torch.tanh(u * log_std.exp() + mean)
    dens = torch.exp(-0.5 * ((torch.atanh(a1.clamp(-1 + 1e-6, 1 - 1e-6)) - mean) / log_std.exp()) ** 2) / (
        log_std.exp() * math.sqrt(2 * math.pi) * (1 - a1**2 + 1e-6)
    )
    assert abs(torch.trapezoid(dens[:, 0], a1[:, 0]).item() - 1.0) < 1e-2
    q1, q2 = TwinQCritic(MID_OBS_DIM, 12, hidden=(32,))(o, a)
    assert q1.shape == q2.shape == (8, 1) and not torch.equal(q1, q2)
    phi = mlp(60, 2, (32, 32), spectral_norm=True)
    for _ in range(20):  # power iterations of the spectral norm converge in training mode
        phi(torch.randn(4, 60))
    phi.eval()
    w = [m.weight for m in phi if isinstance(m, torch.nn.Linear)]
    assert all(torch.linalg.matrix_norm(x, ord=2).item() < 1.05 for x in w)


def _ckpt(tmp_path: Path, name: str = "ok.pt", **changes: Any) -> Path:
    """A valid random mid checkpoint, with entries of its dict replaced (None deletes)."""
    path = random_policy_checkpoint(tmp_path / name, "mid", seed=0, hidden=(16,))
    d = torch.load(path, weights_only=True)
    for k, v in changes.items():
        if v is None:
            del d[k]
        else:
            d[k] = v(d[k]) if callable(v) else v
    torch.save(d, path)
    return path


class _Foo:
    pass


def _nan_weights(sd: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    sd = dict(sd)
    sd["mean.bias"] = torch.full_like(sd["mean.bias"], float("nan"))
    return sd


def _bad_files(tmp: Path) -> dict[str, tuple[Path, str]]:
    """case -> (file, text the one-line message must contain)."""
    (tmp / "text.pt").write_text("not a checkpoint\n")
    (tmp / "empty.pt").write_bytes(b"")
    torch.save({"x": _Foo()}, tmp / "object.pt")
    torch.save([1, 2, 3], tmp / "list.pt")
    high = random_policy_checkpoint(tmp / "high.pt", "high", seed=0, n_heights=4, hidden=(16,))
    layout = [list(r) for r in MID_OBS_LAYOUT]
    return {
        "missing": (tmp / "nope.pt", "no such checkpoint file"),
        "directory": (tmp, "not a regular file"),
        "text": (tmp / "text.pt", "not a torch checkpoint"),
        "empty": (tmp / "empty.pt", "empty file"),
        "object": (tmp / "object.pt", "other than tensors and plain types"),
        "list": (tmp / "list.pt", "holds a list"),
        "format": (_ckpt(tmp, "f.pt", format="sb3-policy"), "format is 'sb3-policy'"),
        "level": (high, "is a 'high' policy, expected a 'mid' policy"),
        "newer": (_ckpt(tmp, "v2.pt", version=FORMAT_VERSION + 1), "newer than this code reads"),
        "older": (_ckpt(tmp, "v0.pt", version=FORMAT_VERSION - 1), "older than this code reads"),
        "layout_field": (
            _ckpt(tmp, "l1.pt", obs_layout=[*layout[:5], ["omega_max", 1], layout[6]]),
            "field 5 is omega_max:1 in the checkpoint but omega_m:1 in the code",
        ),
        "layout_short": (
            _ckpt(tmp, "l2.pt", obs_layout=layout[:-1], obs_dim=34),
            "field 6 is nothing in the checkpoint but z:2 in the code",
        ),
        "layout_size": (_ckpt(tmp, "l3.pt", obs_layout=[["joint_pos", 12], *layout[1:]]), "joint_pos:12"),
        "obs_dim": (_ckpt(tmp, "d.pt", obs_dim=35), "obs_dim 35 differs"),
        "act_dim": (_ckpt(tmp, "a.pt", act_dim=6), "act_dim 6"),
        "missing_entry": (_ckpt(tmp, "m.pt", meta=None), "missing entries ['meta']"),
        "network": (_ckpt(tmp, "n.pt", network={"type": "Transformer"}), "network type 'Transformer' is unknown"),
        "weights": (
            _ckpt(tmp, "w.pt", state_dict=lambda sd: {k: v[:2] for k, v in sd.items()}),
            "network does not load",
        ),
        "nan_weights": (_ckpt(tmp, "nan.pt", state_dict=_nan_weights), "non-finite weights in mean.bias"),
        "obs_norm": (_ckpt(tmp, "o.pt", obs_norm={"mean": torch.zeros(3), "std": torch.ones(3)}), "obs_norm"),
    }


def test_every_checkpoint_error_is_one_clear_line(tmp_path: Path) -> None:
    for case, (path, needle) in _bad_files(tmp_path).items():
        with pytest.raises(CheckpointError) as info:
            load_policy(path, "mid")
        msg = str(info.value)
        assert "\n" not in msg and msg.startswith(f"{path}: "), (case, msg)
        assert needle in msg, (case, msg)


# -- policy IO ---------------------------------------------------------------------------------------


def _home_joint_pos_rad() -> np.ndarray:
    model = load_model()
    return np.asarray(model.key("home").qpos)[model_index(model).joint_qpos]


def _proprioception(tick: int, gyro: tuple[float, float, float] = (0.01, -0.02, 0.03)) -> Proprioception:
    """Proprioception of the robot standing in its home keyframe (unit quaternion, gravity on z)."""
    msg = Proprioception(
        joint_pos=_home_joint_pos_rad().tolist(),
        imu_quat=[1.0, 0.0, 0.0, 0.0],
        imu_gyro=list(gyro),
        imu_accel=[0.05, -0.03, 9.81],
        foot_contact=[True] * 6,
        foot_force=[0.0, 0.0, 2.5] * 6,
    )
    return stamp(msg, tick)


def _cpg_state(tick: int, morphology: np.ndarray = MORPH_DEFAULT, z_norm: float = 0.7) -> CpgState:
    msg = CpgState(
        morphology=list(morphology),
        omega_m=float(omega_max_from_z_norm(z_norm)),
        mu=[-0.5] * 6,
        omega=[-1.0] * 6,
        r=[1.75] * 6,
        r_dot=[0.0] * 6,
        theta=[0.0] * 6,
        alpha=[0.0, math.pi] * 3,
        phase=[0.0, math.pi] * 3,
    )
    return stamp(msg, tick)


def test_mid_observation_matches_the_in_process_layout() -> None:
    prop = _proprioception(12)
    cpg = Cpg(1, default_leg_geometry(), morphology=np.array([0.1, 0.03, 0.04, 0.07, 1.2]), z_norm=0.3)
    state = _cpg_state(11, cpg.morphology[0], 0.3)
    s_ref = obs.proprioception(
        np.array([prop.joint_pos]),
        np.array([prop.imu_quat]),
        np.array([prop.imu_gyro]),
        np.array([prop.imu_accel]),
        cpg,
    )[0]
    assert np.array_equal(proprio_vector(prop, state), s_ref)
    o = mid_observation(prop, state, (0.3, -0.4))
    assert o.dtype == np.float32 and o.shape == (MID_OBS_DIM,)
    assert np.array_equal(o, np.concatenate([s_ref, [0.3, -0.4]]).astype(np.float32))
    fresh = Cpg(1, default_leg_geometry())  # before any CpgState: what a fresh cpg holds
    s0 = proprio_vector(prop, None)
    assert np.array_equal(s0[obs.PROPRIO["morphology"]], fresh.morphology[0])
    assert np.array_equal(s0[obs.PROPRIO["omega_m"]], fresh.omega_m)
    wild = _proprioception(0, gyro=(80.0, 0.0, 0.0))
    assert mid_observation(wild, state, (2.0, 0.0))[obs.PROPRIO["imu_gyro"]][0] == 50.0  # clipped as in the env
    assert np.allclose(mid_observation(wild, state, (2.0, 0.0))[34:], [1.0, 0.0])  # z onto the unit disk


def test_action_to_cpg_command() -> None:
    a = np.linspace(-1.5, 1.5, 12)
    cmd = action_to_cpg_command(a)
    assert list(cmd.mu) == list(np.clip(a[:6], -1, 1)) and list(cmd.omega) == list(np.clip(a[6:], -1, 1))
    for bad in (np.full(12, np.nan), np.zeros(11)):
        with pytest.raises(ValueError):
            action_to_cpg_command(bad)


def test_decision_gate() -> None:
    gate = DecisionGate(12)
    assert [t for t in (5, 6, 12, 12, 13, 24, 30, 31) if gate.due(t)] == [12, 24]
    assert gate.due(37) and gate.late_decisions == 1  # tick 36 was never read: act on 37
    assert not gate.due(38) and gate.due(0)  # a lower tick: the sim restarted
    strict = DecisionGate(12, catch_up=False)
    assert [t for t in (11, 13, 24) if strict.due(t)] == [24]


def test_high_observation_and_commands() -> None:
    assert [n for n, _ in HIGH_OBS_LAYOUT] == [*(n for n, _ in MID_OBS_LAYOUT[:-1]), "heights", "target_heading"]
    terrain = PrivilegedTerrain(nx=2, ny=3, spacing_m=0.1, heights=[-0.05] * 6, target_heading=[0.2, -1.0])
    o = high_observation(_proprioception(120), None, terrain, 6)
    assert o.shape == (42,) and np.allclose(o[34:40], -0.05) and np.allclose(o[40:], [0.2, -1.0])
    with pytest.raises(ValueError, match="expects 9"):
        high_observation(_proprioception(120), None, terrain, 9)
    lateral, skill = command_messages([0.1, 2.0, 0, 0, -1], [0.9, 0.9])
    assert list(lateral.delta_m_p) == [0.1, 1.0, 0, 0, -1]
    assert math.hypot(*skill.z) == pytest.approx(1.0) and lateral.z_norm == pytest.approx(1.0)


def test_teleop_keys() -> None:
    t = Teleop(CommanderConfig(z=(0.5, 0.0)))
    assert split_keys("w\x1b[A\x1b[Da+") == ["w", "\x1b[A", "\x1b[D", "a", "+"]
    for k in split_keys("w\x1b[A\x1b[Da++"):
        assert t.key(k)
    assert t.z_norm == pytest.approx(0.7) and math.degrees(t.heading_rad) == pytest.approx(30.0)
    assert t.next_delta()[4] == 1.0 and t.next_delta()[4] == 1.0 and t.next_delta()[4] == 0.0
    t.key(" ")
    assert np.allclose(t.z, 0.0) and not t.key("q")


# -- services on the bus -----------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for(
    cond: Callable[[], Any], what: str, timeout_s: float = WAIT_S, every: Callable[[], None] | None = None
) -> Any:
    """Poll ``cond`` until it returns something truthy; fail with ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if every is not None:
            every()
        if out := cond():
            return out
        time.sleep(0.002)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


class Bus:
    """The test's hub node (it plays the sim and the cpg) and a heartbeat log of the service under test."""

    def __init__(self, service: str) -> None:
        port = _free_port()
        self.robot = f"t{os.getpid()}x{port}"
        self.hub_endpoint = f"tcp/127.0.0.1:{port}"
        self.node = Node("sim", BusConfig(robot=self.robot, hub=self.hub_endpoint, is_hub=True))
        self.service = service
        self._beats = self.node.session.declare_subscriber(
            topic_key("heartbeat", self.robot, service=service), zenoh.handlers.FifoChannel(1024)
        )
        self.beat: Heartbeat | None = None
        self.out = {t: self.node.output(t) for t in ("proprioception", "cpg_state", "skill", "clock")}
        self.out["privileged_terrain"] = self.node.output("privileged_terrain")

    def env(self) -> dict[str, str]:
        return {**os.environ, "CNS_ZENOH_HUB": self.hub_endpoint, "CNS_ROBOT": self.robot, "PYTHONPATH": str(REPO)}

    def poll_beats(self) -> Heartbeat | None:
        while (s := self._beats.try_recv()) is not None:
            hb = Heartbeat()
            hb.ParseFromString(s.payload.to_bytes())
            self.beat = hb
        return self.beat

    def counter(self, kind: str, topic: str) -> int:
        hb = self.poll_beats()
        return 0 if hb is None else int(getattr(hb, kind).get(topic, 0))

    def wait_counted(self, kind: str, topic: str, publish: Callable[[], None], what: str) -> None:
        """Publish until the service's heartbeat counts one more ``kind`` on ``topic`` (again after 1 s)."""
        before = self.counter(kind, topic)
        last = [-1.0]

        def again() -> None:
            if time.monotonic() - last[0] > 1.0:
                publish()
                last[0] = time.monotonic()

        wait_for(lambda: self.counter(kind, topic) > before, what, every=again)

    def wait_state(self, state: int, sim_tick: int) -> None:
        """Wait for a heartbeat with ``state``, meanwhile publishing Proprioception of ``sim_tick`` every
        50 ms (a tick of a period already decided), so that the service does not see the sim as absent."""
        last = [-1.0]

        def tick() -> None:
            if time.monotonic() - last[0] > 0.05:
                self.out["proprioception"].put(_proprioception(sim_tick), sim_tick)
                last[0] = time.monotonic()

        name = ServiceState.Name(state)
        wait_for(lambda: self.poll_beats() is not None and self.beat.state == state, name, every=tick)

    def put_raw(self, topic: str, payload: bytes) -> None:
        self.node.session.put(topic_key(topic, self.robot), payload)

    def close(self) -> None:
        self._beats.undeclare()
        self.node.close()


@contextmanager
def service(bus: Bus, *args: str) -> Iterator[subprocess.Popen[str]]:
    """A service subprocess on the test bus, killed (and waited for) on the way out."""
    proc = subprocess.Popen(
        [sys.executable, "-m", *args],
        env=bus.env(),
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for(
            lambda: proc.poll() is not None or (bus.poll_beats() is not None and bus.beat.pid == proc.pid),
            f"a heartbeat of {args}",
            timeout_s=30.0,
        )
        assert proc.poll() is None, proc.communicate()[1]
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=10)


@contextmanager
def beating(node: Node) -> Iterator[Node]:
    """A test node that stands in for a service: RUNNING heartbeats at 20 Hz from a thread; closed after."""
    done = threading.Event()
    node.set_state(ServiceState.SERVICE_STATE_RUNNING)

    def beat() -> None:
        while not done.wait(0.05):
            node.heartbeat(force=True)

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield node
    finally:
        done.set()
        thread.join()
        node.close()


def _stop(proc: subprocess.Popen[str]) -> tuple[int, str]:
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10)
    return proc.returncode, err


@pytest.fixture
def mid_bus() -> Iterator[Bus]:
    bus = Bus("mid")
    try:
        yield bus
    finally:
        bus.close()


def _next(inp: Input, tick: int, what: str) -> Any:
    """The next message on ``inp``; it must carry ``tick``."""
    msg = wait_for(inp.poll, what)
    assert msg.header.sim_tick == tick, f"{what}: got tick {msg.header.sim_tick}, expected {tick}"
    return msg


def test_mid_service(tmp_path: Path, mid_bus: Bus) -> None:
    bus = mid_bus
    ckpt = random_policy_checkpoint(tmp_path / "mid.pt", "mid", seed=3)
    policy = load_policy(ckpt, "mid")
    commands = bus.node.input("cpg_command")
    state = _cpg_state(11, np.array([0.08, 0.04, 0.035, 0.06, 1.25]), z_norm=0.6)

    def action(tick: int, z: tuple[float, float]) -> np.ndarray:
        return policy(mid_observation(_proprioception(tick), state, z))

    def decide(tick: int, z: tuple[float, float]) -> None:
        bus.out["proprioception"].put(_proprioception(tick), tick)
        cmd = _next(commands, tick, f"the CpgCommand of tick {tick}")
        assert np.array_equal(np.array([*cmd.mu, *cmd.omega]), action(tick, z)), f"tick {tick}"

    args = ("--checkpoint", str(ckpt), "--z", "0.3", "0.4", "--skill-wait-s", "10")
    with service(bus, "services.mid", *args) as proc:
        bus.wait_counted("received", "cpg_state", lambda: bus.out["cpg_state"].put(state, 11), "the CpgState")
        decide(12, (0.3, 0.4))  # before any Skill: the --z default
        bus.out["proprioception"].put(_proprioception(13), 13)  # not a decision tick: no command ...
        decide(24, (0.3, 0.4))  # ... the next one is stamped 24

        with beating(Node("high", BusConfig(robot=bus.robot, hub=bus.hub_endpoint))) as high:
            skill_out = high.output("skill")
            z1 = (-0.6, 0.2)
            bus.wait_counted("received", "skill", lambda: skill_out.put(Skill(z=z1), 24), "the Skill")
            bus.wait_state(ServiceState.SERVICE_STATE_RUNNING, sim_tick=25)  # 25: no decision tick
            decide(36, z1)

            # malformed inputs are dropped and counted; the service keeps answering
            garbage = {
                "proprioception": [
                    b"\xff\xfe\x00 not protobuf",
                    Proprioception(joint_pos=[0.0] * 17, imu_quat=[1, 0, 0, 0]).SerializeToString(),
                    _proprioception(37, gyro=(math.nan, 0.0, 0.0)).SerializeToString(),
                ],
                "cpg_state": [_cpg_state(38, np.array([0.5, 0.04, 0.035, 0.06, 1.25])).SerializeToString()],
                "skill": [stamp(Skill(z=[0.9, 0.9]), 39).SerializeToString(), b"\x12\x01"],
            }
            for topic, payloads in garbage.items():
                for p in payloads:
                    bus.wait_counted("dropped", topic, lambda t=topic, p=p: bus.put_raw(t, p), f"a drop on {topic}")
            decide(48, z1)

            # lockstep: on a high-level tick the decision waits for that tick's Skill
            z2 = (0.1, -0.7)
            bus.out["clock"].put(Clock(sim_time_s=0.6, mode=ClockMode.CLOCK_MODE_LOCKSTEP, dt_s=0.005), 120)
            wait_for(lambda: bus.counter("received", "clock") >= 1, "the Clock")
            seen = bus.counter("received", "proprioception")
            bus.out["clock"].put(Clock(sim_time_s=0.6, mode=ClockMode.CLOCK_MODE_LOCKSTEP, dt_s=0.005), 120)
            bus.out["proprioception"].put(_proprioception(120), 120)
            wait_for(lambda: bus.counter("received", "proprioception") > seen, "the Proprioception of tick 120")
            assert commands.poll() is None  # still waiting for the Skill
            skill_out.put(Skill(z=z2), 120)
            cmd = _next(commands, 120, "the CpgCommand of tick 120")
            assert np.array_equal(np.array([*cmd.mu, *cmd.omega]), action(120, z2))

        # high lost: DEGRADED, the last z is kept
        bus.wait_state(ServiceState.SERVICE_STATE_DEGRADED, sim_tick=121)
        decide(132, z2)
        assert proc.poll() is None
        rc, err = _stop(proc)
        assert rc == 0, err
        assert bus.beat is not None and bus.beat.dropped["proprioception"] >= 3


def test_mid_refuses_a_missing_or_incompatible_checkpoint(tmp_path: Path) -> None:
    high = random_policy_checkpoint(tmp_path / "high.pt", "high", seed=0, n_heights=4, hidden=(16,))
    cases = {tmp_path / "missing.pt": "no such checkpoint file", high: "expected a 'mid' policy"}
    env = {**os.environ, "CNS_ZENOH_HUB": f"tcp/127.0.0.1:{_free_port()}", "PYTHONPATH": str(REPO)}
    procs = {
        p: subprocess.Popen(
            [sys.executable, "-m", "services.mid", "--checkpoint", str(p)],
            env=env,
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for p in cases
    }
    for path, proc in procs.items():
        try:
            _, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 2
        assert len(err.strip().splitlines()) == 1 and str(path) in err and cases[path] in err, err


def test_high_commander_publishes_the_command() -> None:
    bus = Bus("high")
    try:
        lateral_in, skill_in = bus.node.input("lateral_command"), bus.node.input("skill")
        args = ("services.high", "--commander", "--z", "0.8", "0.0", "--delta-m", "0", "0", "0", "0", "0.5")
        with service(bus, *args) as proc:
            for tick in (120, 121, 240):  # 121 is no decision tick
                bus.out["proprioception"].put(_proprioception(tick), tick)
                if tick % 120:
                    continue
                lateral = _next(lateral_in, tick, f"the LateralCommand of tick {tick}")
                skill = _next(skill_in, tick, f"the Skill of tick {tick}")
                assert list(skill.z) == [0.8, 0.0]
                assert list(lateral.delta_m_p) == [0, 0, 0, 0, 0.5] and lateral.z_norm == pytest.approx(0.8)
                assert not lateral.HasField("omega_m")
            rc, err = _stop(proc)
            assert rc == 0, err
    finally:
        bus.close()


def test_high_policy_decides_and_holds_without_terrain(tmp_path: Path) -> None:
    bus = Bus("high")
    try:
        ckpt = random_policy_checkpoint(tmp_path / "high.pt", "high", seed=5, n_heights=6)
        policy = load_policy(ckpt, "high")
        lateral_in, skill_in = bus.node.input("lateral_command"), bus.node.input("skill")
        terrain = PrivilegedTerrain(nx=2, ny=3, spacing_m=0.1, heights=[-0.05, -0.04, -0.06, -0.05, -0.03, -0.05])
        terrain.target_heading.extend([0.3, -1.2])
        with service(bus, "services.high", "--checkpoint", str(ckpt)) as proc:
            bus.out["privileged_terrain"].put(terrain, 120)
            bus.out["proprioception"].put(_proprioception(120), 120)
            lateral = _next(lateral_in, 120, "the LateralCommand of tick 120")
            skill = _next(skill_in, 120, "the Skill of tick 120")
            a = policy(high_observation(_proprioception(120), None, terrain, 6))
            expected_lateral, expected_skill = command_messages(a[:N_MORPH], a[N_MORPH:])
            assert list(lateral.delta_m_p) == list(expected_lateral.delta_m_p)
            assert list(skill.z) == list(expected_skill.z) and lateral.z_norm == expected_lateral.z_norm
            bus.out["proprioception"].put(_proprioception(240), 240)  # no terrain of tick 240: hold
            held = _next(lateral_in, 240, "the held LateralCommand")
            assert list(held.delta_m_p) == [0.0] * N_MORPH and held.z_norm == lateral.z_norm
            assert list(_next(skill_in, 240, "the held Skill").z) == list(skill.z)
            bus.wait_state(ServiceState.SERVICE_STATE_DEGRADED, sim_tick=241)
            rc, err = _stop(proc)
            assert rc == 0, err
    finally:
        bus.close()


def test_recorded_command_drops_the_program_folder() -> None:
    from services.learning.checkpoint import invocation

    argv = ["some/where/.venv/bin/cns", "train", "high", "--name", "a b"]
    assert invocation(argv) == "cns train high --name 'a b'"
