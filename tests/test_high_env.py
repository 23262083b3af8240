"""The high level's task environment, rewards, scripted controller, ``cns eval tasks`` and ``cns plot morph``.

Real components throughout: the arena model, the vectorised runtime, real (randomly initialised or constant-output)
mid networks loaded from checkpoints, the sim service's own ``Body`` for the bus observation, the recorder's own
MCAP sink. No mid policy in the repository is trained yet, so nothing here claims that the scripted controller
steers: the success test uses a constant-output stand-in with both targets on the course axis.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from mcap.writer import Writer

from schemas.cpg_state_pb2 import CpgState
from schemas.topics import key, load_topics
from services.bus.node import stamp
from services.cli import main as cns_main
from services.cpg.cpg import Cpg
from services.cpg.morphology import MORPH_DEFAULT, update_morphology
from services.cpg.oscillator import omega_max_from_z_norm
from services.high import rewards as R
from services.high.env import HighEnvConfig, HighTaskEnv
from services.high.node import high_observation
from services.high.policy_io import HIGH_SPEC
from services.high.scripted import Calibration, ScriptedController, calibrate
from services.learning.checkpoint import RANDOM_INIT_NOTE, load_policy, random_policy_checkpoint
from services.mid.policy_io import MID_SPEC
from services.recorder.record import McapSink
from services.robot.model import FULL_PHYSICS, leg_geometry, load_model
from services.sim import tasks as K
from services.sim.node import Body, SimConfig
from services.sim.targets import ON_AXIS
from tests.stack import steady_mid_checkpoint

pytestmark = pytest.mark.maths


@pytest.fixture(scope="module")
def random_mid(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return random_policy_checkpoint(tmp_path_factory.mktemp("mid") / "mid_random.pt", MID_SPEC, seed=0)


@pytest.fixture(autouse=True, scope="module")
def _one_torch_thread() -> None:
    import torch

    torch.set_num_threads(1)  # tiny batches: a second thread only spins (as cns eval tasks sets it)


# -- rewards: eq. (12)–(18) ---------------------------------------------------------------------------------------
def test_reward_terms_have_the_signs_of_the_paper() -> None:
    d = np.array([[1.0, 0.0]] * 4)
    v = np.array([[0.1, 0.0], [-0.1, 0.0], [1.0, 0.0], [0.0, 0.2]])
    assert R.reward_v(d, v) == pytest.approx([0.1, -0.1, R.V_MAX_M_S, 0.0])  # eq. (14): toward +, away -, capped
    d_c = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    assert R.reward_d(d, d_c) == pytest.approx([1.0, math.exp(-2.0), math.exp(-1.0), math.exp(-math.sqrt(2.0))])
    assert R.reward_b(np.array([0.0, 0.3, -0.3])) == pytest.approx([0.0, -0.09, -0.09])  # eq. (16)
    up, sideways, air = [0.0, 0.0, 5.0], [5.0, 0.0, 1.0], [0.0, 0.0, 0.0]
    feet = np.array([[up] * 6, [sideways] + [up] * 5, [air] * 6])
    assert R.reward_s(feet).tolist() == [0.0, -1.0, 0.0]  # eq. (17): a foot pushed sideways collides
    assert R.reward_T(3).tolist() == [-0.1] * 3  # eq. (18)


def test_total_is_the_level_times_the_weighted_sum_with_the_papers_weights() -> None:
    w = {t: R.TASK_WEIGHTS[t].as_array().tolist() for t in K.TASKS}
    assert w == {  # Methods §3.4, {w_v, w_d, w_b, w_s, w_T}
        K.Task.STAIRS: [1.0, 1.0, 0.5, 1.0, 1.0],
        K.Task.GAP: [1.0, 1.0, 2.0, 1.0, 1.0],
        K.Task.ALLEY: [2.0, 1.0, 2.0, 2.0, 1.0],
        K.Task.SLOPE: [1.0, 1.5, 1.0, 1.0, 1.0],
    }
    rng = np.random.default_rng(0)
    terms = {k: rng.normal(size=8) for k in R.TERMS}
    task_of = rng.integers(0, 4, size=8)
    level = rng.integers(1, 6, size=8)
    weights = R.weight_matrix(task_of, K.TASKS, R.TASK_WEIGHTS)
    total = R.total_reward(terms, weights, level)
    for n in range(8):
        wt = R.TASK_WEIGHTS[K.TASKS[task_of[n]]]
        expect = level[n] * sum(getattr(wt, k) * terms[k][n] for k in R.TERMS)
        assert total[n] == pytest.approx(expect)


# -- the environment ------------------------------------------------------------------------------------------------
def _bus_observation(env: HighTaskEnv, i: int) -> np.ndarray:
    """What the high service computes for robot i: the sim's own Body (Proprioception, PrivilegedTerrain) on the
    same world and state, CpgState with the cpg's m_p and ω_m, and ``node.high_observation``."""
    scene = K.TaskScene("arena", 0, 0, env.arena.terrain, env.targets_m[i])
    body = Body(SimConfig(world=scene))
    mujoco.mj_setState(body.model, body.data, env.rt.state[i], FULL_PHYSICS)
    mujoco.mj_kinematics(body.model, body.data)
    body.data.sensordata[:] = env.rt.sensordata[i]  # both runtimes read the sensors of the last physics step
    cpg = CpgState(morphology=env.rt.cpg.morphology[i].tolist(), omega_m=float(env.rt.cpg.omega_m[i]))
    terrain = body.privileged_terrain()
    assert terrain is not None
    return high_observation(body.proprioception(), cpg, terrain, env.n_heights)


def test_env_reset_step_shapes_lanes_and_the_bus_observation(random_mid: Path) -> None:
    mid = load_policy(random_mid, MID_SPEC)
    cfg = HighEnvConfig(n_robots=3, tasks=("gap", "alley"))
    with HighTaskEnv(mid, cfg, task_of=np.array(["gap", "alley", "alley"]), level=np.array([1, 5, 2])) as env:
        obs = env.observation()
        assert obs.shape == (3, env.obs_dim) == (3, 34 + 121 + 2) and obs.dtype == np.float32
        assert env.lane.tolist() == [0, 9, 6] and env.max_decisions == 100
        assert np.allclose(env.start_xy_m, env.arena.start_xy_m(env.lane))
        assert np.allclose(env.torso_xy_m, env.start_xy_m, atol=1e-6)  # each robot stands in its own lane
        assert np.all(env.targets_m[:, :, 0] > env.start_xy_m[:, None, 0] + K.OBSTACLE_X0_M)
        for i in range(3):
            assert np.array_equal(obs[i], _bus_observation(env, i)), i

        action = np.array([[1.0, -0.5, 0.0, 0.0, -1.0, 0.6, 0.0], [0, 0, 0, 0, 0, 2.0, 2.0], [0.0] * 7])
        out = env.step(action)
        assert out.obs.shape == obs.shape and out.reward.shape == (3,)
        assert set(out.terms) == set(R.TERMS) and all(v.shape == (3,) for v in out.terms.values())
        assert out.valid.all() and out.step.tolist() == [0, 0, 0] and env.decision_step.tolist() == [1, 1, 1]
        assert np.allclose(out.time_s, 0.6) and np.allclose(out.terms["T"], -0.1)
        assert np.all(out.terms["b"] <= 0.0) and np.all((out.terms["s"] <= 0.0) & (out.terms["s"] >= -1.0))
        assert np.allclose(out.reward, R.total_reward(out.terms, env.weights, env.level))
        # lateral pathway: eq. (5) once from the default shape, ω_m from ‖z‖ (z scaled onto the unit disk)
        assert np.allclose(env.rt.cpg.morphology[0], update_morphology(MORPH_DEFAULT, action[0, :5]))
        assert np.allclose(env.rt.cpg.omega_m, omega_max_from_z_norm(np.array([0.6, 1.0, 0.0])))
        assert np.allclose(env.z[1], [math.sqrt(0.5)] * 2)
        for i in range(3):
            assert np.array_equal(out.obs[i], _bus_observation(env, i)), i
        with pytest.raises(ValueError, match="shape"):
            env.step(np.zeros((2, 7)))


def test_episode_end_idle_and_curriculum_reset(random_mid: Path) -> None:
    mid = load_policy(random_mid, MID_SPEC)
    with HighTaskEnv(mid, HighEnvConfig(n_robots=2, tasks=("slope",), episode_s=1.2), level=1) as env:
        env.targets_m[0] = env.torso_xy_m[0]  # robot 0 stands on both its targets: success at the first mid step
        a = np.zeros((2, 7))
        out = env.step(a)
        assert out.terminated.tolist() == [True, False] and out.success.tolist() == [True, False]
        assert env.time_to_goal_s[0] == pytest.approx(0.06) and out.time_s[0] == pytest.approx(0.06)
        out = env.step(a)  # robot 1 runs out of time (1.2 s = 2 decisions)
        assert out.valid.tolist() == [False, True] and out.reward[0] == 0.0
        assert out.done.all() and (out.truncated[1] or out.fell[1]) and not out.success[1]
        out = env.step(a)  # both idle
        assert not out.valid.any() and np.all(out.reward == 0.0)
        env.reset(np.array([True, False]), levels=np.array([4, 1]))
        assert env.level.tolist() == [4, 1] and env.lane.tolist() == [3, 0]
        assert np.allclose(env.torso_xy_m[0], env.arena.start_xy_m(np.array([3]))[0], atol=1e-6)
        assert env.decision_step.tolist() == [0, 2] and env.done.tolist() == [False, True]
        assert np.allclose(env.rt.cpg.morphology[0], MORPH_DEFAULT)


# -- the scripted controller ----------------------------------------------------------------------------------------
def test_calibration_inverse_of_a_rotated_and_warped_map() -> None:
    beta = np.radians(np.arange(0.0, 360.0, 30.0))
    heading = np.angle(np.exp(1j * (beta + np.radians(90.0) + 0.3 * np.sin(beta))))  # rotated by 90°, warped
    cal = Calibration(beta, heading, np.full(12, 0.2), np.zeros(12, dtype=bool), 1.0)
    want = np.radians([0.0, 45.0, 170.0, -100.0])
    got = cal.z_angle_for(want)
    back = np.interp(got, np.r_[beta, 2 * np.pi], np.unwrap(np.r_[heading, heading[0]]))  # the map, interpolated
    assert np.allclose(np.angle(np.exp(1j * (back - want))), 0.0, atol=1e-9)


def test_scripted_controller_plumbing_with_a_random_mid(random_mid: Path) -> None:
    mid = load_policy(random_mid, MID_SPEC)
    cal = calibrate(mid, directions=6, seconds=1.5, settle_s=0.5)
    assert cal.z_angle_rad.shape == cal.heading_rad.shape == cal.speed_m_s.shape == (6,)
    with HighTaskEnv(mid, HighEnvConfig(n_robots=2, tasks=("stairs",)), level=1) as env:
        ctl = ScriptedController(cal, 2)
        for _ in range(2):
            a = ctl(env)
            assert a.shape == (2, 7) and np.all(a[:, :5] == 0.0)  # δm_p = 0: the default shape
            assert np.allclose(np.hypot(a[:, 5], a[:, 6]), 1.0)  # ‖z‖ = 1
            env.step(a)


def test_scripted_controller_reaches_the_final_target_with_a_walking_stand_in(tmp_path: Path) -> None:
    """A constant-output mid network (a steady tripod that cannot steer) and both targets on the course axis: the
    whole chain (calibration, decisions, mid steps, success detection) on gap level 1. Steering is not tested."""
    mid = load_policy(steady_mid_checkpoint(tmp_path), MID_SPEC)
    cal = calibrate(mid, directions=4, seconds=2.0)
    cfg = HighEnvConfig(n_robots=2, tasks=("gap",), target_ranges=ON_AXIS, episode_s=20.0)
    with HighTaskEnv(mid, cfg, level=1) as env:
        ctl = ScriptedController(cal, 2)
        for _ in range(env.max_decisions):
            if env.step(ctl(env)).done.all():
                break
        s = env.episode_stats()
    assert s.success.all() and not s.fell.any(), s
    assert np.all((s.time_to_goal_s > 3.0) & (s.time_to_goal_s < 20.0))


# -- cns eval tasks -------------------------------------------------------------------------------------------------
def _eval(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    rc = cns_main(["eval", "tasks", *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_eval_tasks_end_to_end(
    tmp_path: Path, random_mid: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    common = ["--json", "--robots", "2", "--seconds", "3", "--runs", "1", "--tasks", "gap", "--levels", "1"]
    rc, out, err = _eval(
        capsys, *common, "--policy", "scripted", "--mid-checkpoint", str(random_mid), "--out", str(tmp_path / "s")
    )
    assert rc == 0, err
    r = json.loads(out)
    assert set(r["tasks"]) == {"gap"} and set(r["tasks"]["gap"]) == {"levels"}
    cell = r["tasks"]["gap"]["levels"]["1"]
    assert set(cell) == {"success_mean", "success_std", "time_to_goal_s", "fall_rate", "collisions_per_min"}
    assert 0.0 <= cell["success_mean"] <= 1.0 and cell["success_std"] == 0.0
    assert r["policy"] == "scripted" and r["mid_note"] == RANDOM_INIT_NOTE
    assert (r["robots"], r["seconds"], r["runs"]) == (2, 3.0, 1) and r["wall_s"] > 0
    assert Path(r["png"]).read_bytes()[:4] == b"\x89PNG" and json.loads(Path(r["json"]).read_text()) == r

    high = random_policy_checkpoint(tmp_path / "high_random.pt", HIGH_SPEC, seed=1, n_heights=121)
    rc, out, err = _eval(
        capsys, *common, "--policy", str(high), "--mid-checkpoint", str(random_mid), "--out", str(tmp_path / "h")
    )
    assert rc == 0, err
    r = json.loads(out)
    assert r["policy"] == str(high) and r["policy_note"] == RANDOM_INIT_NOTE  # labelled: not a trained teacher
    assert set(r["tasks"]["gap"]["levels"]["1"]) == set(cell) and Path(r["png"]).is_file()

    # a folder of teachers, <folder>/<task>/policy.pt, as checkpoints/high ships them: each task gets its own
    (tmp_path / "teachers/gap").mkdir(parents=True)
    (tmp_path / "teachers/gap/policy.pt").write_bytes(high.read_bytes())
    monkeypatch.chdir(tmp_path)  # the default output folder is relative: runs/eval_tasks/<folder name>
    rc, out, err = _eval(capsys, *common, "--policy", str(tmp_path / "teachers"), "--mid-checkpoint", str(random_mid))
    assert rc == 0, err
    r = json.loads(out)
    assert r["teachers"] == {"gap": str(tmp_path / "teachers/gap/policy.pt")}
    assert Path(r["json"]).parent == Path("runs/eval_tasks/teachers")
    rc, out, err = _eval(capsys, *common[:-4], "--policy", str(tmp_path / "teachers"), "--tasks", "gap", "alley")
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1 and "no teacher for alley" in err

    rc, out, err = _eval(capsys, *common, "--mid-checkpoint", str(tmp_path / "missing.pt"))
    assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1 and "no such checkpoint" in err


def test_sighted_headings_show_what_a_camera_sees_and_remember_the_last_sight() -> None:
    from services.high.eval import SightedHeadings

    yaw0, yaw1 = np.zeros(1), np.array([0.3])
    for memory in (False, True):
        sight = SightedHeadings(1, 60.0, 3.0, memory)
        near = np.array([[1.0, 3.5]])  # the final target beyond the 3 m range: never seen, straight ahead
        np.testing.assert_allclose(sight(np.array([[0.2, 0.1]]), near, yaw0), [[0.2, 0.0]])
        shown = sight(np.array([[0.8, 0.1]]), near, yaw1)  # turned away: the intermediate one out of the 30° half-FOV
        np.testing.assert_allclose(shown, [[0.2 - 0.3 if memory else 0.0, 0.0]])
        np.testing.assert_allclose(sight(np.array([[-0.4, 0.1]]), near, yaw1), [[-0.4, 0.0]])  # in view again


def test_eval_tasks_with_camera_limited_headings_is_for_teachers_only(
    tmp_path: Path, random_mid: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    high = random_policy_checkpoint(tmp_path / "high_random.pt", HIGH_SPEC, seed=1, n_heights=121)
    common = ["--json", "--robots", "2", "--seconds", "3", "--runs", "1", "--tasks", "gap", "--levels", "1",
              "--mid-checkpoint", str(random_mid), "--out", str(tmp_path / "e")]  # fmt: skip
    rc, out, err = _eval(capsys, *common, "--policy", str(high), "--heading-fov", "60", "--heading-memory")
    assert rc == 0, err
    r = json.loads(out)
    assert (r["heading_fov_deg"], r["heading_memory"]) == (60.0, True)
    for bad, why in (("scripted", "is for teachers"), ("student", "is for teachers")):
        rc, out, err = _eval(capsys, *common, "--policy", bad, "--heading-fov", "60")
        assert rc == 2 and out == "" and len(err.strip().splitlines()) == 1 and why in err
    rc, out, err = _eval(capsys, *common, "--policy", str(high), "--heading-memory")
    assert rc == 2 and "needs heading_fov_deg" in err


# -- cns plot morph -------------------------------------------------------------------------------------------------
def _cpg_recording(path: Path, ticks: int = 600) -> list[float]:
    """A recording of the cpg_state channel made with the recorder's own sink: a real Cpg stepping at 200 Hz,
    the lateral pathway narrowing it (δw_y = -1) and raising ‖z‖ at every high-level tick. Returns w_y per tick."""
    topic = load_topics()["cpg_state"]
    cpg = Cpg(1, leg_geometry(load_model()))
    wy = []
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sink = McapSink(w)
        t0 = time.time_ns()
        for t in range(ticks):
            if t % 120 == 0:
                cpg.set_lateral(np.array([[0.0, 0.5, 0.0, 0.0, -1.0]]), min(1.0, 0.5 + t / 1200))
            s = cpg.state
            msg = stamp(
                CpgState(
                    morphology=cpg.morphology[0].tolist(),
                    omega_m=float(cpg.omega_m[0]),
                    r=s.r[0].tolist(),
                    theta=s.theta[0].tolist(),
                    alpha=s.alpha[0].tolist(),
                ),
                t,
            )
            assert sink.write(key("cpg_state"), topic, msg.SerializeToString(), t0 + t * 5_000_000)
            wy.append(float(cpg.morphology[0, 4]))
            cpg.step()
        w.finish()
    return wy


def test_plot_morph_from_a_recording(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from services.tools.morph_plot import read_morph_trace

    rec = tmp_path / "run.mcap"
    wy = _cpg_recording(rec)
    trace = read_morph_trace(rec)
    assert trace.robot == "phage" and trace.time_s[-1] == pytest.approx(599 / 200)
    assert np.allclose(trace.morphology[:, 4], wy) and wy[-1] < wy[0]
    png = tmp_path / "alley.png"
    assert cns_main(["plot", "morph", str(rec), "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()

    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("hello")
    for bad in (tmp_path / "missing.mcap", not_mcap):
        assert cns_main(["plot", "morph", str(bad), "--out", str(png)]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and err.startswith("cns plot morph: error:"), err


def test_plot_skill_counts_a_repeated_decision_once(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mcap.writer import Writer

    from schemas.skill_pb2 import Skill
    from services.recorder.record import McapSink
    from services.tools.skill_plot import read_skill_trace

    rec = tmp_path / "run.mcap"
    topic = load_topics()["skill"]
    zs = [(np.cos(0.3 * k), np.sin(0.3 * k)) for k in range(8)]
    with open(rec, "wb") as f:
        w = Writer(f)
        w.start()
        sink = McapSink(w)
        for k, z in enumerate(zs):
            for _ in range(1 + k % 3):  # lockstep re-sends: the same tick up to 3 times
                msg = stamp(Skill(z=list(z)), 120 * k)
                assert sink.write(key("skill"), topic, msg.SerializeToString(), time.time_ns())
        w.finish()
    trace = read_skill_trace(rec)
    assert trace.z.shape == (8, 2) and np.allclose(trace.z, zs)
    assert np.allclose(trace.time_s, 0.6 * np.arange(8))
    png = tmp_path / "skill.png"
    assert cns_main(["plot", "skill", str(rec), "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()
    assert cns_main(["plot", "skill", str(tmp_path / "missing.mcap")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("cns plot skill: error:"), err


def test_eq17_per_contact_sees_the_alley_walls_that_the_net_foot_force_hides(random_mid: Path) -> None:
    mid = load_policy(random_mid, MID_SPEC)
    r_s = {}
    for mode in ("net", "contact"):
        cfg = HighEnvConfig(n_robots=2, tasks=("alley",), collision_force=mode)  # type: ignore[arg-type]
        with HighTaskEnv(mid, cfg, level=5) as env:
            env.rt.state[1, env._root] += 1.6  # robot 1 into the 0.48 m alley, the robot is 0.51 m wide
            r_s[mode] = env.step(np.zeros((2, 7))).terms["s"]
    assert r_s["contact"][1] < -0.5  # feet on the walls at most ticks
    assert r_s["contact"][0] == 0.0  # open ground: a ground contact cannot pass |f_xy| > 4 |f_z| (friction μ = 1)
    assert r_s["net"][1] > r_s["contact"][1] + 0.2  # the ground's reaction hides most wall contacts
    with pytest.raises(ValueError, match="collision_force"):
        HighEnvConfig(collision_force="both")  # type: ignore[arg-type]


SHIPPED_MID = Path(__file__).resolve().parents[1] / "checkpoints" / "mid" / "policy.pt"
SLOPE_TEACHER = SHIPPED_MID.parents[1] / "high" / "slope" / "policy.pt"
REST_S = 10.0  # rest watched after the success [s]
REST_COAST_M = 1.0  # from the success point: up to 0.6 s of walking to the next decision + the blend (0.14-0.64 m)
REST_STILL_M = 0.01  # and still after the first 2 s at rest (measured < 1e-6 m)


@pytest.mark.skipif(not (SHIPPED_MID.exists() and SLOPE_TEACHER.exists()), reason="no shipped mid or slope teacher")
def test_rest_after_success_the_slope_teacher_stands_at_the_goal() -> None:
    """``rest_after_success``: the shipped slope teacher reaches the goal on level 5 (the fastest course, ~5 s), then
    rests there for ``REST_S`` without falling; the episode's numbers are those of the success."""
    mid, teacher = load_policy(SHIPPED_MID, MID_SPEC), load_policy(SLOPE_TEACHER, HIGH_SPEC)
    cfg = HighEnvConfig(n_robots=4, tasks=("slope",), episode_s=30.0, rest_after_success=True)
    with HighTaskEnv(mid, cfg, level=5) as env:
        obs, xy_2s = env.observation(), np.full((env.n, 2), np.nan)
        for _ in range(env.max_decisions):
            out = env.step(teacher(obs))
            obs = out.obs
            late = (env.rest_ticks >= 400) & np.isnan(xy_2s[:, 0])
            xy_2s[late] = env.torso_xy_m[late]
            if (env.rest_ticks >= REST_S * 200).any() and (env.success == (env.rest_ticks >= REST_S * 200)).all():
                break
        s = env.episode_stats()
        ok = env.rest_ticks >= REST_S * 200
        assert ok.sum() >= 2, f"fewer than 2 of 4 robots reached the goal and rested {REST_S:g} s: {s}"
        assert not s.fell_at_rest.any() and not out.valid[ok].any()
        assert np.all(s.rest_drift_m[ok] < REST_COAST_M), s.rest_drift_m
        still = np.linalg.norm(env.torso_xy_m[ok] - xy_2s[ok], axis=1)
        assert np.all(still < REST_STILL_M), still
        assert np.all(s.time_to_goal_s[ok] == s.time_s[ok])  # frozen at the success
