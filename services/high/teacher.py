"""The high-level teacher η(a^h | s, s^e): SAC with a step-conditioned critic, Methods §3.4, eq. (11)–(18).

The algorithm, top to bottom (``TeacherTrainer.step``; docs/high_training.md says more):

1. N robots on the five levels of ONE task (``HighTaskEnv``, ``tasks=(task,)``), the frozen mid policy and the
   CPG underneath; each robot's level d_l of eq. (12) is set by ``curriculum.Curriculum`` after every episode.
2. Every decision (0.6 s) the actor acts on the normalised o (``HIGH_OBS_LAYOUT``) with a^h = [δm_p, z] ∈
   [-1, 1]^7 (``policy_io.decode_action``); the first ``learning_starts`` decisions are uniform in [-1, 1]^7.
3. A transition stores o, a^h, r^h (eq. (12), ``services.high.env``), o', the decision step t of o within its
   episode, the robot's level and ``not_done``.
4. After every vector decision, ``updates_per_step`` SAC updates (``services.learning.sac``).

Step-conditioned critic (our reading of the paper's name; its reference is not available): the twin critics are
Q(o, a, t/T), t the decision within the episode (T = 100), the target uses (t + 1)/T with o'. The actor does not
see t: the deployed policy has no episode clock. ``critic_sees_level`` (an addition) also gives the critics
d_l / 5: the reward scales with d_l, which o does not show.

Ends of an episode (``not_done`` = 0: no bootstrap):

- a fall terminates, with no penalty: eq. (12) pays a positive reward per decision, so a fall costs what it forgoes;
- time-up terminates (``timeout_bootstraps`` False): eq. (11) is a finite sum, which a critic that sees t can
  represent (Pardo et al. 2018, "Time Limits in Reinforcement Learning");
- a success bootstraps from Q(o_goal, (t + 1)/T) (``success_bootstraps``, a deviation): with a terminal success
  the positive per-decision reward would make arriving early a loss;
- with ``success_pays_best`` (a deviation, off by default) the goal is an absorbing state paying eq. (12)'s best
  per-decision reward for the decisions left (``goal_value``): arriving sooner then gains, as r_T of eq. (18)
  intends.

Observation normalisation: clip((o − mean) / std, ±``obs_norm_clip``), frozen at the first update from the
warm-up: per component for s (the quaternion unscaled), one pooled mean and std for the heights (std ≥
``height_std_floor_m``, because the level-1 warm-up's heights hardly vary), the headings unscaled. Stored as the
checkpoint's ``obs_norm``, which ``load_policy`` applies.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from services.high import rewards as R
from services.high.baselines import pathways
from services.high.curriculum import Curriculum
from services.high.env import COLLISION_FORCES, HighEnvConfig, HighStep, HighTaskEnv
from services.high.policy_io import HIGH_OBS_LAYOUT
from services.learning.checkpoint import Policy, load_policy
from services.learning.obs_norm import ObsNormaliser, layout_slice
from services.learning.replay import ReplayBuffer
from services.learning.sac import Sac, SacBatch, SacConfig, SacTrainer
from services.sim import tasks as K
from services.sim.targets import EPISODE_S

WARMUP_ACTIONS: tuple[str, ...] = ("uniform", "policy")
OBS_STD_FLOOR = 1e-3
"""smallest std of a component of s in the observation normalisation, in its units"""
UNSCALED_OBS_FIELDS: tuple[str, ...] = ("imu_quat", "target_heading")
"""fields of o kept at their raw scale (quaternion in [-1, 1], headings in radians)"""
POOLED_OBS_FIELDS: tuple[str, ...] = ("heights",)
"""fields of o normalised with one mean and std over all their components"""


def obs_layout(n_heights: int) -> tuple[tuple[str, int], ...]:
    """``HIGH_OBS_LAYOUT`` with the height grid's size filled in (the layout a checkpoint stores)."""
    return tuple((name, int(n_heights) if size is None else int(size)) for name, size in HIGH_OBS_LAYOUT)


@dataclass(frozen=True)
class HighSacConfig:
    """Every hyperparameter of the teacher's training (docs/high_training.md explains the defaults)."""

    task: str = "gap"
    """the task (``stairs``, ``gap``, ``alley``, ``slope``); its five levels form the curriculum"""
    n_robots: int = 32
    """robots stepped together (transitions per vector decision)"""
    episode_s: float = EPISODE_S
    """episode length [s]; 60 s = T = 100 decisions, the Fig. 4c protocol's"""
    initial_level: int = 1
    """level every robot starts the curriculum at"""
    curriculum_keep_top: bool = False
    """never send a robot down from level 5 (``Curriculum.keep_top``; not the paper's rule)"""
    curriculum_random_share: float = 0.0
    """probability that a finished robot goes to a uniformly random level (``Curriculum.random_share``; not
    the paper's rule)"""
    collision_force: str = "net"
    """f of eq. (17): the foot's net contact force ("net") or each of its contacts ("contact")"""
    heading: str = "motion"
    """d_c of eq. (15): the direction of motion ("motion") or the torso's forward axis ("yaw")"""
    sac: SacConfig = field(default_factory=lambda: SacConfig(hidden=(128, 128), init_alpha=0.1))
    """SAC hyperparameters: actor and each critic 128 x 128 ReLU (256 x 256 halves the updates/s), γ 0.99
    (~ the horizon T = 100), τ 0.005, learning rates 3e-4, α auto-tuned from 0.1 to a target entropy of −7 (−1 per
    action dimension)"""
    step_conditioned: bool = True
    """the critics see t/T, the decision step within the episode (the paper's step-conditioned critic)"""
    critic_sees_level: bool = True
    """the critics also see d_l / 5 (an addition: the reward scales with d_l, which o does not show)"""
    timeout_bootstraps: bool = False
    """bootstrap after the episode's last decision (a truncation); False: time-up terminates (finite horizon,
    eq. (11)). Set True with ``step_conditioned`` False, where the critic cannot know the time left"""
    success_bootstraps: bool = True
    """bootstrap after a success (a deviation: a terminal success would make arriving early a loss); False:
    success terminates"""
    success_pays_best: bool = False
    """a success is an absorbing goal paying eq. (12)'s best per-decision reward for the decisions left (a
    deviation: arriving sooner gains); overrides ``success_bootstraps``"""
    reward_scale: float = 1.0
    """factor on r^h of eq. (12) before SAC (r^h is ~0.5–4 per decision already)"""
    batch_size: int = 256
    """minibatch size of every update"""
    updates_per_step: int = 8
    """gradient updates after each vector decision; update-to-data ratio = updates_per_step / n_robots = 1/4"""
    buffer_capacity: int = 300_000
    """replay buffer size [decisions] (~390 MB when full)"""
    learning_starts: int = 4_000
    """decisions collected (with ``warmup_actions``) before the first update; they also fix obs_norm"""
    warmup_actions: str = "uniform"
    """actions before the first update: "uniform" in [-1, 1]^7 or "policy" (the initial actor, sampled)"""
    obs_norm_clip: float = 10.0
    """bound of the normalised observation [-]"""
    height_std_floor_m: float = 0.05
    """smallest std [m] of the pooled height normalisation"""
    nthread: int = 2
    """physics threads of mujoco.rollout"""
    seed: int = 0
    """seed of the env (initial-state noise, targets), warm-up actions, minibatches and network initialisation"""
    baseline: str | None = None
    """train a Fig. 4c baseline instead of the proposed method's teacher (noalpha, novpath, nolpath, cpgrl;
    docs/baselines.md): its CPG, its action and its pathways, the recipe otherwise unchanged"""

    broken_legs: tuple[str, ...] = ()
    """legs broken in every episode (Fig. 5; ``services.sim.damage``: held folded, read as such)"""
    init_from: str = ""
    """a teacher checkpoint whose actor and observation normalisation the run starts from (relearning after damage,
    Fig. 5); the critics start fresh: ``sac.actor_delay_updates`` lets them learn the actor's values first"""

    def __post_init__(self) -> None:
        K.Task(self.task)  # ValueError for an unknown task
        pathways(self.baseline)  # ValueError for an unknown baseline
        if self.warmup_actions not in WARMUP_ACTIONS:
            raise ValueError(f"warmup_actions must be one of {WARMUP_ACTIONS}, got {self.warmup_actions!r}")
        if self.heading not in ("motion", "yaw"):
            raise ValueError(f"heading must be 'motion' or 'yaw', got {self.heading!r}")
        if self.collision_force not in COLLISION_FORCES:
            raise ValueError(f"collision_force must be one of {COLLISION_FORCES}, got {self.collision_force!r}")
        if not 1 <= self.initial_level <= K.N_LEVELS:
            raise ValueError(f"initial_level must be in 1..{K.N_LEVELS}, got {self.initial_level}")
        for name in ("n_robots", "batch_size", "buffer_capacity", "nthread"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.updates_per_step < 0 or self.learning_starts < 0:
            raise ValueError("updates_per_step and learning_starts must be >= 0")
        if not 0.0 <= self.curriculum_random_share <= 1.0:
            raise ValueError(f"curriculum_random_share must be in [0, 1], got {self.curriculum_random_share}")
        positive = (self.episode_s, self.reward_scale, self.obs_norm_clip, self.height_std_floor_m)
        if not all(x > 0 for x in positive):
            raise ValueError("episode_s, reward_scale, obs_norm_clip and height_std_floor_m must be > 0")


@dataclass
class EpisodeRecord:
    """What one finished training episode did (stochastic policy)."""

    level: int
    success: bool
    fell: bool
    time_s: float
    """episode time [s] at its end"""
    time_to_goal_s: float
    """time of success [s], NaN without"""
    decisions: int
    ep_return: float
    """Σ r^h of eq. (12) over the episode (unscaled, undiscounted)"""
    progress: float
    """``targets.progress`` at the end"""
    collisions: int


class TeacherTrainer(SacTrainer[HighSacConfig]):
    """State of a teacher's training (env, curriculum, buffer, networks, counters) and its step; see the module."""

    def __init__(self, cfg: HighSacConfig, mid_policy: Policy | None) -> None:
        self.cfg = cfg
        torch.manual_seed(cfg.seed)
        self.curriculum = Curriculum(
            cfg.n_robots,
            cfg.initial_level,
            keep_top=cfg.curriculum_keep_top,
            random_share=cfg.curriculum_random_share,
            seed=cfg.seed,
        )
        env_cfg = HighEnvConfig(
            n_robots=cfg.n_robots,
            tasks=(cfg.task,),
            episode_s=cfg.episode_s,
            seed=cfg.seed,
            nthread=cfg.nthread,
            heading=cfg.heading,  # type: ignore[arg-type]
            collision_force=cfg.collision_force,  # type: ignore[arg-type]
            baseline=cfg.baseline,
            broken_legs=tuple(cfg.broken_legs),
        )
        self.env = HighTaskEnv(mid_policy, env_cfg, level=self.curriculum.levels)
        self.horizon = self.env.max_decisions  # T
        self.layout = obs_layout(self.env.n_heights)
        self.obs_dim = self.env.obs_dim
        self.act_dim = self.env.act_dim  # 7 = [δm_p, z]; a baseline's own size (services.high.baselines)
        self.rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0x48494748]))  # warm-up, minibatches
        self.critic_extra = int(cfg.step_conditioned) + int(cfg.critic_sees_level)
        self.buffer = ReplayBuffer(
            cfg.buffer_capacity,
            {
                "obs": (self.obs_dim,),
                "action": (self.act_dim,),
                "reward": (),
                "next_obs": (self.obs_dim,),
                "step": (),
                "level": (),
                "not_done": (),
            },
        )
        self.sac = Sac(self.obs_dim, self.act_dim, cfg.sac, critic_obs_dim=self.obs_dim + self.critic_extra)
        self.normalise = ObsNormaliser(self.obs_dim, cfg.obs_norm_clip)  # fitted by the first update
        if cfg.init_from:
            self._start_from(cfg.init_from)
        self.decisions = 0  # transitions collected
        self.episodes = 0  # episodes finished
        self.last_metrics: dict[str, float] = {}
        self.term_sums = {k: 0.0 for k in ("v", "d", "b", "s", "T", "reward")}  # since the last ``pop_terms``
        self.term_count = 0
        n = cfg.n_robots
        self._return = np.zeros(n)
        self._obs = self.env.observation()

    # -- networks --------------------------------------------------------------------------------
    def _start_from(self, path: str) -> None:
        """The actor and the frozen observation normalisation of a trained policy (``init_from``); CheckpointError /
        ValueError (one line) for a checkpoint of another method or size."""
        start = load_policy(path, pathways(self.cfg.baseline).high_spec)
        if (start.obs_dim, start.act_dim) != (self.obs_dim, self.act_dim):
            raise ValueError(
                f"{path}: obs/action sizes {start.obs_dim}/{start.act_dim}, the run has {self.obs_dim}/{self.act_dim}"
            )
        try:
            self.sac.actor.load_state_dict(start.actor.state_dict())
        except RuntimeError as e:
            raise ValueError(f"{path}: the actor does not fit this run's network: {str(e).splitlines()[0]}") from e
        if start.obs_norm is not None:
            self.normalise.mean = torch.as_tensor(start.obs_norm.mean, dtype=torch.float32)
            self.normalise.std = torch.as_tensor(start.obs_norm.std, dtype=torch.float32)
            self.normalise.fitted = True  # the actor's own normalisation: not refitted on the warm-up

    def _fix_obs_norm(self) -> None:
        """Mean and std of o over the warm-up decisions (see the module docstring), frozen from here on."""
        self.normalise.fit(
            self.buffer.data["obs"][: len(self.buffer)],
            OBS_STD_FLOOR,
            unscaled=[layout_slice(self.layout, name) for name in UNSCALED_OBS_FIELDS],
            pooled=[(layout_slice(self.layout, name), self.cfg.height_std_floor_m) for name in POOLED_OBS_FIELDS],
        )

    def critic_input(self, obs_n: torch.Tensor, step: torch.Tensor, level: torch.Tensor) -> torch.Tensor:
        """[normalised o, t/T, d_l/5] (the last two as configured): the step-conditioned critic's input."""
        extra = []
        if self.cfg.step_conditioned:
            extra.append((step / self.horizon).unsqueeze(-1))
        if self.cfg.critic_sees_level:
            extra.append((level / K.N_LEVELS).unsqueeze(-1))
        return torch.cat([obs_n, *extra], dim=-1) if extra else obs_n

    # -- the algorithm ---------------------------------------------------------------------------
    @staticmethod
    def ended_by(out: HighStep) -> tuple[np.ndarray, np.ndarray]:
        """(fell, success) (N,) bool: the robots whose episode ended in this decision by a fall / by a success."""
        ended = out.terminated | out.truncated
        return ended & out.fell, ended & out.success & ~out.fell

    def not_done(self, out: HighStep) -> np.ndarray:
        """(N,) 1 where the target bootstraps from o' ("Ends of an episode" in the module docstring)."""
        cfg = self.cfg
        fell, success = TeacherTrainer.ended_by(out)
        last = out.step + 1 >= self.horizon
        stop = fell.copy()
        if cfg.success_pays_best or not cfg.success_bootstraps:
            stop |= success
        if not cfg.timeout_bootstraps:
            stop |= out.truncated | last
        return (~stop).astype(np.float32)

    def goal_value(self, out: HighStep, level: np.ndarray) -> np.ndarray:
        """(N,) Σ_{k=1}^{n} γ^k r_best added to the reward of a success with ``success_pays_best`` (else 0): the
        absorbing goal of the module docstring, n = T − 1 − t decisions left, r_best = eq. (12) of
        ``rewards.best_terms`` at the robot's level d_l."""
        cfg = self.cfg
        _, success = TeacherTrainer.ended_by(out)
        if not cfg.success_pays_best or not success.any():
            return np.zeros(success.shape[0])
        n = np.maximum(self.horizon - 1 - np.asarray(out.step), 0)
        r_best = R.total_reward(R.best_terms(success.shape[0], self.env.cfg.v_max_m_s), self.env.weights, level)
        g = cfg.sac.gamma
        return np.where(success, r_best * g * (1.0 - g**n) / (1.0 - g), 0.0)

    def transitions(self) -> int:
        return self.decisions

    def collect(self) -> list[EpisodeRecord]:
        """One decision of every robot into the buffer (steps 1–3 of the module docstring); returns the episodes
        that finished in this decision."""
        cfg, env = self.cfg, self.env
        if self.decisions < cfg.learning_starts and cfg.warmup_actions == "uniform":
            action = self.rng.uniform(-1.0, 1.0, size=(cfg.n_robots, self.act_dim)).astype(np.float32)
        else:
            with torch.no_grad():
                action = self.sac.actor.sample(self.normalise(torch.from_numpy(self._obs)))[0].numpy()
        level = env.level.copy()
        out = env.step(action)
        v = out.valid
        self.buffer.add(
            obs=self._obs[v],
            action=action[v],
            reward=(out.reward + self.goal_value(out, level))[v],
            next_obs=out.obs[v],
            step=out.step[v],
            level=level[v],
            not_done=self.not_done(out)[v],
        )
        self.decisions += int(v.sum())
        self._return[v] += out.reward[v]
        for k in ("v", "d", "b", "s", "T"):
            self.term_sums[k] += float(out.terms[k][v].sum())
        self.term_sums["reward"] += float(out.reward[v].sum())
        self.term_count += int(v.sum())
        finished: list[EpisodeRecord] = []
        obs = out.obs
        if out.done.any():
            st = env.episode_stats()
            for i in np.flatnonzero(out.done):
                finished.append(
                    EpisodeRecord(
                        level=int(st.level[i]),
                        success=bool(st.success[i]),
                        fell=bool(st.fell[i]),
                        time_s=float(st.time_s[i]),
                        time_to_goal_s=float(st.time_to_goal_s[i]),
                        decisions=int(env.decision_step[i]),
                        ep_return=float(self._return[i]),
                        progress=float(st.progress[i]),
                        collisions=int(st.collisions[i]),
                    )
                )
            self.episodes += int(out.done.sum())
            self.curriculum.update(out.done, out.success, out.progress)  # up on success, down under half way
            self._return[out.done] = 0.0
            obs = env.reset(out.done, levels=self.curriculum.levels)
        self._obs = obs
        return finished

    def update(self) -> dict[str, float]:
        """One SAC update on a minibatch, the critics conditioned on (t, d_l) as configured."""
        b = self.buffer.sample(self.cfg.batch_size, self.rng)
        o, o2 = self.normalise(b["obs"]), self.normalise(b["next_obs"])
        return self.sac.update(
            SacBatch(
                obs=o,
                action=b["action"],
                reward=self.cfg.reward_scale * b["reward"],
                next_obs=o2,
                not_done=b["not_done"],
                critic_obs=self.critic_input(o, b["step"], b["level"]),
                next_critic_obs=self.critic_input(o2, b["step"] + 1.0, b["level"]),
            )
        )

    def pop_terms(self) -> dict[str, float]:
        """Mean unweighted reward terms ("r_v"...) and r^h ("reward") per decision since the last call."""
        n = max(self.term_count, 1)
        out = {("reward" if k == "reward" else f"r_{k}"): s / n for k, s in self.term_sums.items()}
        if self.term_count == 0:
            out = {k: float("nan") for k in out}
        self.term_sums = dict.fromkeys(self.term_sums, 0.0)
        self.term_count = 0
        return out

    # -- resuming --------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, object]:
        """Everything but the replay buffer (``buffer.state_dict()``): networks, optimisers, obs_norm, counters,
        curriculum levels and the RNG states. Episodes in progress are not kept: a resumed run starts new ones."""
        return {
            "sac": self.sac.state_dict(),
            **self.normalise.state_dict(),
            "decisions": self.decisions,
            "episodes": self.episodes,
            "levels": torch.from_numpy(self.curriculum.levels.copy()),
            "rng": self.rng.bit_generator.state,
            "env_rng": self.env.rng.bit_generator.state,
            "runtime_rng": self.env.rt.rng.bit_generator.state,
            "curriculum_rng": self.curriculum.rng.bit_generator.state,
            "torch_rng": torch.random.get_rng_state(),
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        self.sac.load_state_dict(state["sac"])  # type: ignore[arg-type]
        self.normalise.load_state_dict(state)
        self.decisions = int(state["decisions"])  # type: ignore[call-overload]
        self.episodes = int(state["episodes"])  # type: ignore[call-overload]
        self.curriculum.levels = state["levels"].numpy().astype(np.int64).copy()  # type: ignore[attr-defined]
        self.rng.bit_generator.state = state["rng"]  # type: ignore[assignment]
        self.env.rng.bit_generator.state = state["env_rng"]  # type: ignore[assignment]
        self.env.rt.rng.bit_generator.state = state["runtime_rng"]  # type: ignore[assignment]
        if "curriculum_rng" in state:  # absent in runs saved before random_share existed
            self.curriculum.rng.bit_generator.state = state["curriculum_rng"]  # type: ignore[assignment]
        torch.random.set_rng_state(state["torch_rng"])  # type: ignore[arg-type]
        self._return[:] = 0.0
        self._obs = self.env.reset(levels=self.curriculum.levels)  # new episodes on the restored levels

    def close(self) -> None:
        self.env.close()
