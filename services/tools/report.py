"""``cns report [--quick] [--out docs/results.md]``: every reproduced figure and table of the paper, each beside what
the paper states, in one markdown file.

Two modes:
- full (default): runs the five cheap in-process figure protocols (``cns figure walk|shapes|osc|gaits|damage``,
  1–2 min on an idle 2-core machine) into ``<out folder>/results/``, then reads those JSONs and the recorded evaluations
  shipped with the checkpoints (``RECORDED``) and writes the markdown and the figures drawn from JSONs.
  ``--recorded-only`` skips the runs and reads the figure JSONs already there. The markdown depends on the JSONs
  alone (no time stamps, no wall times of this run), so ``render_markdown(collect_recorded(...))`` of the
  committed JSONs gives the committed ``docs/results.md`` byte for byte (``tests/test_report.py`` checks it).
- ``--quick``: the same sections from reduced protocols run live (``QUICK``: a few robots, a few seconds), each
  table naming its protocol, for CI; by default into ``runs/report/``, never over ``docs/``.

A piece that does not exist yet (a baseline not trained, the broken leg, the unknown worlds) is a row that says
"not reproduced yet" and what would produce it; nothing is filled in.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from services.tools import figure_runs as fr

DEFAULT_OUT = Path("docs") / "results.md"
QUICK_OUT = Path("runs") / "report" / "results.md"
NOT_YET = "not reproduced yet"

#: recorded evaluations, relative to the repository root (the cwd of ``cns``)
RECORDED: dict[str, str] = {
    "skills": "checkpoints/mid/skills.json",
    "teachers": "checkpoints/high/eval_teachers.json",
    "scripted": "checkpoints/high/eval_scripted.json",
    "worlds": "docs/results/fig6/worlds.json",  # `cns eval worlds --json --out docs/results/fig6` (the student)
    "broken_leg": "checkpoints/broken_leg/eval.json",  # Fig. 5a: docs/broken_leg.md
}
#: Fig. 5a's bar (issue 16): relearned success at least this, and above the healthy teacher's with the leg broken
RELEARN_BAR = 0.8
LEG_POSITION = {"F": "front", "M": "middle", "H": "hind"}  # the second letter of a leg's name
STUDENT_GLOB = ("checkpoints/student", "eval_*.json")
#: the baselines of Fig. 4c (issue 15): folder name under checkpoints/baselines -> the paper's name
BASELINES: dict[str, str] = {"noalpha": "NoAlpha", "novpath": "NoVpath", "nolpath": "NoLpath", "cpgrl": "CPG-RL"}
BASELINE_EVAL = "checkpoints/baselines/<name>/eval.json"  # the JSON of `cns eval tasks --policy <folder> --json`
TEACHER_TASKS: tuple[str, ...] = ("stairs", "gap", "alley", "slope")
LEARNING_RUNS: tuple[tuple[str, str], ...] = (
    ("mid (LSD + SAC)", "checkpoints/mid"),
    *((f"teacher {t} (SAC)", f"checkpoints/high/{t}") for t in TEACHER_TASKS),
    ("student (DAgger)", "checkpoints/student"),
)
FIG4D_PNG = "docs/alley_morph_teacher.png"  # Fig. 4d from a bus recording (docs/high.md), not redrawn here
FIG6B_PNG = "docs/results/fig6/curb_morph.png"  # Fig. 6b from a bus recording of the student on the curb
FIG6B_HOW = (
    "`cns up --env curb --duration 40 --json` (the shipped student, student-v6, and the camera as processes, "
    "realtime, the trainings paused; that run: success in 19.4 s, no fall; the run just before it, the same command, "
    "fell), then `cns plot morph runs/<run>.mcap --out docs/results/fig6/curb_morph.png`"
)
FIG6C_PNG = "docs/results/fig6/curb_skill.png"  # Fig. 6c from the same recording
FIG6C_HOW = (
    "the same recording, `cns plot skill runs/<run>.mcap --out docs/results/fig6/curb_skill.png`: z per decision "
    "step (0.6 s); after the final target (step 33) the high level sends z = 0 and the robot rests there"
)


@dataclass(frozen=True)
class QuickProtocol:
    """The reduced protocols of ``--quick`` (stated next to every number they produce)."""

    walk_s: float = 4.0
    """each CPG-alone walk [s]"""
    shapes_s: float = 2.0
    """each Fig. 2d walk [s] (measured over the last half; no front views)"""
    damage_s: float = 3.0
    """each Fig. 5b/5c run (healthy, LM broken) [s]"""
    osc_s: float = 6.0
    """the Fig. 2e run [s]; ω_m falls over 40–80 % of it"""
    gaits_s: float = 4.0
    """the Fig. 3c run [s] (statistics over the last half)"""
    skills_robots: int = 24
    """robots of the Fig. 3b skill test (one per skill)"""
    skills_s: float = 3.0
    """its episode [s]"""
    task_robots: int = 1
    """robots per task and level (Fig. 4c)"""
    task_s: float = 10.0
    """Fig. 4c episode [s]"""
    task_runs: int = 1
    """Fig. 4c runs"""
    task_levels: tuple[int, ...] = (1, 5)
    """Fig. 4c levels (the easiest and the hardest)"""
    worlds_robots: int = 2
    """robots per unknown world (Fig. 6)"""
    worlds_s: float = 3.0
    """Fig. 6 episode [s]"""


QUICK = QuickProtocol()


@dataclass
class Inputs:
    """Every JSON the markdown is made from: (path as the report names it, content); None where missing."""

    quick: bool
    walk: tuple[str, dict[str, Any]] | None = None
    shapes: tuple[str, dict[str, Any]] | None = None
    damage: tuple[str, dict[str, Any]] | None = None
    osc: tuple[str, dict[str, Any]] | None = None
    gaits: tuple[str, dict[str, Any]] | None = None
    skills: tuple[str, dict[str, Any]] | None = None
    tasks: dict[str, tuple[str, dict[str, Any]]] = field(default_factory=dict)
    """Fig. 4c methods in column order: teachers, scripted, student(s)"""
    baselines: dict[str, tuple[str, dict[str, Any]] | None] = field(default_factory=dict)
    worlds: tuple[str, dict[str, Any]] | None = None
    """Fig. 6: ``cns eval worlds`` of the student"""
    broken_leg: tuple[str, dict[str, Any]] | None = None
    """Fig. 5a: the healthy teacher and the relearned policies with a leg broken (docs/broken_leg.md)"""
    learning: list[tuple[str, str, str, float]] = field(default_factory=list)
    """(what, run name, log path, wall time [s]) of each shipped training run"""
    figures: dict[str, str] = field(default_factory=dict)
    """figure key -> path relative to the markdown's folder"""


def _load(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    data = json.loads(path.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object")
    return data


def _named(root: Path, rel: str) -> tuple[str, dict[str, Any]] | None:
    data = _load(root / rel)
    return None if data is None else (rel, data)


def _learning(root: Path) -> list[tuple[str, str, str, float]]:
    rows = []
    for what, folder in LEARNING_RUNS:
        log = root / folder / "log.csv"
        if not log.is_file():
            continue
        with log.open(newline="") as f:
            last = list(csv.DictReader(f))[-1]
        cfg = _load(root / folder / "config.json") or {}
        rows.append((what, str(cfg.get("name", Path(folder).name)), f"{folder}/log.csv", float(last["wall_s"])))
    return rows


def _read_figures(inp: Inputs, fig_dir: Path, shown_dir: str) -> Inputs:
    """Fill the figure runs' JSONs (``cns figure walk|osc|gaits``) from ``fig_dir``, named ``shown_dir/<file>``."""

    def one(name: str) -> tuple[str, dict[str, Any]] | None:
        data = _load(fig_dir / name)
        return None if data is None else (f"{shown_dir}/{name}", data)

    inp.walk, inp.osc, inp.gaits = one("fig2c_walk.json"), one("fig2e_osc.json"), one("fig3c_gaits.json")
    inp.shapes, inp.damage = one("fig2d_shapes.json"), one("fig5bc_damage.json")
    return inp


def collect_recorded(root: Path = Path("."), fig_dir: Path | None = None) -> Inputs:
    """The inputs of the full report: the recorded evaluations under ``root`` and the figure JSONs in ``fig_dir``
    (default ``root/docs/results``)."""
    fig_dir = root / "docs" / "results" if fig_dir is None else fig_dir
    try:  # named from the repository root where it lies inside it (docs/results), else by its folder's name
        shown = fig_dir.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        shown = fig_dir.name
    inp = _read_figures(Inputs(quick=False), fig_dir, shown)
    inp.skills = _named(root, RECORDED["skills"])
    for key in ("teachers", "scripted"):
        got = _named(root, RECORDED[key])
        if got is not None:
            inp.tasks[key] = got
    folder, pattern = STUDENT_GLOB
    for p in sorted((root / folder).glob(pattern)):
        got = _named(root, f"{folder}/{p.name}")
        if got is not None:
            inp.tasks[f"student {p.stem.removeprefix('eval_')}"] = got
    for name in BASELINES:
        inp.baselines[name] = _named(root, BASELINE_EVAL.replace("<name>", name))
    inp.worlds = _named(root, RECORDED["worlds"])
    inp.broken_leg = _named(root, RECORDED["broken_leg"])
    inp.learning = _learning(root)
    return inp


def _quick_relearning(
    fig_dir: Path, shown: str, q: QuickProtocol, say: Callable[[str], None]
) -> tuple[str, dict[str, Any]] | None:
    """Fig. 5a on the quick protocol: the healthy gap teacher and each shipped relearned policy
    (``checkpoints/broken_leg/gap-<LEG>``) with that leg broken, gap level 5; None when none is shipped."""
    from services.high.eval import EvalTasksConfig, eval_tasks

    recorded = _load(Path(RECORDED["broken_leg"]))
    if recorded is None:
        return None
    legs_shipped = ", ".join(recorded["legs"])
    say(f"quick: Fig. 5a ({q.task_robots} robot(s) x {q.task_s:g} s x 1 run, gap level 5, {legs_shipped} broken)")
    legs: dict[str, Any] = {}
    for leg, c in recorded["legs"].items():
        got = {}
        for key, policy in (("teacher", fr.DamageFigureConfig.teacher), ("relearned", c["policy"])):
            out = fig_dir / "broken_leg" / f"{key}_{leg}"
            cfg = EvalTasksConfig(policy=policy, robots=q.task_robots, seconds=q.task_s, runs=1, tasks=("gap",),
                                  levels=(5,), broken_legs=(leg,), out_dir=str(out), progress=False)  # fmt: skip
            eval_tasks(cfg)
            got[key] = json.loads((out / "tasks.json").read_text())["tasks"]["gap"]["levels"]
        legs[leg] = {**got, "relearn_wall_s": c["relearn_wall_s"], "policy": c["policy"]}
    protocol = {"robots": q.task_robots, "seconds": q.task_s, "runs": 1, "seed": 0, "task": "gap", "levels": [5]}
    result = {"protocol": protocol, "healthy": {}, "legs": legs}  # no healthy run in the quick protocol
    path = fig_dir / "broken_leg" / "eval.json"
    path.write_text(json.dumps(result, indent=2) + "\n")
    return f"{shown}/broken_leg/eval.json", result


def collect_quick(fig_dir: Path, q: QuickProtocol = QUICK, say: Callable[[str], None] = print) -> Inputs:
    """Run the reduced protocols live into ``fig_dir`` and return their inputs."""
    from services.high.eval import DEFAULT_STUDENT, EvalTasksConfig, eval_tasks
    from services.mid.eval import EvalSkillsConfig, eval_skills

    fig_dir.mkdir(parents=True, exist_ok=True)
    shown = fig_dir.name
    say(f"quick: Fig. 2b/2c walks ({q.walk_s:g} s each)")
    fr.walk_figure(fr.WalkFigureConfig(seconds=q.walk_s, gait_window_s=min(4.0, q.walk_s / 2)), fig_dir)
    say(f"quick: Fig. 2d shapes ({q.shapes_s:g} s each, not rendered)")
    fr.shapes_figure(fr.ShapesFigureConfig(seconds=q.shapes_s, window_s=q.shapes_s / 2, render=False), fig_dir)
    say(f"quick: Fig. 5b/5c ({q.damage_s:g} s each)")
    fr.damage_figure(fr.DamageFigureConfig(seconds=q.damage_s, window_s=q.damage_s), fig_dir)
    say(f"quick: Fig. 2e ({q.osc_s:g} s)")
    fr.osc_figure(fr.scaled_osc(q.osc_s), fig_dir)
    say(f"quick: Fig. 3c gaits ({q.gaits_s:g} s)")
    fr.gaits_figure(
        fr.GaitsFigureConfig(seconds=q.gaits_s, stats_window_s=q.gaits_s / 2, plot_window_s=q.gaits_s / 2), fig_dir
    )
    inp = _read_figures(Inputs(quick=True), fig_dir, shown)
    say(f"quick: Fig. 3b skills ({q.skills_robots} robots, {q.skills_s:g} s)")
    eval_skills(
        EvalSkillsConfig(robots=q.skills_robots, seconds=q.skills_s, out_dir=str(fig_dir / "skills"), progress=False)
    )
    inp.skills = (f"{shown}/skills/skills.json", json.loads((fig_dir / "skills" / "skills.json").read_text()))
    policies: list[tuple[str, str]] = [("teachers", "checkpoints/high"), ("scripted", "scripted")]
    if Path(DEFAULT_STUDENT).is_file():
        policies.append(("student", "student"))
    for name in BASELINES:
        if all((Path("checkpoints/baselines") / name / t / "policy.pt").is_file() for t in TEACHER_TASKS):
            policies.append((name, f"checkpoints/baselines/{name}"))
    for key, policy in policies:
        say(
            f"quick: Fig. 4c {key} ({q.task_robots} robot(s) x {q.task_s:g} s x {q.task_runs} run(s), "
            f"levels {q.task_levels})"
        )
        out = fig_dir / f"tasks_{key}"
        cfg = EvalTasksConfig(
            policy=policy,
            robots=q.task_robots,
            seconds=q.task_s,
            runs=q.task_runs,
            levels=q.task_levels,
            out_dir=str(out),
            progress=False,
        )
        eval_tasks(cfg)
        got = (f"{shown}/tasks_{key}/tasks.json", json.loads((out / "tasks.json").read_text()))
        if key in BASELINES:
            inp.baselines[key] = got
        else:
            inp.tasks[key] = got
    for name in BASELINES:
        inp.baselines.setdefault(name, None)
    inp.broken_leg = _quick_relearning(fig_dir, shown, q, say)
    if Path(DEFAULT_STUDENT).is_file():
        from services.high.worlds import EvalWorldsConfig, eval_worlds

        say(f"quick: Fig. 6 unknown worlds ({q.worlds_robots} robots x {q.worlds_s:g} s x 1 run)")
        out = fig_dir / "worlds"
        eval_worlds(
            EvalWorldsConfig(
                robots=q.worlds_robots,
                seconds=q.worlds_s,
                course_seconds=q.worlds_s,
                out_dir=str(out),
                progress=False,
            )
        )
        inp.worlds = (f"{shown}/worlds/worlds.json", json.loads((out / "worlds.json").read_text()))
    inp.learning = _learning(Path("."))
    return inp


# -- figures drawn from the JSONs ------------------------------------------------------------------------
def draw_figures(inp: Inputs, fig_dir: Path) -> None:
    """Fig. 3b (skill map) and Fig. 4c (all methods) from the JSONs, into ``fig_dir``."""
    from services.figures.results import skill_map, tasks_chart

    fig_dir.mkdir(parents=True, exist_ok=True)
    if inp.skills is not None:
        sk = inp.skills[1]["skills"]
        skill_map(
            np.array([s["mean_final_xy_m"] for s in sk]),
            [s["direction_deg"] for s in sk],
            [i // 8 for i in range(len(sk))],
            fig_dir / "fig3b_skills.png",
            f"Fig. 3b: mean final displacement of 24 skills ({_skills_protocol(inp.skills[1])})",
        )
    methods = {_method_label(k, v[1]): _success_cells(v[1]) for k, v in _fig4c_columns(inp).items()}
    if methods:
        tasks_chart(methods, fig_dir / "fig4c_tasks.png", "Fig. 4c: success per task and level (mean ± std)")


def figure_links(inp: Inputs, fig_dir: Path, md_dir: Path) -> dict[str, str]:
    """Each figure the markdown shows -> its path relative to ``md_dir`` (those of ``draw_figures`` in ``fig_dir``,
    the figure runs' PNGs named in their JSONs, the recorded Fig. 3b paths and Fig. 4d)."""

    def rel(p: Path) -> str:
        return os.path.relpath(p, md_dir).replace(os.sep, "/")

    links: dict[str, str] = {}
    figure_runs = (("walk", inp.walk), ("shapes", inp.shapes), ("osc", inp.osc), ("gaits", inp.gaits))
    for key, src in (*figure_runs, ("damage", inp.damage)):
        if src is not None:
            links[key] = rel(fig_dir / str(src[1]["png"]))
    if inp.skills is not None:
        links["skills"] = rel(fig_dir / "fig3b_skills.png")
        traj = (
            fig_dir / "skills" / "trajectories.png"
            if inp.quick
            else Path(RECORDED["skills"]).parent / "trajectories.png"
        )
        if traj.is_file():
            links["trajectories"] = rel(traj)
    if _fig4c_columns(inp):
        links["tasks"] = rel(fig_dir / "fig4c_tasks.png")
    if not inp.quick and Path(FIG4D_PNG).is_file():
        links["alley"] = rel(Path(FIG4D_PNG))
    if not inp.quick and Path(FIG6B_PNG).is_file():
        links["curb"] = rel(Path(FIG6B_PNG))
    if not inp.quick and Path(FIG6C_PNG).is_file():
        links["curb_skill"] = rel(Path(FIG6C_PNG))
    if not inp.quick and inp.worlds is not None and Path(inp.worlds[1]["png"]).is_file():
        links["worlds"] = rel(Path(inp.worlds[1]["png"]))  # drawn by cns eval worlds beside its JSON
    return links


def recorded_markdown(root: Path = Path(".")) -> str:
    """The full report as ``cns report --recorded-only`` writes it to docs/results.md, from the JSONs under ``root``
    (the cwd must be ``root``); no figure is drawn."""
    inp = collect_recorded(root)
    inp.figures = figure_links(inp, root / DEFAULT_OUT.parent / "results", root / DEFAULT_OUT.parent)
    return render_markdown(inp)


def _success_cells(result: dict[str, Any]) -> dict[str, dict[str, tuple[float, float]]]:
    return {
        t: {lv: (c["success_mean"], c["success_std"]) for lv, c in row["levels"].items()}
        for t, row in result["tasks"].items()
    }


def _fig4c_columns(inp: Inputs) -> dict[str, tuple[str, dict[str, Any]]]:
    cols = dict(inp.tasks)
    for name, src in inp.baselines.items():
        if src is not None:
            cols[name] = src
    return cols


# -- markdown ---------------------------------------------------------------------------------------------
def _f(x: Any, digits: int = 2) -> str:
    return "–" if x is None else f"{float(x):.{digits}f}"


def success_cell(cell: dict[str, Any], runs: int) -> str:
    """A Fig. 4c cell: success mean ± std over runs (the mean alone for one run)."""
    if runs == 1:
        return f"{cell['success_mean']:.2f}"
    return f"{cell['success_mean']:.2f} ± {cell['success_std']:.2f}"


def _table(header: Iterable[str], rows: Iterable[Iterable[Any]]) -> list[str]:
    h = list(header)
    lines = ["| " + " | ".join(h) + " |", "|" + "---|" * len(h)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return lines


def _paper(section: str, text: str) -> list[str]:
    return [f"**Paper** ({section}): {text}", ""]


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _tasks_protocol(r: dict[str, Any]) -> str:
    return f"{_plural(r['robots'], 'robot')} × {r['seconds']:g} s × {_plural(r['runs'], 'run')}"


def _skills_protocol(r: dict[str, Any]) -> str:
    return f"{r['robots']} robots, {r['seconds']:g} s, seed {r['seed']}"


def _method_label(key: str, r: dict[str, Any]) -> str:
    name = BASELINES.get(key, key)
    return f"{name} ({r['robots']}×{r['seconds']:g} s×{r['runs']})"


def _missing(what: str, how: str) -> list[str]:
    return [*_table(("piece", "status"), [(what, f"**{NOT_YET}**: {how}")]), ""]


def _section_walk(inp: Inputs) -> list[str]:
    out = ["## Fig. 2b, 2c — the CPG alone walks forward and backward", ""]
    out += _paper(
        "Results §2.2, *Results of the CPG module's motion generation*",
        "“Even if the higher control information is missing, the independent phase component can ensure the CPG "
        "module produces a stable forward or backward gait (Fig. 2c).” Fig. 2b: the ideal tripod gait diagram.",
    )
    if inp.walk is None:
        return out + _missing("Fig. 2b/2c", "run `cns figure walk` (or `cns report`)")
    src, r = inp.walk
    p = r["protocol"]
    out += [
        f"**Here** (`cns figure walk`; protocol: 1 robot, flat ground, {p['seconds']:g} s, neutral μ, ω, "
        f"‖z‖ = {p['z_norm']:g}, seed {p['seed']}; source `{src}`):",
        "",
    ]
    rows = []
    for name, w in r["walks"].items():
        rows.append(
            (
                name,
                f"{w['step_m']:+.2f}",
                _f(w["forward_m"]),
                _f(w["lateral_m"]),
                _f(w["heading_change_deg"], 1),
                _f(w["mean_speed_m_s"], 3),
                "yes" if w["fell"] else "no",
                _f(w["contact_agrees_with_command"]),
            )
        )
    out += _table(
        ("walk", "l [m]", "forward [m]", "lateral [m]", "heading change [°]", "speed [m/s]", "fell",
         "contact = commanded stance (last window)"),
        rows,
    )  # fmt: skip
    out += ["", f"![Fig. 2b: gait diagram of the forward walk]({inp.figures.get('walk', '')})", ""]
    return out


def _section_shapes(inp: Inputs) -> list[str]:
    out = ["## Fig. 2d — shapes from the morphological parameters", ""]
    out += _paper(
        "Fig. 2 caption",
        "“The robot can present different shapes by adjusting the morphological parameters of the CPG module "
        "through the lateral loop.” m_p = {l, h, g_p, g_c, w_y} (Methods §3.2, Table 1) set the body height, the "
        "width, the ground penetration and clearance and the step length of eq. (4).",
    )
    if inp.shapes is None:
        return out + _missing("Fig. 2d", "run `cns figure shapes` (or `cns report`)")
    src, r = inp.shapes
    p = r["protocol"]
    out += [
        f"**Here** (`cns figure shapes`; protocol: the CPG alone walking forward on flat ground, 1 robot, "
        f"{p['seconds']:g} s per shape, neutral μ, ω, ‖z‖ = {p['z_norm']:g}, seed {p['seed']}; measured from the "
        f"bodies' poses over the last {p['window_s']:g} s, feet in the torso frame; each shape is the default m_p "
        f"with one Table 1 extreme; source `{src}`):",
        "",
    ]
    rows = []
    for sh in r["shapes"]:
        m = sh["morphology"]
        rows.append(
            (
                sh["name"],
                f"{m['h']:.2f}",
                f"{m['wy']:.2f}",
                f"{m['gc']:.2f}",
                _f(sh["torso_height_m"], 3),
                _f(sh["stance_width_m"], 3),
                _f(sh["foot_lift_m"], 3),
                _f(sh["stride_m"], 3),
                _f(sh["forward_m"], 2),
                "yes" if sh["fell"] else "no",
            )
        )
    out += _table(
        ("shape", "h [m]", "w_y", "g_c [m]", "torso height [m]", "left–right feet [m]", "foot lift [m]",
         "stride [m]", "forward [m]", "fell"),
        rows,
    )  # fmt: skip
    view = "front views and feet" if r.get("rendered") else "feet only (no offscreen GL where it ran)"
    out += ["", f"![Fig. 2d: shapes from m_p, {view}]({inp.figures.get('shapes', '')})", ""]
    return out


def _section_osc(inp: Inputs) -> list[str]:
    out = ["## Fig. 2e — oscillator r, α, θ and foot X/Z with ω_m falling", ""]
    out += _paper(
        "Results §2.2",
        "“the oscillator can generate a regular amplitude signal r, tripod gait phase α, and adjustable phase θ "
        "(Fig. 2e). Amplitude r and adjustable phase θ can be adjusted by μ, ω … the introduction of the independent "
        "phase enables the oscillator to generate a stable phase signal when the higher signal has a boundary value "
        "(such as ω_i = −1) … During 12-24s, the ω_m decreases, and the frequency of the three phases decreases "
        "simultaneously.” Also: the Z and X coordinates of the feet and smooth joint signals.",
    )
    if inp.osc is None:
        return out + _missing("Fig. 2e", "run `cns figure osc` (or `cns report`)")
    src, r = inp.osc
    p, m = r["protocol"], r["measured"]
    b, a = m["before"], m["after"]
    out += [
        f"**Here** (`cns figure osc`; protocol: 1 robot on flat ground, {p['seconds']:g} s, each leg its own constant "
        f"(μ_i, ω_i), ‖z‖ = {p['z_norm_high']:g} falling linearly to {p['z_norm_low']:g} over "
        f"{p['fall_start_s']:g}–{p['fall_end_s']:g} s, seed {p['seed']}; rates measured over "
        f"{b['window_s'][0]:g}–{b['window_s'][1]:g} s (ω_m = {b['omega_m_rad_s']:.2f} rad/s) and "
        f"{a['window_s'][0]:g}–{a['window_s'][1]:g} s (ω_m = {a['omega_m_rad_s']:.2f} rad/s); source `{src}`). "
        "Measured beside eq. (1)/(4):",
        "",
    ]
    rows = []
    for k, leg in enumerate(r["legs"]):
        rows.append(
            (
                leg,
                f"{p['mu'][k]:+.1f}",
                f"{p['omega'][k]:+.1f}",
                f"{b['r'][k]:.3f} ({b['r_eq1'][k]:.3f})",
                f"{b['alpha_hz'][k]:.3f} → {a['alpha_hz'][k]:.3f} ({b['alpha_hz_eq1']:.3f} → {a['alpha_hz_eq1']:.3f})",
                f"{b['theta_hz'][k]:.3f} → {a['theta_hz'][k]:.3f} "
                f"({b['theta_hz_eq1'][k]:.3f} → {a['theta_hz_eq1'][k]:.3f})",
                f"{b['foot_x_amplitude_m'][k]:.4f} ({b['foot_x_amplitude_m_eq4'][k]:.4f})",
                f"{b['foot_z_min_m'][k]:.3f} … {b['foot_z_max_m'][k]:.3f}",
            )
        )
    out += _table(
        ("leg", "μ", "ω", "r (eq. (1): f(μ))", "α̇/2π [Hz] (eq. (1): ω_m/4π)", "θ̇/2π [Hz] (eq. (1): f(ω)/2π)",
         "foot X amplitude [m] (eq. (4))", "foot Z range [m]"),
        rows,
    )  # fmt: skip
    z = r["z_eq4"]
    out += [
        "",
        f"Eq. (4) puts the foot Z between {z['stance_bottom_m']:.3f} m (−h − g_p) and {z['swing_top_m']:.3f} m "
        "(−h + g_c); the X amplitude is l (r − 1) with the 0.04 m stride limit (docs/cpg.md). Where ω_i = −1 "
        "(LF) θ stays frozen and the leg keeps stepping on α alone. "
        f"Robot fell: {'yes' if r['fell'] else 'no'}; traced oscillator = the runtime's: "
        f"{'yes' if r['trace_equals_runtime'] else 'no'}. Choices where the paper is silent: the (μ_i, ω_i) table "
        "and the linear fall of ‖z‖ (ω_m = u(‖z‖) Ω, u from 1.0 to 0.2).",
        "",
        f"![Fig. 2e]({inp.figures.get('osc', '')})",
        "",
    ]
    return out


def _section_skills(inp: Inputs) -> list[str]:
    out = ["## Fig. 3b — skills in every direction, longer with ‖z‖", ""]
    out += _paper(
        "Results §2.3, *Results of the mid-level controller's skill learning and control*",
        "“we select 24 skills with three different lengths in 8 different directions to drive 1024 robots with "
        "different morphological parameter combinations … the mid-level policy can generate movement trajectories "
        "in different directions under any combination of morphological parameters … With the increase of the skill "
        "length ‖z‖, the motion frequency of the robot legs also increases, resulting in a more distant motion mode.”",
    )
    if inp.skills is None:
        return out + _missing("Fig. 3b", "no skills.json: `cns eval skills --json`")
    src, r = inp.skills
    proto = _skills_protocol(r)
    if r["robots"] != 1024:
        proto += f" (the paper: 1024 robots; {r['robots']} here)"
    out += [f"**Here** (`cns eval skills`; protocol: {proto}, random Table 1 morphologies; source `{src}`):", ""]
    out += _table(
        ("metric", "value", "meaning"),
        [
            ("direction_coverage_deg", _f(r["direction_coverage_deg"]), "360° minus the largest gap between headings"),
            ("norm_ratio_min", _f(r["norm_ratio_min"]), "min over directions of displacement at ‖z‖ = 1 / at 1/3"),
            ("fall_rate", _f(r["fall_rate"], 4), "robots that fell"),
            ("mean_displacement_m", _f(r["mean_displacement_m"]), f"mean ‖xy_T − xy_0‖ in {r['seconds']:g} s"),
        ],
    )  # fmt: skip
    rows = []
    sk = r["skills"]
    for j in range(8):
        rows.append(
            (
                f"{sk[j]['direction_deg']:.0f}",
                _f(sk[16 + j]["heading_deg"], 1),
                *(_f(sk[8 * k + j]["mean_displacement_m"]) for k in range(3)),
                _f(sk[16 + j]["fall_rate"]),
            )
        )
    out += ["", "Per direction β (heading of ‖z‖ = 1; LSD chooses its own map of z to world direction):", ""]
    out += _table(("β [°]", "heading [°]", "disp. ‖z‖=1/3 [m]", "‖z‖=2/3 [m]", "‖z‖=1 [m]", "falls ‖z‖=1"), rows)
    if inp.gaits is not None and "by_norm" in inp.gaits[1]:
        gsrc, g = inp.gaits
        out += [
            "",
            f"Leg frequency against ‖z‖ (`cns figure gaits`: the 24 skills on the default morphology, "
            f"{g['protocol']['seconds']:g} s, means over the 8 directions, statistics over the last "
            f"{g['protocol']['stats_window_s']:g} s; source `{gsrc}`):",
            "",
        ]
        out += _table(
            ("‖z‖", "ω_m [rad/s]", "steps/s per leg", "duty", "displacement [m]", "falls (of 8)"),
            [
                (_f(b["norm"]), _f(b["omega_m_rad_s"]), _f(b["step_hz"]), _f(b["duty_factor"]),
                 _f(b["displacement_m"]), b["falls"])
                for b in g["by_norm"]
            ],
        )  # fmt: skip
    out += ["", f"![Fig. 3b summary: mean final displacement per skill]({inp.figures.get('skills', '')})", ""]
    if "trajectories" in inp.figures:
        out += [f"![Fig. 3b: XY paths (cns eval skills)]({inp.figures['trajectories']})", ""]
    return out


def _section_gaits(inp: Inputs) -> list[str]:
    out = ["## Fig. 3c — gait maps of distinct skills", ""]
    out += _paper(
        "Results §2.3",
        "“Fig. 3c shows the gait maps corresponding to four skill vectors z1, z3, z5, z7 with a length of 1 … the "
        "mid-level policy can produce various gait patterns under the effect of different skill vectors. For example, "
        "the robot will switch between biped and tripod gait under the action of z1. Under z3, the robot learn to "
        "switch between quadruped, tripod, and biped gait.”",
    )
    if inp.gaits is None:
        return out + _missing("Fig. 3c", "run `cns figure gaits` (or `cns report`)")
    src, r = inp.gaits
    p = r["protocol"]
    out += [
        f"**Here** (`cns figure gaits`; protocol: mid policy `{p['checkpoint']}`, the 24 skills of Fig. 3b, one robot "
        f"each, default morphology, {p['seconds']:g} s, seed {p['seed']}; below the 8 unit skills z1..z8 "
        "(‖z‖ = 1, β = 0°, 45°, …); "
        f"statistics over the last {p['stats_window_s']:g} s of measured foot contact; source `{src}`). "
        "Feet down: the fraction of ticks with that many feet on the ground (reading the paper's biped, tripod and "
        "quadruped gaits as 2, 3 and 4 feet in support); tripod: the stance set is exactly {LF, LH, RM} or "
        "{LM, RF, RH}.",
        "",
    ]
    rows = []
    for s in r["skills"]:
        fd = s["feet_down_fraction"]
        rows.append(
            (
                s["name"] + (" (shown)" if s["name"] in r["shown"] else ""),
                f"{s['direction_deg']:.0f}",
                _f(s["heading_deg"], 1),
                _f(s["displacement_m"]),
                _f(s["step_hz"]),
                _f(s["duty_factor"]),
                _f(fd[0] + fd[1]),
                _f(fd[2]),
                _f(fd[3]),
                _f(fd[4]),
                _f(sum(fd[5:])),
                _f(s["tripod_fraction"]),
                "yes" if s["fell"] else "no",
            )
        )
    out += _table(
        ("skill", "β [°]", "heading [°]", "disp. [m]", "steps/s", "duty", "≤1 down", "2 down", "3 down", "4 down",
         "≥5 down", "tripod", "fell"),
        rows,
    )  # fmt: skip
    low = [s["feet_down_fraction"][0] + s["feet_down_fraction"][1] for s in r["skills"]]
    three = [s["feet_down_fraction"][3] for s in r["skills"]]
    tri = [s["tripod_fraction"] for s in r["skills"]]
    hz = [s["step_hz"] for s in r["skills"]]
    out += [
        "",
        f"Over the {len(r['skills'])} unit skills: at most one foot down in {min(low):.2f}–{max(low):.2f} of the "
        f"ticks, three in {min(three):.2f}–{max(three):.2f}, an exact tripod in {min(tri):.2f}–{max(tri):.2f}; "
        f"{min(hz):.1f}–{max(hz):.1f} steps per second per leg.",
        "",
        f"![Fig. 3c]({inp.figures.get('gaits', '')})",
        "",
    ]
    out += _table(
        ("question", "status"),
        [
            (
                "φ input: do the paper's (all of s^d) give more distinct gaits than today's xy-only φ?",
                "**not measured yet**: needs a new mid training (`cns train mid --phi-input full`), then `cns figure "
                "gaits --checkpoint` on both (docs/mid_training.md says why xy is the default)",
            )
        ],
    )
    return [*out, ""]


def _section_tasks(inp: Inputs) -> list[str]:
    out = ["## Fig. 4c — success per task and difficulty, the method and its baselines", ""]
    out += _paper(
        "Results §2.4, *Results of the high-level controller's multi-task learning and decision*, and the caption of "
        "Fig. 4c",
        "“Each baseline test uses 100 parallel robots to run for 60 seconds, and the average of 5 experiments is taken "
        "as the final success rate.” “Under the most difficult conditions of each terrain, the proposed method has a "
        "higher success rate (10% -80%). The effect of NoAlpha is the worst … The effect of NoVpath is better than "
        "other baselines … The effect of NoLpath is inferior to NoVpath … In the narrow alley task … the robot cannot "
        "change its width, resulting in a low success rate.” (The paper gives the numbers in the figure only.)",
    )
    cols = _fig4c_columns(inp)
    if not cols:
        return out + _missing("Fig. 4c", "no recorded `cns eval tasks` JSON")
    lines = []
    for key, (src, r) in cols.items():
        proto = _tasks_protocol(r)
        tag = "the paper's protocol" if (r["robots"], r["seconds"], r["runs"]) == (100, 60.0, 5) else "reduced"
        what = {"teachers": "the proposed method: one SAC teacher per task (privileged heights)",
                "scripted": "non-learned reference: default shape, ‖z‖ = 1 steered through a calibration of the mid "
                            "policy"}.get(key, "depth-image student, camera in the loop" if key.startswith("student")
                                           else f"baseline {BASELINES.get(key, key)}")  # fmt: skip
        lines.append((BASELINES.get(key, key), what, f"{proto} ({tag})", f"`{src}`"))
    out += ["**Here** (`cns eval tasks`), success mean ± std over runs (the mean alone for one run); the columns:", ""]
    out += _table(("column", "policy", "protocol", "source"), lines)
    tasks = list(next(iter(cols.values()))[1]["tasks"])
    header = ["task", "level", *(BASELINES.get(k, k) for k in cols)]
    rows = []
    for t in tasks:
        for lv in next(iter(cols.values()))[1]["tasks"][t]["levels"]:
            cells = []
            for _, r in cols.values():
                c = r["tasks"].get(t, {}).get("levels", {}).get(lv)
                cells.append("–" if c is None else success_cell(c, r["runs"]))
            rows.append((t, lv, *cells))
    out += ["", *_table(header, rows), ""]
    base_rows = []
    for name, label in BASELINES.items():
        src_b = inp.baselines.get(name)
        if src_b is None:
            status = f"**{NOT_YET}** (issue 15): no {BASELINE_EVAL}"
        else:
            have = [t for t in TEACHER_TASKS if t in src_b[1]["tasks"]]
            status = f"in the table above ({_tasks_protocol(src_b[1])})"
            if len(have) < len(TEACHER_TASKS):
                gone = [t for t in TEACHER_TASKS if t not in have]
                status = (
                    f"{', '.join(have)} in the table above ({_tasks_protocol(src_b[1])}); "
                    f"{', '.join(gone)}: **{NOT_YET}**"
                )
        base_rows.append((label, f"`{name}`", status))
    out += ["Baselines of Fig. 4c:", "", *_table(("baseline", "<name>", "status"), base_rows), ""]
    out += _level5_margin(inp)
    if "tasks" in inp.figures:
        out += [f"![Fig. 4c]({inp.figures['tasks']})", ""]
    return out


def _level5_margin(inp: Inputs) -> list[str]:
    """The paper's claim at the hardest level: the proposed method above every baseline by 10–80 %."""
    out = ["At the hardest level (5), the proposed method minus the best baseline (the paper: +0.10 … +0.80):", ""]
    teachers = inp.tasks.get("teachers")
    present = {n: s for n, s in inp.baselines.items() if s is not None}
    if teachers is None or not present:
        return out + _missing("level-5 margin over the baselines", "needs the baselines' evaluations (issue 15)")
    rows = []
    for t, row in teachers[1]["tasks"].items():
        mine = row["levels"].get("5")
        others = {
            BASELINES[n]: s[1]["tasks"].get(t, {}).get("levels", {}).get("5", {}).get("success_mean")
            for n, s in present.items()
        }
        others = {k: v for k, v in others.items() if v is not None}
        if mine is None or not others:
            continue
        best = max(others, key=lambda k: others[k])
        rows.append((t, _f(mine["success_mean"]), f"{best} {_f(others[best])}",
                     f"{mine['success_mean'] - others[best]:+.2f}"))  # fmt: skip
    out += [*_table(("task", "proposed, level 5", "best baseline", "margin"), rows), ""]
    missing = [BASELINES[n] for n, s in inp.baselines.items() if s is None]
    if missing:
        out += [f"Baselines still missing from the margin: {', '.join(missing)} ({NOT_YET}).", ""]
    return out


def _section_alley(inp: Inputs) -> list[str]:
    out = ["## Fig. 4d — the shape while passing the alley", ""]
    out += _paper(
        "Results §2.4",
        "“In 6-13 seconds, the high-level controller analyzes the characteristics of obstacles and makes the robot "
        "curl up and enter the alley. Its width w_y decreases rapidly, its height h increases, and its ω_m is high … "
        "then the robot walks out of the alley, and the width returns to normal.”",
    )
    if inp.quick:
        return [*out, "Not part of the quick report (a bus recording; see docs/results.md).", ""]
    if "alley" not in inp.figures:
        return out + _missing(
            "Fig. 4d", "`cns up --task alley --level 5 --duration 60`, then `cns plot morph RUN.mcap`"
        )
    return [
        *out,
        "**Here**: from a bus recording of the shipped alley teacher (`cns up --task alley --level 5 --duration 60`, "
        "`cns plot morph`; docs/high.md reads it: w_y falls to 1.1, the bottom of Table 1, in the alley). Not "
        "redrawn by `cns report` (it needs the whole stack).",
        "",
        f"![Fig. 4d]({inp.figures['alley']})",
        "",
    ]


def _section_learning(inp: Inputs) -> list[str]:
    out = ["## Learning time — the high level learns in a fraction of the mid level's time", ""]
    out += _paper(
        "Methods §3.4, *Multi-task reinforcement learning of the high-level controller*",
        "“the learning process can be completed in a short time (about 1/3 of the learning time of the mid-level "
        "policy)”.",
    )
    if not inp.learning:
        return out + _missing("learning times", "no shipped training logs")
    mid = next((w for what, _, _, w in inp.learning if what.startswith("mid")), None)
    rows = []
    for what, name, log, wall in inp.learning:
        ratio = "–" if mid is None else f"{wall / mid:.2f}"
        rows.append((what, f"`{name}`", f"{wall:.0f}", ratio, f"`{log}`"))
    out += ["**Here** (wall time of the last row of each shipped run's log, a 2-core CPU machine):", ""]
    out += [*_table(("run", "name", "wall [s]", "÷ mid", "source"), rows), ""]
    out += [
        "Each teacher had a 1-hour cap (its card); the mid policy a 100-minute cap. The paper's ratio is per task "
        "policy as well (its hardware and budget are not given).",
        "",
    ]
    return out


def relearn_verdict(leg: dict[str, Any], level: str) -> bool:
    """Fig. 5a's bar for one leg at ``level``: relearned success >= ``RELEARN_BAR`` and above the healthy teacher's
    with that leg broken."""
    after, before = leg["relearned"][level]["success_mean"], leg["teacher"][level]["success_mean"]
    return bool(after >= RELEARN_BAR and after > before)


def _relearning(inp: Inputs) -> list[str]:
    assert inp.broken_leg is not None
    src, r = inp.broken_leg
    p = r["protocol"]
    lv = str(max(p["levels"]))
    out = [
        f"Fig. 5a (`cns train high --broken-leg LEG --init-from checkpoints/high/gap/policy.pt`, "
        f"{max(c['relearn_wall_s'] for c in r['legs'].values()) / 60:.0f} min at most each, then `cns eval tasks "
        f"--broken-leg LEG`; protocol: {p['robots']} robots × {p['seconds']:g} s × {p['runs']} runs on gap level {lv} "
        f"(where a broken leg costs the healthy teacher; docs/broken_leg.md)"
        + (f"; no leg broken: {success_cell(r['healthy'][lv], p['runs'])}" if lv in r["healthy"] else "")
        + f"; source `{src}`, the policies in `checkpoints/broken_leg/`):",
        "",
    ]
    rows = []
    for leg, c in r["legs"].items():
        t, a = c["teacher"][lv], c["relearned"][lv]
        name = f"{leg} ({LEG_POSITION.get(leg[1:], leg)})"
        rows.append((name, success_cell(t, p["runs"]), _f(t["fall_rate"]), success_cell(a, p["runs"]),
                     _f(a["fall_rate"]), f"{c['relearn_wall_s']:.0f}",
                     "met" if relearn_verdict(c, lv) else "**not met**"))  # fmt: skip
    header = ("leg broken", "healthy teacher", "falls", "relearned", "falls", "relearning [s]",
              f"≥ {RELEARN_BAR:g} and above the teacher")  # fmt: skip
    return [*out, *_table(header, rows), ""]


def _damage_runs(inp: Inputs) -> list[str]:
    assert inp.damage is not None
    src, r = inp.damage
    p = r["protocol"]
    out = [
        f"Fig. 5b, 5c (`cns figure damage`; protocol: 1 robot on gap level {p['level']} (the paper's difficulty 0.6 "
        f"read linearly, docs/broken_leg.md), {p['seconds']:g} s, seed {p['seed']}, the shipped **healthy** gap "
        f"teacher `{p['teacher']}` with and without {p['leg']} broken"
        + (f", and `{p['relearned']}` relearned with {p['leg']} broken" if len(r["runs"]) > 2 else "")
        + f", in process as on the bus; step frequency and duty factor of the stepping legs up to the goal or the end; "
        f"a broken leg is held folded up, clear of the ground; source `{src}`):",
        "",
    ]
    rows = []
    for name, run in r["runs"].items():
        duty = " ".join(f"{leg} {d:.2f}" for leg, d in zip(r["legs"], run["duty_factor_legs"], strict=True))
        rows.append(
            (
                name,
                "yes" if run["reached_goal"] else "no",
                "yes" if run["fell"] else "no",
                _f(run["time_to_goal_s"], 1),
                _f(run["forward_m"]),
                _f(run["step_hz"]),
                _f(run["duty_factor"]),
                duty,
            )
        )
    out += _table(
        ("run", "goal", "fell", "time to goal [s]", "forward [m]", "steps/s", "duty factor", "stance per leg"), rows
    )
    out += ["", f"![Fig. 5b/5c: gait map and foot X]({inp.figures.get('damage', '')})", ""]
    return out


def _section_damage_and_worlds(inp: Inputs) -> list[str]:
    out = ["## Fig. 5 and Fig. 6 — limb damage and unknown worlds", ""]
    out += _paper(
        "Results §2.5, *Results of rapid recovery of movement in case of limb damage*",
        "“Fig. 5a demonstrates the robot's adaptability in crossing a gap (difficulty 0.6) when the robot's front, "
        "middle, and hind legs are broken, respectively … After the failure of the middle leg, the other five legs of "
        "the robot adjust their gait … the robot's gait frequency decreases.”",
    )
    rows = []
    if inp.broken_leg is None:
        rows.append(("Fig. 5a: gap success with a front, middle, hind leg broken, before and after relearning",
                     f"**{NOT_YET}** (docs/broken_leg.md)"))  # fmt: skip
    if inp.damage is None:
        rows.append(("Fig. 5b, 5c: gait map and foot X, healthy vs LM broken", f"**{NOT_YET}** (`cns figure damage`)"))
    if rows:
        out += [*_table(("piece", "status"), rows), ""]
    if inp.broken_leg is not None:
        out += _relearning(inp)
    if inp.damage is not None:
        out += _damage_runs(inp)
    out += _paper(
        "Results §2.6, *Results of unknown environment adaption*",
        "“The robot can move independently on the outdoor dirt ground and cross the stone path … climb the stone "
        "bridge … drill into an irregularly shaped cave and quickly climb the curb … navigate autonomously in "
        "multi-objective combined terrain without being affected by limb fracture.”",
    )
    if inp.worlds is None:
        return (
            out
            + _missing("Fig. 6a: zero-shot in the unknown worlds", "`cns eval worlds --json`")
            + [
                *_table(("piece", "status"), [("Fig. 6b, 6c: morphology and skill traces", f"**{NOT_YET}**")]),
                "",
            ]
        )
    path, r = inp.worlds
    course_seconds = r.get("course_seconds", r["seconds"])
    course_s = (
        f"; the combined course {course_seconds:g} s, for its four obstacles" if course_seconds != r["seconds"] else ""
    )
    out += [
        f"Fig. 6a: the {r['policy_kind']} zero-shot, camera in the loop ({_tasks_protocol(r)}, a reduced protocol"
        f"{course_s}; `cns eval worlds`, from `{path}`). Progress: the way made to the final target at the end of the "
        "episode (1 = on it).",
        "",
    ]
    rows2 = []
    for w, c in r["worlds"].items():
        legs = f" ({', '.join(c['broken_legs'])} broken)" if c["broken_legs"] else ""
        rows2.append((f"{w}{legs}", success_cell(c, r["runs"]), _f(c["progress_mean"]), _f(c["fall_rate"]),
                      _f(c["time_to_goal_s"], 1)))  # fmt: skip
    out += [*_table(("world", "success", "progress", "falls", "time to goal [s]"), rows2), ""]
    if not inp.quick and "worlds" in inp.figures:
        out += [f"![Fig. 6a]({inp.figures['worlds']})", ""]
    if "curb" in inp.figures:
        out += [f"Fig. 6b: the shape while climbing the curb, from a bus recording: {FIG6B_HOW}.", "",
                f"![Fig. 6b]({inp.figures['curb']})", ""]  # fmt: skip
    if "curb_skill" in inp.figures:
        out += [f"Fig. 6c: the skill vector while climbing the curb: {FIG6C_HOW}.", "",
                f"![Fig. 6c]({inp.figures['curb_skill']})", ""]  # fmt: skip
    rest = [(f"Fig. {n}", f"**{NOT_YET}**") for n, k in (("6b: morphology trace", "curb"),
            ("6c: skill trace", "curb_skill")) if k not in inp.figures]  # fmt: skip
    if rest:
        out += [*_table(("piece", "status"), rest), ""]
    return out


def _summary(inp: Inputs) -> list[str]:
    def status(ok: bool) -> str:
        return "reproduced (below)" if ok else f"**{NOT_YET}**"

    base = []
    for n, src in inp.baselines.items():
        if src is not None:
            have = [t for t in TEACHER_TASKS if t in src[1]["tasks"]]
            base.append(BASELINES[n] + ("" if len(have) == len(TEACHER_TASKS) else f" ({', '.join(have)} only)"))
    rows = [
        ("Fig. 2b, 2c", "CPG alone: tripod, forward and backward", status(inp.walk is not None)),
        ("Fig. 2d", "shapes from m_p", status(inp.shapes is not None)),
        ("Fig. 2e", "r, α, θ, foot X/Z; ω_m falling over 12–24 s", status(inp.osc is not None)),
        ("Fig. 3b", "24 skills, directions and ‖z‖", status(inp.skills is not None)),
        ("Fig. 3c", "gait maps of unit skills", status(inp.gaits is not None)),
        ("Fig. 3c, φ input", "all of s^d vs xy-only φ", "**not measured yet**"),
        ("Fig. 4c", "proposed method per task and level", status("teachers" in inp.tasks)),
        ("Fig. 4c baselines", "NoAlpha, NoVpath, NoLpath, CPG-RL",
         f"{', '.join(base)} reproduced" if base else f"**{NOT_YET}**"),
        ("Fig. 4d", "shape in the alley", "full report only" if inp.quick else status("alley" in inp.figures)),
        ("Methods §3.4", "high learns in ~1/3 of mid's time", status(bool(inp.learning))),
        ("Fig. 5", "broken leg, relearning",
         _fig5_status(inp)),
        ("Fig. 6", "unknown worlds", "Fig. 6a measured (below)" if inp.worlds is not None else f"**{NOT_YET}**"),
    ]  # fmt: skip
    return [*_table(("paper", "claim", "status"), rows), ""]


def _fig5_status(inp: Inputs) -> str:
    parts = []
    if inp.broken_leg is not None:
        _, r = inp.broken_leg
        lv = str(max(r["protocol"]["levels"]))
        met = [leg for leg, c in r["legs"].items() if relearn_verdict(c, lv)]
        parts.append(
            f"5a relearning measured (bar met for {len(met)} of {len(r['legs'])} legs: {', '.join(met) or 'none'})"
        )
    else:
        parts.append(f"5a relearning **{NOT_YET}**")
    if inp.damage is not None:
        parts.append("5b/5c measured")
    return "; ".join(parts) + " (below)"


def render_markdown(inp: Inputs) -> str:
    """The whole report from ``inp`` alone (deterministic: the same inputs give the same bytes)."""
    head = ["# Results: the paper's figures and tables, reproduced", ""]
    if not inp.quick:
        head += [
            "Written by `cns report` (services/tools/report.py) from the shipped checkpoints and the evaluations "
            "recorded beside them; do not edit by hand: `tests/test_report.py` checks that regenerating it from the "
            "recorded JSONs gives this file. Paper: *Hierarchical learning control for autonomous robots inspired by "
            "central nervous system* (arXiv 2408.03525). Each section quotes what the paper states, then what this "
            "code measures, with the protocol that produced it and the JSON it came from.",
            "",
            "Regenerate: `cns report` (runs the Fig. 2b/2c, 2d, 2e, 3c and 5b/5c protocols, about two minutes, then "
            "reads everything), `cns report --recorded-only` (reads only; after a new evaluation JSON is shipped), "
            "`cns figure walk|shapes|osc|gaits|damage` (one figure). Figures and the figure runs' JSONs are in "
            "docs/results/.",
            "",
        ]
    if inp.quick:
        head += [
            "> **QUICK REPORT** (`cns report --quick`): every evaluation below is a reduced protocol run live (named "
            "beside it; the learning times are read from the shipped logs): a smoke test of the pipeline, not a "
            "reproduction. The full report is docs/results.md.",
            "",
        ]
    body = [
        *_summary(inp),
        *_section_walk(inp),
        *_section_shapes(inp),
        *_section_osc(inp),
        *_section_skills(inp),
        *_section_gaits(inp),
        *_section_tasks(inp),
        *_section_alley(inp),
        *_section_learning(inp),
        *_section_damage_and_worlds(inp),
    ]
    return "\n".join(head + body).rstrip("\n") + "\n"


def build_report(out: Path, quick: bool = False, run_figures: bool = True, say: Callable[[str], None] = print) -> Path:
    """Write the report to ``out`` (module docstring); figures and figure JSONs into ``out``'s folder/results."""
    md_dir = out.parent
    fig_dir = md_dir / "results"
    if quick:
        inp = collect_quick(fig_dir, say=say)
    else:
        if run_figures:
            for which in ("walk", "shapes", "osc", "gaits", "damage"):
                say(f"figure {which}")
                fr.run_figure(which, fig_dir)
        inp = collect_recorded(Path("."), fig_dir)
    draw_figures(inp, fig_dir)
    inp.figures = figure_links(inp, fig_dir, md_dir)
    md_dir.mkdir(parents=True, exist_ok=True)
    out.write_text(render_markdown(inp))
    return out


# -- command line ------------------------------------------------------------------------------------
def _run_report(args: argparse.Namespace) -> int:
    from services.clitools import CliError
    from services.learning.checkpoint import CheckpointError

    out = args.out or (QUICK_OUT if args.quick else DEFAULT_OUT)
    if args.quick and args.recorded_only:
        raise CliError("--quick runs its protocols live; --recorded-only is for the full report")

    def say(msg: str) -> None:
        print(f"cns report: {msg}", file=sys.stderr)

    try:
        path = build_report(out, quick=args.quick, run_figures=not args.recorded_only, say=say)
    except (ValueError, KeyError, CheckpointError, FileNotFoundError) as e:
        raise CliError(f"{type(e).__name__}: {e}") from e
    print(path)
    return 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``cns report`` and ``cns figure``."""
    p = subparsers.add_parser(
        "report",
        help="regenerate docs/results.md: every reproduced figure and table beside the paper's result",
        description="Full (default): run the Fig. 2b/2c, 2e and 3c protocols in process (about a minute), read them "
        "and the recorded evaluations of the shipped checkpoints, write the markdown and its figures "
        f"(default {DEFAULT_OUT}, figures in its folder's results/). --quick: reduced protocols run live "
        f"(a few robots and seconds, named beside every number; default {QUICK_OUT}). Missing pieces are "
        "'not reproduced yet' rows.",
    )
    p.add_argument("--quick", action="store_true", help="reduced protocols run live (CI); numbers are not the paper's")
    p.add_argument(
        "--out", type=Path, default=None, help=f"markdown file (default {DEFAULT_OUT}; --quick: {QUICK_OUT})"
    )
    p.add_argument(
        "--recorded-only",
        action="store_true",
        help="full report without running the figure protocols: reads the figure JSONs already in results/",
    )
    p.set_defaults(func=_run_report)
    fr.add_commands(subparsers)
