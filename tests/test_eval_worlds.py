"""``cns eval worlds`` (Fig. 6) as users run it: every world in the JSON, a user height map as one more world, the
numbers bounded as their definitions say, and bad input refused in one line. The shipped student drives; a short
episode keeps it cheap (the figures' numbers come from the default protocol, docs/results.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.test_cli import cns

pytestmark = pytest.mark.service


def test_eval_worlds_reports_every_world_and_a_user_map(tmp_path: Path) -> None:
    bumps = tmp_path / "bumps.npy"
    np.save(bumps, 0.2 * np.abs(np.sin(np.linspace(0.0, 12.0, 60)))[None, :].repeat(40, axis=0))  # 0.02 m bumps
    out = cns("eval", "worlds", "--json", "--robots", "2", "--seconds", "3", "--course-seconds", "4",
              "--terrain", str(bumps), "--out", str(tmp_path / "ev"))  # fmt: skip
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert list(r["worlds"]) == ["rough", "curb", "cave", "bridge", "course", "course-broken", "bumps.npy"]
    assert r["worlds"]["course-broken"]["broken_legs"] == ["LM"] and r["worlds"]["course"]["broken_legs"] == []
    assert [w["seconds"] for w in r["worlds"].values()] == [3, 3, 3, 3, 4, 4, 3]  # the course is four obstacles long
    for w in r["worlds"].values():
        assert 0.0 <= w["success_mean"] <= 1.0 and 0.0 <= w["fall_rate"] <= 1.0
        assert -1.0 < w["progress_mean"] < 1.0
    assert r["policy_kind"] == "student" and Path(r["png"]).is_file() and Path(r["json"]).is_file()


def test_eval_worlds_refuses_a_missing_map_and_an_unknown_world(tmp_path: Path) -> None:
    out = cns("eval", "worlds", "--terrain", str(tmp_path / "nope.png"))
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "no such height map" in out.stderr
    out = cns("eval", "worlds", "--worlds", "moon")
    assert out.returncode == 2 and "invalid choice" in out.stderr
