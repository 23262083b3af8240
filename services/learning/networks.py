"""Small networks shared by the trainers of every level (SAC for mid and high, LSD's φ).

References
- SAC: Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications" — the tanh-squashed
  Gaussian actor (their appendix C, the log-likelihood correction of the tanh) and twin Q critics
  with the minimum taken for the target (clipped double Q). Paper eq. (9) uses SAC for the mid
  level, eq. (11)–(18) for the high level.
- cleanrl ``sac_continuous_action.py``: the bounded log-std parameterisation
  log σ = min + ½ (max − min)(tanh(x) + 1).
- LSD (Park et al. 2022): φ is 1-Lipschitz; ``mlp(..., spectral_norm=True)`` normalises every
  linear layer (design brief §7).

Every action of cns lives in [-1, 1] (mid a = [μ, ω] ∈ [-1, 1]^12; high a^h = [δm_p, z] with
δm_p ∈ [-1, 1]^5 and z clipped into the unit disk by the high service), so the actor has no action
scale or bias: its deterministic action is tanh(mean).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

#: Activation names usable in checkpoints (``network.activation``) -> module class.
ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "silu": nn.SiLU}
LOG_STD_MIN = -5.0  # lower bound of log σ [-] (cleanrl's value)
LOG_STD_MAX = 2.0  # upper bound of log σ [-]
_TANH_EPS = 1e-6  # keeps log(1 - tanh²) finite at the saturation


def activation(name: str) -> nn.Module:
    """A fresh activation module by name (``ACTIVATIONS``); ValueError for an unknown name."""
    try:
        return ACTIVATIONS[name]()
    except KeyError:
        raise ValueError(f"unknown activation {name!r}; known: {', '.join(ACTIVATIONS)}") from None


def mlp(
    in_dim: int,
    out_dim: int,
    hidden: Sequence[int],
    act: str = "relu",
    output_act: str | None = None,
    spectral_norm: bool = False,
) -> nn.Sequential:
    """Linear -> act -> ... -> Linear [-> output_act]: ``len(hidden)`` hidden layers.

    ``spectral_norm`` wraps every linear layer in ``torch.nn.utils.parametrizations.spectral_norm``,
    which with 1-Lipschitz activations makes the whole network 1-Lipschitz (LSD's φ).
    """
    dims = [int(in_dim), *(int(h) for h in hidden), int(out_dim)]
    layers: list[nn.Module] = []
    for k in range(len(dims) - 1):
        lin = nn.Linear(dims[k], dims[k + 1])
        layers.append(nn.utils.parametrizations.spectral_norm(lin) if spectral_norm else lin)
        if k < len(dims) - 2:
            layers.append(activation(act))
    if output_act is not None:
        layers.append(activation(output_act))
    return nn.Sequential(*layers)


class TanhGaussianActor(nn.Module):
    """SAC actor π(a|o): a = tanh(u), u ~ N(mean(o), σ(o)²), every action component in (-1, 1).

    ``forward`` gives (mean, log σ); ``sample`` a reparameterised action with its log-likelihood;
    ``act(o, deterministic=True)`` tanh(mean), what a deployed policy does.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        hidden: Sequence[int] = (256, 256),
        act: str = "relu",
        log_std_min: float = LOG_STD_MIN,
        log_std_max: float = LOG_STD_MAX,
    ) -> None:
        super().__init__()
        if not hidden:
            raise ValueError("the actor needs at least one hidden layer")
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        self.hidden = tuple(int(h) for h in hidden)
        self.activation = act
        self.log_std_min = float(log_std_min)
        self.log_std_max = float(log_std_max)
        self.trunk = mlp(obs_dim, self.hidden[-1], self.hidden[:-1], act, output_act=act)
        self.mean = nn.Linear(self.hidden[-1], act_dim)
        self.log_std = nn.Linear(self.hidden[-1], act_dim)

    def network_config(self) -> dict[str, object]:
        """The constructor arguments as plain types (the checkpoint's ``network`` entry)."""
        return {
            "type": type(self).__name__,
            "hidden": list(self.hidden),
            "activation": self.activation,
            "log_std_min": self.log_std_min,
            "log_std_max": self.log_std_max,
        }

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, log σ), each (..., act_dim); log σ squashed into [log_std_min, log_std_max]."""
        h = self.trunk(obs)
        log_std = torch.tanh(self.log_std(h))
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (log_std + 1.0)
        return self.mean(h), log_std

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(a, log π(a|o) (..., 1), tanh(mean)) with a = tanh(mean + σ ε), ε ~ N(0, I).

        log π includes the change of variables of the tanh: log N(u) − Σ log(1 − tanh(u)²)
        (Haarnoja et al. 2018, appendix C).
        """
        mean, log_std = self(obs)
        std = log_std.exp()
        u = mean + std * torch.randn_like(mean)
        a = torch.tanh(u)
        log_prob = -0.5 * (((u - mean) / std) ** 2 + 2.0 * log_std + math.log(2.0 * math.pi))
        log_prob = log_prob - torch.log(1.0 - a.pow(2) + _TANH_EPS)
        return a, log_prob.sum(-1, keepdim=True), torch.tanh(mean)

    @torch.no_grad()
    def act(self, obs: torch.Tensor, deterministic: bool = True) -> torch.Tensor:
        """An action (..., act_dim) in [-1, 1]: tanh(mean) if ``deterministic``, else a sample."""
        if deterministic:
            return torch.tanh(self(obs)[0])
        return self.sample(obs)[0]


class TwinQCritic(nn.Module):
    """Two independent Q(o, a) networks (clipped double Q of SAC); ``forward`` gives (q1, q2), each (..., 1).

    A step-conditioned critic (high level, design brief §7) is this module with the step index
    appended to the observation by the trainer.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256), act: str = "relu") -> None:
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        self.q1 = mlp(obs_dim + act_dim, 1, hidden, act)
        self.q2 = mlp(obs_dim + act_dim, 1, hidden, act)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, action], dim=-1)
        return self.q1(x), self.q2(x)

    def min_q(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """min(q1, q2) (..., 1), SAC's target and actor objective."""
        q1, q2 = self(obs, action)
        return torch.minimum(q1, q2)
