"""The high-level teacher's trainer (SAC with a step-conditioned critic, Methods §3.4): a tiny real training on
HighTaskEnv with a randomly initialised mid policy, its checkpoint, resume, the CLI's errors, the bootstrap rule."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from services import cli
from services.high import __main__ as high_main
from services.high import train as high_train
from services.high.policy_io import HIGH_ACT_DIM, HIGH_SPEC, high_obs_dim
from services.high.rewards import TASK_WEIGHTS
from services.high.teacher import HighSacConfig, TeacherTrainer
from services.learning.checkpoint import load_policy, random_policy_checkpoint
from services.learning.obs_norm import layout_slice
from services.learning.sac import SacConfig
from services.mid.policy_io import MID_SPEC
from services.sim.tasks import Task

pytestmark = pytest.mark.maths

TINY = HighSacConfig(
    task="gap",
    n_robots=4,
    episode_s=3.0,  # 5 decisions
    sac=SacConfig(hidden=(16, 16)),
    batch_size=16,
    updates_per_step=2,
    buffer_capacity=1_000,
    learning_starts=40,
    nthread=1,
    seed=1,
)


@pytest.fixture(scope="module")
def mid_ckpt(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return random_policy_checkpoint(tmp_path_factory.mktemp("mid") / "mid.pt", MID_SPEC, seed=0, hidden=(32, 32))


def _run(tmp_path: Path, mid: Path, total: int, **kw: object) -> high_train.TrainHighConfig:
    return high_train.TrainHighConfig(
        name="tiny",
        runs_dir=str(tmp_path),
        mid_checkpoint=str(mid),
        total_decisions=total,
        teacher=TINY,
        log_every_decisions=40,
        stats_window_episodes=16,
        progress=False,
        **kw,  # type: ignore[arg-type]
    )


def test_tiny_training_writes_a_high_checkpoint_and_resumes(tmp_path: Path, mid_ckpt: Path) -> None:
    s1 = high_train.train_high(_run(tmp_path, mid_ckpt, 160), command="pytest first")
    run = tmp_path / "tiny"
    assert s1["decisions"] == 160 and s1["updates"] > 0 and s1["episodes"] >= 160 // 5
    # what `python -m services.high --checkpoint` and `cns eval tasks --policy` load
    cfg = high_main.parse(["--checkpoint", str(run / "policy.pt")])
    policy = load_policy(cfg.checkpoint, HIGH_SPEC)
    heights = policy.field("heights")
    assert heights.stop - heights.start == 121 and policy.obs_dim == high_obs_dim(121)
    assert policy.obs_norm is not None and policy.meta["decisions"] == 160 and policy.meta["seed"] == TINY.seed
    assert policy.meta["task"] == "gap" and policy.meta["command"] == "pytest first"
    assert policy.meta["teacher_config"]["step_conditioned"] is True and len(policy.meta["mid_sha256"]) == 64
    a = policy(np.zeros(policy.obs_dim, dtype=np.float32))
    assert a.shape == (HIGH_ACT_DIM,) and np.all(np.abs(a) <= 1.0)
    for f in ("train_state.pt", "replay.pt", "curves.png", "config.json"):
        assert (run / f).is_file(), f
    rows = (run / "log.csv").read_text().strip().splitlines()
    assert rows[0].split(",") == list(high_train.LOG_COLUMNS) and len(rows) == 1 + 160 // 40
    last = dict(zip(rows[0].split(","), rows[-1].split(","), strict=True))
    assert 0.0 <= float(last["success_rate"]) + float(last["fall_rate"]) <= 1.0 and float(last["level_mean"]) >= 1.0

    with pytest.raises(FileExistsError):  # a second start over the run is refused
        high_train.train_high(_run(tmp_path, mid_ckpt, 160))
    with pytest.raises(ValueError, match=r"teacher\.batch_size"):  # resume keeps the algorithm's config
        high_train.train_high(replace(_run(tmp_path, mid_ckpt, 240, resume=True), teacher=replace(TINY, batch_size=8)))
    other_mid = random_policy_checkpoint(tmp_path / "other_mid.pt", MID_SPEC, seed=5, hidden=(32, 32))
    with pytest.raises(ValueError, match="another mid policy"):
        high_train.train_high(_run(tmp_path, other_mid, 240, resume=True))

    s2 = high_train.train_high(_run(tmp_path, mid_ckpt, 240, resume=True), command="pytest resume")
    assert s2["decisions"] == 240 and s2["updates"] > s1["updates"] and s2["episodes"] > s1["episodes"]
    meta = load_policy(run / "policy.pt", HIGH_SPEC).meta
    assert meta["commands"] == ["pytest first", "pytest resume"] and meta["decisions"] == 240
    assert len((run / "log.csv").read_text().strip().splitlines()) == 1 + 240 // 40
    assert sorted(p.name for p in (run / "checkpoints").iterdir())[-1] == "policy_000000240.pt"


def test_step_conditioned_critic_and_stored_transitions(mid_ckpt: Path) -> None:
    tr = TeacherTrainer(replace(TINY, learning_starts=1_000), load_policy(mid_ckpt, MID_SPEC))
    try:
        obs_dim = tr.obs_dim
        assert tr.sac.actor.obs_dim == obs_dim  # the deployed actor needs no clock
        assert tr.sac.critic.obs_dim == obs_dim + 2  # [o, t/T, d_l/5]
        assert tr.horizon == 5
        for _ in range(6):
            tr.step()
        n = len(tr.buffer)
        assert n == 24 and tr.decisions == 24
        step = tr.buffer.data["step"][:n].reshape(6, 4)
        # the decision index within the episode, a new episode after T (robots that fell early restart sooner)
        assert any(list(step[:, k]) == [0, 1, 2, 3, 4, 0] for k in range(4))
        not_done = tr.buffer.data["not_done"][:n].reshape(6, 4)
        assert np.all(not_done[step == 4] == 0.0)  # time-up at the 5th decision terminates (finite horizon, eq. (11))
        o = torch.zeros(2, obs_dim)
        x = tr.critic_input(o, torch.tensor([0.0, 4.0]), torch.tensor([1.0, 5.0]))
        assert x.shape == (2, obs_dim + 2) and torch.allclose(x[:, -2:], torch.tensor([[0.0, 0.2], [0.8, 1.0]]))
        tr._fix_obs_norm()
        h = layout_slice(tr.layout, "heights")
        std = tr.normalise.std.numpy()
        assert np.all(std[h] == std[h][0]) and std[h][0] >= TINY.height_std_floor_m  # one pooled height scale
        assert np.all(std[layout_slice(tr.layout, "target_heading")] == 1.0)
    finally:
        tr.close()


def _out(**kw: object) -> SimpleNamespace:
    n = 5
    base = {k: np.zeros(n, dtype=bool) for k in ("terminated", "truncated", "fell", "success")}
    base["step"] = np.array([3, 3, 3, 3, 99])
    base.update(kw)
    return SimpleNamespace(**base)


def test_bootstrap_rule_falls_and_time_up_terminate_success_bootstraps() -> None:
    #            running  fell   success  time-up  success at the last decision
    term = np.array([False, True, True, False, True])
    out = _out(
        terminated=term,
        truncated=np.array([False, False, False, True, False]),
        fell=np.array([False, True, False, False, False]),
        success=np.array([False, False, True, False, True]),
    )
    me = SimpleNamespace(cfg=HighSacConfig(), horizon=100)
    assert TeacherTrainer.not_done(me, out).tolist() == [1.0, 0.0, 1.0, 0.0, 0.0]  # type: ignore[arg-type]
    me.cfg = HighSacConfig(success_bootstraps=False, timeout_bootstraps=True)
    assert TeacherTrainer.not_done(me, out).tolist() == [1.0, 0.0, 0.0, 1.0, 0.0]  # type: ignore[arg-type]


def test_success_pays_best_is_the_absorbing_goal_value() -> None:
    """A success with success_pays_best adds Σ_{k=1}^{n} γ^k r_best and terminates; sooner pays more."""
    n = 5
    out = _out(
        terminated=np.array([False, True, True, True, True]),
        fell=np.array([False, True, False, False, False]),
        success=np.array([False, False, True, True, True]),
        step=np.array([3, 3, 10, 50, 99]),
    )
    w = TASK_WEIGHTS[Task.SLOPE].as_array()
    env = SimpleNamespace(cfg=SimpleNamespace(v_max_m_s=0.3), weights=np.tile(w, (n, 1)))
    level = np.array([5, 5, 5, 5, 5])
    me = SimpleNamespace(cfg=HighSacConfig(), horizon=100, env=env)
    assert TeacherTrainer.goal_value(me, out, level).tolist() == [0.0] * n  # type: ignore[arg-type]
    me.cfg = HighSacConfig(success_pays_best=True)
    got = TeacherTrainer.goal_value(me, out, level)  # type: ignore[arg-type]
    r_best = 5 * (1.0 * 0.3 + 1.5 * 1.0 + 1.0 * -0.1)  # d_l (w_v v_max + w_d + w_T r_T), slope weights
    g = 0.99
    assert got[:2].tolist() == [0.0, 0.0]  # running, fell
    assert got[2] == pytest.approx(sum(g**k * r_best for k in range(1, 90)))  # 89 decisions left
    assert got[2] > got[3] > 0.0 and got[4] == 0.0  # sooner pays more; none left at the last decision
    assert TeacherTrainer.not_done(me, out).tolist() == [1.0, 0.0, 0.0, 0.0, 0.0]  # type: ignore[arg-type]


def test_cli_flags_and_bad_arguments(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    high_train.add_commands(parser.add_subparsers())
    args = parser.parse_args(["high", "--task", "alley", "--seed", "3", "--hidden", "64", "64", "--no-step-critic"])
    cfg = high_train.config_from_args(args)
    assert cfg.teacher.task == "alley" and cfg.teacher.seed == 3 and cfg.teacher.sac.hidden == (64, 64)
    assert not cfg.teacher.step_conditioned and cfg.teacher.success_bootstraps
    d = high_train.config_to_dict(cfg)
    assert high_train.config_from_dict(d) == cfg
    with pytest.raises(ValueError, match="unknown"):
        high_train.config_from_dict({**d, "typo": 1})

    missing = str(tmp_path / "nope.pt")
    for argv, needle in (
        (["train", "high"], "--task is required"),
        (["train", "high", "--task", "lava"], "invalid choice: 'lava'"),
        (["train", "high", "--task", "gap", "--robots", "0"], "n_robots must be >= 1"),
        (["train", "high", "--task", "gap", "--mid-checkpoint", missing], "no such checkpoint file"),
        (["train", "high", "--resume", "--name", "x", "--runs-dir", str(tmp_path)], "no train state"),
    ):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err and err.startswith("cns train high: error:"), err
