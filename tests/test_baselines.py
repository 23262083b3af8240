"""The baselines of Fig. 4c (docs/baselines.md): the NoAlpha and CPG-RL oscillators' maths, each baseline's
decoding of its action, that NoLpath never moves m_p and NoVpath / CPG-RL run without a mid policy, tiny trainings
of each baseline saved, loaded and evaluated as a folder, and the refusal of a policy of another method."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from services.cpg import oscillator as osc
from services.cpg.morphology import MORPH_DEFAULT
from services.high.baselines import BASELINE_NAMES, PROPOSED, pathways
from services.high.env import HighEnvConfig, HighTaskEnv
from services.high.eval import EvalTasksConfig, eval_tasks
from services.high.policy_io import HIGH_SPEC, decode_action
from services.high.teacher import HighSacConfig
from services.high.train import TrainHighConfig, train_high
from services.learning.checkpoint import CheckpointError, load_policy, random_policy_checkpoint
from services.learning.sac import SacConfig
from services.mid import eval as mid_eval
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
        episode_steps=20,
        phi_hidden=(8, 8),
        sac=SacConfig(hidden=(16, 16)),
        batch_size=32,
        updates_per_step=1,
        buffer_capacity=2_000,
        learning_starts=64,
        seed=3,
        cpg_variant="no_alpha",
        nthread=1,
    )
    cfg = mid_train.TrainMidConfig(
        name="tiny", runs_dir=str(tmp_path), total_env_steps=128, lsd=lsd, progress=False, save_replay=False
    )
    out = mid_train.train_mid(cfg, command="cns train mid --cpg-variant no_alpha")
    policy = load_policy(out["policy"], mid_spec("no_alpha"))
    assert policy.meta["cpg_variant"] == "no_alpha" and policy.meta["lsd_config"]["cpg_variant"] == "no_alpha"
    assert mid_train.stored_config(Path(out["run_dir"])).lsd == lsd
    with pytest.raises(CheckpointError, match="'noalpha' baseline"):
        load_policy(out["policy"], MID_SPEC)
    with pytest.raises(ValueError, match="cpg_variant must be one of"):
        replace(lsd, cpg_variant="cpg_rl")


# -- the high level's baselines (services.high.baselines) ------------------------------------------------------
TINY_TEACHER = HighSacConfig(
    task="gap",
    n_robots=4,
    episode_s=3.0,  # 5 decisions
    sac=SacConfig(hidden=(16, 16)),
    batch_size=16,
    updates_per_step=1,
    buffer_capacity=1_000,
    learning_starts=20,
    nthread=1,
    seed=1,
)


def _mid_for(baseline: str, tmp_path: Path) -> Path | None:
    spec = pathways(baseline).mid_spec
    if spec is None:
        return None
    return random_policy_checkpoint(tmp_path / f"mid_{baseline}.pt", spec, seed=0, hidden=(32, 32))


@pytest.mark.maths
def test_each_baseline_decodes_its_action_into_its_pathways() -> None:
    rng = np.random.default_rng(0)
    assert {b: pathways(b).act_dim for b in (None, *BASELINE_NAMES)} == {
        None: 7,
        "noalpha": 7,
        "novpath": 18,
        "nolpath": 2,
        "cpgrl": 12,
    }
    a = rng.uniform(-1.5, 1.5, (5, 7))
    proposed, noalpha = PROPOSED.decode(a), pathways("noalpha").decode(a)
    want = decode_action(a)
    for c in (proposed, noalpha):
        assert c.cpg_action is None and c.delta_morph is not None
        assert np.array_equal(c.delta_morph, want[0]) and np.array_equal(c.z, want[1])
    c = pathways("nolpath").decode(a[:, 5:])
    assert c.delta_morph is None and c.cpg_action is None  # m_p is never moved; z for the mid policy
    assert np.array_equal(c.z, want[1]) and np.array_equal(c.z_norm, want[2])
    a18 = rng.uniform(-1.5, 1.5, (5, 18))
    c = pathways("novpath").decode(a18)
    clipped = np.clip(a18, -1, 1)
    assert c.cpg_action is not None and c.delta_morph is not None
    assert np.array_equal(c.cpg_action, clipped[:, :12]) and np.array_equal(c.delta_morph, clipped[:, 12:17])
    assert np.allclose(osc.omega_max_from_z_norm(c.z_norm), (0.2 + 0.8 * (clipped[:, 17] + 1) / 2) * 8 * np.pi)
    assert np.all(c.z == 0.0)
    c = pathways("cpgrl").decode(rng.uniform(-1, 1, (5, 12)))
    assert c.delta_morph is None and np.allclose(osc.omega_max_from_z_norm(c.z_norm), 8 * np.pi)  # ω_m = Ω
    with pytest.raises(ValueError, match=r"shape \(N, 18\)"):
        pathways("novpath").decode(a)
    with pytest.raises(ValueError, match="non-finite"):
        pathways("cpgrl").decode(np.full((1, 12), np.nan))
    with pytest.raises(ValueError, match="unknown baseline 'noVpath'"):
        pathways("noVpath")


@pytest.mark.maths
def test_cpg_rl_oscillator_has_one_phase_locked_by_the_coupling() -> None:
    """CPG-RL: α never moves, φ = θ, and the coupling of θ (not an α) pulls the legs into the tripod of eq. (2)."""
    v = osc.CpgVariant.CPG_RL
    rng = np.random.default_rng(2)
    s = osc.OscillatorState.initial(2, v)
    s.theta[:] = rng.uniform(0, 2 * np.pi, (2, 6))  # any start
    s = _run(s, 6.0, np.zeros((2, 6)), np.zeros((2, 6)), osc.omega_max_from_z_norm(np.array([0.5, 1.0])), v)
    assert np.all(s.alpha == 0.0) and np.array_equal(osc.mixed_phase(s, v), s.theta)
    rel = np.mod(s.theta - s.theta[:, :1] + np.pi, 2 * np.pi) - np.pi  # relative to LF
    assert np.allclose(np.abs(rel), np.abs(np.mod(osc.TRIPOD_PHASE0 + np.pi, 2 * np.pi) - np.pi), atol=1e-3)
    stopped = _run(s, 1.0, np.zeros((2, 6)), -np.ones((2, 6)), osc.omega_max_from_z_norm(np.array([1.0, 1.0])), v)
    assert np.allclose(stopped.theta, s.theta, atol=1e-6)  # f(ω) = 0: no rhythm without the policy (no α)


@pytest.mark.service
def test_nolpath_keeps_the_default_morphology_while_the_proposed_method_moves_it(tmp_path: Path) -> None:
    mid = load_policy(_mid_for("nolpath", tmp_path), MID_SPEC)  # type: ignore[arg-type]
    rng = np.random.default_rng(4)
    cfg = HighEnvConfig(n_robots=3, tasks=("alley",), nthread=1, count_collisions=False)
    with HighTaskEnv(mid, replace(cfg, baseline="nolpath")) as env:
        assert env.act_dim == 2
        for _ in range(3):
            env.step(rng.uniform(-1, 1, (3, 2)))
            assert np.array_equal(env.rt.cpg.morphology, np.broadcast_to(MORPH_DEFAULT, (3, 5)))
    with HighTaskEnv(mid, cfg) as env:
        env.step(np.concatenate([np.ones((3, 5)), np.zeros((3, 2))], axis=1))
        assert not np.allclose(env.rt.cpg.morphology, MORPH_DEFAULT)  # the lateral loop of the proposed method


@pytest.mark.service
@pytest.mark.parametrize("baseline", ["novpath", "cpgrl"])
def test_novpath_and_cpgrl_drive_the_cpg_without_a_mid_policy(baseline: str, tmp_path: Path) -> None:
    pw = pathways(baseline)
    cfg = HighEnvConfig(n_robots=2, tasks=("gap",), nthread=1, count_collisions=False, baseline=baseline)
    mid = load_policy(_mid_for("nolpath", tmp_path), MID_SPEC)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="has no mid level"):
        HighTaskEnv(mid, cfg)
    a = np.random.default_rng(5).uniform(-1, 1, (2, pw.act_dim))
    with HighTaskEnv(None, cfg) as env:
        assert env.mid is None and env.rt.cpg.variant is pw.cpg_variant
        x0 = env.rt.torso_xyz().copy()
        env.step(a)
        assert np.array_equal(env.rt.cpg.mu, a[:, :6]) and np.array_equal(env.rt.cpg.omega, a[:, 6:12])
        assert not np.allclose(env.rt.torso_xyz(), x0)  # the body moved under the decision's own μ, ω
        if baseline == "cpgrl":
            assert np.array_equal(env.rt.cpg.morphology, np.broadcast_to(MORPH_DEFAULT, (2, 5)))
            assert np.allclose(env.rt.cpg.omega_m, 8 * np.pi)


@pytest.mark.service
@pytest.mark.parametrize("baseline", BASELINE_NAMES)
def test_a_tiny_baseline_training_saves_loads_and_evaluates_like_the_teachers_folder(
    baseline: str, tmp_path: Path
) -> None:
    mid = _mid_for(baseline, tmp_path)
    cfg = TrainHighConfig(
        name="gap",  # runs/<folder>/gap/policy.pt: the <folder>/<task>/policy.pt layout of checkpoints/baselines
        runs_dir=str(tmp_path / baseline),
        mid_checkpoint="" if mid is None else str(mid),
        total_decisions=40,
        teacher=replace(TINY_TEACHER, baseline=baseline),
        log_every_decisions=20,
        stats_window_episodes=8,
        progress=False,
        save_replay=False,
    )
    out = train_high(cfg, command=f"cns train high --baseline {baseline} --task gap")
    pw = pathways(baseline)
    policy = load_policy(out["policy"], pw.high_spec)
    assert policy.baseline == baseline and policy.act_dim == pw.act_dim and policy.meta["baseline"] == baseline
    assert (policy.meta["mid_sha256"] == "none") == (mid is None)
    with pytest.raises(CheckpointError, match=f"is a '{baseline}' baseline 'high' policy, expected a 'high' policy"):
        load_policy(out["policy"], HIGH_SPEC)  # the teacher loader refuses it, in one line
    result = eval_tasks(
        EvalTasksConfig(
            policy=str(tmp_path / baseline),
            mid_checkpoint="" if mid is None else str(mid),
            robots=2,
            seconds=1.2,
            runs=1,
            tasks=("gap",),
            levels=(1,),
            out_dir=str(tmp_path / "eval"),
            nthread=1,
            progress=False,
        )
    )
    assert result["baseline"] == baseline and result["teachers"] == {"gap": out["policy"]}
    cell = result["tasks"]["gap"]["levels"]["1"]
    assert 0.0 <= cell["success_mean"] <= 1.0 and 0.0 <= cell["fall_rate"] <= 1.0
    assert (result["mid_checkpoint"] == "") == (mid is None)


@pytest.mark.maths
def test_a_baseline_loader_refuses_the_shipped_teacher_in_one_line() -> None:
    teacher = Path(__file__).resolve().parents[1] / "checkpoints" / "high" / "gap" / "policy.pt"
    with pytest.raises(CheckpointError, match="is the proposed method's 'high' policy, expected a 'noalpha'") as e:
        load_policy(teacher, pathways("noalpha").high_spec)
    assert "\n" not in str(e.value)
    assert load_policy(teacher, HIGH_SPEC).baseline is None  # a version 1 file: the proposed method's


@pytest.mark.service
def test_eval_skills_runs_a_no_alpha_mid_on_the_no_alpha_cpg(tmp_path: Path) -> None:
    ckpt = random_policy_checkpoint(tmp_path / "mid.pt", mid_spec("no_alpha"), seed=0, hidden=(32, 32))
    cfg = mid_eval.EvalSkillsConfig(checkpoint=str(ckpt), robots=24, seconds=0.6, out_dir=str(tmp_path), progress=False)
    assert mid_eval.eval_skills(cfg)["cpg_variant"] == "no_alpha"
    paper = random_policy_checkpoint(tmp_path / "paper.pt", MID_SPEC, seed=0, hidden=(32, 32))
    assert mid_eval.eval_skills(replace(cfg, checkpoint=str(paper)))["cpg_variant"] == "paper"
