"""``cns train student`` (DAgger, eq. (19)–(20)) end to end on a tiny budget: it collects camera images labelled by
the shipped teachers, learns, writes a student checkpoint that loads, and resumes. A plumbing test: the few
updates here train nothing."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from services.high.student import StudentPilot, load_student

TINY = [
    "--robots", "8", "--total-decisions", "160", "--teacher-decisions", "80", "--learning-starts", "40",
    "--updates-per-step", "1", "--batch-size", "16", "--log-every", "80", "--buffer", "500", "--no-progress",
    "--pretrain-decisions", "0", "--pretrain-updates", "0",
]  # fmt: skip


def _train(tmp_path: Path, *extra: str) -> dict:
    cmd = [sys.executable, "-m", "services.cli", "train", "student", "--name", "t", "--runs-dir", str(tmp_path)]
    out = subprocess.run([*cmd, *TINY, *extra, "--json"], capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.service  # cns train student as a subprocess
def test_train_save_load_resume(tmp_path: Path) -> None:
    # the memory's path through collect, the dataset and learn; the channels-last network through training and resume
    first = _train(tmp_path, "--heading-memory", "--channels-last")
    assert first["decisions"] >= 160 and first["updates"] > 0
    run = tmp_path / "t"
    rows = list(csv.DictReader((run / "log.csv").open()))
    assert len(rows) == 2 and float(rows[-1]["beta"]) == 0.0 and np.isfinite(float(rows[-1]["loss"]))
    net, meta = load_student(run / "policy.pt")
    assert meta["decisions"] == first["decisions"] and set(meta["teachers"]) == {"stairs", "gap", "alley", "slope"}
    assert net.cfg.heading_memory
    assert all(p.is_contiguous() for p in net.parameters())  # a checkpoint loads in the default layout
    a, d = StudentPilot(net, 2)(np.full((2, 64, 64), 1.0, np.float32), np.zeros((2, 34), np.float32))
    assert a.shape == (2, 7) and np.all(np.abs(a) <= 1.0) and d.shape == (2, 2)
    resumed = _train(tmp_path, "--resume", "--total-decisions", "240")
    assert resumed["decisions"] >= 240 and resumed["updates"] > first["updates"]
    assert len(list(csv.DictReader((run / "log.csv").open()))) == 3


@pytest.mark.maths
def test_a_teacher_checkpoint_is_not_a_student(tmp_path: Path) -> None:
    from services.learning.checkpoint import CheckpointError

    with pytest.raises(CheckpointError, match="expected a 'student' policy"):
        load_student("checkpoints/high/gap/policy.pt")


@pytest.mark.maths
def test_late_levels_replace_the_levels_after_their_decisions() -> None:
    from types import SimpleNamespace

    from services.high.train_student import StudentAlgoConfig, StudentTrainer, TrainStudentConfig

    cfg = TrainStudentConfig(student=StudentAlgoConfig(levels=(5,), late_levels=(1, 2), late_after_decisions=100))
    tr = SimpleNamespace(cfg=cfg, decisions=99, rng=np.random.default_rng(0))
    assert set(StudentTrainer.draw_levels(tr, 200).tolist()) == {5}  # type: ignore[arg-type]
    tr.decisions = 100
    assert set(StudentTrainer.draw_levels(tr, 200).tolist()) == {1, 2}  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="late levels"):
        StudentAlgoConfig(late_levels=(6,))


@pytest.mark.maths
def test_the_dataset_is_a_fifo_with_or_without_images() -> None:
    from services.high.train_student import Dataset

    for hw in ((2, 3), None):
        ds = Dataset(5, hw, n_heights=4)
        for start in (0, 3, 6):  # 3 + 3 + 3 samples into 5 slots: the oldest 4 are overwritten
            n = np.arange(start, start + 3, dtype=np.float32)
            depth = None if hw is None else np.repeat(n, 6).reshape(3, 2, 3)
            ds.add(depth, np.repeat(n, 34).reshape(3, 34), np.zeros((3, 4)), np.zeros((3, 2)), np.zeros((3, 7)))
        assert ds.size == 5 and ds.next == 4
        assert sorted(ds.s[:, 0].tolist()) == [4.0, 5.0, 6.0, 7.0, 8.0]
        if hw is not None:
            assert np.array_equal(ds.depth[:, 0, 0].astype(np.float32), ds.s[:, 0])
        assert set(ds.state_dict()) == {"size", "next", *ds.keys}


@pytest.mark.service  # cns train student as a subprocess
def test_the_pretraining_fits_the_action_head_once_and_a_resume_skips_it(tmp_path: Path) -> None:
    pre = ["--pretrain-decisions", "48", "--pretrain-updates", "30", "--actor-batch-size", "32"]  # after TINY's 0s
    first = _train(tmp_path, *pre)
    _, meta = load_student(tmp_path / "t" / "policy.pt")
    facts = meta["pretrain"]
    assert facts["decisions"] >= 48 and facts["updates"] == 30 and np.isfinite(facts["loss_action_true_last_1000"])
    resumed = subprocess.run(
        [sys.executable, "-m", "services.cli", "train", "student", "--name", "t", "--runs-dir", str(tmp_path),
         *TINY, *pre, "--resume", "--total-decisions", "240"],
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "pretraining:" not in resumed.stderr and load_student(tmp_path / "t" / "policy.pt")[1]["pretrain"] == facts
    assert first["decisions"] >= 160
    with pytest.raises(ValueError, match="pretrain_decisions and pretrain_updates >= 0"):
        from services.high.train_student import StudentAlgoConfig

        StudentAlgoConfig(pretrain_updates=-1)
