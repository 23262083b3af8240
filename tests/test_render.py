"""``cns render``: a real recording of the stack rendered to an mp4 (frames, size, the depth inset), the world
rebuilt from the recording's metadata, and bad input as one line with exit code 2."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
from mcap.writer import CompressionType, Writer

from schemas.body_state_pb2 import BodyState
from schemas.clock_pb2 import Clock
from schemas.header_pb2 import Header
from schemas.topics import key as topic_key
from schemas.topics import load_topics
from services.constants import CPG_DT_S, WORLD_METADATA
from services.recorder.record import McapSink
from services.tools.render import INSET_FRACTION, INSET_MARGIN_PX, depth_inset, read_run
from services.tools.video import frame_stride_ticks
from tests.stack import ROOT, Stack, wait_for

WORLD = {"CNS_TASK": "gap", "CNS_TASK_LEVEL": "5", "CNS_TASK_SEED": "3"}


def cns(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "services.cli", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})},
        timeout=300,
    )


def frames_of(mp4: Path) -> list[np.ndarray]:
    with imageio.get_reader(mp4) as r:
        return [np.asarray(f) for f in r]


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3 s or more of sim, cpg and camera on gap level 5 (seed 3), recorded by the recorder service: body
    states, joint angles and depth images of a real walk, and the world in the recording's metadata."""
    out = tmp_path_factory.mktemp("render") / "run.mcap"
    with Stack() as s:
        s.start("sim", env=WORLD)  # the hub: the others connect to it
        s.start("recorder", str(out), env=WORLD)
        s.start("cpg")
        s.start("camera", "--noise", "student", env=WORLD)
        for name in ("sim", "recorder", "cpg", "camera"):
            s.wait_alive(name, 90)
        depth = s.probe.input("depth")

        def tick() -> int | None:
            depth.poll()
            return None if depth.latest is None else int(depth.latest.header.sim_tick) + 1

        start = wait_for(tick, 60, "a depth image") - 1  # everything is recorded from here on

        def recorded_3_s() -> bool:
            t = tick()
            return t is not None and t - 1 >= start + round(3.0 / CPG_DT_S)

        wait_for(recorded_3_s, 120, "3 s of sim time recorded with depth images")
        s.signal("recorder", signal.SIGINT)
        assert s.procs["recorder"].wait(30) == 0
    return out


@pytest.mark.stack
def test_render_a_real_recording_frames_size_and_depth_inset(recording: Path, tmp_path: Path) -> None:
    run = read_run(recording)
    assert run.world == WORLD  # the recorder kept the world the sim was told
    assert len(run.depth.ticks) >= 5 and run.duration_s >= 2.0
    mp4 = tmp_path / "run.mp4"
    size = ("--width", "160", "--height", "128")
    p = cns("render", str(recording), "--out", str(mp4), "--fps", "10", *size, "--end", "2")
    assert p.returncode == 0, p.stderr
    stride = frame_stride_ticks(10.0)
    n = len(range(int(run.pose.ticks[0]), int(run.pose.ticks[0]) + round(2.0 / CPG_DT_S) + 1, stride))
    assert f"{n} frames 160x128 at 10 fps" in p.stdout and "gap, level 5, seed 3" in p.stdout, p.stdout
    frames = frames_of(mp4)
    assert len(frames) == n
    assert frames[0].shape == (128, 160, 3)
    # the inset of the last frame is the camera's depth image of that tick: colour map of a depth image with
    # near ground and far background, not a uniform patch
    last_tick = int(run.pose.ticks[0]) + (n - 1) * stride
    image = run.depth.at(last_tick)
    assert image is not None and float(image.max() - image.min()) > 0.5  # [m]
    h = max(16, round(INSET_FRACTION * 128))
    expected = depth_inset(image, h).astype(float)
    w = expected.shape[1]
    got = frames[-1][INSET_MARGIN_PX : INSET_MARGIN_PX + h, 160 - w - INSET_MARGIN_PX : 160 - INSET_MARGIN_PX]
    inner = (slice(2, -2), slice(2, -2))  # inside the white frame
    assert expected[inner].std() > 20.0
    assert np.abs(got[inner].astype(float) - expected[inner]).mean() < 25.0  # lossy codec, same picture


@pytest.mark.stack
def test_start_and_end_cut_the_video(recording: Path, tmp_path: Path) -> None:
    mp4 = tmp_path / "cut.mp4"
    p = cns(
        "render",
        str(recording),
        "--out",
        str(mp4),
        "--fps",
        "5",
        "--width",
        "64",
        "--height",
        "48",
        "--start",
        "1",
        "--end",
        "2",
        "--quiet",
    )
    assert p.returncode == 0, p.stderr
    assert len(frames_of(mp4)) == 6  # t = 1.0, 1.2, ..., 2.0 s
    assert p.stderr == ""  # --quiet: no progress


def _synthetic(path: Path, body_states: bool, world: dict[str, str] | None = None) -> None:
    """An MCAP written by the recorder's own sink: a torso walking along x (and a clock), no camera."""
    table = load_topics()
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="test")
        if world is not None:
            w.add_metadata(WORLD_METADATA, world)
        sink = McapSink(w)
        for t in range(0, 200, 4):
            h = Header(sim_tick=t)
            sink.write(topic_key("clock", "phage"), table["clock"], Clock(header=h).SerializeToString(), t)
            if body_states:
                b = BodyState(header=h, position=[0.002 * t, 0.0, 0.06], orientation=[1.0, 0.0, 0.0, 0.0])
                sink.write(topic_key("body_state", "phage"), table["body_state"], b.SerializeToString(), t)
        w.finish()


@pytest.mark.maths
def test_bad_input_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from services.tools.render import main

    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(b"\x89MCAP0\r\n" + os.urandom(300))
    no_body = tmp_path / "clock_only.mcap"
    _synthetic(no_body, body_states=False)
    no_joints = tmp_path / "no_joints.mcap"
    _synthetic(no_joints, body_states=True, world=WORLD)
    cases = [
        ([str(tmp_path / "missing.mcap")], "missing.mcap: no such recording file"),
        ([str(corrupt)], "corrupt.mcap: not a readable MCAP recording"),
        ([str(no_body)], "clock_only.mcap: no body_state messages"),
        ([str(no_joints)], "no_joints.mcap: no proprioception of robot 'phage'"),
        ([str(no_joints), "--width", "100"], "must be a multiple of 8"),
        ([str(no_joints), "--start", "-1"], "must be >= 0 s"),
    ]
    for args, needle in cases:
        assert main(["render", *args, "--out", str(tmp_path / "x.mp4")]) == 2, args
        err = capsys.readouterr().err
        assert needle in err.strip().splitlines()[-1], (args, err)
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.stack
def test_egl_failing_falls_back_to_osmesa(recording: Path, tmp_path: Path) -> None:
    """EGL made to fail (a device id that is not a number): the render runs again with OSMesa; where OSMesa is
    installed it writes the video, where not both failures end in one error line, exit code 2, no file."""
    mp4 = tmp_path / "fallback.mp4"
    args = ("render", str(recording), "--out", str(mp4), "--fps", "5", "--width", "64", "--height", "48", "--end", "1")
    p = cns(*args, env={"MUJOCO_GL": "egl", "MUJOCO_EGL_DEVICE_ID": "not-a-number"})
    assert "no offscreen GL with MUJOCO_GL=egl" in p.stderr and "trying MUJOCO_GL=osmesa" in p.stderr, p.stderr
    if p.returncode == 0:
        assert len(frames_of(mp4)) == 6
    else:
        assert p.returncode == 2
        assert p.stderr.strip().splitlines()[-1].startswith("cns render: error: no offscreen GL with MUJOCO_GL=osmesa")
        assert not mp4.exists()


@pytest.mark.maths
def test_depth_inset_near_bright_far_dark_and_size() -> None:
    d = np.tile(np.linspace(0.3, 3.0, 64, dtype=np.float32)[:, None], (1, 48))  # near at the top row
    rgb = depth_inset(d, 128)
    assert rgb.shape == (128, 96, 3) and rgb.dtype == np.uint8
    near, far = rgb[4:10, 4:-4].astype(float).mean(), rgb[-10:-4, 4:-4].astype(float).mean()
    assert near > far + 100
    d[0, 0] = np.nan
    assert depth_inset(d, 128)[1, 1].tolist() == [0, 0, 0]  # a non-finite pixel is black


@pytest.mark.maths
def test_ticks_continue_across_a_sim_restart(tmp_path: Path) -> None:
    from services.tools.render import _continued

    assert _continued([0, 0, 1, 2, 3, 0, 1, 2]).tolist() == [0, 0, 1, 2, 3, 4, 5, 6]
    assert _continued([5, 6, 7]).tolist() == [5, 6, 7]
