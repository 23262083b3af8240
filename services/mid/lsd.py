"""Skill discovery of the mid level: LSD (Park et al. 2022) with SAC on N robots, Methods §3.3, eq. (6)–(10).

The algorithm, top to bottom (``LsdTrainer.step``; docs/mid_training.md says more):

1. Each robot runs episodes of ``episode_steps`` mid steps (0.06 s each). At the start of an episode it
   draws a skill z uniformly in the unit disk (eq. (10)) and a morphology m_p uniformly from Table 1;
   the lateral pathway sets ω_m = u(‖z‖) Ω from ‖z‖.
2. The policy π(a | s, z) acts on o = [s, z] (``MID_OBS_LAYOUT``, exactly what the mid service feeds it),
   a = [μ, ω] ∈ [-1, 1]^12 held for 12 ticks. The actor starts near μ = ``init_mu``, ω = ``init_omega`` with
   a small std, where the CPG's gait is safe; the first ``learning_starts`` transitions use ``warmup_actions``.
3. Each transition stores o, a, o', the φ input of s^d and s'^d, z, the motion reward r^m = −w_z v_z²
   (eq. (7), v_z the torso's world vertical velocity at the end of the step) and ``not_done``: 0 after a
   fall (termination), 1 otherwise, so a time-limit truncation bootstraps (Pardo et al. 2018).
4. After every vector step, ``updates_per_step`` gradient updates, each on one minibatch:
   a. φ: minimise −mean((φ(s'^d) − φ(s^d))ᵀ z) (the LSD repository's loss, eq. (6)); φ is 1-Lipschitz
      by spectral normalisation of every linear layer with ReLU between them (the constraint of eq. (6));
   b. reward with the updated φ, no gradient: r = (φ(s'^d) − φ(s^d))ᵀ z − w_z v_z² (eq. (8)), minus
      ``fall_penalty`` on a fall (a deviation, see ``LsdConfig.fall_penalty``), times ``reward_scale``;
   c. SAC (``services.learning.sac``) on r: critics, actor, temperature, target critics (eq. (9)).

The φ input (``phi_input``, a deviation) is a subset of s^d (``SD_LAYOUT``); the paper feeds all of it, but the
policy sets the oscillator rates and amplitudes in s^d directly, and a 1-Lipschitz φ over them pays more than
walking (design brief §7 pitfall). ``"xy"`` (the torso's world xy) makes the skills locomotion skills.

Observation normalisation: clip((o − mean) / std, ±``obs_norm_clip``), frozen from the warm-up (quaternion and
z kept as they are); stored as the checkpoint's ``obs_norm``, which the mid service applies to the raw o.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from services.cpg.cpg import N_ACTION
from services.cpg.morphology import sample_morphology
from services.cpg.oscillator import CpgVariant
from services.learning.networks import TanhGaussianActor, mlp
from services.learning.obs_norm import ObsNormaliser, layout_slice
from services.learning.replay import ReplayBuffer
from services.learning.sac import Sac, SacBatch, SacConfig, SacTrainer
from services.mid.policy_io import MID_OBS_DIM, MID_OBS_LAYOUT
from services.mid.skills import OBS_HIGH, OBS_LOW, W_VZ, Z_DIM, sample_z
from services.runtime.observations import SD, SD_DIM, SD_LAYOUT
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime

#: φ input subsets of s^d (``observations.SD_LAYOUT`` field names; "xy" = the first two values of xyz).
PHI_INPUTS: dict[str, tuple[str, ...]] = {
    "xy": ("xy",),
    "xyz": ("xyz",),
    "body": ("xyz", "rpy", "lin_vel", "ang_vel"),
    "full": tuple(f.name for f in SD_LAYOUT),
}
WARMUP_ACTIONS: tuple[str, ...] = ("prior", "policy", "uniform")
#: CPG variants a mid policy is trained on: the paper's and the NoAlpha baseline's (docs/baselines.md).
MID_CPG_VARIANTS: tuple[str, ...] = (CpgVariant.PAPER.value, CpgVariant.NO_ALPHA.value)
"""what ``LsdConfig.warmup_actions`` may name"""
#: Fields of o that keep their raw scale in the observation normalisation (they live in [-1, 1]).
UNSCALED_OBS_FIELDS: tuple[str, ...] = ("imu_quat", "z")
VZ_INDEX = SD["lin_vel"].start + 2  # s^d index of the torso's world vertical velocity v_z [m/s]
OBS_STD_FLOOR = 1e-3  # smallest std of the observation normalisation, in the field's units


def phi_input_index(name: str) -> np.ndarray:
    """Indices into s^d (60,) of the φ input subset ``name`` (``PHI_INPUTS``)."""
    if name not in PHI_INPUTS:
        raise ValueError(f"unknown phi_input {name!r}; known: {', '.join(PHI_INPUTS)}")
    parts = []
    for f in PHI_INPUTS[name]:
        sl = slice(SD["xyz"].start, SD["xyz"].start + 2) if f == "xy" else SD[f]
        parts.append(np.arange(sl.start, sl.stop))
    return np.concatenate(parts)


@dataclass(frozen=True)
class LsdConfig:
    """Every hyperparameter of mid-level skill discovery (docs/mid_training.md explains the defaults)."""

    n_robots: int = 32
    """robots stepped together in one VecRuntime (transitions per vector step)"""
    episode_steps: int = 200
    """episode length [mid steps of 0.06 s]; 200 = 12 s, LSD's trajectory length; truncation bootstraps"""
    phi_input: str = "xy"
    """φ input, a subset of s^d (``PHI_INPUTS``: xy, xyz, body, full)"""
    phi_hidden: tuple[int, ...] = (64, 64)
    """hidden widths of φ (every linear layer spectrally normalised, ReLU)"""
    phi_lr: float = 1e-4
    """Adam learning rate of φ (LSD: 3e-5 with 1024-wide nets and minibatch 2048)"""
    w_z: float = W_VZ
    """w_z of eq. (7), weight of the v_z² penalty [s²/m²]"""
    fall_penalty: float = 2.0
    """reward added once at a fall (the terminal transition), in the units of eq. (8) [m of φ progress].
    Deviation from the paper, which is silent on falls: with termination alone an early fall pays (it ends
    the −w_z v_z² penalties, and a fall moves the torso along z); 0 = eq. (8) alone"""
    reward_scale: float = 10.0
    """factor on r of eq. (8) before SAC (per-step displacements are ~1 cm; this brings r to ~0.1)"""
    sac: SacConfig = field(default_factory=lambda: SacConfig(init_alpha=0.01, actor_delay_updates=2000))
    """SAC hyperparameters (networks, γ, τ, learning rates, temperature). α starts at LSD's 0.01, because a
    larger entropy bonus outweighs r and widens the policy out of the safe gait; the critics learn alone for
    the first 2000 updates, because an actor that follows a random critic leaves the safe gait"""
    batch_size: int = 512
    """minibatch size of every update (φ and SAC share it)"""
    updates_per_step: int = 4
    """gradient updates after each vector step; update-to-data ratio = updates_per_step / n_robots"""
    buffer_capacity: int = 1_000_000
    """replay buffer size [transitions]"""
    learning_starts: int = 10_000
    """transitions collected before the first update (they also fix obs_norm)"""
    warmup_actions: str = "prior"
    """actions before the first update: "prior" (tanh(atanh(a_init) + ``warmup_noise`` ε), around the actor's
    initial mean), "policy" (the initial actor sampled on unnormalised o) or "uniform" in [-1, 1]"""
    warmup_noise: float = 0.1
    """std of the pre-tanh Gaussian noise of the "prior" warm-up"""
    init_mu: float = -0.75
    """initial mean command μ of the actor (its mean-head bias is atanh of it). Eq. (4) strides grow with
    r − 1 = f(μ) − 1, so the actor starts at short strides, where the gait is safe"""
    init_omega: float = 0.0
    """initial mean command ω (equal on all legs keeps the tripod of eq. (2): θ̇ = ω_m / 2 everywhere)"""
    init_std: float = 0.1
    """initial pre-tanh std of the actor. Small, because ω is a phase-rate command: white noise on it is
    integrated into the phases θ and breaks the tripod"""
    obs_norm_clip: float = 10.0
    """bound of the normalised observation [-]"""
    stagger_start: bool = True
    """the first episodes last a random 1..episode_steps steps, so robots do not all reset together"""
    nthread: int = 2
    """physics threads of mujoco.rollout"""
    seed: int = 0
    """seed of z, morphology, initial-state noise, minibatches and network initialisation"""
    cpg_variant: str = CpgVariant.PAPER.value
    """oscillator the skills are learned on (``MID_CPG_VARIANTS``): "paper" (eq. (1)) or "no_alpha" (the NoAlpha
    baseline of Fig. 4c: φ = θ, no α, no phase coupling; docs/baselines.md)"""

    def __post_init__(self) -> None:
        phi_input_index(self.phi_input)
        if self.cpg_variant not in MID_CPG_VARIANTS:
            raise ValueError(f"cpg_variant must be one of {MID_CPG_VARIANTS}, got {self.cpg_variant!r}")
        if self.warmup_actions not in WARMUP_ACTIONS:
            raise ValueError(f"warmup_actions must be one of {WARMUP_ACTIONS}, got {self.warmup_actions!r}")
        if not (abs(self.init_mu) < 1.0 and abs(self.init_omega) < 1.0):
            raise ValueError("init_mu and init_omega must lie in (-1, 1)")
        if not (self.init_std > 0 and self.warmup_noise >= 0):
            raise ValueError("init_std must be > 0 and warmup_noise >= 0")
        for name in ("n_robots", "episode_steps", "batch_size", "buffer_capacity", "nthread"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.updates_per_step < 0 or self.learning_starts < 0:
            raise ValueError("updates_per_step and learning_starts must be >= 0")
        if not (self.reward_scale > 0 and self.phi_lr > 0 and self.obs_norm_clip > 0):
            raise ValueError("reward_scale, phi_lr and obs_norm_clip must be > 0")
        if self.w_z < 0 or self.fall_penalty < 0:
            raise ValueError("w_z and fall_penalty must be >= 0")


def make_phi(in_dim: int, hidden: tuple[int, ...]) -> nn.Sequential:
    """φ: R^in -> R^2, every linear layer spectrally normalised, ReLU between: 1-Lipschitz (eq. (6))."""
    return mlp(in_dim, Z_DIM, hidden, act="relu", spectral_norm=True)


def lsd_reward(
    phi: nn.Module, phi_in: torch.Tensor, next_phi_in: torch.Tensor, z: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """(r^lsd (B,), Δφ (B, 2)) with r^lsd = (φ(s'^d) − φ(s^d))ᵀ z, eq. (8); one φ pass over both states."""
    b = phi_in.shape[0]
    out = phi(torch.cat([phi_in, next_phi_in]))
    dphi = out[b:] - out[:b]
    return (dphi * z).sum(-1), dphi


def prior_action(mu: float, omega: float) -> np.ndarray:
    """a = [μ × 6, ω × 6] (12,)."""
    return np.array([mu] * (N_ACTION // 2) + [omega] * (N_ACTION // 2))


@torch.no_grad()
def init_action_prior(actor: TanhGaussianActor, mu: float, omega: float, std: float, gain: float = 0.1) -> None:
    """Start the actor at mean action a = [μ, ..., ω, ...] with pre-tanh std ``std``: the mean head's bias is
    atanh(a), the log-std head's bias gives log σ = ln std, and both heads' weights are scaled by ``gain``
    (the outputs then depend little on o at first). Only the initialisation; SAC moves it."""
    actor.mean.bias.copy_(torch.atanh(torch.as_tensor(prior_action(mu, omega), dtype=torch.float32)))
    actor.mean.weight.mul_(gain)
    lo, hi = actor.log_std_min, actor.log_std_max  # log σ = lo + (hi − lo)(tanh(x) + 1) / 2
    x = math.atanh(2.0 * (math.log(std) - lo) / (hi - lo) - 1.0)
    actor.log_std.bias.fill_(x)
    actor.log_std.weight.mul_(gain)


def policy_observation(rt: VecRuntime, z: np.ndarray) -> np.ndarray:
    """o = [s, z] (N, 36) float32 clipped to the skill environment's bounds: ``MID_OBS_LAYOUT``, the input
    ``policy_io.mid_observation`` builds on the bus and ``cns/HexapodSkill-v0`` returns."""
    return np.clip(np.concatenate([rt.proprioception(), z], axis=1), OBS_LOW, OBS_HIGH).astype(np.float32)


def motion_reward(vz_m_s: np.ndarray, w_z: float = W_VZ) -> np.ndarray:
    """r^m = −w_z v_z², eq. (7), v_z [m/s]."""
    return -w_z * np.asarray(vz_m_s) ** 2


class SkillEnv:
    """The mid level's training task on N robots of one VecRuntime: eq. (10) z and Table 1 morphology per
    episode, the policy input o = [s, z], the φ input and r^m; episodes end by a fall or the time limit."""

    def __init__(
        self,
        n: int,
        episode_steps: int,
        phi_index: np.ndarray,
        seed: int,
        nthread: int = 2,
        variant: CpgVariant = CpgVariant.PAPER,
    ) -> None:
        self.n = n
        self.episode_steps = episode_steps
        self.phi_index = phi_index
        self.rng = np.random.default_rng(seed)
        self.rt = VecRuntime(RuntimeConfig(n_robots=n, seed=seed + 1, nthread=nthread, variant=variant))
        self.z = np.zeros((n, Z_DIM))
        self.steps = np.zeros(n, dtype=np.int64)
        self.limit = np.full(n, episode_steps, dtype=np.int64)  # time limit of the current episode
        self.reset(np.ones(n, dtype=bool))

    def reset(self, mask: np.ndarray) -> None:
        """New episodes for the robots in ``mask``: Table 1 morphology, eq. (10) z, ω_m from ‖z‖."""
        k = int(mask.sum())
        if k == 0:
            return
        self.rt.cpg.morphology[mask] = sample_morphology(self.rng, k)
        self.z[mask] = sample_z(self.rng, k)
        self.rt.set_lateral(None, np.linalg.norm(self.z, axis=1))  # lateral pathway: ω_m = u(‖z‖) Ω
        self.rt.reset(mask)
        self.steps[mask] = 0
        self.limit[mask] = self.episode_steps

    def observation(self) -> np.ndarray:
        """o = [s, z] (N, 36), ``policy_observation``."""
        return policy_observation(self.rt, self.z)

    def skill_state(self) -> np.ndarray:
        return self.rt.skill_state()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One mid step of every robot; returns s'^d (N, 60), fell (N,), truncated (N,)."""
        self.rt.step_mid(action)
        self.steps += 1
        return self.rt.skill_state(), self.rt.fallen(), self.steps >= self.limit

    def close(self) -> None:
        self.rt.close()


@dataclass
class EpisodeStats:
    """What one finished episode did; φ distances with the φ of its end."""

    z: np.ndarray
    """(2,) skill"""
    xy_m: np.ndarray
    """(2,) torso displacement over the episode, world [m]"""
    dphi: np.ndarray
    """(2,) φ(s^d_T) − φ(s^d_0)"""
    motion_return: float
    """Σ r^m [-]"""
    steps: int
    fell: bool


class LsdTrainer(SacTrainer[LsdConfig]):
    """State of a training run (runtime, buffer, networks, counters) and its step; see the module docstring."""

    def __init__(self, cfg: LsdConfig) -> None:
        self.cfg = cfg
        torch.manual_seed(cfg.seed)
        self.phi_index = phi_input_index(cfg.phi_input)
        self.env = SkillEnv(
            cfg.n_robots, cfg.episode_steps, self.phi_index, cfg.seed, cfg.nthread, CpgVariant(cfg.cpg_variant)
        )
        self.rng = np.random.default_rng(cfg.seed + 2)  # actions during warm-up, minibatches
        d = len(self.phi_index)
        self.buffer = ReplayBuffer(
            cfg.buffer_capacity,
            {
                "obs": (MID_OBS_DIM,),
                "action": (N_ACTION,),
                "next_obs": (MID_OBS_DIM,),
                "phi_in": (d,),
                "next_phi_in": (d,),
                "z": (Z_DIM,),
                "motion_reward": (),
                "not_done": (),
            },
        )
        self.sac = Sac(MID_OBS_DIM, N_ACTION, cfg.sac)
        init_action_prior(self.sac.actor, cfg.init_mu, cfg.init_omega, cfg.init_std)
        self._prior_u = np.arctanh(prior_action(cfg.init_mu, cfg.init_omega))  # pre-tanh prior mean
        self.phi = make_phi(d, cfg.phi_hidden)
        self.phi_opt = torch.optim.Adam(self.phi.parameters(), lr=cfg.phi_lr)
        self.normalise = ObsNormaliser(MID_OBS_DIM, cfg.obs_norm_clip)  # fitted by the first update
        self.env_steps = 0  # transitions collected
        self.episodes = 0  # episodes finished
        self.last_metrics: dict[str, float] = {}
        self._start_episodes(np.ones(cfg.n_robots, dtype=bool))
        if cfg.stagger_start:
            self.env.limit[:] = self.rng.integers(1, cfg.episode_steps + 1, size=cfg.n_robots)
        self._logged = ~np.full(cfg.n_robots, cfg.stagger_start)  # staggered first episodes are not logged
        self._obs = self.env.observation()
        self._sd = self.env.skill_state()

    # -- episodes --------------------------------------------------------------------------------
    def _start_episodes(self, mask: np.ndarray) -> None:
        """Bookkeeping of new episodes (the env already reset them)."""
        if not hasattr(self, "_xy0"):
            n = self.cfg.n_robots
            self._xy0 = np.zeros((n, 2))
            self._sd0 = np.zeros((n, SD_DIM))
            self._motion_return = np.zeros(n)
        self._xy0[mask] = self.env.rt.torso_xyz()[mask, :2]
        self._sd0[mask] = self.env.skill_state()[mask]
        self._motion_return[mask] = 0.0

    # -- networks --------------------------------------------------------------------------------
    def _fix_obs_norm(self) -> None:
        """Mean and std of o over the warm-up transitions, frozen from here on."""
        obs = self.buffer.data["obs"][: len(self.buffer)]
        self.normalise.fit(
            obs, OBS_STD_FLOOR, unscaled=[layout_slice(MID_OBS_LAYOUT, name) for name in UNSCALED_OBS_FIELDS]
        )

    @torch.no_grad()
    def phi_of(self, sd: np.ndarray) -> np.ndarray:
        """φ(s^d) (k, 2) for s^d rows (k, 60), without a power iteration (eval mode)."""
        self.phi.eval()
        out = self.phi(torch.as_tensor(sd[:, self.phi_index], dtype=torch.float32)).numpy()
        self.phi.train()
        return out

    # -- the algorithm ---------------------------------------------------------------------------
    def transitions(self) -> int:
        return self.env_steps

    def collect(self) -> list[EpisodeStats]:
        """One vector step of all robots into the buffer (steps 1–3 of the module docstring); returns the
        episodes that finished in this step."""
        cfg, env = self.cfg, self.env
        warmup = self.env_steps < cfg.learning_starts and cfg.warmup_actions != "policy"
        if warmup and cfg.warmup_actions == "uniform":
            action = self.rng.uniform(-1.0, 1.0, size=(cfg.n_robots, N_ACTION)).astype(np.float32)
        elif warmup:  # "prior": noise around the actor's initial mean
            noise = cfg.warmup_noise * self.rng.standard_normal((cfg.n_robots, N_ACTION))
            action = np.tanh(self._prior_u + noise).astype(np.float32)
        else:
            with torch.no_grad():
                action = self.sac.actor.sample(self.normalise(torch.from_numpy(self._obs)))[0].numpy()
        next_sd, fell, truncated = env.step(action)
        next_obs = env.observation()
        r_m = motion_reward(next_sd[:, VZ_INDEX], cfg.w_z)
        self.buffer.add(
            obs=self._obs,
            action=action,
            next_obs=next_obs,
            phi_in=self._sd[:, self.phi_index],
            next_phi_in=next_sd[:, self.phi_index],
            z=env.z,
            motion_reward=r_m,
            not_done=(~fell).astype(np.float32),  # truncation bootstraps, a fall does not
        )
        self._motion_return += r_m
        self.env_steps += cfg.n_robots
        done = fell | truncated
        finished: list[EpisodeStats] = []
        if done.any():
            logged = done & self._logged
            if logged.any():
                dphi = self.phi_of(next_sd[logged]) - self.phi_of(self._sd0[logged])
                xy = env.rt.torso_xyz()[logged, :2] - self._xy0[logged]
                for k, i in enumerate(np.flatnonzero(logged)):
                    finished.append(
                        EpisodeStats(
                            env.z[i].copy(),
                            xy[k],
                            dphi[k],
                            float(self._motion_return[i]),
                            int(env.steps[i]),
                            bool(fell[i]),
                        )
                    )
            self.episodes += int(done.sum())
            env.reset(done)
            self._start_episodes(done)
            self._logged |= done
            next_obs = env.observation()
            next_sd = env.skill_state()
        self._obs, self._sd = next_obs, next_sd
        return finished

    def update(self) -> dict[str, float]:
        """One gradient step of φ (4a) and of SAC on the LSD reward with the new φ (4b, 4c)."""
        cfg = self.cfg
        b = self.buffer.sample(cfg.batch_size, self.rng)
        # 4a. φ: maximise (φ(s') − φ(s))ᵀ z under the 1-Lipschitz constraint (spectral norm)
        r_lsd, _ = lsd_reward(self.phi, b["phi_in"], b["next_phi_in"], b["z"])
        phi_loss = -r_lsd.mean()
        self.phi_opt.zero_grad(set_to_none=True)
        phi_loss.backward()
        self.phi_opt.step()
        # 4b. eq. (8) with the updated φ, and the fall penalty on terminal transitions (not_done = 0)
        with torch.no_grad():
            r_lsd, _ = lsd_reward(self.phi, b["phi_in"], b["next_phi_in"], b["z"])
            fell = 1.0 - b["not_done"]
            reward = cfg.reward_scale * (r_lsd + b["motion_reward"] - cfg.fall_penalty * fell)
        # 4c. SAC
        metrics = self.sac.update(
            SacBatch(
                obs=self.normalise(b["obs"]),
                action=b["action"],
                reward=reward,
                next_obs=self.normalise(b["next_obs"]),
                not_done=b["not_done"],
            )
        )
        metrics["phi_loss"] = float(phi_loss.detach())
        metrics["reward_lsd"] = float(r_lsd.mean())
        metrics["reward_motion"] = float(b["motion_reward"].mean())
        return metrics

    # -- resuming --------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, object]:
        """Everything but the replay buffer (``buffer.state_dict()``): networks, optimisers, obs_norm,
        counters and the RNG states. The robots' episodes in progress are not kept: a resumed run starts
        new episodes."""
        return {
            "sac": self.sac.state_dict(),
            "phi": self.phi.state_dict(),
            "phi_opt": self.phi_opt.state_dict(),
            **self.normalise.state_dict(),
            "env_steps": self.env_steps,
            "episodes": self.episodes,
            "rng": self.rng.bit_generator.state,
            "env_rng": self.env.rng.bit_generator.state,
            "runtime_rng": self.env.rt.rng.bit_generator.state,
            "torch_rng": torch.random.get_rng_state(),
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        self.sac.load_state_dict(state["sac"])  # type: ignore[arg-type]
        self.phi.load_state_dict(state["phi"])  # type: ignore[arg-type]
        self.phi_opt.load_state_dict(state["phi_opt"])  # type: ignore[arg-type]
        self.normalise.load_state_dict(state)
        self.env_steps = int(state["env_steps"])  # type: ignore[call-overload]
        self.episodes = int(state["episodes"])  # type: ignore[call-overload]
        self.rng.bit_generator.state = state["rng"]  # type: ignore[assignment]
        self.env.rng.bit_generator.state = state["env_rng"]  # type: ignore[assignment]
        self.env.rt.rng.bit_generator.state = state["runtime_rng"]  # type: ignore[assignment]
        torch.random.set_rng_state(state["torch_rng"])  # type: ignore[arg-type]
        # new episodes for every robot, drawn from the restored streams
        every = np.ones(self.cfg.n_robots, dtype=bool)
        self.env.reset(every)
        self._start_episodes(every)
        self._logged[:] = True
        self._obs, self._sd = self.env.observation(), self.env.skill_state()

    def close(self) -> None:
        self.env.close()


def direction_coverage_deg(headings_rad: np.ndarray) -> float:
    """360° minus the largest angular gap between headings (NaNs dropped); 0 for fewer than two."""
    h = np.sort(np.mod(headings_rad[np.isfinite(headings_rad)], 2 * math.pi))
    if len(h) < 2:
        return 0.0
    gaps = np.diff(np.r_[h, h[0] + 2 * math.pi])
    return float(360.0 - np.degrees(gaps.max()))
