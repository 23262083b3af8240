"""The four shipped teachers in checkpoints/high/ are what their folders and cards say they are."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from services.high.policy_io import HIGH_SPEC
from services.learning.checkpoint import load_policy

pytestmark = pytest.mark.maths

ROOT = Path(__file__).resolve().parents[1]
HIGH = ROOT / "checkpoints" / "high"
MID = ROOT / "checkpoints" / "mid" / "policy.pt"


@pytest.mark.parametrize("task", ["stairs", "gap", "alley", "slope"])
def test_shipped_teacher_matches_its_folder_card_and_mid_policy(task: str) -> None:
    folder = HIGH / task
    policy = load_policy(folder / "policy.pt", HIGH_SPEC)  # CheckpointError if it cannot serve the high level
    meta = policy.meta
    assert meta["task"] == task
    # a teacher is only valid on the exact mid policy it was trained on: the one shipped beside it
    assert meta["mid_sha256"] == hashlib.sha256(MID.read_bytes()).hexdigest()
    config = json.loads((folder / "config.json").read_text())
    assert config["teacher"]["task"] == task and config["name"] in meta["notes"]
    card = (folder / "MODEL_CARD.md").read_text()
    assert f"`{config['name']}`" in card.splitlines()[0]  # the card's title names the run
    assert meta["command"] in card  # and gives its exact command
    assert (folder / "log.csv").stat().st_size > 0 and (folder / "curves.png").stat().st_size > 0
