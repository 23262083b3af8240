"""Small pieces shared by the trainers' run folders (``services/mid/train.py``, ``services/high/train.py``).

Typed, frozen config dataclasses (STYLE.md item 5) go to and come from plain dicts (config.json, the train
state, a policy's meta) with ``config_to_dict`` / ``build_config``, where an unknown key is an error; a resumed
run compares its config with the stored one field by field (``config_diff``); ``set_dotted`` applies a flag
to a nested field (``"lsd.sac.hidden"``); ``atomic_torch_save`` writes a file that is either old or new, never
half-written (a run killed during a checkpoint keeps its previous one). ``drive`` is the loop both trainers run:
step, log a row every so many transitions, checkpoint every so many seconds, stop at the budget or the wall cap,
save on the way out (Ctrl-C included).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any, Protocol


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A config dataclass as plain types only (tuples as lists), for JSON and ``torch.load(weights_only=True)``."""

    def plain(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [plain(x) for x in v]
        return v

    return plain(asdict(cfg))


def build_config(cls: type, d: Mapping[str, Any], nested: Mapping[str, type]) -> Any:
    """Inverse of ``config_to_dict``: ``cls(**d)`` with lists back to tuples and the fields named in ``nested``
    (field name -> dataclass, at any depth) built recursively; ValueError for a key ``cls`` does not have."""
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} keys {unknown}")
    kw: dict[str, Any] = {}
    for k, v in d.items():
        if k in nested and isinstance(v, Mapping):
            v = build_config(nested[k], v, nested)
        elif isinstance(v, list):
            v = tuple(v)
        kw[k] = v
    return cls(**kw)


def config_diff(given: Any, stored: Any, prefix: str = "") -> list[str]:
    """Dotted names of the fields where two config dataclasses differ, with both values."""
    out = []
    for f in fields(given):
        x, y = getattr(given, f.name), getattr(stored, f.name)
        if dataclasses.is_dataclass(x) and dataclasses.is_dataclass(y):
            out += config_diff(x, y, f"{prefix}{f.name}.")
        elif x != y:
            out.append(f"{prefix}{f.name} ({y!r} stored, {x!r} given)")
    return out


def set_dotted(cfg: Any, dotted: str, value: Any) -> Any:
    """A copy of ``cfg`` with the nested field ``dotted`` (``"a.b.c"``) set to ``value`` (``dataclasses.replace``)."""
    head, _, rest = dotted.partition(".")
    if not rest:
        return replace(cfg, **{head: value})
    return replace(cfg, **{head: set_dotted(getattr(cfg, head), rest, value)})


def atomic_torch_save(obj: object, path: Path) -> None:
    """``torch.save`` to a temporary file beside ``path``, then rename it over ``path``."""
    import torch

    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def open_run_dir(
    run_dir: Path,
    cfg: Any,
    *,
    resume: bool,
    load_state: Callable[[Path], dict[str, Any]],
    from_dict: Callable[[dict[str, Any]], Any],
    overridable: Sequence[str],
    check_state: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any] | None:
    """Start or continue the run in ``run_dir``: with ``resume`` its train state (``load_state``), after checking
    that ``cfg`` equals the stored config except for the ``overridable`` fields (ValueError naming the fields);
    ``check_state(state)`` may raise for more (both before anything is written); without ``resume``,
    FileExistsError if a run is there already. Writes ``config.json``. Returns the state or None."""
    state = None
    if resume:
        state = load_state(run_dir)
        old = from_dict(state["config"])
        diffs = config_diff(replace(cfg, **{k: getattr(old, k) for k in overridable}), old)
        if diffs:
            raise ValueError(f"{run_dir}: --resume with a different config: {'; '.join(diffs)}")
        if check_state is not None:
            check_state(state)
    elif (run_dir / "train_state.pt").exists():
        raise FileExistsError(f"{run_dir} already holds a run; pass --resume to continue it or another --name")
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(json.dumps(config_to_dict(cfg), indent=2) + "\n")
    return state


def restore_trainer(trainer: Any, state: dict[str, Any] | None, run_dir: Path) -> None:
    """Load a resumed run's trainer state and, when it was saved, its replay buffer (``replay.pt``)."""
    if state is None:
        return
    import torch

    trainer.load_state_dict(state["trainer"])
    replay = run_dir / "replay.pt"
    if state.get("has_replay") and replay.is_file():
        trainer.buffer.load_state_dict(torch.load(replay, map_location="cpu", weights_only=True))


@dataclass(frozen=True)
class Rates:
    """Speeds over the transitions since the previous log row (what a row's ``*_per_s`` columns hold)."""

    transitions_per_s: float
    updates_per_s: float


@dataclass(frozen=True)
class DriveResult:
    stopped: str
    """why the loop ended: "budget" or "max_wall_s" (Ctrl-C re-raises after the final save)"""
    row: dict[str, float]
    """the last log row ({} when none was written)"""
    wall_s: float
    """wall time of the whole run [s], earlier invocations included"""
    policy: Path
    """what the final ``save`` returned"""


class LoopSettings(Protocol):
    """The fields of a trainer's run config that ``drive`` reads (``TrainMidConfig``, ``TrainHighConfig``)."""

    @property
    def stats_window_episodes(self) -> int: ...  # finished episodes a log row's statistics are taken over
    @property
    def checkpoint_every_s(self) -> float: ...  # wall seconds between checkpoints
    @property
    def max_wall_s(self) -> float: ...  # stop after this many wall seconds in this invocation (0: no limit)
    @property
    def progress(self) -> bool: ...  # a progress bar (on a terminal)


def drive(
    *,
    step: Callable[[], Iterable[Any]],
    transitions: Callable[[], int],
    updates: Callable[[], int],
    total: int,
    log_every: int,
    make_row: Callable[[Sequence[Any], float, Rates], dict[str, float]],
    postfix: Callable[[dict[str, float]], dict[str, str]],
    save: Callable[[float, dict[str, float]], Path],
    log_csv: Path,
    columns: Sequence[str],
    resumed: bool,
    settings: LoopSettings,
    wall_before_s: float,
    desc: str,
    unit: str,
) -> DriveResult:
    """The training loop: ``step()`` until ``transitions()`` reaches ``total`` or ``max_wall_s`` (0: none) has
    passed in this invocation. ``step`` returns the episodes that finished (kept in a window of
    ``stats_window_episodes``); every ``log_every`` transitions ``make_row(window, wall_s, rates)`` becomes a row of
    ``log_csv`` (appended when ``resumed`` and the file exists, else a new file with a header of ``columns``;
    missing columns are NaN); every ``checkpoint_every_s`` and once at the end, also on an exception,
    ``save(wall_s, last_row)``."""
    from tqdm import tqdm

    append = resumed and log_csv.is_file()
    log_f = log_csv.open("a" if append else "w", newline="")
    writer = csv.DictWriter(log_f, fieldnames=list(columns))
    if not append:
        writer.writeheader()
    episodes: deque[Any] = deque(maxlen=settings.stats_window_episodes)
    t_start = time.perf_counter()
    last_ckpt = t_start
    last = (t_start, transitions(), updates())
    next_log = (transitions() // log_every + 1) * log_every
    row: dict[str, float] = {}
    bar = tqdm(
        total=total,
        initial=min(transitions(), total),
        unit=unit,
        unit_scale=True,
        desc=desc,
        disable=None if settings.progress else True,  # None: only on a terminal (a log file gets log.csv)
        dynamic_ncols=True,
    )

    def wall_s() -> float:
        return wall_before_s + time.perf_counter() - t_start

    stopped = "budget"
    try:
        while transitions() < total:
            before = transitions()
            episodes.extend(step())
            bar.update(transitions() - before)
            now = time.perf_counter()
            if transitions() >= next_log:
                next_log += log_every
                dt_s = max(now - last[0], 1e-9)
                rates = Rates((transitions() - last[1]) / dt_s, (updates() - last[2]) / dt_s)
                row = make_row(list(episodes), round(wall_s(), 2), rates)
                writer.writerow({k: row.get(k, float("nan")) for k in columns})
                log_f.flush()
                last = (now, transitions(), updates())
                bar.set_postfix(**postfix(row))
            if now - last_ckpt >= settings.checkpoint_every_s:
                save(wall_s(), row)
                last_ckpt = time.perf_counter()
            if settings.max_wall_s and now - t_start >= settings.max_wall_s:
                stopped = "max_wall_s"
                break
    finally:
        bar.close()
        log_f.close()
        policy = save(wall_s(), row)
    return DriveResult(stopped, row, round(wall_s(), 1), policy)
