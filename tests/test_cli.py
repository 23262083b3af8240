"""The ``cns`` command line, run as users run it (a subprocess of the installed entry point)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.service

WALK_KEYS = {
    "distance_m",
    "forward_m",
    "lateral_m",
    "heading_change_deg",
    "fell",
    "mean_speed_m_s",
    "sim_seconds",
    "wall_seconds",
}


def cns(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(
        [sys.executable, "-m", "services.cli", *args], capture_output=True, text=True, timeout=timeout, env=env
    )


def test_walk_json() -> None:
    out = cns("walk", "--seconds", "3", "--json")
    assert out.returncode == 0, out.stderr
    m = json.loads(out.stdout)
    assert set(m) == WALK_KEYS
    assert m["forward_m"] > 0.3 and m["fell"] is False
    assert m["sim_seconds"] >= 3.0


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["walk", "--l", "0.5"], "outside Table 1"),
        (["walk", "--z-norm", "2"], "must be in [0, 1]"),
        (["walk", "--robots", "0"], "must be >= 1"),
        (["walk", "--seconds", "abc"], "invalid"),
        (["walk", "--task", "gap", "--level", "9"], "invalid choice"),
        (["walk", "--terrain", "missing.png"], "missing.png"),
        (["fly"], "invalid choice"),
    ],
)
def test_bad_arguments_give_one_readable_line(args: list[str], needle: str) -> None:
    out = cns(*args)
    assert out.returncode == 2
    assert needle in out.stderr
    assert "Traceback" not in out.stderr


def test_gait_plot_and_video(tmp_path: Path) -> None:
    png, mp4 = tmp_path / "gait.png", tmp_path / "walk.mp4"
    out = cns("walk", "--seconds", "1", "--json", "--gait-plot", str(png), "--video", str(mp4))
    assert out.returncode == 0, out.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert mp4.stat().st_size > 10_000
    import imageio.v2 as imageio

    with imageio.get_reader(mp4) as reader:
        frames = [f for _, f in zip(range(5), reader, strict=False)]
    assert len(frames) == 5 and frames[0].std() > 5  # a real picture, not a blank frame


def test_bench_physics_reports_both_layouts() -> None:
    out = cns("bench", "physics", "--json", "--seconds", "0.2")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    for key in ("runtime_steps_s", "rollout_steps_s"):
        assert set(r[key]) == {"1", "64"} and all(v > 0 for v in r[key].values())
    assert r["ratio_64"] == pytest.approx(r["runtime_steps_s"]["64"] / r["rollout_steps_s"]["64"], rel=1e-2)


@pytest.mark.parametrize("task", ["slope", "stairs", "gap", "alley"])
def test_walk_crosses_every_level_1_task_with_the_cpg_alone(task: str) -> None:
    out = cns("walk", "--task", task, "--level", "1", "--seconds", "60", "--json")
    assert out.returncode == 0, out.stderr
    m = json.loads(out.stdout)
    assert m["success"] is True and m["fell"] is False
    assert 0 < m["time_to_goal_s"] <= 60


def test_walk_into_the_level_5_gap_fails() -> None:
    m = json.loads(cns("walk", "--task", "gap", "--level", "5", "--seconds", "60", "--json").stdout)
    assert m["success"] is False and m["time_to_goal_s"] is None


def test_walk_refuses_two_worlds() -> None:
    out = cns("walk", "--task", "gap", "--env", "rough")
    assert out.returncode == 2 and "choose one of" in out.stderr
