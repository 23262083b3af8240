"""The baselines of Fig. 4c (docs/baselines.md): the NoAlpha oscillator's maths, the NoAlpha mid policy's
checkpoint tag, and the refusal of a policy of another baseline."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from services.cpg import oscillator as osc
from services.learning.checkpoint import CheckpointError, load_policy, random_policy_checkpoint
from services.learning.sac import SacConfig
from services.mid import train as mid_train
from services.mid.lsd import LsdConfig
from services.mid.policy_io import MID_SPEC, mid_spec

NO_ALPHA = osc.CpgVariant.NO_ALPHA


def _run(s: osc.OscillatorState, seconds: float, mu, omega, omega_m, variant, dt: float = 0.005):
    for _ in range(round(seconds / dt)):
        s = osc.step(s, mu, omega, omega_m, variant, dt)
    return s


@pytest.mark.maths
def test_no_alpha_has_no_alpha_no_coupling_and_phi_is_theta() -> None:
    """φ = θ, α ≡ 0 from the start, θ̇_i = f(ω_i) on every leg alone: legs that start together and get
    different ω drift apart at exactly the difference of their rates (no coupling pulls them back)."""
    rng = np.random.default_rng(0)
    s0 = osc.OscillatorState.initial(3, NO_ALPHA, rng, phase_noise_rad=0.05)
    assert np.all(s0.alpha == 0.0)
    assert np.all(np.abs(s0.theta) <= 0.05)  # no tripod offsets: every leg starts near θ = 0
    omega_m = osc.omega_max_from_z_norm(np.array([0.2, 0.6, 1.0]))
    omega = rng.uniform(-1, 1, (3, 6))
    s = _run(s0, 2.0, np.zeros((3, 6)), omega, omega_m, NO_ALPHA)
    assert np.all(s.alpha == 0.0)
    assert np.array_equal(osc.mixed_phase(s, NO_ALPHA), s.theta)
    assert np.allclose(s.theta - s0.theta, osc.f_omega(omega, omega_m) * 2.0, rtol=1e-12, atol=1e-12)


@pytest.mark.maths
def test_no_alpha_with_equal_omega_keeps_all_legs_in_phase_and_stops_when_silent() -> None:
    """No tripod is built in: equal commands move all six legs together (a pronk, not a tripod), and the
    neutral ω = −1 of a silent mid level stops the rhythm (no α carries it)."""
    s0 = osc.OscillatorState.initial(1, NO_ALPHA)
    om = osc.omega_max_from_z_norm(np.array([1.0]))
    s = _run(s0, 1.0, np.zeros((1, 6)), np.zeros((1, 6)), om, NO_ALPHA)
    phi = osc.mixed_phase(s, NO_ALPHA)
    assert np.allclose(phi, phi[:, :1]) and np.allclose(phi, 0.5 * om[0])
    s = _run(s0, 1.0, np.zeros((1, 6)), -np.ones((1, 6)), om, NO_ALPHA)
    assert np.allclose(osc.mixed_phase(s, NO_ALPHA), 0.0)


@pytest.mark.maths
def test_frozen_alpha_keeps_the_tripod_offsets() -> None:
    """The weaker ablation under its own name: α frozen at the tripod offsets, φ = α_0 + θ."""
    v = osc.CpgVariant.FROZEN_ALPHA
    s0 = osc.OscillatorState.initial(1, v)
    s = _run(s0, 1.0, np.zeros((1, 6)), np.zeros((1, 6)), osc.omega_max_from_z_norm(np.array([1.0])), v)
    assert np.allclose(s.alpha, osc.TRIPOD_PHASE0)
    assert np.allclose(osc.mixed_phase(s, v), osc.TRIPOD_PHASE0 + s.theta)


@pytest.mark.maths
def test_mid_spec_tags_the_no_alpha_mid_and_each_loader_refuses_the_other(tmp_path: Path) -> None:
    noalpha = random_policy_checkpoint(tmp_path / "noalpha.pt", mid_spec("no_alpha"), seed=1, hidden=(8,))
    paper = random_policy_checkpoint(tmp_path / "paper.pt", MID_SPEC, seed=1, hidden=(8,))
    assert load_policy(noalpha, mid_spec("no_alpha")).baseline == "noalpha"
    assert load_policy(paper, mid_spec("paper")).baseline is None
    with pytest.raises(CheckpointError, match="is a 'noalpha' baseline 'mid' policy, expected a 'mid' policy") as e:
        load_policy(noalpha, MID_SPEC)
    assert "\n" not in str(e.value)
    with pytest.raises(CheckpointError, match="is the proposed method's 'mid' policy, expected a 'noalpha' baseline"):
        load_policy(paper, mid_spec("no_alpha"))
    with pytest.raises(ValueError, match="no mid policy is trained on CPG variant 'cpg_rl'"):
        mid_spec("cpg_rl")


@pytest.mark.service
def test_a_tiny_no_alpha_mid_training_saves_a_tagged_policy_on_the_no_alpha_cpg(tmp_path: Path) -> None:
    lsd = LsdConfig(
        n_robots=4,
        episode_steps=30,
        phi_hidden=(8, 8),
        sac=SacConfig(hidden=(16, 16)),
        batch_size=32,
        updates_per_step=1,
        buffer_capacity=2_000,
        learning_starts=120,
        seed=3,
        cpg_variant="no_alpha",
        nthread=1,
    )
    cfg = mid_train.TrainMidConfig(
        name="tiny", runs_dir=str(tmp_path), total_env_steps=200, lsd=lsd, progress=False, save_replay=False
    )
    out = mid_train.train_mid(cfg, command="cns train mid --cpg-variant no_alpha")
    policy = load_policy(out["policy"], mid_spec("no_alpha"))
    assert policy.meta["cpg_variant"] == "no_alpha" and policy.meta["lsd_config"]["cpg_variant"] == "no_alpha"
    assert mid_train.stored_config(Path(out["run_dir"])).lsd == lsd
    with pytest.raises(CheckpointError, match="'noalpha' baseline"):
        load_policy(out["policy"], MID_SPEC)
    with pytest.raises(ValueError, match="cpg_variant must be one of"):
        replace(lsd, cpg_variant="cpg_rl")
