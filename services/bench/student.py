"""``cns bench student``: updates/s of the depth-image student's learner, by memory layout and torch threads.

One update is what ``cns train student``'s learner does per gradient step (``StudentTrainer.learn``): the student
network of the default ``StudentNetConfig`` on a batch of ``batch_size`` samples (depth images, s, true d and the
teacher's action), the loss of eq. (20) plus the height term (``student_loss``), backward and one Adam step. The
samples are random (the speed does not depend on the values). Layouts: ``contiguous`` (PyTorch's default NCHW) and
``channels_last`` (NHWC, ``StudentTrainConfig.channels_last``), each on 1 and on ``threads`` torch threads, taking
turns measurement by measurement so that a machine whose speed drifts drifts through all of them alike.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from services.high.student import (
    LossWeights,
    StudentNet,
    StudentNetConfig,
    headings_to_vectors,
    student_loss,
    to_channels_last,
)

LAYOUTS = ("contiguous", "channels_last")


def _update_fn(layout: str, batch_size: int, seed: int = 0):
    cfg = StudentNetConfig()
    torch.manual_seed(seed)
    net = StudentNet(cfg)
    if layout == "channels_last":
        net = to_channels_last(net)
    opt = torch.optim.Adam(net.parameters(), lr=5e-4)
    rng = np.random.default_rng(seed)
    h, w = cfg.image_hw
    depth = torch.as_tensor(rng.uniform(0.05, cfg.max_range_m, (batch_size, h, w)), dtype=torch.float32)
    s = torch.as_tensor(rng.normal(size=(batch_size, cfg.proprio_dim)), dtype=torch.float32)
    d = headings_to_vectors(rng.uniform(-np.pi, np.pi, (batch_size, 2)))
    act = torch.as_tensor(rng.uniform(-1.0, 1.0, (batch_size, cfg.act_dim)), dtype=torch.float32)
    heights = torch.as_tensor(rng.normal(0.0, 0.05, (batch_size, cfg.n_heights)), dtype=torch.float32)
    weights = LossWeights()

    def update() -> None:
        out = net(depth, s, d)
        loss, _ = student_loss(out, act, d, heights, weights)
        opt.zero_grad()
        loss.backward()
        opt.step()

    return update


def bench_student(seconds: float = 3.0, batch_size: int = 128, threads: int = 2, rounds: int = 3) -> dict:
    """Updates/s per layout and thread count (the best of ``rounds`` measurements of ``seconds / rounds`` each), and
    each layout's speed-up over contiguous on one thread."""
    counts = sorted({1, threads})
    cases = [(layout, n) for n in counts for layout in LAYOUTS]
    fns = {c: _update_fn(c[0], batch_size) for c in cases}
    before = torch.get_num_threads()
    best: dict[tuple[str, int], float] = dict.fromkeys(cases, 0.0)
    try:
        for c in cases:  # warm-up: oneDNN picks its kernels on the first calls
            torch.set_num_threads(c[1])
            for _ in range(3):
                fns[c]()
        for _ in range(rounds):
            for c in cases:
                torch.set_num_threads(c[1])
                n, t0 = 0, time.perf_counter()
                while (dt := time.perf_counter() - t0) < seconds / rounds:
                    fns[c]()
                    n += 1
                best[c] = max(best[c], n / dt)
    finally:
        torch.set_num_threads(before)
    base = best[("contiguous", 1)]
    return {
        "batch_size": batch_size,
        "updates_per_s": {f"{layout}_threads{n}": round(v, 2) for (layout, n), v in best.items()},
        "speedup_over_contiguous_threads1": {
            f"{layout}_threads{n}": round(v / base, 3) for (layout, n), v in best.items()
        },
        "torch": torch.__version__,
    }
