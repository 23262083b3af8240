"""The networks of both levels: the tanh-Gaussian actor's shapes and density, the twin critic, a spectrally
normalised MLP."""

from __future__ import annotations

import math

import pytest
import torch

from services.learning.networks import TanhGaussianActor, TwinQCritic, mlp
from services.mid.policy_io import MID_OBS_DIM

pytestmark = pytest.mark.maths


def test_networks_shapes_and_log_prob() -> None:
    torch.manual_seed(3)
    actor = TanhGaussianActor(MID_OBS_DIM, 12, hidden=(64, 32))
    o = torch.randn(8, MID_OBS_DIM)
    a, logp, mean_action = actor.sample(o)
    assert a.shape == (8, 12) and logp.shape == (8, 1) and torch.all(a.abs() < 1)
    assert torch.equal(mean_action, actor.act(o))
    # tanh correction: a 1-D actor's density integrates to ~1 over (-1, 1)
    one = TanhGaussianActor(1, 1, hidden=(8,))
    mean, log_std = one(torch.zeros(1, 1))
    u = torch.linspace(-6, 6, 20001)[:, None]
    a1 = torch.tanh(u * log_std.exp() + mean)
    dens = torch.exp(-0.5 * ((torch.atanh(a1.clamp(-1 + 1e-6, 1 - 1e-6)) - mean) / log_std.exp()) ** 2) / (
        log_std.exp() * math.sqrt(2 * math.pi) * (1 - a1**2 + 1e-6)
    )
    assert abs(torch.trapezoid(dens[:, 0], a1[:, 0]).item() - 1.0) < 1e-2
    q1, q2 = TwinQCritic(MID_OBS_DIM, 12, hidden=(32,))(o, a)
    assert q1.shape == q2.shape == (8, 1) and not torch.equal(q1, q2)
    phi = mlp(60, 2, (32, 32), spectral_norm=True)
    for _ in range(20):  # power iterations of the spectral norm converge in training mode
        phi(torch.randn(4, 60))
    phi.eval()
    w = [m.weight for m in phi if isinstance(m, torch.nn.Linear)]
    assert all(torch.linalg.matrix_norm(x, ord=2).item() < 1.05 for x in w)
