"""Gymnasium environments over the in-process runtime: checker, seeding, reward, autoreset."""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from services.cpg.morphology import MORPH_DEFAULT, MORPH_MAX, MORPH_MIN
from services.mid import gym_env
from services.mid.gym_env import (
    ENV_ID,
    OBS_DIM,
    HexapodSkillEnv,
    HexapodSkillVectorEnv,
)
from services.mid.skills import W_VZ, sample_z
from services.runtime.observations import PROPRIO, SD, up_z
from services.runtime.vec_runtime import VecRuntime

pytestmark = pytest.mark.maths

Z_SLICE = slice(OBS_DIM - 2, OBS_DIM)
UPSIDE_DOWN_QUAT = np.array([0.0, 1.0, 0.0, 0.0])  # 180° about x


@pytest.fixture
def env() -> Iterator[HexapodSkillEnv]:
    e = HexapodSkillEnv()
    yield e
    e.close()


def _actions(seed: int, n_steps: int, n_envs: int | None = None) -> np.ndarray:
    shape = (n_steps, 12) if n_envs is None else (n_steps, n_envs, 12)
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=shape).astype(np.float32)


def _turn_upside_down(rt: VecRuntime, robot: int) -> None:
    """Put one robot's torso upside down in the runtime state, so it counts as fallen after a step."""
    quat_start = 1 + rt.index.root_qpos.start + 3  # FULLPHYSICS state = [time, qpos, ...]
    rt.state[robot, quat_start : quat_start + 4] = UPSIDE_DOWN_QUAT
    np.testing.assert_array_equal(rt.torso_quat()[robot], UPSIDE_DOWN_QUAT)


def _rollout(e: HexapodSkillEnv, seed: int, actions: np.ndarray, z: list[float] | None = None) -> tuple:
    obs, _ = e.reset(seed=seed, options=None if z is None else {"z": z})
    out_obs, out_rew = [obs], []
    for a in actions:
        obs, rew, term, trunc, _ = e.step(a)
        out_obs.append(obs)
        out_rew.append(rew)
        if term or trunc:
            break
    return np.array(out_obs), np.array(out_rew)


# -- single env ---------------------------------------------------------------------------------
def test_check_env_passes_without_warnings() -> None:
    e = gymnasium.make(ENV_ID)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(e.unwrapped, skip_render_check=True)
        user = [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
        assert user == []
    finally:
        e.close()


def test_spaces(env: HexapodSkillEnv) -> None:
    assert env.action_space.shape == (12,) and env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)
    assert env.observation_space.shape == (36,) and env.observation_space.dtype == np.float32
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(np.isfinite(env.observation_space.high))
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs in env.observation_space
    assert info["skill_state"].shape == (60,) and info["skill_state"].dtype == np.float64
    assert info["fell"] is False
    np.testing.assert_array_equal(obs[Z_SLICE], info["z"].astype(np.float32))
    np.testing.assert_allclose(obs[PROPRIO["morphology"]], MORPH_DEFAULT, rtol=1e-6)


def test_same_seed_same_actions_same_episode(env: HexapodSkillEnv) -> None:
    actions = _actions(1, 30)
    obs_a, rew_a = _rollout(env, 7, actions)
    obs_other, _ = _rollout(env, 8, actions)  # a different episode in between
    obs_b, rew_b = _rollout(env, 7, actions)
    assert len(obs_a) == 31
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    assert not np.array_equal(obs_a[0], obs_other[0])  # the seed reaches z and the initial noise
    assert not np.array_equal(obs_a[0, PROPRIO["joint_pos"]], obs_other[0, PROPRIO["joint_pos"]])


def test_z_option_and_lateral_pathway(env: HexapodSkillEnv) -> None:
    obs_slow, info = env.reset(seed=0, options={"z": [0.0, 0.1]})
    np.testing.assert_array_equal(info["z"], [0.0, 0.1])
    np.testing.assert_allclose(obs_slow[Z_SLICE], [0.0, 0.1])
    obs_fast, _ = env.reset(seed=0, options={"z": [0.6, -0.8]})
    # ω_m = u(‖z‖) Ω with u linear [0, 1] -> [0.2, 1.0], Ω = 8π rad/s
    np.testing.assert_allclose(obs_slow[PROPRIO["omega_m"]], (0.2 + 0.8 * 0.1) * 8 * np.pi, rtol=1e-6)
    np.testing.assert_allclose(obs_fast[PROPRIO["omega_m"]], 8 * np.pi, rtol=1e-6)
    with pytest.raises(ValueError, match="unit disk"):
        env.reset(options={"z": [0.9, 0.9]})
    with pytest.raises(ValueError, match="shape"):
        env.reset(options={"z": [0.1, 0.2, 0.3]})


def test_reward_is_displacement_on_z_minus_vz_penalty(env: HexapodSkillEnv) -> None:
    z = np.array([0.3, -0.4])
    env.reset(seed=3, options={"z": z})
    assert W_VZ == 0.1  # w_z of eq. (7)
    rt = env.runtime
    penalties = []
    for a in _actions(2, 10):
        xy0 = rt.torso_xyz()[0, :2].copy()
        _, reward, _, _, info = env.step(a)
        vz = info["skill_state"][SD["lin_vel"].start + 2]
        np.testing.assert_array_equal(vz, rt.qvel()[0, rt.index.root_qvel][2])  # world vertical velocity
        penalties.append(0.1 * vz**2)
        expected = float(np.dot(rt.torso_xyz()[0, :2] - xy0, z)) - penalties[-1]
        assert reward == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert max(penalties) > 1e-6  # the v_z term is exercised, not vanishing
    # the default gait walks along +x: commanding +x pays, commanding -x costs
    neutral = np.zeros((40, 12), dtype=np.float32)
    _, rew_fwd = _rollout(env, 4, neutral, z=[1.0, 0.0])
    _, rew_back = _rollout(env, 4, neutral, z=[-1.0, 0.0])
    assert rew_fwd.sum() > 0.1 and rew_back.sum() < -0.1


def test_fall_terminates(env: HexapodSkillEnv) -> None:
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(np.zeros(12, dtype=np.float32))
    assert not terminated and not truncated and not info["fell"]
    _turn_upside_down(env.runtime, 0)
    obs, _, terminated, truncated, info = env.step(np.zeros(12, dtype=np.float32))
    assert terminated and info["fell"] and not truncated
    assert up_z(obs[PROPRIO["imu_quat"]].astype(float)) < 0.5


def test_truncation_after_max_episode_steps() -> None:
    e = HexapodSkillEnv(max_episode_steps=3)
    try:
        e.reset(seed=0)
        flags = [e.step(np.zeros(12, dtype=np.float32))[3] for _ in range(3)]
        assert flags == [False, False, True]
    finally:
        e.close()


def test_random_morphology_per_reset() -> None:
    e = HexapodSkillEnv(morphology="random")
    try:
        m = np.array([e.reset(seed=s)[0][PROPRIO["morphology"]] for s in range(4)], dtype=float)
        assert np.all(m >= MORPH_MIN.astype(np.float32)) and np.all(m <= MORPH_MAX.astype(np.float32))
        assert len({tuple(row) for row in m}) == 4
        np.testing.assert_array_equal(m[1], e.reset(seed=1)[0][PROPRIO["morphology"]])
    finally:
        e.close()
    with pytest.raises(ValueError, match="Table 1"):
        HexapodSkillEnv(morphology=MORPH_MAX + 0.1)


def test_sample_z_is_uniform_on_the_disk() -> None:
    z = sample_z(np.random.default_rng(0), 20_000)
    r2 = np.sum(z**2, axis=1)
    assert z.shape == (20_000, 2) and np.all(r2 <= 1.0)
    assert abs(r2.mean() - 0.5) < 0.01  # ‖z‖² = R ~ U(0, 1)
    assert np.all(np.abs(z.mean(axis=0)) < 0.02)
    assert abs(np.mean(r2 < 0.25) - 0.25) < 0.01  # area fraction of the disk of radius 1/2


@pytest.mark.skipif("MUJOCO_GL" not in os.environ, reason="offscreen rendering needs MUJOCO_GL (egl, osmesa)")
def test_render_rgb_array() -> None:
    e = HexapodSkillEnv(render_mode="rgb_array")
    try:
        e.reset(seed=0)
        frame = e.render()
        assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 5
    finally:
        e.close()


# -- vector env ---------------------------------------------------------------------------------
def test_vector_shapes_and_finite_random_steps() -> None:
    n = 8
    v = HexapodSkillVectorEnv(num_envs=n)
    try:
        assert v.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
        assert v.single_observation_space.shape == (36,) and v.single_action_space.shape == (12,)
        assert v.observation_space.shape == (n, 36) and v.action_space.shape == (n, 12)
        obs, info = v.reset(seed=0)
        assert obs.shape == (n, 36) and obs.dtype == np.float32 and obs in v.observation_space
        assert len({tuple(z) for z in info["z"]}) == n  # one z per robot
        v.action_space.seed(0)
        expected_steps, ended = np.zeros(n, dtype=int), np.zeros(n, dtype=bool)
        for _ in range(15):
            obs, reward, terminated, truncated, info = v.step(v.action_space.sample())
            assert np.all(np.isfinite(obs)) and obs in v.observation_space
            assert reward.shape == (n,) and np.all(np.isfinite(reward))
            assert terminated.shape == truncated.shape == (n,) and terminated.dtype == np.bool_
            assert info["skill_state"].shape == (n, 60) and info["_skill_state"].all()
            np.testing.assert_array_equal(obs[:, Z_SLICE], info["z"].astype(np.float32))
            np.testing.assert_array_equal(reward[ended], 0.0)  # robots autoreset on this step
            expected_steps = np.where(ended, 0, expected_steps + 1)
            np.testing.assert_array_equal(v.episode_steps, expected_steps)
            ended = terminated | truncated
        with pytest.raises(ValueError, match="shape"):
            v.step(np.zeros((n - 1, 12)))
    finally:
        v.close()


def test_vector_of_one_matches_single_env(env: HexapodSkillEnv) -> None:
    actions = _actions(5, 20)
    obs_single, rew_single = _rollout(env, 11, actions)
    v = HexapodSkillVectorEnv(num_envs=1)
    try:
        obs, _ = v.reset(seed=11)
        obs_vec, rew_vec = [obs[0]], []
        for a in actions:
            obs, rew, *_ = v.step(a[None])
            obs_vec.append(obs[0])
            rew_vec.append(rew[0])
    finally:
        v.close()
    np.testing.assert_array_equal(obs_single, np.array(obs_vec))
    np.testing.assert_array_equal(rew_single, np.array(rew_vec))


def test_vector_autoreset_next_step_after_truncation() -> None:
    n = 3
    envs = [HexapodSkillVectorEnv(num_envs=n, max_episode_steps=3) for _ in range(2)]
    try:
        home_obs, home_info = envs[0].reset(seed=2)
        envs[1].reset(seed=2)
        actions = _actions(3, 4, n)
        for t in range(3):
            out = [e.step(actions[t]) for e in envs]
            np.testing.assert_array_equal(out[0][0], out[1][0])
            assert not out[0][2].any() and out[0][3].tolist() == [t == 2] * n
        moved_xy = out[0][4]["skill_state"][:, :2]
        # step 4: every robot is reset; its action is ignored (the two envs get different ones)
        o0, r0, te0, tr0, i0 = envs[0].step(actions[3])
        o1, *_ = envs[1].step(-actions[3])
        np.testing.assert_array_equal(o0, o1)
        np.testing.assert_array_equal(r0, np.zeros(n))
        assert not te0.any() and not tr0.any() and not i0["fell"].any()
        assert np.all(envs[0].episode_steps == 0)
        # a fresh first observation: torso back at the home pose, new commands drawn
        np.testing.assert_array_equal(i0["skill_state"][:, :3], home_info["skill_state"][:, :3])
        assert np.all(np.linalg.norm(moved_xy - home_info["skill_state"][:, :2], axis=1) > 1e-4)  # soft start: slow
        assert not np.array_equal(i0["z"], home_info["z"])
        np.testing.assert_array_equal(o0[:, Z_SLICE], i0["z"].astype(np.float32))
        assert not np.array_equal(o0[:, PROPRIO["joint_pos"]], home_obs[:, PROPRIO["joint_pos"]])  # new noise
        # and the episode runs again
        _, r, _, tr, _ = envs[0].step(actions[0])
        assert np.all(envs[0].episode_steps == 1) and np.all(r != 0.0) and not tr.any()
    finally:
        for e in envs:
            e.close()


def test_vector_autoreset_only_the_fallen_robot() -> None:
    n = 4
    v = HexapodSkillVectorEnv(num_envs=n)
    try:
        v.reset(seed=5)
        zero = np.zeros((n, 12), dtype=np.float32)
        for _ in range(3):
            v.step(zero)
        _turn_upside_down(v.runtime, 1)
        obs, _, terminated, truncated, info = v.step(zero)
        assert terminated.tolist() == [False, True, False, False] and not truncated.any()
        assert info["fell"].tolist() == terminated.tolist()
        assert up_z(obs[1, PROPRIO["imu_quat"]].astype(float)) < 0.5  # the terminal observation, not a reset one
        z_before = info["z"].copy()
        obs, reward, terminated, truncated, info = v.step(zero)
        assert v.episode_steps.tolist() == [5, 0, 5, 5]
        assert reward[1] == 0.0 and np.all(reward[[0, 2, 3]] != 0.0)
        assert not terminated.any() and not truncated.any()
        assert up_z(obs[1, PROPRIO["imu_quat"]].astype(float)) > 0.99
        np.testing.assert_array_equal(info["z"][[0, 2, 3]], z_before[[0, 2, 3]])
        assert not np.array_equal(info["z"][1], z_before[1])
        # the reset robot is back at the home keyframe (the reset noise is on the joints only)
        home_xyz = v.runtime.torso_xyz(v.runtime._home_state)
        np.testing.assert_array_equal(v.runtime.torso_xyz()[1], home_xyz)
    finally:
        v.close()


def test_vector_reset_mask_and_z_option() -> None:
    n = 3
    v = HexapodSkillVectorEnv(num_envs=n)
    try:
        v.reset(seed=0, options={"z": [0.5, 0.0]})
        for _ in range(5):
            obs, *_ = v.step(np.zeros((n, 12), dtype=np.float32))
        np.testing.assert_allclose(obs[:, Z_SLICE], [[0.5, 0.0]] * n)
        mask = np.array([False, True, False])
        obs2, info = v.reset(options={"reset_mask": mask, "z": [[0, 0], [0, -1.0], [0, 0]]})
        np.testing.assert_array_equal(obs2[[0, 2]], obs[[0, 2]])
        np.testing.assert_allclose(info["z"], [[0.5, 0.0], [0.0, -1.0], [0.5, 0.0]])
        assert v.episode_steps.tolist() == [5, 0, 5]
    finally:
        v.close()


def test_vector_random_morphology_per_robot() -> None:
    v = HexapodSkillVectorEnv(num_envs=4, morphology="random")
    try:
        obs, _ = v.reset(seed=0)
        m = obs[:, PROPRIO["morphology"]]
        assert len({tuple(row) for row in m}) == 4
        assert np.all(m >= MORPH_MIN.astype(np.float32)) and np.all(m <= MORPH_MAX.astype(np.float32))
    finally:
        v.close()


# -- registration -------------------------------------------------------------------------------
def test_make_and_make_vec() -> None:
    gym_env._register()  # registering twice is harmless
    assert ENV_ID in gymnasium.registry
    e = gymnasium.make(ENV_ID, max_episode_steps=-1, morphology="random")
    try:
        assert type(e.unwrapped).__name__ == "HexapodSkillEnv"
        assert e.observation_space.shape == (36,)
        obs, _ = e.reset(seed=0)
        obs, *_ = e.step(e.action_space.sample())
        assert obs in e.observation_space
    finally:
        e.close()
    v = gymnasium.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point", max_episode_steps=2)
    try:
        assert type(v).__name__ == "HexapodSkillVectorEnv" and v.num_envs == 4
        v.reset(seed=0)
        truncated = [v.step(v.action_space.sample())[3].tolist() for _ in range(3)]
        assert truncated == [[False] * 4, [True] * 4, [False] * 4]
    finally:
        v.close()
