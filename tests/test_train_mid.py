"""Mid-level skill discovery (LSD + SAC, Methods §3.3, eq. (6)–(10)): the trainer, its checkpoints, the
reward, φ's Lipschitz constraint, eq. (10) sampling and the Fig. 3b/3c evaluation. Tiny sizes: fast."""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from schemas.cpg_state_pb2 import CpgState
from schemas.proprioception_pb2 import Proprioception
from services.cpg.morphology import MORPH_MAX, MORPH_MIN
from services.cpg.oscillator import omega_max_from_z_norm
from services.learning.checkpoint import load_policy, random_policy_checkpoint
from services.learning.replay import ReplayBuffer
from services.learning.sac import FusedTwinQCritic, SacBatch, SacConfig
from services.mid import eval as mid_eval
from services.mid import train as mid_train
from services.mid.lsd import (
    PHI_INPUTS,
    VZ_INDEX,
    LsdConfig,
    LsdTrainer,
    SkillEnv,
    direction_coverage_deg,
    lsd_reward,
    make_phi,
    motion_reward,
    phi_input_index,
    policy_observation,
)
from services.mid.policy_io import MID_OBS_DIM, MID_SPEC, mid_observation
from services.mid.skills import W_VZ, sample_z
from services.runtime.observations import SD

pytestmark = pytest.mark.maths

TINY = LsdConfig(
    n_robots=4,
    episode_steps=30,
    phi_hidden=(8, 8),
    sac=SacConfig(hidden=(16, 16)),
    batch_size=32,
    updates_per_step=2,
    buffer_capacity=2_000,
    learning_starts=120,
    seed=3,
)


def _tiny_run(tmp_path: Path, total: int, **kw: object) -> mid_train.TrainMidConfig:
    return mid_train.TrainMidConfig(
        name="tiny",
        runs_dir=str(tmp_path),
        total_env_steps=total,
        lsd=TINY,
        log_every_env_steps=60,
        stats_window_episodes=16,
        progress=False,
        **kw,  # type: ignore[arg-type]
    )


def test_tiny_training_writes_a_mid_checkpoint_and_resumes(tmp_path: Path) -> None:
    s1 = mid_train.train_mid(_tiny_run(tmp_path, 400), command="pytest first")
    run = tmp_path / "tiny"
    assert s1["env_steps"] == 400 and s1["updates"] > 0
    policy = load_policy(run / "policy.pt", MID_SPEC)  # what python -m services.mid --checkpoint does
    assert policy.obs_norm is not None and policy.meta["env_steps"] == 400 and policy.meta["seed"] == TINY.seed
    assert policy.meta["command"] == "pytest first" and policy.meta["lsd_config"]["phi_input"] == "xy"
    a = policy(np.zeros(MID_OBS_DIM, dtype=np.float32))
    assert a.shape == (12,) and np.all(np.abs(a) <= 1.0)
    assert (run / "train_state.pt").is_file() and (run / "replay.pt").is_file() and (run / "curves.png").is_file()
    rows = (run / "log.csv").read_text().strip().splitlines()
    assert rows[0].split(",") == list(mid_train.LOG_COLUMNS) and len(rows) > 3

    with pytest.raises(FileExistsError):  # a second start over the run is refused
        mid_train.train_mid(_tiny_run(tmp_path, 400))
    with pytest.raises(ValueError, match=r"lsd\.batch_size"):  # resume keeps the algorithm's config
        mid_train.train_mid(replace(_tiny_run(tmp_path, 600, resume=True), lsd=replace(TINY, batch_size=16)))

    s2 = mid_train.train_mid(_tiny_run(tmp_path, 600, resume=True), command="pytest resume")
    assert s2["env_steps"] == 600 and s2["updates"] > s1["updates"]
    meta = load_policy(run / "policy.pt", MID_SPEC).meta
    assert meta["commands"] == ["pytest first", "pytest resume"] and meta["env_steps"] == 600
    assert len((run / "log.csv").read_text().strip().splitlines()) > len(rows)
    assert sorted(p.name for p in (run / "checkpoints").iterdir())[-1] == "policy_0000000600.pt"


def test_cli_flags_and_resume_use_the_stored_config(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    mid_train.add_commands(sub)
    args = parser.parse_args(["mid", "--robots", "8", "--hidden", "64", "64", "--lr", "1e-3", "--fixed-alpha"])
    cfg = mid_train.config_from_args(args)
    assert cfg.lsd.n_robots == 8 and cfg.lsd.sac.hidden == (64, 64) and cfg.lsd.sac.critic_lr == 1e-3
    assert not cfg.lsd.sac.autotune_alpha and cfg.lsd.batch_size == LsdConfig().batch_size
    d = mid_train.config_to_dict(cfg)
    assert mid_train.config_from_dict(d) == cfg
    with pytest.raises(ValueError, match="unknown"):
        mid_train.config_from_dict({**d, "typo": 1})


def test_lsd_reward_is_eq8_computed_by_hand() -> None:
    torch.manual_seed(0)
    phi = make_phi(2, (8, 8))
    x, y, z = torch.randn(5, 2), torch.randn(5, 2), torch.randn(5, 2)
    r, dphi = lsd_reward(phi, x, y, z)
    with torch.no_grad():
        by_hand = ((phi(y) - phi(x)) * z).sum(-1)  # (φ(s') − φ(s))ᵀ z
    assert torch.allclose(r.detach(), by_hand, atol=1e-6) and dphi.shape == (5, 2)
    assert np.allclose(motion_reward(np.array([0.0, 0.5, -2.0])), [0.0, -0.1 * 0.25, -0.1 * 4.0])
    assert W_VZ == 0.1 and VZ_INDEX == SD["lin_vel"].start + 2

    # the reward SAC sees in the trainer: scale · ((φ(s'^d) − φ(s^d))ᵀ z − w_z v_z² − fall_penalty · fell)
    tr = LsdTrainer(replace(TINY, learning_starts=0, updates_per_step=0))
    try:
        while len(tr.buffer) < 200:
            tr.step()
        seen: list[SacBatch] = []
        tr.sac.update = lambda b: seen.append(b) or {}  # type: ignore[method-assign]
        tr.rng = np.random.default_rng(7)
        tr.update()
        b = tr.buffer.sample(TINY.batch_size, np.random.default_rng(7))  # the same minibatch
        with torch.no_grad():
            tr.phi.eval()  # no power iteration: the φ of the update's reward pass
            dphi = tr.phi(b["next_phi_in"]) - tr.phi(b["phi_in"])
        expected = TINY.reward_scale * (
            (dphi * b["z"]).sum(-1) + b["motion_reward"] - TINY.fall_penalty * (1.0 - b["not_done"])
        )
        assert torch.allclose(seen[0].reward, expected, atol=1e-4)
        assert torch.all(b["motion_reward"] <= 0.0)
    finally:
        tr.close()


def test_stored_motion_reward_is_the_vz_penalty() -> None:
    env = SkillEnv(3, 10, phi_input_index("xy"), seed=1)
    try:
        tr_sd, _, _ = env.step(np.zeros((3, 12)))
        assert np.allclose(motion_reward(tr_sd[:, VZ_INDEX]), -0.1 * env.skill_state()[:, SD["lin_vel"]][:, 2] ** 2)
    finally:
        env.close()


def test_phi_is_spectrally_normalised_and_1_lipschitz() -> None:
    torch.manual_seed(1)
    phi = make_phi(60, (64, 64))
    linears = [m for m in phi.modules() if isinstance(m, torch.nn.Linear)]
    assert len(linears) == 3
    for m in linears:
        assert type(m.parametrizations.weight[0]).__name__ == "_SpectralNorm"
    with torch.no_grad():  # weights far from 1-Lipschitz, then the power iteration converges in train mode
        for m in linears:
            m.parametrizations.weight.original.mul_(25.0)
        for _ in range(60):
            phi(torch.randn(8, 60))
    phi.eval()
    x = torch.randn(4000, 60) * 3.0
    y = torch.cat([x[:2000] + 1e-3 * torch.randn(2000, 60), torch.randn(2000, 60)])  # close and far pairs
    with torch.no_grad():
        ratio = (phi(x) - phi(y)).norm(dim=1) / (x - y).norm(dim=1)
    assert float(ratio.max()) <= 1.0 + 1e-3


def test_eq10_skills_are_uniform_in_the_unit_disk() -> None:
    z = sample_z(np.random.default_rng(0), 200_000)
    r2 = (z**2).sum(1)
    assert r2.max() <= 1.0
    assert abs(r2.mean() - 0.5) < 0.005  # E[R] = 1/2 for R ~ U(0, 1)
    assert abs((r2 <= 0.25).mean() - 0.25) < 0.005  # area fraction of the disk of radius 1/2
    sector = np.floor(np.mod(np.arctan2(z[:, 1], z[:, 0]), 2 * math.pi) / (math.pi / 4)).astype(int)
    assert np.allclose(np.bincount(sector, minlength=8) / len(z), 1 / 8, atol=0.005)


def test_skill_env_draws_z_and_morphology_per_episode() -> None:
    env = SkillEnv(16, 10, phi_input_index("xy"), seed=2)
    try:
        zn = np.linalg.norm(env.z, axis=1)
        assert np.all(zn <= 1.0) and len(np.unique(zn)) == 16
        assert np.allclose(env.rt.cpg.omega_m, omega_max_from_z_norm(zn))  # lateral pathway
        m = env.rt.cpg.morphology
        assert np.all(m >= MORPH_MIN) and np.all(m <= MORPH_MAX) and len(np.unique(m[:, 0])) == 16
        z_before, m_before = env.z.copy(), m.copy()
        mask = np.zeros(16, dtype=bool)
        mask[:4] = True
        env.reset(mask)
        assert not np.allclose(env.z[:4], z_before[:4]) and np.array_equal(env.z[4:], z_before[4:])
        assert not np.allclose(env.rt.cpg.morphology[:4], m_before[:4])
    finally:
        env.close()


def test_policy_input_is_what_the_mid_service_builds() -> None:
    env = SkillEnv(2, 10, phi_input_index("xy"), seed=4)
    try:
        env.step(np.random.default_rng(0).uniform(-1, 1, (2, 12)))
        o = env.observation()
        sd, sens, cpg = env.rt.sensordata, env.rt.sensors, env.rt.cpg
        for i in range(2):
            prop = Proprioception(
                joint_pos=sd[i, sens.joint_pos].tolist(),
                imu_quat=sd[i, sens.quat].tolist(),
                imu_gyro=sd[i, sens.gyro].tolist(),
                imu_accel=sd[i, sens.accel].tolist(),
            )
            state = CpgState(morphology=cpg.morphology[i].tolist(), omega_m=float(cpg.omega_m[i]))
            assert np.allclose(mid_observation(prop, state, env.z[i]), o[i], rtol=1e-6, atol=1e-6)
        assert np.array_equal(policy_observation(env.rt, env.z), o)
    finally:
        env.close()


def test_actor_starts_at_the_safe_gait_prior() -> None:
    tr = LsdTrainer(replace(TINY, init_mu=-0.75, init_omega=0.0, init_std=0.1))
    try:
        o = torch.randn(256, MID_OBS_DIM)  # what normalised observations look like
        mean, log_std = tr.sac.actor(o)
        a = torch.tanh(mean)
        assert torch.allclose(a[:, :6].mean(0), torch.full((6,), -0.75), atol=0.05)
        assert torch.allclose(a[:, 6:].mean(0), torch.zeros(6), atol=0.05)
        assert torch.allclose(log_std.exp().mean(0), torch.full((12,), 0.1), rtol=0.15)
        tr.step()  # warm-up actions around the prior
        acts = tr.buffer.data["action"][: len(tr.buffer)]
        assert np.all(np.abs(acts[:, :6].mean(0) + 0.75) < 0.1)
    finally:
        tr.close()


def test_phi_inputs_and_direction_coverage() -> None:
    assert list(phi_input_index("xy")) == [0, 1]
    assert len(phi_input_index("full")) == 60 and len(phi_input_index("body")) == 12 and "xy" in PHI_INPUTS
    with pytest.raises(ValueError):
        phi_input_index("qpos")
    assert direction_coverage_deg(np.radians(np.arange(0, 360, 45))) == pytest.approx(315.0)
    assert direction_coverage_deg(np.radians([0.0, 10.0, 20.0])) == pytest.approx(20.0)
    assert direction_coverage_deg(np.array([0.3])) == 0.0


def test_replay_buffer_ring_and_state_round_trip() -> None:
    rb = ReplayBuffer(5, {"x": (2,), "r": ()})
    for k in range(3):
        rb.add(x=np.full((3, 2), k), r=np.arange(3) + 3 * k)
    assert len(rb) == 5 and rb.added == 9
    state = rb.state_dict()
    assert state["data"]["r"].tolist() == [4, 5, 6, 7, 8]  # oldest first
    rb2 = ReplayBuffer(5, {"x": (2,), "r": ()})
    rb2.load_state_dict(state)
    assert sorted(rb2.data["r"].tolist()) == [4, 5, 6, 7, 8] and rb2.added == 9
    b = rb2.sample(16, np.random.default_rng(0))
    assert b["x"].shape == (16, 2) and b["x"].dtype == torch.float32
    with pytest.raises(ValueError):
        rb.add(x=np.zeros((2, 2)))


def test_fused_twin_critic_matches_two_mlps() -> None:
    torch.manual_seed(0)
    c = FusedTwinQCritic(5, 3, (8, 8))
    o, a = torch.randn(4, 5), torch.randn(4, 3)
    q1, q2 = c(o, a)
    x = torch.cat([o, a], -1)
    for k, q in enumerate((q1, q2)):
        h = x
        for i, (w, b) in enumerate(zip(c.weights, c.biases, strict=True)):
            h = h @ w[k] + b[k]
            h = torch.relu(h) if i < len(c.weights) - 1 else h
        assert torch.allclose(q, h, atol=1e-6)
    assert torch.equal(c.min_q(o, a), torch.minimum(q1, q2))


def test_eval_skills_on_a_random_checkpoint(tmp_path: Path) -> None:
    ckpt = random_policy_checkpoint(tmp_path / "mid.pt", MID_SPEC, seed=0, hidden=(32, 32))
    out = mid_eval.eval_skills(
        mid_eval.EvalSkillsConfig(
            checkpoint=str(ckpt), robots=24, seconds=0.6, out_dir=str(tmp_path / "ev"), progress=False
        )
    )
    for key in ("direction_coverage_deg", "norm_ratio_min", "fall_rate", "skills", "trajectories_png", "gaits_png"):
        assert key in out
    assert len(out["skills"]) == 24 and {s["norm"] for s in out["skills"]} == {0.3333, 0.6667, 1.0}
    assert {"mean_displacement_m", "heading_deg", "fall_rate"} <= set(out["skills"][0])
    assert 0.0 <= out["direction_coverage_deg"] <= 360.0 and 0.0 <= out["fall_rate"] <= 1.0
    for key in ("trajectories_png", "gaits_png"):
        assert Path(out[key]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "ev" / "skills.json").is_file()
    with pytest.raises(ValueError):
        mid_eval.EvalSkillsConfig(checkpoint=str(ckpt), robots=10)
