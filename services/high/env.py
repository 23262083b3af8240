"""The high level's task environment: N hexapods, each on one task at one level, in one process (Methods §3.4).

``HighTaskEnv`` is what the teacher trainer and ``cns eval tasks`` (Fig. 4c) step; docs/high.md has its members,
the trainer loop and the measurements. Underneath each robot run, exactly as the bus stack runs them, the frozen
mid policy (a ``load_policy`` checkpoint, deterministic, deciding every 12 ticks from o = [s, z]) and the CPG; the
high level decides every 10 mid steps (120 ticks, 0.6 s, 1.67 Hz).

World: the ``tasks.curriculum_arena`` of the chosen tasks x 5 levels in ONE MuJoCo model (lane k = task index
x 5 + level − 1, lanes 4 m apart), so that robots on different tasks and levels share one ``VecRuntime`` and one
``mujoco.rollout`` call per mid step; a robot whose level changes (curriculum) is reset into another lane.

Baselines of Fig. 4c (``HighEnvConfig.baseline``, ``services.high.baselines``): another CPG variant, another a^h and
its decoding, and no mid policy for NoVpath and CPG-RL (the decision's μ, ω then go to the CPG directly).

One decision, ``step(a)`` with a^h = [δm_p, z] (N, 7) (``policy_io.decode_action``):
1. lateral pathway: δm_p ∈ [-1, 1]^5 applied once by eq. (5), ‖z‖ -> ω_m = u(‖z‖) Ω (``VecRuntime.set_lateral``);
2. ventromedial pathway: z (on the unit disk) held for the mid policy during the decision's 10 mid steps;
3. after every mid step (60 ms): success / fall / time-up (``targets.episode_outcome``, latched at the first
   mid step it holds, so time_to_goal has 60 ms resolution), the intermediate target, collisions.

Observation: ``policy_io.high_observation_vector`` of s (``VecRuntime.proprioception``), the height scan
(``scanner.HeightScanner``, x-major) and the eq. (13) headings (``targets.target_headings`` as angles): the same
builder and the same numbers as the bus service gets from the sim's ``PrivilegedTerrain`` (a test checks it).

Reward r^h of eq. (12) per decision, with ``rewards``' formulas. The paper gives the formulas, not how per-tick
quantities become one value per 0.6 s decision, nor which target d points to; our reading (docs/high.md,
"Interpretations"):
- d (eq. (13), for eq. (14) and (15)): the unit vector, world frame, from the torso at the start of the decision
  to the CURRENT target: the intermediate one until the torso has come within ``SUCCESS_RADIUS_M`` of it or has
  passed it along the course (x beyond it), then the final one. (The observation always has both headings.)
- v (eq. (14)): the torso's mean horizontal velocity over the decision (displacement / time), world frame, because
  the torso sways within a gait cycle; r_v = min(<d, v>, 0.3 m/s), not bounded below.
- d_c (eq. (15)): "the current heading direction of the robot in world coordinates", read as the direction of
  MOTION v / ‖v‖ (0 below ``STILL_M_S``), because the skills move the body regardless of its yaw;
  ``HighEnvConfig.heading = "yaw"`` uses the torso's forward axis instead. r_d ∈ [e^-2, 1].
- v_z (eq. (16)): the torso's world vertical speed at every physics tick; r_b = −mean over the decision of v_z².
- r_s (eq. (17)): per tick −1 if any foot has |f_xy| > 4 |f_z| (``rewards.reward_s``), averaged over the
  decision's ticks: r_s ∈ [-1, 0]; body contacts are the separate collision count. f is
  ``HighEnvConfig.collision_force``: "net" (default), the foot's net contact force; "contact", each of its contacts
  on its own, closer to the paper's "collisions between the foot and the obstacle" (the net force hides a stance
  foot pressed against a wall behind the ground's vertical reaction).
- r_T = −0.1 per decision (eq. (18)); d_l = the robot's level 1..5 (eq. (12)); weights per task (``TASK_WEIGHTS``).
- A robot that ends its episode inside a decision is averaged over the mid steps up to its end. No terminal
  bonus or fall penalty (the paper names none). After its end a robot is idle: reward 0, ``valid`` False,
  until ``reset`` starts its next episode (the runtime freezes it, ``VecRuntime.step_ticks(active=)``).

Rest at the goal (``HighEnvConfig.rest_after_success``, off by default: it costs the physics of finished robots):
a robot that reached the final target is simulated on until the episode's time is up, from its next decision on
with the rest command ``policy_io.REST_ACTION`` in place of the policy's (as the high service rests once the sim
flags the goal reached; docs/high.md, "Rest at the goal"). Its episode's numbers stay those of the success (time,
reward, collisions, ``valid``); ``EpisodeStats.fell_at_rest`` and ``rest_drift_m`` say what the rest did.

Collisions (Fig. 4c's "collisions"): after every mid step, contacts (penetration ≥ 0) between an obstacle
(``contacts.obstacle_geoms``: stairs, ramps, walls, roofs; not the ground slabs nor the pit floor) and the robot's
non-foot geoms are found with ``mj_collision`` on the state; a collision is the start of such contact. Sampled
every 60 ms, so touches shorter than that can be missed. Per minute = count / episode minutes.

Episodes: 60 s (``targets.EPISODE_S``) = 100 decisions; success = the torso within 0.20 m of the final target;
fall = tipped over 60° or torso below −0.05 m (``targets.fallen``). ``decision_step`` is the index of the next
decision within the episode (0 after a reset): the step the critic is conditioned on.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import mujoco
import numpy as np

from services.camera.depth import CameraConfig, NoiseConfig, RendererKind
from services.camera.robots import DEFAULT_CAMERA, NO_NOISE, RobotCameras
from services.constants import CPG_HZ, HIGH_PERIOD_TICKS, MID_PERIOD_TICKS
from services.cpg.morphology import MORPH_DEFAULT
from services.cpg.oscillator import omega_max_from_z_norm
from services.high import rewards as R
from services.high.baselines import pathways
from services.high.policy_io import (
    high_obs_dim,
    high_observation_vector,
    privileged_terrain_arrays,
)
from services.learning.checkpoint import Policy
from services.mid.lsd import policy_observation
from services.mid.policy_io import CPG_INITIAL_Z_NORM
from services.robot.frames import yaw_from_quat
from services.robot.model import FULL_PHYSICS
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime
from services.sim import tasks as K
from services.sim.contacts import obstacle_geoms
from services.sim.damage import leg_index
from services.sim.scanner import HeightScanConfig, HeightScanner
from services.sim.targets import (
    EPISODE_S,
    SUCCESS_RADIUS_M,
    TARGETS,
    Outcome,
    TargetRange,
    episode_outcome,
    fallen,
    progress,
)
from services.sim.terrain import build_model

MID_STEPS_PER_DECISION = HIGH_PERIOD_TICKS // MID_PERIOD_TICKS  # 10
DECISION_S = HIGH_PERIOD_TICKS / CPG_HZ  # 0.6 s
STILL_M_S = 1e-3
"""below this mean horizontal speed [m/s] the direction of motion d_c is taken as 0 (eq. (15))"""
HeadingSource = Literal["motion", "yaw"]
CollisionForce = Literal["net", "contact"]
COLLISION_FORCES: tuple[str, ...] = ("net", "contact")


@dataclass(frozen=True)
class HighEnvConfig:
    """Settings of ``HighTaskEnv``."""

    n_robots: int = 1
    """robots stepped together"""
    tasks: tuple[str, ...] = tuple(t.value for t in K.TASKS)
    """tasks in the arena (each with its 5 levels); robots pick theirs by index into this tuple"""
    episode_s: float = EPISODE_S
    """episode length [s] (60 s = 100 decisions)"""
    seed: int = 0
    """seed of the initial-state noise and of the targets"""
    nthread: int = 2
    """physics threads of the rollout"""
    target_ranges: TargetRange = TARGETS
    """where the two targets are drawn"""
    weights: Mapping[str, R.RewardWeights] = field(
        default_factory=lambda: {t.value: w for t, w in R.TASK_WEIGHTS.items()}
    )
    """weight set of eq. (12) per task name"""
    v_max_m_s: float = R.V_MAX_M_S
    """v_max of eq. (14) [m/s]"""
    heading: HeadingSource = "motion"
    """d_c of eq. (15): the direction of motion ("motion") or the torso's forward axis ("yaw")"""
    collision_force: CollisionForce = "net"
    """f of eq. (17): each foot's net contact force ("net") or each of its contacts ("contact"); module docstring"""
    scan: HeightScanConfig = field(default_factory=HeightScanConfig)
    """the height-sample grid (its nx * ny must match a teacher checkpoint's heights field)"""
    count_collisions: bool = True
    """find non-foot contacts after every mid step (about 15 µs per robot and mid step)"""
    mid_batch_invariant: bool = False
    """evaluate the mid policy row by row (bitwise equal to the bus service; slower)"""
    rest_after_success: bool = False
    """simulate robots that reached the final target on, at rest, until the episode's time is up (module docstring)"""
    baseline: str | None = None
    """the Fig. 4c baseline (``baselines.Baseline``: noalpha, novpath, nolpath, cpgrl), None: the proposed method"""
    broken_legs: tuple[str, ...] = ()
    """legs broken on every robot for the whole run (Fig. 5; ``services.sim.damage``: held folded, read as such)"""

    def __post_init__(self) -> None:
        pathways(self.baseline)  # ValueError for an unknown baseline
        for leg in self.broken_legs:
            leg_index(leg)  # ValueError (one line) for an unknown leg
        if self.n_robots < 1:
            raise ValueError(f"n_robots must be >= 1, got {self.n_robots}")
        if not self.tasks:
            raise ValueError("tasks must name at least one task")
        unknown = sorted(set(self.weights) - {t.value for t in K.TASKS})
        if unknown:
            raise ValueError(f"reward weights for unknown tasks {unknown}")
        for t in self.tasks:
            K.Task(t)  # ValueError for an unknown task
            if t not in self.weights:
                raise ValueError(f"no reward weights for task {t!r}")
        if not self.episode_s > 0.0:
            raise ValueError(f"episode_s must be > 0, got {self.episode_s}")
        if self.heading not in ("motion", "yaw"):
            raise ValueError(f"heading must be 'motion' or 'yaw', got {self.heading!r}")
        if self.collision_force not in COLLISION_FORCES:
            raise ValueError(f"collision_force must be one of {COLLISION_FORCES}, got {self.collision_force!r}")


@dataclass(frozen=True)
class HighStep:
    """What one decision of ``HighTaskEnv.step`` did, per robot (N,)."""

    obs: np.ndarray
    """(N, obs_dim) float32 after the decision (a finished robot's terminal observation)"""
    reward: np.ndarray
    """r^h of eq. (12); 0 for robots that were idle"""
    terms: dict[str, np.ndarray]
    """the unweighted terms r_v, r_d, r_b, r_s, r_T, keyed "v", "d", "b", "s", "T" (0 for idle robots)"""
    valid: np.ndarray
    """the robot's episode was running during this decision (its transition counts)"""
    step: np.ndarray
    """index of the decision just taken within the episode (0-based; the next observation has step + 1)"""
    terminated: np.ndarray
    """the episode ended in this decision by success or fall"""
    truncated: np.ndarray
    """the episode ended in this decision by time-up (neither success nor fall)"""
    done: np.ndarray
    """the episode is over (now or earlier): reset these robots"""
    success: np.ndarray
    """reached the final target (this episode)"""
    fell: np.ndarray
    """fell (this episode)"""
    progress: np.ndarray
    """``targets.progress`` towards the final target, now (at the episode's end for a finished one)"""
    time_s: np.ndarray
    """episode time [s] at the end of the decision (frozen at the episode's end)"""
    collisions: np.ndarray
    """non-foot contacts with the terrain begun during this decision"""


@dataclass(frozen=True)
class EpisodeStats:
    """Per-robot outcome of the current (or just finished) episodes, (N,) each."""

    task: np.ndarray
    """task names"""
    level: np.ndarray
    """levels 1..5"""
    done: np.ndarray
    success: np.ndarray
    fell: np.ndarray
    time_s: np.ndarray
    """episode time [s] (at success or fall: when it happened)"""
    time_to_goal_s: np.ndarray
    """time of success [s], NaN without"""
    collisions: np.ndarray
    """non-foot contacts with the terrain in the episode"""
    torso_collisions: np.ndarray
    """of which contacts of the torso or head (the rest: femurs, tibias)"""
    progress: np.ndarray
    """``targets.progress`` towards the final target (at the episode's end for a finished one)"""
    fell_at_rest: np.ndarray
    """fell after the success, while resting (``rest_after_success``; False without it)"""
    rest_drift_m: np.ndarray
    """horizontal distance [m] of the torso now from where it was at the success; NaN without a success"""


class HighTaskEnv:
    """N hexapods on the tasks of the arena under a frozen mid policy; see the module docstring."""

    def __init__(
        self,
        mid_policy: Policy | None,
        cfg: HighEnvConfig = HighEnvConfig(),
        task_of: np.ndarray | None = None,
        level: np.ndarray | int = 1,
    ) -> None:
        """``task_of`` (N,): task index into ``cfg.tasks`` or task name per robot (None: round-robin over the
        tasks); ``level`` (N,) or one level 1..5. The robots start their first episodes (``reset``).
        ``mid_policy``: the frozen mid policy of ``cfg.baseline`` (its checkpoint's baseline tag must fit), None
        for the baselines without a mid level (NoVpath, CPG-RL)."""
        self.pathways = pathways(cfg.baseline)
        want = self.pathways.mid_spec
        if want is None:
            if mid_policy is not None:
                raise ValueError(f"baseline {cfg.baseline} has no mid level: pass no mid policy")
        elif mid_policy is None or mid_policy.level != "mid":
            got = "none" if mid_policy is None else f"a {mid_policy.level!r} one"
            raise ValueError(f"the mid policy must be a 'mid' checkpoint, got {got}")
        elif mid_policy.baseline != want.baseline:
            raise ValueError(f"the mid policy is not a {want.describe()} (its baseline is {mid_policy.baseline!r})")
        self.cfg = cfg
        self.n = cfg.n_robots
        self.mid: Policy | None = None
        if mid_policy is not None:
            self.mid = copy.copy(mid_policy)  # the caller's object keeps its own evaluation mode
            self.mid.batch_invariant = cfg.mid_batch_invariant
        self.tasks: tuple[K.Task, ...] = tuple(K.Task(t) for t in cfg.tasks)
        self.arena = K.curriculum_arena(self.tasks)
        self.model = build_model(self.arena.terrain)
        runtime = RuntimeConfig(n_robots=self.n, seed=cfg.seed, nthread=cfg.nthread, variant=self.pathways.cpg_variant)
        self.rt = VecRuntime(runtime, model=self.model)
        for leg in cfg.broken_legs:  # Fig. 5: the damage stays over resets (``LegDamage`` is the runtime's)
            self.rt.damage.set(leg, True)
        self.scanner = HeightScanner(self.model, cfg.scan)
        self.n_heights = cfg.scan.nx * cfg.scan.ny
        self.obs_dim = high_obs_dim(self.n_heights)
        self.act_dim = self.pathways.act_dim
        self.max_decisions = math.ceil(cfg.episode_s / DECISION_S - 1e-9)
        self.rng = np.random.default_rng(np.random.SeedSequence([int(cfg.seed), 0x416E7A]))  # targets
        self._weights_by_task = {t: cfg.weights[t.value] for t in self.tasks}
        # FULLPHYSICS state = [time, qpos, qvel, ...]: where the free joint's x, y sit in a state vector
        self._root = mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_TIME) + self.rt.index.root_qpos.start
        self._vz = self.rt.index.root_qvel.start + 2  # qvel index of the torso's world vertical speed
        self._scratch = mujoco.MjData(self.model)  # for sensors at a reset and the collision check
        robot = self.model.geom_bodyid > 0
        colliding = (self.model.geom_contype != 0) | (self.model.geom_conaffinity != 0)
        self._body_geom = robot & colliding
        self._body_geom[self.rt.index.foot_geoms] = False
        self._torso_geom = self._body_geom & (self.model.geom_bodyid == self.rt.index.torso_body)  # torso, head
        self._obstacle_geom = obstacle_geoms(self.model)  # ground slabs and the pit floor are not collisions

        n = self.n
        self.task_of = np.zeros(n, dtype=np.int64)
        self.level = np.ones(n, dtype=np.int64)
        self._set_assignment(np.ones(n, dtype=bool), task_of, level, default_round_robin=True)
        self.lane = self.arena.lane(self.task_of, self.level)
        self.targets_m = np.zeros((n, 2, 2))
        self.start_xy_m = np.zeros((n, 2))
        self.z = np.zeros((n, 2))
        self.target_index = np.zeros(n, dtype=np.int64)
        self.decision_step = np.zeros(n, dtype=np.int64)
        self.episode_ticks = np.zeros(n, dtype=np.int64)
        self.done = np.zeros(n, dtype=bool)
        self.success = np.zeros(n, dtype=bool)
        self.fell = np.zeros(n, dtype=bool)
        self.time_to_goal_s = np.full(n, np.nan)
        self.goal_xy_m = np.full((n, 2), np.nan)
        """(N, 2) world xy [m] of the torso at the success; NaN without"""
        self.rest_ticks = np.zeros(n, dtype=np.int64)
        """ticks simulated at rest after the success (``rest_after_success``)"""
        self.fell_at_rest = np.zeros(n, dtype=bool)
        self._episode_ticks_max = round(cfg.episode_s * CPG_HZ)
        self.collisions = np.zeros(n, dtype=np.int64)
        self.torso_collisions = np.zeros(n, dtype=np.int64)
        self._progress_at_end = np.zeros(n)
        self._touching = np.zeros(n, dtype=bool)
        self._torso_touching = np.zeros(n, dtype=bool)
        self.weights = np.zeros((n, len(R.TERMS)))
        self.reset()

    # -- assignment ----------------------------------------------------------------------------------------------
    def _set_assignment(
        self,
        mask: np.ndarray,
        task_of: np.ndarray | None,
        level: np.ndarray | int | None,
        default_round_robin: bool = False,
    ) -> None:
        n = self.n
        if task_of is not None:
            t = np.asarray(task_of)
            t = np.broadcast_to(t, (n,)) if t.ndim == 0 else t
            if t.shape != (n,):
                raise ValueError(f"task_of must have shape ({n},), got {t.shape}")
            if t.dtype.kind in "US":
                names = [x.value for x in self.tasks]
                bad = sorted({str(x) for x in t} - set(names))
                if bad:
                    raise ValueError(f"tasks {bad} are not in the arena {names}")
                t = np.array([names.index(str(x)) for x in t])
            t = t.astype(np.int64)
            if np.any(t < 0) or np.any(t >= len(self.tasks)):
                raise ValueError(f"task indices must be in 0..{len(self.tasks) - 1}")
            self.task_of[mask] = t[mask]
        elif default_round_robin:
            self.task_of[mask] = (np.arange(n) % len(self.tasks))[mask]
        if level is not None:
            lv = np.broadcast_to(np.asarray(level, dtype=np.int64), (n,))
            if np.any(lv[mask] < 1) or np.any(lv[mask] > K.N_LEVELS):
                raise ValueError(f"levels must be in 1..{K.N_LEVELS}")
            self.level[mask] = lv[mask]

    # -- episodes ------------------------------------------------------------------------------------------------
    def reset(
        self,
        mask: np.ndarray | None = None,
        *,
        levels: np.ndarray | int | None = None,
        task_of: np.ndarray | None = None,
    ) -> np.ndarray:
        """Start new episodes for all robots or those in ``mask`` (N,) bool, optionally on new levels / tasks
        ((N,) arrays, read where ``mask``); returns ``observation()`` of all robots.

        A new episode: the lane of its (task, level), the home pose with seeded noise (``VecRuntime.reset``),
        the default morphology and ‖z‖ = 0.5 (a fresh cpg's), z = 0, new targets from the env's generator."""
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if mask.shape != (self.n,):
            raise ValueError(f"mask must have shape ({self.n},), got {mask.shape}")
        if not mask.any():
            return self.observation()
        self._set_assignment(mask, task_of, levels)
        self.lane = self.arena.lane(self.task_of, self.level)
        self.weights[mask] = R.weight_matrix(self.task_of, self.tasks, self._weights_by_task)[mask]
        cpg = self.rt.cpg
        cpg.morphology[mask] = MORPH_DEFAULT
        cpg.omega_m[mask] = omega_max_from_z_norm(CPG_INITIAL_Z_NORM)
        self.rt.reset(mask)
        idx = np.flatnonzero(mask)
        start = self.arena.start_xy_m(self.lane[idx])
        self.rt.state[idx, self._root : self._root + 2] = start  # into the robot's lane (yaw 0, flat start)
        self._refresh_sensors(idx)
        self.start_xy_m[idx] = start
        self.targets_m[idx] = self.arena.draw_targets(self.rng, self.lane[idx], self.cfg.target_ranges)
        self.z[idx] = 0.0
        self.target_index[idx] = 0
        self.decision_step[idx] = 0
        self.episode_ticks[idx] = 0
        self.done[idx] = self.success[idx] = self.fell[idx] = False
        self.time_to_goal_s[idx] = np.nan
        self.goal_xy_m[idx] = np.nan
        self.rest_ticks[idx] = 0
        self.fell_at_rest[idx] = False
        self.collisions[idx] = self.torso_collisions[idx] = 0
        self._progress_at_end[idx] = 0.0
        self._touching[idx] = self._torso_touching[idx] = False
        return self.observation()

    def _refresh_sensors(self, idx: np.ndarray) -> None:
        """Sensors of moved reset states, evaluated as ``VecRuntime.reset`` does (the state, its ctrl, forward)."""
        d = self._scratch
        for i in idx:
            mujoco.mj_setState(self.model, d, self.rt.state[i], FULL_PHYSICS)
            d.ctrl[:] = self.rt.ctrl[i]
            mujoco.mj_forward(self.model, d)
            self.rt.sensordata[i] = d.sensordata

    # -- readings ------------------------------------------------------------------------------------------------
    @property
    def torso_xy_m(self) -> np.ndarray:
        """(N, 2) world xy of the torsos [m]."""
        return self.rt.torso_xyz()[:, :2].copy()

    @property
    def yaw_rad(self) -> np.ndarray:
        """(N,) world yaw of the torsos [rad]."""
        return yaw_from_quat(self.rt.torso_quat())

    @property
    def time_s(self) -> np.ndarray:
        """(N,) episode time [s]."""
        return self.episode_ticks / CPG_HZ

    @property
    def current_target_m(self) -> np.ndarray:
        """(N, 2) world xy of each robot's current target (intermediate, then final)."""
        return self.targets_m[np.arange(self.n), self.target_index]

    @property
    def task_names(self) -> np.ndarray:
        return np.array([self.tasks[k].value for k in self.task_of])

    def observation(self) -> np.ndarray:
        """o (N, obs_dim) float32, layout v1 (``services.high.policy_io``)."""
        heights, heading = privileged_terrain_arrays(
            self.scanner, self.rt.torso_xyz(), yaw_from_quat(self.rt.torso_quat()), self.targets_m
        )
        return high_observation_vector(self.rt.proprioception(), heights, heading)

    def cameras(
        self,
        camera: CameraConfig = DEFAULT_CAMERA,
        noise: NoiseConfig = NO_NOISE,
        renderer: RendererKind = "raycast",
        nthread: int = 1,
    ) -> RobotCameras:
        """Head depth cameras over this env's arena with the target posts, for ``depth_images`` (a new renderer
        model, compiled here; the env itself renders nothing)."""
        return RobotCameras.for_terrain(self.arena.terrain, camera, noise, renderer, nthread)

    def depth_images(self, cameras: RobotCameras, mask: np.ndarray | None = None) -> np.ndarray:
        """(N, H, W) float32 head depth images [m] of the robots now: each alone in its lane at its own qpos, with
        the posts at its own targets, through ``cameras``' noise; NaN rows for robots not in ``mask`` (N,) bool."""
        return cameras.render(self.rt.qpos(), self.targets_m, mask)

    def outcome(self) -> Outcome:
        """``targets.episode_outcome`` of every robot now (not latched)."""
        return episode_outcome(
            self.time_s, self.start_xy_m, self.rt.torso_xyz(), self.rt.torso_quat(), self.targets_m, self.cfg.episode_s
        )

    def episode_stats(self) -> EpisodeStats:
        return EpisodeStats(
            self.task_names,
            self.level.copy(),
            self.done.copy(),
            self.success.copy(),
            self.fell.copy(),
            self.time_s,
            self.time_to_goal_s.copy(),
            self.collisions.copy(),
            self.torso_collisions.copy(),
            self.progress(),
            self.fell_at_rest.copy(),
            np.linalg.norm(self.rt.torso_xyz()[:, :2] - self.goal_xy_m, axis=1),
        )

    @property
    def resting(self) -> np.ndarray:
        """(N,) reached the final target and simulated on at rest (``rest_after_success``): not fallen, time left."""
        if not self.cfg.rest_after_success:
            return np.zeros(self.n, dtype=bool)
        return self.success & ~self.fell_at_rest & (self.episode_ticks + self.rest_ticks < self._episode_ticks_max)

    def progress(self) -> np.ndarray:
        """(N,) ``targets.progress`` towards the final target: now, or at the end of a finished episode."""
        now = progress(self.start_xy_m, self.rt.torso_xyz()[:, :2], self.targets_m)
        return np.where(self.done, self._progress_at_end, now)

    # -- one decision --------------------------------------------------------------------------------------------
    def _update_target_index(self) -> None:
        """Intermediate target done once reached (within the success radius) or passed along the course (+x)."""
        xy = self.rt.torso_xyz()[:, :2]
        inter = self.targets_m[:, 0]
        near = np.linalg.norm(xy - inter, axis=1) <= SUCCESS_RADIUS_M
        passed = xy[:, 0] >= inter[:, 0]
        self.target_index[(self.target_index == 0) & (near | passed)] = 1

    def _body_contacts(self, alive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) a non-foot robot geom touches an obstacle, and (N,) the torso or head does (not ``alive``: False)."""
        out = np.zeros(self.n, dtype=bool)
        torso = np.zeros(self.n, dtype=bool)
        d = self._scratch
        for i in np.flatnonzero(alive):
            mujoco.mj_setState(self.model, d, self.rt.state[i], FULL_PHYSICS)
            mujoco.mj_kinematics(self.model, d)
            mujoco.mj_collision(self.model, d)
            if d.ncon == 0:
                continue
            c = d.contact
            g1, g2 = c.geom[: d.ncon, 0], c.geom[: d.ncon, 1]
            touch = c.dist[: d.ncon] <= 0.0
            obst1, obst2 = self._obstacle_geom[g1], self._obstacle_geom[g2]
            out[i] = bool(np.any(touch & ((self._body_geom[g1] & obst2) | (self._body_geom[g2] & obst1))))
            torso[i] = bool(np.any(touch & ((self._torso_geom[g1] & obst2) | (self._torso_geom[g2] & obst1))))
        return out, torso

    def _collision_forces(self, sensors: np.ndarray) -> np.ndarray:
        """f of eq. (17) for (..., nsensordata): (..., 6, 3) net per foot, or (..., 6 x slots, 3) per contact."""
        if self.cfg.collision_force == "net":
            return self.rt.foot_forces(sensors)
        f = self.rt.foot_contact_forces(sensors)
        return f.reshape(*f.shape[:-3], -1, 3)

    def step(self, action: np.ndarray) -> HighStep:
        """One high-level decision a^h (N, act_dim; 7 for the proposed method) for every robot: 10 mid steps; see the
        module docstring."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.n, self.act_dim):
            raise ValueError(f"action must have shape ({self.n}, {self.act_dim}), got {a.shape}")
        resting = self.resting
        if resting.any():  # the rest command replaces the policy's for robots already at the goal
            a = np.where(resting[:, None], self.pathways.rest_action, a)
        command = self.pathways.decode(a)
        delta, z, z_norm = command.delta_morph, command.z, command.z_norm
        valid = ~self.done
        step_index = self.decision_step.copy()
        xy0 = self.rt.torso_xyz()[:, :2].copy()
        g = self.current_target_m
        d_world = _unit(g - xy0)  # eq. (13), to the current target, at the start of the decision
        self.rt.set_lateral(delta, z_norm, rest=resting if resting.any() else None)  # eq. (5) once, ω_m = u(‖z‖) Ω
        self.z = z
        xy_end = xy0.copy()
        ticks = np.zeros(self.n, dtype=np.int64)
        vz2_sum = np.zeros(self.n)
        rs_sum = np.zeros(self.n)
        started = np.zeros(self.n, dtype=np.int64)
        terminated = np.zeros(self.n, dtype=bool)
        truncated = np.zeros(self.n, dtype=bool)
        for _ in range(MID_STEPS_PER_DECISION):
            alive = ~self.done
            resting = self.resting
            if not (alive | resting).any():
                break
            cpg_action = command.cpg_action  # μ, ω of the decision itself (NoVpath, CPG-RL), or the mid policy's
            if self.mid is not None:
                cpg_action = self.mid(policy_observation(self.rt, self.z))
            assert cpg_action is not None  # a Pathways without a mid level always decodes μ, ω
            states, sensors, _ = self.rt.step_mid(cpg_action, active=alive | resting if resting.any() else alive)
            self.episode_ticks[alive] += MID_PERIOD_TICKS
            self.rest_ticks[resting] += MID_PERIOD_TICKS
            ticks[alive] += MID_PERIOD_TICKS
            vz = self.rt.qvel(states)[..., self._vz]  # (N, 12) world vertical speed [m/s]
            vz2_sum[alive] += (vz**2).sum(axis=1)[alive]
            rs_sum[alive] += R.reward_s(self._collision_forces(sensors)).sum(axis=1)[alive]  # eq. (17) per tick
            xy_end[alive] = self.rt.torso_xyz()[alive, :2]
            if self.cfg.count_collisions:
                touching, torso = self._body_contacts(alive)
                new = touching & ~self._touching & alive
                started += new
                self.collisions += new
                self.torso_collisions += torso & ~self._torso_touching & alive
                self._touching = np.where(alive, touching, self._touching)
                self._torso_touching = np.where(alive, torso, self._torso_touching)
            self._update_target_index()
            out = self.outcome()
            ended = out.done & alive
            terminated |= ended & (out.success | out.fell)
            truncated |= ended & ~(out.success | out.fell)
            self.success |= ended & out.success
            self.fell |= ended & out.fell
            self.time_to_goal_s[ended & out.success] = self.time_s[ended & out.success]
            self.goal_xy_m[ended & out.success] = self.rt.torso_xyz()[ended & out.success, :2]
            if resting.any():
                self.fell_at_rest |= resting & fallen(self.rt.torso_xyz(), self.rt.torso_quat())
            self._progress_at_end[ended] = out.progress[ended]
            self.done |= ended
        self.decision_step[valid] += 1
        dt_s = np.maximum(ticks, 1) / CPG_HZ
        v_world = (xy_end - xy0) / dt_s[:, None]  # mean horizontal velocity over the decision
        if self.cfg.heading == "motion":
            speed = np.linalg.norm(v_world, axis=1, keepdims=True)
            d_c = np.where(speed > STILL_M_S, v_world / np.maximum(speed, STILL_M_S), 0.0)
        else:
            yaw = self.yaw_rad
            d_c = np.stack([np.cos(yaw), np.sin(yaw)], axis=1)
        n_ticks = np.maximum(ticks, 1)
        terms = {
            "v": R.reward_v(d_world, v_world, self.cfg.v_max_m_s),
            "d": R.reward_d(d_world, d_c),
            "b": -vz2_sum / n_ticks,  # eq. (16), mean of −v_z² over the decision's ticks
            "s": rs_sum / n_ticks,  # eq. (17), mean over the decision's ticks
            "T": R.reward_T(self.n),
        }
        terms = {k: np.where(valid, v, 0.0) for k, v in terms.items()}
        reward = np.where(valid, R.total_reward(terms, self.weights, self.level), 0.0)
        obs = self.observation()
        return HighStep(
            obs=obs,
            reward=reward,
            terms=terms,
            valid=valid,
            step=step_index,
            terminated=terminated,
            truncated=truncated,
            done=self.done.copy(),
            success=self.success.copy(),
            fell=self.fell.copy(),
            progress=self.progress(),
            time_s=self.time_s,
            collisions=started,
        )

    def close(self) -> None:
        self.rt.close()

    def __enter__(self) -> HighTaskEnv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _unit(v: np.ndarray) -> np.ndarray:
    """Rows of v (N, 2) scaled to unit length (0 where v = 0)."""
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(n > 1e-9, v / np.maximum(n, 1e-9), 0.0)
