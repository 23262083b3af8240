"""Soft Actor-Critic, the part shared by the trainers of every level (paper eq. (9) mid, eq. (11)–(18) high).

References
- Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications": soft Bellman target with
  clipped double Q, reparameterised actor loss, automatic temperature α with a target entropy
  (their eq. (17)–(18)); Polyak-averaged target critics.
- cleanrl ``sac_continuous_action.py``: the order of the three updates and their defaults.
- Pardo et al. 2018, "Time Limits in RL": bootstrap through a time-limit truncation, not through a
  termination; the caller says which with ``not_done`` (1 for "keep bootstrapping").

What is level-specific — the reward (LSD's φ for mid, the task rewards for high), the environment, the
replay contents — stays in the level's trainer, which builds a ``SacBatch`` and calls ``Sac.update``.

``SacTrainer`` is the loop step every level's trainer shares: collect into the buffer, then the updates once warm.

``FusedTwinQCritic`` holds both Q networks in one set of (2, in, out) weights and evaluates them with
batched matrix products (``torch.baddbmm``): one op per layer instead of two, which is what bounds a
small network's update on a CPU (``cns bench train`` measures both). Same interface as
``networks.TwinQCritic``.
"""

from __future__ import annotations

import abc
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

import torch
from torch import nn

from services.learning.networks import TanhGaussianActor, TwinQCritic, activation
from services.learning.obs_norm import ObsNormaliser
from services.learning.replay import ReplayBuffer


@dataclass(frozen=True)
class SacConfig:
    """Hyperparameters of SAC (defaults: cleanrl's, with smaller networks for this CPU)."""

    hidden: tuple[int, ...] = (128, 128)
    """hidden widths of the actor and of each Q network"""
    activation: str = "relu"
    """hidden activation (``networks.ACTIVATIONS``)"""
    gamma: float = 0.99
    """discount γ of eq. (9) [-]"""
    tau: float = 0.005
    """Polyak factor of the target critics per update [-]"""
    actor_lr: float = 3e-4
    """Adam learning rate of the actor"""
    critic_lr: float = 3e-4
    """Adam learning rate of the twin critics"""
    alpha_lr: float = 3e-4
    """Adam learning rate of log α (automatic temperature)"""
    init_alpha: float = 0.1
    """initial temperature α [reward units per nat]"""
    autotune_alpha: bool = True
    """tune α to hold the policy entropy at ``target_entropy``; False keeps α = init_alpha (LSD's choice)"""
    target_entropy_per_dim: float = -1.0
    """target entropy per action dimension [nat]; Haarnoja et al. use -1 (target -act_dim)"""
    fused_critic: bool = True
    """evaluate the twin critics with batched matmuls (``FusedTwinQCritic``); False: ``TwinQCritic``"""
    actor_delay_updates: int = 0
    """train only the critics for this many first updates, so that the actor does not follow the gradients
    of a random critic out of its initial (prior) behaviour"""
    grad_clip_norm: float | None = None
    """clip the global gradient norm of each network before its step; None = no clipping"""

    def __post_init__(self) -> None:
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise ValueError(f"hidden must be non-empty positive widths, got {self.hidden}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {self.gamma}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {self.tau}")
        if not self.init_alpha > 0.0:
            raise ValueError(f"init_alpha must be > 0, got {self.init_alpha}")
        if self.actor_delay_updates < 0:
            raise ValueError(f"actor_delay_updates must be >= 0, got {self.actor_delay_updates}")


class FusedTwinQCritic(nn.Module):
    """Two Q(o, a) MLPs stored as (2, in, out) weights, evaluated together; ``forward`` gives (q1, q2)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (256, 256), act: str = "relu") -> None:
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        dims = [self.obs_dim + self.act_dim, *(int(h) for h in hidden), 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in itertools.pairwise(dims):
            bound = 1.0 / math.sqrt(fan_in)  # nn.Linear's default initialisation, per network
            self.weights.append(nn.Parameter(torch.empty(2, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(2, 1, fan_out).uniform_(-bound, bound)))
        self.act = activation(act)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, action], dim=-1)
        h = x.unsqueeze(0).expand(2, *x.shape)
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w)
            if k < last:
                h = self.act(h)
        return h[0], h[1]

    def min_q(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        q1, q2 = self(obs, action)
        return torch.minimum(q1, q2)


@dataclass
class SacBatch:
    """One minibatch for ``Sac.update``; every tensor has the batch as its first axis."""

    obs: torch.Tensor
    """(B, obs_dim) actor input at t"""
    action: torch.Tensor
    """(B, act_dim) action taken at t, in [-1, 1]"""
    reward: torch.Tensor
    """(B,) reward r_t"""
    next_obs: torch.Tensor
    """(B, obs_dim) actor input at t + 1"""
    not_done: torch.Tensor
    """(B,) 1 to bootstrap from t + 1 (running or truncated by the time limit), 0 after a termination"""
    critic_obs: torch.Tensor | None = None
    """(B, critic_obs_dim) critic input at t if it differs from ``obs`` (the high level's step index)"""
    next_critic_obs: torch.Tensor | None = None
    """(B, critic_obs_dim) critic input at t + 1"""


def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Polyak averaging θ' <- (1 − τ) θ' + τ θ, in place."""
    with torch.no_grad():
        tp: list[torch.Tensor] = list(target.parameters())
        sp: list[torch.Tensor] = list(source.parameters())
        torch._foreach_lerp_(tp, sp, tau)


def _clip(params: Sequence[nn.Parameter], max_norm: float | None) -> None:
    if max_norm is not None:
        nn.utils.clip_grad_norm_(params, max_norm)


class Sac:
    """Actor, twin critics with their targets, temperature and the three Adam optimisers."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: SacConfig = SacConfig(), critic_obs_dim: int | None = None):
        self.cfg = cfg
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.critic_obs_dim = self.obs_dim if critic_obs_dim is None else int(critic_obs_dim)
        self.actor = TanhGaussianActor(self.obs_dim, self.act_dim, cfg.hidden, cfg.activation)
        critic_cls = FusedTwinQCritic if cfg.fused_critic else TwinQCritic
        self.critic: FusedTwinQCritic | TwinQCritic = critic_cls(
            self.critic_obs_dim, self.act_dim, cfg.hidden, cfg.activation
        )
        self.critic_target: FusedTwinQCritic | TwinQCritic = critic_cls(
            self.critic_obs_dim, self.act_dim, cfg.hidden, cfg.activation
        )
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(cfg.init_alpha), requires_grad=cfg.autotune_alpha)
        self.target_entropy = cfg.target_entropy_per_dim * self.act_dim
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr) if cfg.autotune_alpha else None
        self.updates = 0

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.exp())

    def update(self, b: SacBatch) -> dict[str, float]:
        """One gradient step of the critics, the actor and α on ``b``; returns the losses and diagnostics."""
        cfg = self.cfg
        alpha = self.log_alpha.detach().exp()
        c_obs = b.obs if b.critic_obs is None else b.critic_obs
        c_next = b.next_obs if b.next_critic_obs is None else b.next_critic_obs
        # critics: soft Bellman target with clipped double Q (Haarnoja et al. 2018, eq. (5) and §5)
        with torch.no_grad():
            next_a, next_logp, _ = self.actor.sample(b.next_obs)
            q_next = self.critic_target.min_q(c_next, next_a).squeeze(-1) - alpha * next_logp.squeeze(-1)
            target = b.reward + b.not_done * cfg.gamma * q_next
        q1, q2 = self.critic(c_obs, b.action)
        critic_loss = 0.5 * ((q1.squeeze(-1) - target) ** 2).mean() + 0.5 * ((q2.squeeze(-1) - target) ** 2).mean()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        _clip(list(self.critic.parameters()), cfg.grad_clip_norm)
        self.critic_opt.step()
        soft_update(self.critic_target, self.critic, cfg.tau)
        self.updates += 1
        metrics = {"critic_loss": critic_loss.item(), "q_mean": float(q1.detach().mean()), "alpha": float(alpha)}
        if self.updates <= cfg.actor_delay_updates:
            return {**metrics, "actor_loss": float("nan"), "entropy": float("nan")}
        # actor: minimise α log π(a|o) − min Q(o, a), a reparameterised; the critics get no gradient
        self.critic.requires_grad_(False)
        a, logp, _ = self.actor.sample(b.obs)
        actor_loss = (alpha * logp.squeeze(-1) - self.critic.min_q(c_obs, a).squeeze(-1)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        _clip(list(self.actor.parameters()), cfg.grad_clip_norm)
        self.actor_opt.step()
        self.critic.requires_grad_(True)
        # temperature: hold the entropy at the target (Haarnoja et al. 2018, eq. (18))
        entropy = -logp.detach().mean()
        if self.alpha_opt is not None:
            alpha_loss = self.log_alpha * (entropy - self.target_entropy).detach()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
        return {**metrics, "actor_loss": actor_loss.item(), "entropy": float(entropy)}

    def state_dict(self) -> dict[str, object]:
        """Everything needed to resume: networks, optimisers, temperature, update counter."""
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "alpha_opt": None if self.alpha_opt is None else self.alpha_opt.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        self.actor.load_state_dict(state["actor"])  # type: ignore[arg-type]
        self.critic.load_state_dict(state["critic"])  # type: ignore[arg-type]
        self.critic_target.load_state_dict(state["critic_target"])  # type: ignore[arg-type]
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])  # type: ignore[arg-type]
        self.actor_opt.load_state_dict(state["actor_opt"])  # type: ignore[arg-type]
        self.critic_opt.load_state_dict(state["critic_opt"])  # type: ignore[arg-type]
        if self.alpha_opt is not None and state["alpha_opt"] is not None:
            self.alpha_opt.load_state_dict(state["alpha_opt"])  # type: ignore[arg-type]
        self.updates = int(state["updates"])  # type: ignore[call-overload]


class WarmUp(Protocol):
    """The fields of a level's trainer config that ``SacTrainer.learn`` reads (``LsdConfig``, ``HighSacConfig``)."""

    @property
    def learning_starts(self) -> int: ...  # transitions collected before the first update
    @property
    def updates_per_step(self) -> int: ...  # gradient updates after each vector step
    @property
    def batch_size(self) -> int: ...
    @property
    def buffer_capacity(self) -> int: ...


WarmUpT = TypeVar("WarmUpT", bound=WarmUp)


class SacTrainer(abc.ABC, Generic[WarmUpT]):
    """What a level's SAC trainer shares with the others: ``step`` = ``collect`` (the level's environment into
    ``buffer``) then ``learn``, which runs ``cfg.updates_per_step`` updates once ``cfg.learning_starts``
    transitions are collected and the buffer holds a minibatch's and a warm-up's worth (after a resume without the
    stored buffer the current policy refills it first), fitting the observation normaliser before the first.

    A subclass sets ``cfg``, ``buffer``, ``normalise`` and ``last_metrics`` and implements the abstract methods."""

    cfg: WarmUpT
    buffer: ReplayBuffer
    normalise: ObsNormaliser
    last_metrics: dict[str, float]

    @abc.abstractmethod
    def transitions(self) -> int:
        """Transitions collected so far (robots x steps of the level)."""

    @abc.abstractmethod
    def collect(self) -> list[Any]:
        """One step of every robot into ``buffer``; returns the episodes that finished."""

    @abc.abstractmethod
    def _fix_obs_norm(self) -> None:
        """Fit ``normalise`` on the buffer (the warm-up transitions)."""

    @abc.abstractmethod
    def update(self) -> dict[str, float]:
        """One gradient update; returns its metrics."""

    def step(self) -> list[Any]:
        """``collect`` then ``learn``: one pass of the training loop; returns the episodes that finished."""
        finished = self.collect()
        self.learn()
        return finished

    def learn(self) -> None:
        """``cfg.updates_per_step`` updates once warm (see the class docstring)."""
        cfg = self.cfg
        min_buffer = max(cfg.batch_size, min(cfg.learning_starts, cfg.buffer_capacity))
        if self.transitions() < cfg.learning_starts or len(self.buffer) < min_buffer:
            return
        if not self.normalise.fitted:
            self._fix_obs_norm()
        for _ in range(cfg.updates_per_step):
            self.last_metrics = self.update()
