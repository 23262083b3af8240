"""The depth-image student's network and loss (eq. (19)–(20)): shapes, the heading mix, the loss terms, and that
a few gradient steps fit a fixed batch (the loss can go down)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from services.high.student import (
    HEADING_TOLERANCE,
    MEMORY_DIM,
    HeadingMemory,
    LossWeights,
    StudentNet,
    StudentNetConfig,
    StudentPilot,
    headings_to_vectors,
    mix_headings,
    student_action,
    student_loss,
    vectors_to_headings,
)

pytestmark = pytest.mark.maths


def _batch(n: int, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
    depth = torch.as_tensor(rng.uniform(0.05, 3.0, (n, 64, 64)), dtype=torch.float32)
    s = torch.as_tensor(rng.normal(size=(n, 34)), dtype=torch.float32)
    d = headings_to_vectors(rng.uniform(-math.pi, math.pi, (n, 2)))
    h = torch.as_tensor(rng.normal(0.0, 0.05, (n, 121)), dtype=torch.float32)
    a = torch.as_tensor(rng.uniform(-1, 1, (n, 7)), dtype=torch.float32)
    return depth, s, d, h, a


def test_shapes_and_ranges() -> None:
    torch.manual_seed(0)
    net = StudentNet(StudentNetConfig(heading_memory=True))
    depth, s, _, _, _ = _batch(5, np.random.default_rng(0))
    out = net(depth, s, memory=torch.zeros(5, MEMORY_DIM))
    assert out.heights_m.shape == (5, 121) and out.headings.shape == (5, 2, 2) and out.action.shape == (5, 7)
    assert torch.allclose(torch.linalg.vector_norm(out.headings, dim=-1), torch.ones(5, 2), atol=1e-5)
    assert float(out.action.detach().abs().max()) <= 1.0
    a, d_rad = student_action(net, depth.numpy(), s.numpy(), memory=np.zeros((5, MEMORY_DIM), np.float32))
    assert a.shape == (5, 7) and d_rad.shape == (5, 2) and np.all(np.abs(d_rad) <= math.pi)


def test_heading_mix_is_eq_19() -> None:
    d_true = headings_to_vectors(torch.tensor([[0.0, 0.0]]))
    near = headings_to_vectors(torch.tensor([[0.5, 0.7]]))  # chord 2 sin(a/2): 0.495 < 0.6 < 0.687
    mixed = mix_headings(d_true, near)
    assert torch.allclose(mixed[0, 0], near[0, 0]) and torch.allclose(mixed[0, 1], d_true[0, 1])
    assert 2 * math.sin(0.25) < HEADING_TOLERANCE < 2 * math.sin(0.35)
    angles = torch.tensor([[1.0, -2.5]])
    assert torch.allclose(vectors_to_headings(headings_to_vectors(angles)), angles, atol=1e-6)


def test_the_action_reads_the_mix_only_with_a_true_heading() -> None:
    torch.manual_seed(1)
    net = StudentNet()
    depth, s, _, _, _ = _batch(3, np.random.default_rng(1))
    own = net(depth, s).action
    far = -net(depth, s).headings  # every true heading opposite the prediction: the mix takes the true one
    assert not torch.allclose(net(depth, s, far).action, own)
    assert torch.allclose(net(depth, s, net(depth, s).headings).action, own)


def test_loss_is_the_sum_of_its_terms_and_can_be_fitted() -> None:
    torch.manual_seed(2)
    net = StudentNet(StudentNetConfig(channels=(8, 8, 8, 8), trunk=(64, 64), actor=(64,)))
    depth, s, d, h, a = _batch(16, np.random.default_rng(2))
    w = LossWeights(action=1.0, heading=0.5, heights=2.0)
    loss, terms = student_loss(net(depth, s, d), a, d, h, w)
    expected = terms["loss_action"] + 0.5 * terms["loss_heading"] + 2.0 * terms["loss_heights"]
    assert loss.item() == pytest.approx(expected, rel=1e-5)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    first = loss.item()
    for _ in range(60):
        loss, _ = student_loss(net(depth, s, d), a, d, h, w)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert loss.item() < 0.5 * first


def _s_with_yaw(yaw_rad: float) -> np.ndarray:
    s = np.zeros((1, 34), np.float32)
    s[0, 18:22] = [math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)]  # imu_quat w, x, y, z
    return s


def test_the_heading_memory_turns_with_the_robot_and_starts_empty() -> None:
    """A target seen straight ahead, then the robot turns 90° left: the memory says it is now on the right."""
    mem = HeadingMemory(1)
    rows = np.array([0])
    assert np.array_equal(mem.inputs(_s_with_yaw(0.3), rows), np.zeros((1, MEMORY_DIM), np.float32))
    mem.update(_s_with_yaw(0.0), np.array([[0.0, math.pi / 4]]), rows)
    got = mem.inputs(_s_with_yaw(math.pi / 2), rows)[0]
    ahead_now = np.array([math.cos(-math.pi / 2), math.sin(-math.pi / 2)])
    left45_now = np.array([math.cos(-math.pi / 4), math.sin(-math.pi / 4)])
    assert np.allclose(got[:2], ahead_now, atol=1e-6) and np.allclose(got[2:4], left45_now, atol=1e-6)
    assert got[4] == 1.0
    mem.reset(np.array([True]))
    assert mem.inputs(_s_with_yaw(0.0), rows)[0, 4] == 0.0


def test_the_pilot_feeds_each_decision_the_last_one() -> None:
    """The same image and s twice: the second decision reads the first one's d̂, so a student with a memory answers
    differently than a fresh one; after a reset it answers as the first time (same inputs, same output)."""
    torch.manual_seed(4)
    net = StudentNet(StudentNetConfig(heading_memory=True)).eval()
    pilot = StudentPilot(net, 2)
    depth, s, _, _, _ = _batch(2, np.random.default_rng(4))
    s_np = s.numpy()
    s_np[:, 18:22] = [1.0, 0.0, 0.0, 0.0]
    first, _ = pilot(depth.numpy(), s_np)
    second, _ = pilot(depth.numpy(), s_np)
    assert not np.allclose(first, second)
    assert np.allclose(pilot.memory.inputs(s_np, np.arange(2))[:, 4], 1.0)  # type: ignore[union-attr]
    pilot.reset()
    again, _ = pilot(depth.numpy(), s_np)
    assert np.allclose(again, first, atol=1e-6)
    with pytest.raises(ValueError, match="heading memory"):
        net(depth, s)


def test_a_student_from_before_the_memory_loads_without_one() -> None:
    """The shipped student-v6 was written before ``heading_memory`` existed: it loads as a student without one."""
    from services.high.student import load_student
    from services.learning.checkpoint import read_checkpoint

    path = "checkpoints/student/policy.pt"
    net, _ = load_student(path)
    if "heading_memory" in read_checkpoint(path)["network"]:
        pytest.skip("the shipped student has the field; no older checkpoint in the repository")
    assert not net.cfg.heading_memory and StudentPilot(net, 1).memory is None


def test_bad_image_size_is_refused() -> None:
    with pytest.raises(ValueError, match="divisible"):
        StudentNetConfig(image_hw=(60, 64))


def test_eval_tasks_runs_a_student_with_the_camera_in_the_loop(tmp_path) -> None:
    """`cns eval tasks --policy <student.pt>`: images rendered per decision, the JSON names the student (a random
    network: plumbing, not a result)."""
    from services.high.eval import EvalTasksConfig, eval_tasks
    from services.high.student import load_student, save_student

    torch.manual_seed(3)
    path = save_student(tmp_path / "student.pt", StudentNet(), notes="random init, not trained")
    assert load_student(path)[1]["notes"] == "random init, not trained"
    cfg = EvalTasksConfig(
        policy=str(path), tasks=("gap",), levels=(5,), robots=2, runs=1, seconds=3.0, out_dir=str(tmp_path / "ev")
    )
    result = eval_tasks(replace(cfg, progress=False))
    assert result["policy_kind"] == "student" and result["student"] == str(path) and result["teachers"] == {}
    assert result["camera_noise"]["gaussian_std_m"] > 0
    assert 0.0 <= result["tasks"]["gap"]["levels"]["5"]["success_mean"] <= 1.0
