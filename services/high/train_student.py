"""``cns train student``: the depth-image student distilled from the four teachers by DAgger (Methods, second
stage; Ross et al. 2011; eq. (19)–(20)).

N robots walk the most difficult level of all four tasks at once (round robin over stairs, gap, alley, slope;
other levels with ``levels``),
each labelled by the shipped teacher of its task (``checkpoints/high/<task>/policy.pt``, deterministic). Every
decision: the cameras render the robots that are running (noisy, ``STUDENT_NOISE``), the teachers label the
privileged observations (action a_T, height samples h, headings d), and the robot acts with the teacher's action
or the student's own: each episode is driven by its teacher with probability β, which falls linearly from 1 to 0
over the first ``teacher_decisions`` transitions (DAgger's mixture policy), and the student's action reads
eq. (19)'s heading mix. Every visited state goes into a FIFO dataset;
``updates_per_step`` minibatches of the loss of eq. (20) (+ the height term) follow each decision.

The loop below is the whole schedule: collect → learn → log → save.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from services.flags import ConfigCommand, Flag, one_line_errors, print_summary, run_config
from services.learning import runs
from services.learning.run_dir import Curves, RunDir, RunSettings, Speed, StateFormat, load_state

STATE_FORMAT = StateFormat("cns-student-train-state", 1)
DEFAULT_MID_CHECKPOINT = "checkpoints/mid/policy.pt"
DEFAULT_TEACHERS = "checkpoints/high"
RESUME_OVERRIDABLE = (*RunSettings.RESUME_OVERRIDABLE, "total_decisions", "log_every_decisions")
LOG_COLUMNS: tuple[str, ...] = (
    "decisions",  # transitions collected (robot x decision of 0.6 s)
    "updates",  # gradient updates
    "episodes",  # student-driven episodes finished
    "wall_s",  # training wall time so far, over resumes [s]
    "decisions_per_s",
    "updates_per_s",
    "beta",  # DAgger's β: probability that a new episode is driven by its teacher
    "dataset",  # samples held
    "success_rate",  # window's student-driven episodes that reached the final target
    "fall_rate",
    "success_stairs",
    "success_gap",
    "success_alley",
    "success_slope",
    "loss",  # eq. (20) + height term, mean over the updates since the last row
    "loss_action",
    "loss_heading",
    "loss_heights",
    "loss_action_true",  # ‖act(s, h, d) − a_T‖² of the action head on the true inputs (its own updates)
    "heading_miss",  # share of (robot, target) with ‖d̂ − d‖ >= 0.6 in the last collected decision
)
CURVES = Curves(
    title="depth-image student, DAgger over the four teachers",
    x_column="decisions",
    x_scale=1e3,
    x_label="decisions [k]",
    panels=(
        ("success / fall rate", ("success_rate", "fall_rate")),
        ("success per task", ("success_stairs", "success_gap", "success_alley", "success_slope")),
        ("loss (eq. (20) + heights)", ("loss",)),
        ("‖â − a_T‖² (on ĥ, d̂; on true h, d)", ("loss_action", "loss_action_true")),
        ("‖d̂ − d‖²", ("loss_heading",)),
        ("height MSE [m²]", ("loss_heights",)),
        ("heading outside eq. (19)'s 0.6", ("heading_miss",)),
        ("DAgger's β", ("beta",)),
        ("speed", ("decisions_per_s", "updates_per_s")),
    ),
    divide={},
)


@dataclass(frozen=True)
class StudentAlgoConfig:
    """The student's DAgger hyperparameters."""

    n_robots: int = 32
    """robots collecting together (a multiple of 4 keeps the tasks balanced)"""
    levels: tuple[int, ...] = (5,)
    """levels an episode is drawn from, uniformly (a repeated level counts more); the default is the most difficult
    level, as in the paper; ``1 2 3 4 5 5 5 5`` (level 5 half the episodes) was tried, docs/student.md"""
    late_levels: tuple[int, ...] = (1, 2, 3, 4, 5, 5, 5, 5)
    """levels drawn instead of ``levels`` once ``late_after_decisions`` transitions are collected (empty: never): a
    curriculum that learns level 5 first and the easier courses afterwards (student-v5, v6; docs/student.md)"""
    late_after_decisions: int = 55_000
    """transitions after which episodes draw their level from ``late_levels``"""
    seed: int = 0
    """seed of the network, the arena's noise and targets, and the camera noise"""
    teachers: str = DEFAULT_TEACHERS
    """folder with <task>/policy.pt, one teacher per task"""
    teacher_decisions: int = 20_000
    """DAgger's β: an episode is driven by its teacher with probability β = 1 − decisions / this (drawn per episode),
    by the student afterwards"""
    buffer_capacity: int = 60_000
    """samples kept (FIFO; a depth image is stored as float16, 8 KB)"""
    batch_size: int = 128
    """samples per gradient update"""
    updates_per_step: int = 8
    """gradient updates after every collected decision of the N robots (student-v1: 4; v4, shipped: 8)"""
    learning_starts: int = 2_000
    """samples before the first update"""
    lr: float = 5e-4
    """Adam learning rate"""
    w_action: float = 1.0
    """weight of ‖â − a_T‖² (eq. (20))"""
    w_heading: float = 1.0
    """weight of ‖d̂ − d‖² (eq. (20))"""
    w_heights: float = 10.0
    """weight of the height-sample MSE [1/m²] (the text's height prediction)"""
    detach_heights: bool = False
    """the action head reads ĥ without passing the action loss back into it, so ĥ learns heights (the height
    term alone) rather than whatever helps the action; tried in student-v3 with ``actor_updates_per_step`` 4:
    worse (docs/student.md)"""
    actor_updates_per_step: int = 0
    """extra updates of the action head alone after every decision, on the samples' true s, h, d (no image: a
    fraction of an image update's cost); tried in student-v3, docs/student.md"""
    actor_batch_size: int = 512
    """samples per action-head update"""
    pretrain_decisions: int = 96_000
    """before DAgger: transitions of teacher-driven rollouts with no camera, labels only (s, h, d, a_T), on
    ``pretrain_levels`` (0: none); cheap, since nothing is rendered (docs/student.md, "Pretraining")"""
    pretrain_levels: tuple[int, ...] = (1, 2, 3, 4, 5)
    """levels the pretraining rollouts draw from"""
    pretrain_updates: int = 40_000
    """updates of the action head alone on those labels (true s, h, d; batch ``actor_batch_size``) before DAgger
    (none without ``pretrain_decisions``)"""
    heading_memory: bool = False
    """the student also reads its last d̂, turned into the yaw frame of now (``StudentNetConfig.heading_memory``);
    tried in student-v7, not shipped (docs/student.md, "Heading memory")"""
    channels_last: bool = False
    """the network in channels-last memory while it trains (NHWC convolutions: about 1.4x the learner's updates/s
    on this machine's CPU, ``cns bench student``); its outputs differ from the default layout's in the last float
    bits (~1e-7), so a run with it is another run than without; the checkpoint loads in the default layout"""
    nthread: int = 1
    """physics threads of the rollout"""
    net: Any = None
    """network sizes (``student.StudentNetConfig``; None: its defaults)"""

    def __post_init__(self) -> None:
        if self.n_robots < 1 or self.batch_size < 1 or self.updates_per_step < 0 or self.buffer_capacity < 1:
            raise ValueError("n_robots, batch_size, buffer_capacity >= 1 and updates_per_step >= 0 required")
        if self.actor_updates_per_step < 0 or self.actor_batch_size < 1:
            raise ValueError("actor_updates_per_step >= 0 and actor_batch_size >= 1 required")
        if not self.levels or not all(1 <= lv <= 5 for lv in self.levels):
            raise ValueError(f"levels must be in 1..5, got {self.levels}")
        if not self.pretrain_levels or not all(1 <= lv <= 5 for lv in self.pretrain_levels):
            raise ValueError(f"pretrain levels must be in 1..5, got {self.pretrain_levels}")
        if self.pretrain_decisions < 0 or self.pretrain_updates < 0:
            raise ValueError("pretrain_decisions and pretrain_updates >= 0 required")
        if not all(1 <= lv <= 5 for lv in self.late_levels) or self.late_after_decisions < 0:
            raise ValueError(f"late levels must be in 1..5 and late_after_decisions >= 0, got {self.late_levels}")


@dataclass(frozen=True)
class TrainStudentConfig(RunSettings):
    """A student's training run: DAgger's hyperparameters (``student``), the mid policy and teachers, the budget."""

    runs_dir: str = "runs/student"
    mid_checkpoint: str = DEFAULT_MID_CHECKPOINT
    """the frozen mid policy underneath (the one the teachers were trained on)"""
    total_decisions: int = 200_000
    """budget [transitions = robots x decisions]; ``max_wall_s`` ends slower runs"""
    log_every_decisions: int = 3_200
    """transitions between two rows of log.csv"""
    save_replay: bool = False
    """store the dataset with each checkpoint (about 0.5 GB at the default capacity)"""
    student: StudentAlgoConfig = field(default_factory=StudentAlgoConfig)
    """DAgger's hyperparameters"""

    def __post_init__(self) -> None:
        self.check("total_decisions", "log_every_decisions")


def config_from_dict(d: dict[str, Any]) -> TrainStudentConfig:
    """Inverse of ``runs.config_to_dict``; an unknown key is an error."""
    from services.high.student import StudentNetConfig

    student = d.get("student")
    if isinstance(student, dict) and "level" in student:  # stored before ``levels`` (student-v1): one level
        d = {**d, "student": {**{k: v for k, v in student.items() if k != "level"}, "levels": [student["level"]]}}
    cfg: TrainStudentConfig = runs.build_config(
        TrainStudentConfig, d, {"student": StudentAlgoConfig, "net": StudentNetConfig}
    )
    return cfg


class Dataset:
    """The aggregated DAgger dataset: a FIFO of (depth, s, h, d, a_T, memory) samples, with ``state_dict``; with
    ``image_hw`` None it holds labels only (s, h, d, a_T: the pretraining's). ``memory``: the student's
    ``HeadingMemory.inputs`` when the state was visited (part of the state a student with a memory acts on)."""

    KEYS = ("depth", "s", "heights", "headings", "action", "memory")

    def __init__(self, capacity: int, image_hw: tuple[int, int] | None, n_heights: int) -> None:
        self.capacity = capacity
        self.depth = np.zeros((capacity, *image_hw) if image_hw else (0,), np.float16)
        self.s = np.zeros((capacity, 34), np.float32)
        self.heights = np.zeros((capacity, n_heights), np.float32)
        self.headings = np.zeros((capacity, 2), np.float32)  # angles [rad]
        self.action = np.zeros((capacity, 7), np.float32)
        from services.high.student import MEMORY_DIM

        self.memory = np.zeros((capacity, MEMORY_DIM) if image_hw else (0,), np.float32)
        self.size = 0
        self.next = 0

    @property
    def keys(self) -> tuple[str, ...]:
        return self.KEYS if self.depth.ndim > 1 else self.KEYS[1:-1]

    def add(
        self,
        depth: np.ndarray | None,
        s: np.ndarray,
        h: np.ndarray,
        d: np.ndarray,
        a: np.ndarray,
        memory: np.ndarray | None = None,
    ) -> None:
        n = s.shape[0]
        if n > self.capacity:  # only the newest fit
            keep = slice(n - self.capacity, n)
            depth = None if depth is None else depth[keep]
            memory = None if memory is None else memory[keep]
            s, h, d, a = s[keep], h[keep], d[keep], a[keep]
            n = self.capacity
        i = (self.next + np.arange(n)) % self.capacity
        if self.depth.ndim > 1:
            assert depth is not None, "this dataset stores images"
            self.depth[i] = depth
            self.memory[i] = 0.0 if memory is None else memory
        self.s[i], self.heights[i], self.headings[i], self.action[i] = s, h, d, a
        self.next = int((self.next + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
        i = rng.integers(0, self.size, n)
        return (
            self.depth[i].astype(np.float32),
            self.s[i],
            self.heights[i],
            self.headings[i],
            self.action[i],
            self.memory[i],
        )

    def sample_labels(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
        """(s, h, d, a_T) of n samples, no image."""
        i = rng.integers(0, self.size, n)
        return self.s[i], self.heights[i], self.headings[i], self.action[i]

    def state_dict(self) -> dict[str, object]:
        import torch

        n = self.size
        return {"size": n, "next": self.next, **{k: torch.from_numpy(getattr(self, k)[:n].copy()) for k in self.keys}}

    def load_state_dict(self, state: dict[str, object]) -> None:
        n = int(state["size"])  # type: ignore[call-overload]
        for k in self.keys:
            if k in state:  # a state from before the memory has none: zeros, as at an episode's start
                getattr(self, k)[:n] = state[k].numpy()  # type: ignore[attr-defined]
        self.size, self.next = n, int(state["next"])  # type: ignore[call-overload]


def is_late(a: StudentAlgoConfig, decisions: int) -> bool:
    """Whether the level curriculum has switched to ``late_levels`` after ``decisions`` transitions."""
    return bool(a.late_levels) and decisions >= a.late_after_decisions


class StudentTrainer:
    """The env, the teachers, the cameras, the student and its dataset; ``collect`` and ``learn`` are one step."""

    def __init__(self, cfg: TrainStudentConfig) -> None:
        import torch

        from services.camera.depth import STUDENT_NOISE
        from services.camera.robots import RobotCameras
        from services.high.env import HighEnvConfig, HighTaskEnv
        from services.high.eval import teacher_paths
        from services.high.policy_io import HIGH_SPEC
        from services.high.student import HeadingMemory, LossWeights, StudentNet, StudentNetConfig, to_channels_last
        from services.learning.checkpoint import load_policy
        from services.mid.policy_io import MID_SPEC
        from services.sim.tasks import TASKS

        a = cfg.student
        self.cfg = cfg
        self.tasks = tuple(t.value for t in TASKS)
        torch.manual_seed(a.seed)
        self.rng = np.random.default_rng(np.random.SeedSequence([a.seed, 0x57D]))
        mid = load_policy(cfg.mid_checkpoint, MID_SPEC)
        self.teachers = {t: load_policy(p, HIGH_SPEC) for t, p in teacher_paths(a.teachers, self.tasks).items()}
        for p in self.teachers.values():
            p.batch_invariant = False  # labels in batches (the last float bits do not matter for a label)
        task_of = np.arange(a.n_robots) % len(self.tasks)
        self.decisions = self.updates = self.episodes = 0  # before the first levels are drawn
        env_cfg = HighEnvConfig(n_robots=a.n_robots, tasks=self.tasks, seed=a.seed, nthread=a.nthread)
        self.env = HighTaskEnv(mid, env_cfg, task_of=task_of, level=self.draw_levels(a.n_robots))
        net_cfg = a.net or StudentNetConfig(n_heights=self.env.n_heights, heading_memory=a.heading_memory)
        self.cameras = RobotCameras.for_terrain(self.env.arena.terrain, noise=replace(STUDENT_NOISE, seed=a.seed))
        self.net = StudentNet(net_cfg)
        if a.channels_last:  # before the optimisers: their moments take the parameters' layout
            self.net = to_channels_last(self.net)
        self.memory = HeadingMemory(a.n_robots) if net_cfg.heading_memory else None
        self.opt = torch.optim.Adam(self.net.parameters(), lr=a.lr)
        self.actor_opt = torch.optim.Adam(self.net.actor.parameters(), lr=a.lr)  # its own moments: the other
        # parameters get no gradient in its steps, and the main Adam would move them on stale momentum
        self.weights = LossWeights(a.w_action, a.w_heading, a.w_heights)
        self.buffer = Dataset(a.buffer_capacity, net_cfg.image_hw, self.env.n_heights)
        self.h_slice = slice(34, 34 + self.env.n_heights)
        self.obs = self.env.observation()
        self.norm_set = False
        self.teacher_drives = np.ones(a.n_robots, dtype=bool)  # per episode: β's draw
        self.last_miss = float("nan")
        self._losses: list[dict[str, float]] = []
        self._actor_losses: list[float] = []
        self.pretrain_facts: dict[str, float] | None = None  # set once the pretraining is done (or there is none)
        if not a.pretrain_decisions:  # no pretraining (its updates need its labels)
            self.pretrain_facts = {}

    def _set_norm_once(self, s: np.ndarray) -> None:
        """The s normalisation from the first decision's running robots (fixed afterwards, saved)."""
        if not self.norm_set:
            self.net.set_proprio_norm(s.mean(0), s.std(0) + 0.05)
            self.norm_set = True

    def _actor_step(self, data: Dataset) -> float:
        """One update of the action head alone on a batch of ``data``'s true s, h, d; its loss ‖â − a_T‖²."""
        import torch

        from services.high.student import headings_to_vectors

        s, h, d, act = (torch.as_tensor(x) for x in data.sample_labels(self.rng, self.cfg.student.actor_batch_size))
        loss = ((self.net.act(self.net.normalise(s), h, headings_to_vectors(d)) - act) ** 2).sum(-1).mean()
        self.actor_opt.zero_grad()
        loss.backward()
        self.actor_opt.step()
        return float(loss.item())

    def pretrain(self, bar: Any = None) -> dict[str, float]:
        """Before DAgger: ``pretrain_decisions`` transitions of teacher-driven rollouts on ``pretrain_levels`` with no
        camera (labels only), then ``pretrain_updates`` updates of the action head alone on their true s, h, d; the
        robots start DAgger on fresh episodes of its own levels. ``bar`` (tqdm) counts both phases."""
        import time

        a, env = self.cfg.student, self.env
        t0 = time.perf_counter()
        labels = Dataset(a.pretrain_decisions + env.n, None, env.n_heights)
        pick = np.asarray(a.pretrain_levels, np.int64)
        obs = env.reset(np.ones(env.n, bool), levels=self.rng.choice(pick, size=env.n))
        while labels.size < a.pretrain_decisions:
            running = ~env.done
            s, heights, d = obs[:, :34], obs[:, self.h_slice], obs[:, -2:]
            a_teacher = self.teacher_actions(obs)
            self._set_norm_once(s[running])
            labels.add(None, s[running], heights[running], d[running], a_teacher[running])
            if bar is not None:
                bar.update(int(running.sum()))
            step = env.step(a_teacher)
            obs = env.reset(step.done, levels=self.rng.choice(pick, size=env.n)) if step.done.any() else step.obs
        rollout_s = time.perf_counter() - t0
        losses: list[float] = []
        for _ in range(a.pretrain_updates):
            losses.append(self._actor_step(labels))
            if bar is not None:
                bar.update(1)
        self.obs = env.reset(np.ones(env.n, bool), levels=self.draw_levels(env.n))
        if self.memory is not None:
            self.memory.reset()
        self.pretrain_facts = {
            "decisions": float(labels.size),
            "updates": float(a.pretrain_updates),
            "loss_action_true_last_1000": float(np.mean(losses[-1000:])) if losses else math.nan,
            "rollout_s": round(rollout_s, 1),
            "updates_s": round(time.perf_counter() - t0 - rollout_s, 1),
        }
        return self.pretrain_facts

    def draw_levels(self, n: int) -> np.ndarray:
        """Levels of n new episodes, uniform over ``levels`` (repeats weigh more), over ``late_levels`` late."""
        a = self.cfg.student
        return self.rng.choice(np.asarray(a.late_levels if is_late(a, self.decisions) else a.levels, np.int64), size=n)

    @property
    def beta(self) -> float:
        """DAgger's β now: the probability that a new episode is driven by its teacher."""
        return max(0.0, 1.0 - self.decisions / max(self.cfg.student.teacher_decisions, 1))

    def teacher_actions(self, obs: np.ndarray) -> np.ndarray:
        a = np.empty((obs.shape[0], 7), np.float64)
        for k, t in enumerate(self.tasks):
            rows = self.env.task_of == k
            if rows.any():
                a[rows] = self.teachers[t](obs[rows])
        return a

    def collect(self) -> list[tuple[str, bool, bool]]:
        """One decision of every robot: render, label, act, store; returns the student-driven episodes that finished
        (task, success, fell)."""
        import torch

        from services.high.student import heading_miss_rate, headings_to_vectors, vectors_to_headings

        env, obs = self.env, self.obs
        running = ~env.done
        depth = self.cameras.render(env.rt.qpos(), env.targets_m, running)
        s, heights, d = obs[:, :34], obs[:, self.h_slice], obs[:, -2:]
        a_teacher = self.teacher_actions(obs)
        self._set_norm_once(s[running])
        action = a_teacher.copy()
        # the student's forward pass: for the robots it drives, and with a memory for every running robot (whoever
        # drives, its memory is the state it would act on)
        rows = np.flatnonzero(running if self.memory is not None else running & ~self.teacher_drives)
        memory = None if self.memory is None else self.memory.inputs(s[rows], rows)
        if rows.size:
            d_true = headings_to_vectors(d[rows])
            mem = None if memory is None else torch.as_tensor(memory)
            with torch.inference_mode():  # the student acts on eq. (19)'s mix of its d̂ and the true d
                out = self.net(torch.as_tensor(depth[rows]), torch.as_tensor(s[rows]), d_true, memory=mem)
            drives = ~self.teacher_drives[rows]
            action[rows[drives]] = out.action.numpy()[drives]
            if drives.any():
                self.last_miss = heading_miss_rate(out.headings[drives], d_true[drives])
            if self.memory is not None:
                self.memory.update(s[rows], vectors_to_headings(out.headings).numpy(), rows)
        self.buffer.add(depth[running], s[running], heights[running], d[running], a_teacher[running], memory)
        self.decisions += int(running.sum())
        step = env.step(action)
        finished = [
            (str(self.tasks[env.task_of[i]]), bool(step.success[i]), bool(step.fell[i]))
            for i in np.flatnonzero(step.done & running & ~self.teacher_drives)
        ]
        self.episodes += len(finished)
        if step.done.any():
            self.teacher_drives[step.done] = self.rng.random(int(step.done.sum())) < self.beta
            levels = np.zeros(env.n, np.int64)
            levels[step.done] = self.draw_levels(int(step.done.sum()))
            self.obs = env.reset(step.done, levels=levels)
            if self.memory is not None:
                self.memory.reset(step.done)
        else:
            self.obs = step.obs
        return finished

    def learn(self) -> None:
        """``updates_per_step`` gradient steps of eq. (20) + the height term, then ``actor_updates_per_step`` of the
        action head on true inputs."""
        import torch

        from services.high.student import headings_to_vectors, student_loss

        a = self.cfg.student
        if self.buffer.size < a.learning_starts:
            return
        for _ in range(a.updates_per_step):
            depth, s, h, d, act, mem = (torch.as_tensor(x) for x in self.buffer.sample(self.rng, a.batch_size))
            d_vec = headings_to_vectors(d)
            memory = mem if self.net.cfg.heading_memory else None
            out = self.net(depth, s, d_vec, detach_heights=a.detach_heights, memory=memory)
            loss, terms = student_loss(out, act, d_vec, h, self.weights)
            self.opt.zero_grad()
            loss.backward()
            self.opt.step()
            self.updates += 1
            self._losses.append({"loss": loss.item(), **terms})
        for _ in range(a.actor_updates_per_step):
            self._actor_losses.append(self._actor_step(self.buffer))

    def pop_losses(self) -> dict[str, float]:
        keys = ("loss", "loss_action", "loss_heading", "loss_heights")
        out = {k: float(np.mean([x[k] for x in self._losses])) if self._losses else math.nan for k in keys}
        out["loss_action_true"] = float(np.mean(self._actor_losses)) if self._actor_losses else math.nan
        self._losses.clear()
        self._actor_losses.clear()
        return out

    def state_dict(self) -> dict[str, object]:
        return {
            "net": self.net.state_dict(),
            "opt": self.opt.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "counters": [self.decisions, self.updates, self.episodes],
            "norm_set": self.norm_set,
            "teacher_drives": self.teacher_drives.tolist(),
            "pretrain": self.pretrain_facts,
        }

    def load_state_dict(self, state: dict[str, object]) -> None:
        self.net.load_state_dict(state["net"])  # type: ignore[arg-type]
        self.opt.load_state_dict(state["opt"])  # type: ignore[arg-type]
        if "actor_opt" in state:  # runs from before the action-head updates have none
            self.actor_opt.load_state_dict(state["actor_opt"])  # type: ignore[arg-type]
        self.decisions, self.updates, self.episodes = (int(x) for x in state["counters"])  # type: ignore[attr-defined]
        self.norm_set = bool(state["norm_set"])
        self.teacher_drives = np.asarray(state["teacher_drives"], dtype=bool)
        self.pretrain_facts = state.get("pretrain", {})  # type: ignore[assignment]  # None: stopped before its end
        if is_late(self.cfg.student, self.decisions):
            self.obs = self.env.reset(np.ones(self.env.n, bool), levels=self.draw_levels(self.env.n))  # resumed late

    def close(self) -> None:
        self.cameras.close()
        self.env.close()


def log_row(tr: StudentTrainer, window: deque[tuple[str, bool, bool]], wall_s: float, speed: Speed) -> dict[str, Any]:
    rates = speed.rates(tr.decisions, tr.updates)
    row: dict[str, Any] = {
        "decisions": tr.decisions,
        "updates": tr.updates,
        "episodes": tr.episodes,
        "wall_s": round(wall_s, 2),
        "decisions_per_s": round(rates.transitions_per_s, 1),
        "updates_per_s": round(rates.updates_per_s, 1),
        "beta": round(tr.beta, 4),
        "dataset": tr.buffer.size,
        "success_rate": float(np.mean([e[1] for e in window])) if window else math.nan,
        "fall_rate": float(np.mean([e[2] for e in window])) if window else math.nan,
        "heading_miss": tr.last_miss,
        **tr.pop_losses(),
    }
    for t in tr.tasks:
        hits = [e[1] for e in window if e[0] == t]
        row[f"success_{t}"] = float(np.mean(hits)) if hits else math.nan
    return row


def save(run: RunDir, tr: StudentTrainer, last: dict[str, Any]) -> Path:
    """The student checkpoint (latest + snapshot) and the train state."""
    from services.high.student import save_student

    cfg: TrainStudentConfig = run.cfg
    note = f"depth-image student, DAgger over the four teachers (services/high/train_student.py), run {run.path.name}"
    facts = {
        "decisions": tr.decisions,
        "updates": tr.updates,
        "episodes": tr.episodes,
        "levels": list(cfg.student.levels),
        "teachers": {t: str(p.path) for t, p in tr.teachers.items()},
        "mid_checkpoint": cfg.mid_checkpoint,
        "success_rate": last.get("success_rate") if math.isfinite(last.get("success_rate", math.nan)) else None,
        "pretrain": tr.pretrain_facts,
        "student_config": runs.config_to_dict(cfg)["student"],
    }

    def write(path: Path, command: str, meta: Any) -> Path:
        return save_student(
            path, tr.net, command=command, seed=cfg.student.seed, notes=note, extra_meta={**meta, **facts}
        )

    return run.save_with(tr, write, f"policy_{tr.decisions:09d}.pt", cfg.save_replay)


def train_student(cfg: TrainStudentConfig, command: str | None = None) -> dict[str, Any]:
    """Run (or resume) a student's training; returns a summary."""
    import datetime as dt

    import torch

    from services.learning.checkpoint import invocation

    name = cfg.name or f"student-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    cfg = replace(cfg, name=name)
    torch.set_num_threads(cfg.torch_threads)
    run = RunDir.open(
        Path(cfg.runs_dir) / name,
        cfg,
        fmt=STATE_FORMAT,
        resume=cfg.resume,
        from_dict=config_from_dict,
        overridable=RESUME_OVERRIDABLE,
        columns=LOG_COLUMNS,
        curves=CURVES,
        command=invocation() if command is None else command,
    )
    tr = StudentTrainer(cfg)
    run.restore(tr)
    if tr.pretrain_facts is None:  # a fresh run (or one stopped during its pretraining) with a pretraining
        a = cfg.student
        total = a.pretrain_decisions + a.pretrain_updates
        with run.progress_bar(total, 0, "pretrain action head", "it", cfg.progress) as pbar:
            print(f"pretraining: {tr.pretrain(pbar)}", file=sys.stderr, flush=True)
    window: deque[tuple[str, bool, bool]] = deque(maxlen=cfg.stats_window_episodes)
    speed = Speed(tr.decisions, tr.updates)
    next_log = (tr.decisions // cfg.log_every_decisions + 1) * cfg.log_every_decisions
    bar = run.progress_bar(cfg.total_decisions, tr.decisions, f"train student {name}", "dec", cfg.progress)
    stopped, row = "budget", {}
    try:
        while tr.decisions < cfg.total_decisions:
            before = tr.decisions
            window.extend(tr.collect())  # render, label by the teachers, act (teacher first, then student), store
            tr.learn()  # eq. (20) + heights on minibatches of the aggregated dataset
            bar.update(tr.decisions - before)
            if tr.decisions >= next_log:
                next_log += cfg.log_every_decisions
                row = log_row(tr, window, run.wall_s(), speed)
                run.log(row)
                bar.set_postfix(succ=f"{row['success_rate']:.2f}", loss=f"{row['loss']:.3f}", beta=f"{row['beta']:.2f}")
            if run.checkpoint_due(cfg.checkpoint_every_s):
                save(run, tr, row)
            if cfg.max_wall_s and run.elapsed_s() >= cfg.max_wall_s:
                stopped = "max_wall_s"
                break
    finally:
        bar.close()
        run.close()
        try:
            policy = save(run, tr, row)
        finally:
            tr.close()
    return {
        "run_dir": str(run.path),
        "policy": str(policy),
        "stopped": stopped,
        "decisions": tr.decisions,
        "updates": tr.updates,
        "episodes": tr.episodes,
        "wall_s": round(run.wall_s(), 1),
        "last_log": row,
    }


# -- command line ------------------------------------------------------------------------------------
def flags() -> tuple[Flag, ...]:
    """The flags of ``cns train student``."""
    return (
        Flag("name"),
        Flag("runs_dir"),
        Flag("mid_checkpoint"),
        Flag("student.teachers"),
        Flag("total_decisions"),
        Flag("max_wall_s"),
        Flag("student.n_robots", "--robots"),
        Flag("student.levels", choices=(1, 2, 3, 4, 5)),
        Flag("student.late_levels", choices=(1, 2, 3, 4, 5)),
        Flag("student.late_after_decisions"),
        Flag("student.teacher_decisions"),
        Flag("student.buffer_capacity", "--buffer"),
        Flag("student.batch_size"),
        Flag("student.updates_per_step"),
        Flag("student.learning_starts"),
        Flag("student.lr"),
        Flag("student.w_heights"),
        Flag("student.detach_heights"),
        Flag("student.actor_updates_per_step"),
        Flag("student.actor_batch_size"),
        Flag("student.pretrain_decisions"),
        Flag("student.pretrain_levels", choices=(1, 2, 3, 4, 5)),
        Flag("student.pretrain_updates"),
        Flag("student.heading_memory"),
        Flag("student.channels_last"),
        Flag("student.nthread", "--physics-threads"),
        Flag("student.seed"),
        Flag("torch_threads"),
        Flag("checkpoint_every_s"),
        Flag("log_every_decisions", "--log-every"),
        Flag("stats_window_episodes"),
        Flag("resume"),
        Flag("save_replay"),
        Flag("progress", "--no-progress", negate=True, help="no progress bar"),
    )


def config_from_args(args: argparse.Namespace) -> TrainStudentConfig:
    """The run's config: the stored one with --resume, else the defaults, with the given flags applied."""
    return run_config(args, TrainStudentConfig(), stored_config, flags())


def stored_config(run_dir: Path) -> TrainStudentConfig:
    """The config a run was started with (from its train state)."""
    return config_from_dict(load_state(run_dir, STATE_FORMAT)["config"])


@one_line_errors("cns train student")
def run_train_student(args: argparse.Namespace) -> int:
    print_summary(train_student(config_from_args(args)), args.json)
    return 0


HELP = "distil the depth-image student from the four teachers (DAgger, eq. (19)–(20))"
DESCRIPTION = """DAgger over the shipped teachers (checkpoints/high/<task>/policy.pt) on all four tasks at once,
level 5 (other levels: --levels): the student reads the noisy head-camera depth image
and the proprioception, predicts the height samples and the target headings, and the action
(services/high/student.py). Writes
runs/student/<name>/ (policy.pt, train_state.pt for --resume, log.csv, curves.png)."""
COMMAND = ConfigCommand("student", TrainStudentConfig, flags, run_train_student, HELP, DESCRIPTION)


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``student`` to the sub-commands of ``cns train``."""
    COMMAND.add_to(subparsers)
