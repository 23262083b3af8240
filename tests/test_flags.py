"""Flags generated from config dataclasses (services/flags.py) and the run folder's format check."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import torch

from services.flags import Flag, add_flags, apply_flags, field_docs, first_sentence, require
from services.learning.run_dir import StateFormat, load_state

pytestmark = pytest.mark.maths


@dataclass(frozen=True)
class Inner:
    hidden: tuple[int, ...] = (8, 8)
    """hidden widths. Measured history that the help leaves out"""
    actor_lr: float = 1e-3
    """actor learning rate"""
    critic_lr: float = 1e-3
    """critic learning rate"""
    tuned: bool = True
    """tune it"""


@dataclass(frozen=True)
class Outer:
    robots: int = 4
    """robots stepped together, eq. (8) style"""
    task: str = "gap"
    """the task"""
    keep: bool = False
    """keep the top level"""
    tasks: tuple[str, ...] = ("gap",)
    """tasks to test"""
    inner: Inner = field(default_factory=Inner)
    """the algorithm"""

    def __post_init__(self) -> None:
        require(self, at_least_one=("robots",))


FLAGS = (
    Flag("robots"),
    Flag("task", choices=("gap", "slope")),
    Flag("keep"),
    Flag("tasks", choices=("gap", "slope"), unique=True),
    Flag("inner.hidden"),
    Flag("inner.actor_lr", "--lr", also=("inner.critic_lr",)),
    Flag("inner.tuned", "--fixed", negate=True),
)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(exit_on_error=False)
    add_flags(p, Outer(), FLAGS)
    return p


def test_flags_take_type_help_and_choices_from_the_fields() -> None:
    assert field_docs(Inner)["hidden"].startswith("hidden widths. Measured")
    assert first_sentence(field_docs(Inner)["hidden"]) == "hidden widths"
    assert first_sentence("w_z of eq. (7) [s²/m²]") == "w_z of eq. (7) [s²/m²]"
    text = _parser().format_help()
    assert "robots stepped together, eq. (8) style (default 4)" in text and "Measured" not in text
    argv = "--robots 8 --task slope --keep --tasks slope gap slope --hidden 4 2 --lr 0.5 --fixed"
    args = _parser().parse_args(argv.split())
    cfg = apply_flags(Outer(), args, FLAGS)
    assert cfg.robots == 8 and cfg.task == "slope" and cfg.keep and cfg.tasks == ("slope", "gap")
    assert cfg.inner == Inner(hidden=(4, 2), actor_lr=0.5, critic_lr=0.5, tuned=False)
    with pytest.raises(argparse.ArgumentError, match="invalid choice"):
        _parser().parse_args(["--task", "lava"])
    with pytest.raises(ValueError, match="robots must be >= 1"):
        apply_flags(Outer(), _parser().parse_args(["--robots", "0"]), FLAGS)


def test_a_flag_not_given_keeps_the_value_of_the_config_it_is_applied_to() -> None:
    stored = Outer(robots=16, inner=Inner(hidden=(32,), tuned=False))  # e.g. a run's own config with --resume
    cfg = apply_flags(stored, _parser().parse_args(["--task", "slope"]), FLAGS)
    assert cfg == Outer(robots=16, task="slope", inner=Inner(hidden=(32,), tuned=False))


def test_a_train_state_of_another_format_or_version_is_one_line(tmp_path: Path) -> None:
    torch.save({"format": "cns-mid-train-state", "version": 1}, tmp_path / "train_state.pt")
    assert load_state(tmp_path, StateFormat("cns-mid-train-state", 1))["version"] == 1
    with pytest.raises(ValueError, match="a cns-mid-train-state train state, not a cns-high-train-state one"):
        load_state(tmp_path, StateFormat("cns-high-train-state", 1))
    with pytest.raises(ValueError, match="version 1, this cns reads version 2"):
        load_state(tmp_path, StateFormat("cns-mid-train-state", 2))
    with pytest.raises(FileNotFoundError, match="no train state"):
        load_state(tmp_path / "nope", StateFormat("cns-mid-train-state", 1))
