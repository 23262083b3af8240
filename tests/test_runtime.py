"""The vectorised in-process runtime: walking, determinism, observation layouts."""

from __future__ import annotations

import numpy as np
import pytest

from services.cpg.morphology import morphology_from_kwargs
from services.runtime.observations import PROPRIO_DIM, SD_DIM
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime
from services.runtime.walk import WalkConfig, walk

pytestmark = pytest.mark.maths


def test_walks_forward_and_backward() -> None:
    fwd, _, rt = walk(WalkConfig(seconds=5.0, robots=2))
    rt.close()
    back, _, rt = walk(WalkConfig(seconds=5.0, robots=2, morphology=morphology_from_kwargs(l=-0.06)))
    rt.close()
    assert fwd["forward_m"] > 0.5 and not fwd["fell"]
    assert back["forward_m"] < -0.5 and not back["fell"]
    still, _, rt = walk(WalkConfig(seconds=5.0, morphology=morphology_from_kwargs(l=0.0)))
    rt.close()
    assert abs(still["forward_m"]) < 0.1  # l = 0 steps in place


def test_faster_with_larger_skill_norm() -> None:
    slow, _, rt = walk(WalkConfig(seconds=5.0, z_norm=0.2))
    rt.close()
    fast, _, rt = walk(WalkConfig(seconds=5.0, z_norm=1.0))
    rt.close()
    assert fast["forward_m"] > 1.5 * slow["forward_m"] > 0


def _trajectory(seed: int) -> np.ndarray:
    with VecRuntime(RuntimeConfig(n_robots=3, seed=seed)) as rt:
        rng = np.random.default_rng(0)
        out = []
        for _ in range(20):
            rt.step_mid(rng.uniform(-1, 1, size=(3, 12)))
            out.append(rt.state.copy())
    return np.array(out)


def test_deterministic_for_a_seed() -> None:
    a, b, c = _trajectory(7), _trajectory(7), _trajectory(8)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_robots_are_independent_of_batch_size() -> None:
    """Robot 0 of a batch of 4 follows the same trajectory as a batch of 1 with the same start."""
    with VecRuntime(RuntimeConfig(n_robots=4, seed=1, phase_noise_rad=0, joint_noise_rad=0)) as big:
        with VecRuntime(RuntimeConfig(n_robots=1, seed=1, phase_noise_rad=0, joint_noise_rad=0)) as one:
            for _ in range(30):
                big.step_mid(None)
                one.step_mid(None)
            assert np.array_equal(big.state[0], one.state[0])


def test_observation_layouts() -> None:
    with VecRuntime(RuntimeConfig(n_robots=2)) as rt:
        rt.step_mid(None)
        s, sd = rt.proprioception(), rt.skill_state()
        assert s.shape == (2, PROPRIO_DIM) == (2, 34)
        assert sd.shape == (2, SD_DIM) == (2, 60)
        assert np.all(np.isfinite(s)) and np.all(np.isfinite(sd))
        assert np.allclose(np.linalg.norm(s[:, 18:22], axis=1), 1.0)  # quaternion
        assert np.allclose(s[:, 28:33], rt.cpg.morphology)
        assert np.allclose(sd[:, 0:3], rt.torso_xyz())
        assert np.allclose(sd[:, 24:30] ** 2 + sd[:, 30:36] ** 2, 1.0)  # (sin θ, cos θ)


def test_lateral_input_changes_morphology_and_frequency() -> None:
    with VecRuntime(RuntimeConfig(n_robots=1)) as rt:
        m0, om0 = rt.cpg.morphology.copy(), rt.cpg.omega_m.copy()
        rt.set_lateral(np.array([[0, 0, 0, 0, -1.0]]), 1.0)
        assert np.isclose(rt.cpg.morphology[0, 4], m0[0, 4] - 0.02 * 0.4)
        assert rt.cpg.omega_m[0] > om0[0]


def test_docs_tables_match_the_layouts() -> None:
    from pathlib import Path

    from services.runtime.observations import PROPRIO_LAYOUT, SD_LAYOUT

    doc = (Path(__file__).resolve().parents[1] / "docs" / "runtime.md").read_text()
    for layout in (PROPRIO_LAYOUT, SD_LAYOUT):
        k = 0
        for f in layout:
            index = f"{k}:{k + f.size}" if f.size > 1 else f"{k}"
            assert f"| {index} | {f.name} | {f.size} |" in doc, f"docs/runtime.md lacks the row of {f.name}"
            k += f.size


def test_inactive_robots_are_frozen_and_active_ones_unchanged() -> None:
    cfg = RuntimeConfig(n_robots=4, seed=3, nthread=1)
    with VecRuntime(cfg) as full, VecRuntime(cfg) as part:
        active = np.array([True, False, True, False])
        a = np.random.default_rng(0).uniform(-1.0, 1.0, (4, 12))
        for _ in range(5):
            full.step_mid(a)
        frozen = part.state.copy()
        for _ in range(5):
            st, sd, _ = part.step_mid(a, active=active)
        assert np.array_equal(part.state[active], full.state[active])  # bitwise: the rollout steps robots alone
        assert np.array_equal(part.state[~active], frozen[~active])
        assert np.array_equal(st[~active], np.repeat(frozen[~active, None], st.shape[1], axis=1))
        assert np.array_equal(sd[active], full._block_sensor[active])
        part.step_mid(a, active=np.zeros(4, bool))  # nobody active: nothing moves, no error
        assert np.array_equal(part.state[~active], frozen[~active])


def test_rest_stands_still_and_the_block_matches_tick_by_tick() -> None:
    """The lateral rest command (``Cpg.set_rest``): after the blend the neutral tripod gait stands at the home stance,
    robot 1 (resting) still while robot 0 walks on; a 12-tick block gives the targets of 12 single ticks."""
    with VecRuntime(RuntimeConfig(n_robots=2, seed=0)) as rt:
        for _ in range(50):  # 3 s of the neutral gait
            rt.step_mid(None)
        rt.set_lateral(rest=np.array([False, True]))
        single = rt.cpg.__class__(2, rt.cpg.geometry)  # the same cpg state stepped one tick at a time
        single.state, single.rest, single.rest_ticks = rt.cpg.state.copy(), rt.cpg.rest.copy(), rt.cpg.rest_ticks.copy()
        single.ticks_since_start = rt.cpg.ticks_since_start.copy()
        single.mu, single.omega, single.omega_m = rt.cpg.mu.copy(), rt.cpg.omega.copy(), rt.cpg.omega_m.copy()
        _, _, block = rt.step_mid(None)
        np.testing.assert_allclose(np.stack([single.step() for _ in range(12)], axis=1), block, atol=1e-12)
        for _ in range(30):  # 1.8 s: past the 1 s blend
            rt.step_mid(None)
        xy = rt.torso_xyz()[:, :2].copy()
        for _ in range(50):  # 3 s more
            rt.step_mid(None)
        moved = np.linalg.norm(rt.torso_xyz()[:, :2] - xy, axis=1)
        assert moved[1] < 1e-3 < 0.05 < moved[0], moved
        assert not rt.fallen().any()
        rt.set_lateral(rest=False)  # and back to walking
        for _ in range(50):
            rt.step_mid(None)
        assert np.linalg.norm(rt.torso_xyz()[1, :2] - xy[1]) > 0.05


def test_advance_over_missed_ticks_keeps_the_gait_on_the_clock() -> None:
    """``Cpg.advance`` (a realtime cpg that missed k sim ticks): its next targets are those of k + 1 single ticks,
    during the soft start and the rest blend too."""
    from services.cpg.cpg import Cpg
    from services.robot.model import default_leg_geometry

    a, b = Cpg(2, default_leg_geometry()), Cpg(2, default_leg_geometry())
    for cpg in (a, b):
        cpg.set_action(np.full((2, 12), 0.3))
        cpg.set_rest(np.array([False, True]))
    for k in (0, 1, 5, 12):
        a.advance(k)
        for _ in range(k):
            b.step()
        np.testing.assert_allclose(a.step(), b.step(), atol=1e-12)
    np.testing.assert_array_equal(a.ticks_since_start, b.ticks_since_start)
    np.testing.assert_array_equal(a.rest_ticks, b.rest_ticks)
