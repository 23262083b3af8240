"""A training run's folder (``runs/<level>/<name>/``), the one object every trainer's loop writes through.

| file                           | what                                                                       |
|--------------------------------|----------------------------------------------------------------------------|
| ``config.json``                | the run's config dataclass (every hyperparameter), written at ``open``     |
| ``policy.pt``                  | the latest policy (``services.learning.checkpoint`` format)                |
| ``checkpoints/policy_<n>.pt``  | a copy of it at every save, ``<n>`` the transitions collected              |
| ``train_state.pt``             | resumable state: the trainer's ``state_dict()``, config, commands, wall time |
| ``replay.pt``                  | the replay buffer (optional; without it a resumed run refills it first)    |
| ``log.csv``                    | one row per log interval, the trainer's columns                            |
| ``curves.png``                 | learning curves from ``log.csv`` (``Curves``)                              |

``RunDir.open`` starts a run or, with ``resume``, continues it: the stored config must equal the given one except
for the fields the trainer lets a resume change; the train state names its format and version, and another one
is refused in one line. The trainer keeps its own loop (cleanrl's habit: the loop is what a reader wants to see)
and calls ``log``, ``checkpoint_due`` and ``save`` from it (``Speed`` gives a row's speeds).
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from services.learning.runs import atomic_torch_save, config_diff, config_to_dict


@dataclass(frozen=True)
class RunSettings:
    """The bookkeeping fields of every trainer's run config; a trainer's config extends it with its budget, log
    interval and algorithm (and may give these other defaults)."""

    name: str = ""
    """run name, the folder under ``runs_dir``; empty: made from the start time"""
    runs_dir: str = "runs"
    """where runs live"""
    max_wall_s: float = 3600.0
    """stop after this much wall time in this invocation [s] (checkpoint first); 0 = no limit. A --resume gets
    its own allowance"""
    torch_threads: int = 1
    """torch intra-op threads (1: the physics has the other core; ``cns bench train``)"""
    checkpoint_every_s: float = 300.0
    """wall time between checkpoints [s] (also at the end and on Ctrl-C)"""
    stats_window_episodes: int = 64
    """episode statistics of a log row are over the last this many finished episodes"""
    save_replay: bool = True
    """store the replay buffer with each checkpoint"""
    resume: bool = False
    """continue the run ``name`` from its train_state.pt"""
    progress: bool = True
    """show a tqdm progress bar (only where stderr is a terminal)"""

    RESUME_OVERRIDABLE: ClassVar[tuple[str, ...]] = (
        "runs_dir",
        "max_wall_s",
        "checkpoint_every_s",
        "stats_window_episodes",
        "save_replay",
        "torch_threads",
        "progress",
        "resume",
    )
    """the fields a resumed run may change (a trainer adds its budget and log interval)"""

    def check(self, budget: str, log_every: str) -> None:
        """ValueError unless the fields named ``budget`` (transitions) and ``log_every`` and
        ``stats_window_episodes`` are >= 1, ``torch_threads`` >= 1, ``checkpoint_every_s`` > 0, ``max_wall_s`` >= 0,
        and a ``resume`` has a ``name``."""
        if getattr(self, budget) < 1 or getattr(self, log_every) < 1 or self.stats_window_episodes < 1:
            raise ValueError(f"{budget}, {log_every} and stats_window_episodes must be >= 1")
        if self.torch_threads < 1 or self.checkpoint_every_s <= 0 or self.max_wall_s < 0:
            raise ValueError("torch_threads >= 1, checkpoint_every_s > 0 and max_wall_s >= 0 required")
        if self.resume and not self.name:
            raise ValueError("--resume needs the --name of the run to continue")


@dataclass(frozen=True)
class StateFormat:
    """Name and version a trainer's ``train_state.pt`` carries; a resume refuses any other."""

    name: str
    version: int


@dataclass(frozen=True)
class Curves:
    """The learning-curve figure of a trainer: 3 x 3 panels of ``log.csv`` columns against one x column."""

    title: str
    x_column: str
    x_scale: float
    """x shown as ``column / x_scale``"""
    x_label: str
    panels: tuple[tuple[str, tuple[str, ...]], ...]
    """(panel title, columns) x 9"""
    divide: Mapping[str, float]
    """columns shown divided by a constant (e.g. entropy / action dimensions)"""


@dataclass(frozen=True)
class Rates:
    """Speeds over the transitions since the previous log row (what a row's ``*_per_s`` columns hold)."""

    transitions_per_s: float
    updates_per_s: float


class Speed:
    """Transitions and updates per wall second between two calls of ``rates`` (the first from construction)."""

    def __init__(self, transitions: int, updates: int) -> None:
        self._last = (time.perf_counter(), transitions, updates)

    def rates(self, transitions: int, updates: int) -> Rates:
        now = time.perf_counter()
        t0, n0, u0 = self._last
        dt_s = max(now - t0, 1e-9)
        self._last = (now, transitions, updates)
        return Rates((transitions - n0) / dt_s, (updates - u0) / dt_s)


@dataclass(frozen=True)
class PolicyToSave:
    """What ``RunDir.save`` writes as the run's ``policy.pt`` (``checkpoint.save_policy``'s arguments)."""

    actor: Any
    """the actor network (``networks.TanhGaussianActor``)"""
    spec: Any
    """the level's ``checkpoint.PolicySpec``"""
    layout: Sequence[tuple[str, int]]
    """the observation layout the actor reads"""
    obs_norm: Any
    """its ``checkpoint.ObsNorm``"""
    seed: int
    notes: str
    meta: Mapping[str, Any]
    """the trainer's facts (counters, config), after the run's commands, start and wall time"""


class Resumable(Protocol):
    """What ``RunDir`` needs of a trainer: its state (without the buffer) and its replay buffer."""

    buffer: Any

    def state_dict(self) -> dict[str, object]: ...
    def load_state_dict(self, state: dict[str, object]) -> None: ...


def load_state(run_dir: Path, fmt: StateFormat) -> dict[str, Any]:
    """``run_dir/train_state.pt``; FileNotFoundError without one, ValueError (one line) for another format."""
    import torch

    path = Path(run_dir) / "train_state.pt"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no train state to resume from")
    state = torch.load(path, map_location="cpu", weights_only=True)
    name, version = (state.get("format"), state.get("version")) if isinstance(state, dict) else (None, None)
    if name != fmt.name:
        raise ValueError(f"{path}: a {name or 'unknown'} train state, not a {fmt.name} one (another trainer's run?)")
    if version != fmt.version:
        raise ValueError(
            f"{path}: {fmt.name} version {version}, this cns reads version {fmt.version}; resume it with the cns "
            "that wrote it, or start a new run"
        )
    return state


def plot_curves(log_csv: Path, out: Path, curves: Curves) -> Path | None:
    """``curves`` of a run from its log.csv; None if the log has no rows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not log_csv.is_file():
        return None
    with log_csv.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    col = {k: np.array([float(r[k]) if r[k] not in ("", "nan") else np.nan for r in rows]) for k in rows[0]}
    x = col[curves.x_column] / curves.x_scale
    fig, axes = plt.subplots(3, 3, figsize=(13, 9), sharex=True)
    for ax, (title, keys) in zip(axes.flat, curves.panels, strict=True):
        for k in keys:
            ax.plot(x, col[k] / curves.divide.get(k, 1.0), label=k, lw=1.2)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        if len(keys) > 1:
            ax.legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel(curves.x_label)
    fig.suptitle(f"{curves.title}: {log_csv.parent.name}")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


class RunDir:
    """An open run folder: its resumed state (or None), the commands and wall time over invocations, the log
    writer and the clock of this invocation. Use ``RunDir.open``; ``close`` the log at the end."""

    def __init__(
        self,
        path: Path,
        cfg: Any,
        fmt: StateFormat,
        columns: Sequence[str],
        curves: Curves,
        state: dict[str, Any] | None,
        command: str,
    ) -> None:
        self.path = path
        self.cfg = cfg
        self.fmt = fmt
        self.columns = tuple(columns)
        self.curves = curves
        self.state = state
        """the resumed train state, None for a new run"""
        self.commands: list[str] = [*state["commands"], command] if state else [command]
        self.started: str = state["started"] if state else dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        self.wall_before_s = float(state["wall_s"]) if state else 0.0
        self.log_csv = path / "log.csv"
        append = state is not None and self.log_csv.is_file()
        self._log_f = self.log_csv.open("a" if append else "w", newline="")
        self._writer = csv.DictWriter(self._log_f, fieldnames=list(self.columns))
        if not append:
            self._writer.writeheader()
        self.t_start = time.perf_counter()
        self._last_save = self.t_start

    @classmethod
    def open(
        cls,
        path: Path,
        cfg: Any,
        *,
        fmt: StateFormat,
        resume: bool,
        from_dict: Callable[[dict[str, Any]], Any],
        overridable: Sequence[str],
        columns: Sequence[str],
        curves: Curves,
        command: str,
        check_state: Callable[[dict[str, Any]], None] | None = None,
    ) -> RunDir:
        """Start or continue the run in ``path``: with ``resume`` its train state, after checking that ``cfg``
        equals the stored config except for the ``overridable`` fields (ValueError naming the fields);
        ``check_state(state)`` may raise for more (both before anything is written); without ``resume``,
        FileExistsError if a run is there already. Writes ``config.json``."""
        state = None
        if resume:
            state = load_state(path, fmt)
            old = from_dict(state["config"])
            diffs = config_diff(replace(cfg, **{k: getattr(old, k) for k in overridable}), old)
            if diffs:
                raise ValueError(f"{path}: --resume with a different config: {'; '.join(diffs)}")
            if check_state is not None:
                check_state(state)
        elif (path / "train_state.pt").exists():
            raise FileExistsError(f"{path} already holds a run; pass --resume to continue it or another --name")
        path.mkdir(parents=True, exist_ok=True)
        (path / "config.json").write_text(json.dumps(config_to_dict(cfg), indent=2) + "\n")
        return cls(path, cfg, fmt, columns, curves, state, command)

    # -- resuming --------------------------------------------------------------------------------
    def restore(self, trainer: Resumable) -> None:
        """Load a resumed run's trainer state and, when it was saved, its replay buffer (``replay.pt``)."""
        if self.state is None:
            return
        import torch

        trainer.load_state_dict(self.state["trainer"])
        replay = self.path / "replay.pt"
        if self.state.get("has_replay") and replay.is_file():
            trainer.buffer.load_state_dict(torch.load(replay, map_location="cpu", weights_only=True))

    # -- clock and log ---------------------------------------------------------------------------
    def wall_s(self) -> float:
        """Training wall time over every invocation of the run [s]."""
        return self.wall_before_s + time.perf_counter() - self.t_start

    def elapsed_s(self) -> float:
        """Wall time of this invocation [s]."""
        return time.perf_counter() - self.t_start

    def log(self, row: Mapping[str, float]) -> None:
        """One row of log.csv (missing columns NaN), flushed."""
        self._writer.writerow({k: row.get(k, float("nan")) for k in self.columns})
        self._log_f.flush()

    def checkpoint_due(self, every_s: float) -> bool:
        """True once ``every_s`` wall seconds have passed since the last ``save`` (or ``open``)."""
        return time.perf_counter() - self._last_save >= every_s

    def progress_bar(self, total: int, done: int, desc: str, unit: str, enabled: bool) -> Any:
        """A tqdm bar over the budget (only on a terminal; a log file gets log.csv)."""
        from tqdm import tqdm

        return tqdm(
            total=total,
            initial=min(done, total),
            unit=unit,
            unit_scale=True,
            desc=desc,
            disable=None if enabled else True,
            dynamic_ncols=True,
        )

    # -- saving ----------------------------------------------------------------------------------
    def save(
        self,
        trainer: Resumable,
        policy: PolicyToSave,
        snapshot: str,
        save_replay: bool,
        extra_state: Mapping[str, object] | None = None,
    ) -> Path:
        """The actor policy (``checkpoint.save_policy``) and the rest of ``save_with``."""
        from services.learning.checkpoint import save_policy

        def write(path: Path, command: str, meta: Mapping[str, Any]) -> Path:
            return save_policy(
                path,
                policy.actor,
                policy.spec,
                policy.layout,
                obs_norm=policy.obs_norm,
                command=command,
                seed=policy.seed,
                notes=policy.notes,
                extra_meta={**meta, **policy.meta},
            )

        return self.save_with(trainer, write, snapshot, save_replay, extra_state)

    def save_with(
        self,
        trainer: Resumable,
        write_policy: Callable[[Path, str, Mapping[str, Any]], Path],
        snapshot: str,
        save_replay: bool,
        extra_state: Mapping[str, object] | None = None,
    ) -> Path:
        """The policy (``write_policy(path, command, meta)``, meta: the commands, start and wall time of the run; a
        copy in ``checkpoints/<snapshot>``), the train state (with ``extra_state``), the replay buffer when
        ``save_replay``, and the curves. Returns the policy's path."""
        meta = {"commands": self.commands, "started": self.started, "wall_s": round(self.wall_s(), 1)}
        path = write_policy(self.path / "policy.pt", self.commands[-1], meta)
        snap = self.path / "checkpoints" / snapshot
        snap.parent.mkdir(exist_ok=True)
        snap.write_bytes(path.read_bytes())
        state = {
            "format": self.fmt.name,
            "version": self.fmt.version,
            "config": config_to_dict(self.cfg),
            "trainer": trainer.state_dict(),
            "wall_s": self.wall_s(),
            "commands": self.commands,
            "started": self.started,
            **(extra_state or {}),
            "has_replay": save_replay,
        }
        if save_replay:
            atomic_torch_save(trainer.buffer.state_dict(), self.path / "replay.pt")
        atomic_torch_save(state, self.path / "train_state.pt")
        plot_curves(self.log_csv, self.path / "curves.png", self.curves)
        self._last_save = time.perf_counter()
        return path

    def close(self) -> None:
        self._log_f.close()
