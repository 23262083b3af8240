"""Fig. 5 plumbing: a broken leg in the task environment (training and evaluation) and relearning that starts from
a trained teacher (``HighSacConfig.init_from``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from services.high.env import HighEnvConfig, HighTaskEnv
from services.high.policy_io import HIGH_SPEC
from services.high.teacher import HighSacConfig, TeacherTrainer
from services.learning.checkpoint import CheckpointError, load_policy
from services.mid.policy_io import MID_SPEC

pytestmark = pytest.mark.maths

ROOT = Path(__file__).resolve().parents[1]
GAP_TEACHER = ROOT / "checkpoints/high/gap/policy.pt"


@pytest.fixture(scope="module")
def mid():
    return load_policy(ROOT / "checkpoints/mid/policy.pt", MID_SPEC)


def test_a_broken_leg_stays_broken_over_resets_and_holds_its_joints(mid) -> None:
    cfg = HighEnvConfig(n_robots=2, tasks=("gap",), seed=1, nthread=1, broken_legs=("LM",))
    with HighTaskEnv(mid, cfg, level=5) as env:
        assert env.rt.damage.broken[:, 1].all() and env.rt.damage.broken.sum() == 2  # LM on both robots
        env.reset()
        assert env.rt.damage.broken[:, 1].all()
        for _ in range(3):
            env.step(np.zeros((2, env.act_dim)))
        q = env.rt.qpos()[:, env.rt.index.joint_qpos].reshape(2, 6, 3)
        np.testing.assert_allclose(q[:, 1], env.rt.damage.fixed_rad[:, 1], atol=0.05)  # held folded


def test_an_unknown_leg_is_one_line() -> None:
    with pytest.raises(ValueError) as e:
        HighEnvConfig(broken_legs=("XX",))
    assert "\n" not in str(e.value) and "XX" in str(e.value)


def test_relearning_starts_from_the_teachers_actor_and_normalisation(mid) -> None:
    tr = TeacherTrainer(
        HighSacConfig(task="gap", n_robots=2, nthread=1, broken_legs=("LF",), init_from=str(GAP_TEACHER)), mid
    )
    try:
        teacher = load_policy(GAP_TEACHER, HIGH_SPEC)
        for k, v in teacher.actor.state_dict().items():
            assert torch.equal(tr.sac.actor.state_dict()[k], v), k
        assert tr.normalise.fitted and teacher.obs_norm is not None
        np.testing.assert_array_equal(tr.normalise.mean.numpy(), teacher.obs_norm.mean.astype(np.float32))
        assert tr.env.rt.damage.broken[:, 0].all()
    finally:
        tr.env.close()


def test_relearning_from_a_mid_checkpoint_is_refused_in_one_line(mid) -> None:
    with pytest.raises(CheckpointError) as e:
        TeacherTrainer(
            HighSacConfig(task="gap", n_robots=2, nthread=1, init_from=str(ROOT / "checkpoints/mid/policy.pt")), mid
        )
    assert "\n" not in str(e.value)
