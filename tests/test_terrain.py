"""The world: task geometry and its table, targets and curriculum, privileged senses, environments, user maps, CLI."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import mujoco
import numpy as np
import pytest

from services.bench import envelope
from services.high import rewards as R
from services.high.curriculum import Curriculum
from services.robot.model import FOOT_CONTACT_SLOTS, load_model, model_index, sensor_layout
from services.sim import contacts, environments, heightmap, scanner
from services.sim import targets as G
from services.sim import tasks as K
from services.sim import terrain as T

pytestmark = pytest.mark.maths

DOCS = Path(__file__).resolve().parents[1] / "docs" / "terrain.md"


def _geom(model: mujoco.MjModel, name: str) -> int:
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    assert g >= 0, name
    return g


def _world_geom_arrays(model: mujoco.MjModel) -> tuple[np.ndarray, ...]:
    w = model.geom_bodyid == 0
    return model.geom_pos[w], model.geom_size[w], model.geom_quat[w], model.geom_type[w], model.hfield_data


# -- building ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("task", K.TASKS)
def test_same_seed_same_world_different_seed_different_targets(task: K.Task) -> None:
    a, b, c = K.build_task(task, 3, seed=7), K.build_task(task, 3, seed=7), K.build_task(task, 3, seed=8)
    assert a.terrain.digest() == b.terrain.digest() == c.terrain.digest()  # geometry depends on (task, level) only
    for x, y in zip(_world_geom_arrays(a.model()), _world_geom_arrays(b.model()), strict=True):
        assert np.array_equal(x, y)
    assert np.array_equal(a.targets_m, b.targets_m)
    assert not np.allclose(a.targets_m, c.targets_m)


def test_random_environments_are_seeded() -> None:
    for name in ("rough", "cave", "course"):
        assert environments.environment(name, 3).digest() == environments.environment(name, 3).digest()
    assert environments.environment("rough", 3).digest() != environments.environment("rough", 4).digest()
    assert environments.environment("cave", 3).digest() != environments.environment("cave", 4).digest()


def test_models_keep_the_flat_scene_layout_and_collision_classes() -> None:
    flat = load_model()
    m = K.build_task("alley", 5).model()
    assert (m.nq, m.nv, m.nu, m.nsensordata) == (flat.nq, flat.nv, flat.nu, flat.nsensordata)
    world = m.geom_bodyid == 0
    assert np.all(m.geom_contype[world] == T.WORLD_CONTYPE) and np.all(m.geom_conaffinity[world] == T.WORLD_CONAFFINITY)
    assert set(m.geom_group[world]) == {T.TERRAIN_GROUP, T.CEILING_GROUP}
    assert np.all(m.geom_group[~world] == 0)  # the robot: group 0, never hit by the scans
    assert m.geom_group[_geom(m, "ceiling")] == T.CEILING_GROUP


def test_sizes_match_the_table() -> None:
    for k in range(1, K.N_LEVELS + 1):
        p = K.level_params("stairs", k)
        m = K.build_task("stairs", k).model()
        for s in range(p.n_steps):
            g = _geom(m, f"step{s + 1}")
            assert math.isclose(m.geom_pos[g, 2] + m.geom_size[g, 2], (s + 1) * p.step_height_m, abs_tol=1e-9)
        assert math.isclose(m.geom_size[_geom(m, "step1"), 0] * 2, 2 * p.n_steps * p.tread_m + p.landing_m)

        p = K.level_params("gap", k)
        m = K.build_task("gap", k).model()
        near, far = _geom(m, "ground0"), _geom(m, "ground1")
        edge_near = m.geom_pos[near, 0] + m.geom_size[near, 0]
        edge_far = m.geom_pos[far, 0] - m.geom_size[far, 0]
        assert math.isclose(edge_far - edge_near, p.width_m, abs_tol=1e-9)
        assert math.isclose(m.geom_pos[near, 2] - m.geom_size[near, 2], -p.depth_m, abs_tol=1e-9)

        p = K.level_params("alley", k)
        m = K.build_task("alley", k).model()
        left, right = _geom(m, "wall_left"), _geom(m, "wall_right")
        gap = (m.geom_pos[left, 1] - m.geom_size[left, 1]) - (m.geom_pos[right, 1] + m.geom_size[right, 1])
        assert math.isclose(gap, p.width_m, abs_tol=1e-9)
        roof = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ceiling")
        if p.ceiling_m is None:
            assert roof < 0
        else:
            assert math.isclose(m.geom_pos[roof, 2] - m.geom_size[roof, 2], p.ceiling_m, abs_tol=1e-9)

        p = K.level_params("slope", k)
        m = K.build_task("slope", k).model()
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        up = d.geom_xmat[_geom(m, "ramp_up")].reshape(3, 3)[:, 2]  # top-face normal
        assert math.isclose(math.degrees(math.atan2(-up[0], up[2])), p.angle_deg, abs_tol=1e-6)
        plateau = _geom(m, "plateau")
        assert math.isclose(m.geom_pos[plateau, 2] + m.geom_size[plateau, 2], p.rise_m, abs_tol=1e-9)


def test_docs_level_table_matches_the_code() -> None:
    assert K.level_table_markdown() in DOCS.read_text(), "regenerate: cns terrain table"


def test_level_5_needs_a_change_of_shape() -> None:
    """The dimensional arguments of docs/terrain.md, measured: level 5 is out of the default's envelope and inside
    the envelope of ``BEST_MORPHOLOGY``."""
    default = envelope.walking_envelope()
    alley = envelope.walking_envelope(np.array(envelope.BEST_MORPHOLOGY[K.Task.ALLEY]))
    p = K.level_params("alley", 5)
    assert alley.width_m < p.width_m < default.width_m
    assert alley.top_m < p.ceiling_m < default.top_m
    gap = envelope.walking_envelope(np.array(envelope.BEST_MORPHOLOGY[K.Task.GAP]))
    foot = 2 * 0.012  # a foothold must take the whole foot sphere
    assert default.advance_per_cycle_m < K.level_params("gap", 5).width_m + foot < gap.advance_per_cycle_m
    slope = envelope.walking_envelope(np.array(envelope.BEST_MORPHOLOGY[K.Task.SLOPE]))
    lim_default = envelope.static_slope_limit_deg(np.array(default.morphology), default.torso_mean_z_m)
    lim_best = envelope.static_slope_limit_deg(np.array(slope.morphology), slope.torso_mean_z_m)
    assert lim_default < K.level_params("slope", 5).angle_deg < lim_best


# -- targets, headings, curriculum -------------------------------------------------------------------------------------


def test_targets_lie_in_the_documented_ranges() -> None:
    r = G.TARGETS
    for task in K.TASKS:
        for seed in range(20):
            sc = K.build_task(task, 2, seed)
            end = sc.terrain.obstacle_x_m[1]
            (xi, yi), (xf, yf) = sc.targets_m
            assert r.intermediate_dx_m[0] <= xi - end <= r.intermediate_dx_m[1]
            assert abs(yi) <= sc.terrain.target_half_width_m
            assert r.final_dx_m[0] <= xf - end <= r.final_dx_m[1] and abs(yf) <= r.final_half_width_m
            assert xf < sc.terrain.extent_x_m[1]


def test_headings_eq13_in_the_yaw_frame() -> None:
    targets = np.array([[[1.0, 0.0], [0.0, 2.0]], [[3.0, 4.0], [0.0, 0.0]]])
    xy = np.array([[0.0, 0.0], [0.0, 0.0]])
    yaw = np.array([math.pi / 2, 0.0])
    d = G.target_headings(xy, yaw, targets)
    assert np.allclose(d[0, 0], [0.0, -1.0])  # target east, robot facing north: to its right
    assert np.allclose(d[0, 1], [1.0, 0.0])  # target north: straight ahead
    assert np.allclose(d[1, 0], [0.6, 0.8])
    assert np.allclose(d[1, 1], [0.0, 0.0])  # standing on it
    assert np.allclose(G.target_distances(xy, targets), [[1.0, 2.0], [5.0, 0.0]])


def test_success_fall_and_progress() -> None:
    targets = np.array([[[1.0, 0.0], [2.0, 0.0]]] * 3)
    start = np.zeros((3, 2))
    up = np.array([1.0, 0.0, 0.0, 0.0])
    tipped = np.array([math.cos(0.6), math.sin(0.6), 0.0, 0.0])  # rolled 68.8°
    xyz = np.array([[1.85, 0.05, 0.06], [0.5, 0.0, 0.06], [1.0, 0.0, 0.06]])
    out = G.episode_outcome(10.0, start, xyz, np.stack([up, up, tipped]), targets)
    assert out.success.tolist() == [True, False, False]
    assert out.fell.tolist() == [False, False, True]
    assert out.done.tolist() == [True, False, True]
    assert np.allclose(out.progress[1:], [0.25, 0.5])
    late = G.episode_outcome(60.0, start, xyz[1:2], up[None], targets[:1])
    assert late.done[0] and not late.success[0]
    pit = G.episode_outcome(5.0, start[:1], np.array([[1.1, 0.0, -0.2]]), up[None], targets[:1])
    assert pit.fell[0]


def test_curriculum_up_down_and_clamp() -> None:
    c = Curriculum(5, initial_level=np.array([1, 3, 3, 5, 1]))
    change = c.update(
        done=np.array([True, True, True, True, False]),
        success=np.array([True, False, False, True, True]),
        progress=np.array([1.0, 0.7, 0.2, 1.0, 1.0]),
    )
    assert c.levels.tolist() == [2, 3, 2, 5, 1]  # up; stays (over half way); down; clamped at 5; not done
    assert change.tolist() == [1, 0, -1, 0, 0]
    c.update(np.ones(5, bool), np.zeros(5, bool), np.zeros(5))
    c.update(np.ones(5, bool), np.zeros(5, bool), np.zeros(5))
    assert c.levels.tolist() == [1, 1, 1, 3, 1]  # clamped at 1

    keep = Curriculum(3, initial_level=np.array([5, 4, 5]), keep_top=True)
    keep.update(np.ones(3, bool), np.zeros(3, bool), np.array([0.1, 0.1, 0.9]))
    assert keep.levels.tolist() == [5, 3, 5]  # failing on the top level keeps it there; below it the usual rule

    mixed = Curriculum(400, initial_level=5, keep_top=True, random_share=0.25, seed=1)
    mixed.update(np.ones(400, bool), np.zeros(400, bool), np.zeros(400))
    moved = np.bincount(mixed.levels, minlength=6)[1:5].sum()  # 0.25 x 4/5 of them land below 5
    assert 50 < moved < 110 and set(np.unique(mixed.levels)) == {1, 2, 3, 4, 5}
    still = Curriculum(4, initial_level=3, random_share=1.0)
    still.update(np.zeros(4, bool), np.ones(4, bool), np.ones(4))
    assert still.levels.tolist() == [3, 3, 3, 3]  # only finished episodes move
    with pytest.raises(ValueError, match="random_share"):
        Curriculum(2, random_share=1.5)


def test_arena_puts_every_task_and_level_in_one_model() -> None:
    arena = K.curriculum_arena()
    m = T.build_model(arena.terrain)
    lanes = arena.lane(np.array([0, 1, 2, 3]), np.array([1, 5, 4, 2]))
    assert lanes.tolist() == [0, 9, 13, 16]
    starts = arena.start_xy_m(lanes)
    assert len({round(y, 6) for y in starts[:, 1]}) == 4 and np.allclose(starts[:, 0], 0.0)
    targets = arena.draw_targets(np.random.default_rng(0), lanes)
    assert np.allclose(targets[:, :, 1].mean(axis=1), starts[:, 1], atol=0.5)
    q = T.start_qpos(m, tuple(starts[1]))
    assert q.shape == (m.nq,) and math.isclose(q[1], starts[1, 1])


# -- privileged senses -------------------------------------------------------------------------------------------------


def test_height_scan_reads_a_step_edge_and_never_the_robot() -> None:
    sc = K.build_task("stairs", 3)
    model = sc.model()
    scan = scanner.HeightScanner(model)
    s = K.level_params("stairs", 3).step_height_m
    z = T.home_torso_height_m()
    pts = scan.cfg.points_yaw_frame()
    xyz = np.array([[0.75, 0.0, z], [0.75, 0.0, z]])
    h = scan.heights(xyz, np.array([0.0, math.pi / 2]))
    assert h.shape == (2, 11, 11)
    world_x = 0.75 + pts[..., 0]  # robot 0: yaw 0
    beyond, before = world_x > 1.0 + 1e-3, world_x < 1.0 - 1e-3
    assert beyond.any() and before.any()
    assert np.allclose(h[0][beyond], s - z, atol=0.005)
    assert np.allclose(h[0][before], -z, atol=0.005)
    world_x = 0.75 - pts[..., 1]  # robot 1: facing +y, so its yaw-frame y points to world -x
    assert np.allclose(h[1][world_x > 1.0 + 1e-3], s - z, atol=0.005)
    assert np.allclose(h[1][world_x < 1.0 - 1e-3], -z, atol=0.005)
    # the scanner's own MjData has the robot standing at the start: its torso and legs are never hit
    home = scan.heights(np.array([[0.0, 0.0, z]]), np.array([0.0]))
    assert np.allclose(home, -z, atol=1e-6)


def test_height_scan_over_a_gap_and_under_a_roof() -> None:
    gap = K.build_task("gap", 5)
    scan = scanner.HeightScanner(gap.model())
    h = scan.heights(np.array([[0.9, 0.0, 0.062]]), np.array([0.0]))[0]
    x = 0.9 + scan.cfg.points_yaw_frame()[..., 0]
    inside = (x > 1.0 + 1e-3) & (x < 1.0 + K.level_params("gap", 5).width_m - 1e-3)
    assert np.allclose(h[inside], T.FLOOR_Z_M - 0.062, atol=1e-6)
    alley = K.build_task("alley", 5)
    scan = scanner.HeightScanner(alley.model())
    ceiling = scan.ceiling(np.array([[1.5, 0.0, 0.05], [0.0, 0.0, 0.05]]), np.zeros(2))
    under = np.abs(scan.cfg.points_yaw_frame()[..., 1]) < 0.2
    assert np.allclose(ceiling[0][under], 0.17 - 0.05, atol=1e-6)
    assert np.allclose(ceiling[1], scan.cfg.ceiling_max_m)  # no roof over the start
    walls = scan.heights(np.array([[1.5, 0.0, 0.05]]), np.zeros(1))[0]
    on_walls = np.abs(scan.cfg.points_yaw_frame()[..., 1]) > 0.25  # the walls begin at |y| = 0.24 m
    assert np.allclose(walls[on_walls], 0.30 - 0.05, atol=1e-6)


def test_collision_flag_eq17() -> None:
    f = np.zeros((2, 6, 3))
    f[0, 0] = (3.0, 4.0, 1.0)  # |f_xy| = 5 > 4 * 1
    f[0, 1] = (3.0, 4.0, 1.25)  # 5 = 4 * 1.25: not strictly greater
    f[0, 2] = (0.5, 0.0, 10.0)  # standing
    f[0, 3] = (0.0, 2.0, -0.4)  # |f_z| counts: 2 > 1.6
    flags = R.foot_collision_flags(f)
    assert flags[0].tolist() == [True, False, False, True, False, False]
    assert not flags[1].any()  # feet in the air
    assert R.reward_s(f).tolist() == [-1.0, 0.0]


_BALL_AT_A_WALL = """<mujoco><worldbody>
<geom name="floor" type="plane" size="2 2 .1"/>
<geom name="wall" type="box" pos="0.2 0 0.2" size="0.05 1 0.2"/>
<body name="b" pos="0.1 0 0.05"><freejoint/><geom name="ball" type="sphere" size="0.05" mass="1"/></body>
</worldbody><sensor>
<contact name="net" geom1="ball" data="found force" reduce="netforce" num="1"/>
<contact name="each" geom1="ball" data="found force normal tangent" reduce="maxforce" num="3"/>
</sensor></mujoco>"""


def test_eq17_per_contact_sees_a_foot_pressed_on_a_wall_that_the_net_force_hides() -> None:
    m = mujoco.MjModel.from_xml_string(_BALL_AT_A_WALL)
    d = mujoco.MjData(m)
    for _ in range(500):
        d.xfrc_applied[1, :3] = (20.0, 0.0, 0.0)  # 20 N into the wall, 9.81 N of weight
        mujoco.mj_step(m, d)
    net = d.sensordata[1:4]
    each = contacts.contact_forces_world(d.sensordata[4:].reshape(3, 10))
    assert np.allclose(each.sum(axis=0), net, atol=1e-6)  # the contacts add up to the net force
    assert np.allclose(np.sort(np.abs(each[:2]), axis=0)[:, [0, 2]], [[0.0, 0.0], [20.0, 9.81]], atol=0.05)
    assert not R.foot_collision_flags(net)  # 20 < 4 x 9.81: the net force hides the wall
    assert R.foot_collision_flags(each).tolist() == [True, False, False]  # the wall contact; ground; empty slot


def test_foot_contact_sensors_add_up_to_the_net_foot_force() -> None:
    m = T.build_model(K.task_terrain("alley", 5))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    for _ in range(200):
        mujoco.mj_step(m, d)
    lay = sensor_layout(m)
    each = contacts.contact_forces_world(d.sensordata[lay.foot_contacts].reshape(6, FOOT_CONTACT_SLOTS, 10))
    net = d.sensordata[lay.foot_contact].reshape(6, 4)[:, 1:]
    assert np.allclose(each.sum(axis=1), net, atol=1e-6) and (net[:, 2] < -1.0).all()  # standing on six feet


def test_vertical_speed_and_balance_reward_eq16() -> None:
    m = load_model()
    idx = model_index(m)
    qvel = np.zeros((2, m.nv))
    qvel[0, idx.root_qvel.start : idx.root_qvel.start + 3] = (0.3, -0.1, 0.2)
    qvel[1, idx.root_qvel.start + 2] = -0.5
    qvel[:, idx.root_qvel.start + 3 :] = 1.0  # angular and joint velocities do not count
    vz = R.vertical_speed(qvel, idx.root_qvel.start)
    assert np.allclose(vz, [0.2, -0.5])
    assert np.allclose(R.reward_b(vz), [-0.04, -0.25])


# -- environments and user terrain -------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", environments.ENVIRONMENTS)
def test_environments_build_and_start_clear_of_the_ground(name: str) -> None:
    sc = K.build_environment(name, seed=1)
    m = sc.model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
    mujoco.mj_forward(m, d)
    assert d.ncon <= 6  # at most the six feet touch at the start
    assert sc.targets_m[1, 0] > sc.terrain.obstacle_x_m[1]
    if name == "bridge":
        slope = max(math.degrees(abs(b.pitch_rad)) for b in sc.terrain.boxes)
        assert slope > max(p.angle_deg for p in K.LEVELS[K.Task.SLOPE])  # steeper than any trained slope


def test_user_terrain_from_png_and_npy(tmp_path: Path) -> None:
    img = np.zeros((21, 41), dtype=np.uint8)
    img[:, 20:] = 255  # a step up of the full vertical scale halfway along x
    png = tmp_path / "step.png"
    assert cv2.imwrite(str(png), img)
    arr = np.zeros((21, 41))
    arr[:, 20:] = 0.5
    npy = tmp_path / "step.npy"
    np.save(npy, arr)
    for path, scale_z in ((png, 0.05), (npy, 0.1)):
        sc = K.build_user(path, 0.05, scale_z)
        m = sc.model()
        f = sc.terrain.hfields[0]
        assert f.half_extent_m == pytest.approx((1.0, 0.5))
        scan = scanner.HeightScanner(m, scanner.HeightScanConfig(nx=3, ny=1, spacing_m=0.6, center_ahead_m=0.0))
        h = scan.heights(np.array([[heightmap.USER_MAP_X0_M + 1.0, 0.0, 0.1]]), np.zeros(1))[0, 0]
        assert h == pytest.approx([-0.1, -0.1 + 0.05, -0.1 + 0.05], abs=2e-3)  # x = 0.9, 1.5, 2.1 m
    top = np.zeros((4, 6))
    top[0, :] = 1.0  # image row 0 is the +y edge
    np.save(tmp_path / "top.npy", top)
    t = heightmap.user_terrain(tmp_path / "top.npy", 0.1, 0.1)
    assert t.hfields[0].heights_m[-1, 0] == pytest.approx(0.1) and t.hfields[0].heights_m[0, 0] == pytest.approx(0.0)


def test_bad_height_maps_give_one_line_value_errors(tmp_path: Path) -> None:
    rgb = tmp_path / "rgb.png"
    cv2.imwrite(str(rgb), np.zeros((8, 8, 3), np.uint8))
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not a png")
    flat = tmp_path / "flat.npy"
    np.save(flat, np.zeros(10))
    nan = tmp_path / "nan.npy"
    np.save(nan, np.full((4, 4), np.nan))
    text = tmp_path / "map.txt"
    text.write_text("1 2\n3 4\n")
    good = tmp_path / "good.npy"
    np.save(good, np.zeros((4, 4)))
    cases = [
        (tmp_path / "missing.png", 0.02, 0.1, "no such file"),
        (rgb, 0.02, 0.1, "grayscale"),
        (junk, 0.02, 0.1, "not a readable PNG"),
        (flat, 0.02, 0.1, "2-D"),
        (nan, 0.02, 0.1, "NaN"),
        (text, 0.02, 0.1, ".png or a .npy"),
        (good, 0.0, 0.1, "positive"),
        (good, 0.02, -1.0, "positive"),
    ]
    for path, sxy, sz, words in cases:
        with pytest.raises(ValueError) as e:
            heightmap.user_terrain(path, sxy, sz)
        assert words in str(e.value) and "\n" not in str(e.value), str(e.value)


# -- the CPG alone at level 1 ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("task", [K.Task.SLOPE, K.Task.ALLEY, K.Task.STAIRS, K.Task.GAP])
def test_cpg_alone_crosses_level_1(task: K.Task) -> None:
    """Default morphology, neutral μ, ω, ‖z‖ = 0.5; the CPG cannot steer, so both targets sit on the course axis."""
    run = envelope.run_cpg_only(K.build_task(task, 1, seed=0, ranges=G.ON_AXIS), seconds=30.0, seed=0)
    assert run.success and run.crossed and not run.fell, run
    assert run.time_s < 28.0  # 3.2 m course part at ~0.16 m/s after the 1 s soft start


# -- cns terrain -------------------------------------------------------------------------------------------------------


def test_preview_and_sheet_render(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from services.sim import terrain_cli

    out = tmp_path / "gap5.png"
    rc = terrain_cli.main(
        ["terrain", "preview", "--task", "gap", "--level", "5", "--out", str(out), "--width", "160", "--height", "100"]
    )
    assert rc == 0 and out.exists()
    img = cv2.imread(str(out))
    assert img.shape == (100, 160, 3) and img.std() > 10
    for flag in (["--env", "cave"], ["--terrain", str(tmp_path / "nope.npy")]):
        rc = terrain_cli.main(["terrain", "preview", *flag, "--out", str(tmp_path / "x.png"), "--width", "96"])
        if flag[0] == "--env":
            assert rc == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "no such file" in err[0]
    sheet = terrain_cli.render_sheet(seed=0, tile=(64, 40), environments=False)
    assert sheet.ndim == 3 and sheet.shape[0] > 200


def test_obstacle_geoms_are_obstacles_walls_and_roofs_not_ground() -> None:
    m = T.build_model(K.task_terrain("alley", 5))
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) for i in np.flatnonzero(contacts.obstacle_geoms(m))}
    assert {"wall_left", "wall_right", "ceiling"} <= names
    assert not any(n.startswith("ground") or n == "floor" for n in names)
    robot = m.geom_bodyid > 0
    assert not contacts.obstacle_geoms(m)[robot].any()


def test_the_launchers_world_variables_pick_an_unknown_environment() -> None:
    """``cns up --env cave --seed 3`` sets CNS_ENV and CNS_TASK_SEED; the sim and the camera build the same world."""
    scene = K.scene_from_env({"CNS_ENV": "cave", "CNS_TASK_SEED": "3"})
    assert scene is not None and scene.name == "cave"
    again = K.build_environment("cave", 3)
    assert np.array_equal(scene.targets_m, again.targets_m) and scene.terrain.description == again.terrain.description
    assert K.scene_from_env({"CNS_TASK": "gap", "CNS_TASK_LEVEL": "2"}).name == "gap"
    assert K.scene_from_env({}) is None
