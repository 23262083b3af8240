"""``cns report``: the committed docs/results.md is what the recorded JSONs give; ``--quick`` runs end to end and its
numbers are those of the JSONs it wrote; the gait statistics of Fig. 3c on constructed contact patterns."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from services.constants import CPG_DT_S
from services.tools.figure_runs import gait_stats
from services.tools.report import BASELINES, NOT_YET, recorded_markdown

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = (
    "## Fig. 2b, 2c",
    "## Fig. 2d",
    "## Fig. 2e",
    "## Fig. 3b",
    "## Fig. 3c",
    "## Fig. 4c",
    "## Fig. 4d",
    "## Learning time",
    "## Fig. 5 and Fig. 6",
)


def _row(md: str, *first: str) -> list[str]:
    """The cells of the one table row whose first cells are ``first``."""
    prefix = "| " + " | ".join(first) + " |"
    rows = [line for line in md.splitlines() if line.startswith(prefix)]
    assert len(rows) == 1, f"expected one row {prefix!r}, found {len(rows)}"
    return [c.strip() for c in rows[0].strip("|").split("|")]


def _cell(c: dict, runs: int) -> str:
    return f"{c['success_mean']:.2f}" if runs == 1 else f"{c['success_mean']:.2f} ± {c['success_std']:.2f}"


@pytest.mark.maths
def test_committed_results_md_is_current(monkeypatch: pytest.MonkeyPatch) -> None:
    """Regenerating the full report from the recorded JSONs gives the committed file byte for byte."""
    monkeypatch.chdir(ROOT)
    committed = (ROOT / "docs" / "results.md").read_text()
    assert recorded_markdown(Path(".")) == committed, "docs/results.md is stale: run `cns report` (or --recorded-only)"
    for rel in ("results/fig2b_gait.png", "results/fig2e_osc.png", "results/fig3b_skills.png",
                "results/fig3c_gaits.png", "results/fig4c_tasks.png"):  # fmt: skip
        assert (ROOT / "docs" / rel).is_file(), rel
        assert f"]({rel})" in committed


@pytest.mark.maths
def test_committed_fig4c_cells_are_the_recorded_evaluations() -> None:
    md = (ROOT / "docs" / "results.md").read_text()
    teachers = json.loads((ROOT / "checkpoints/high/eval_teachers.json").read_text())
    scripted = json.loads((ROOT / "checkpoints/high/eval_scripted.json").read_text())
    assert "100 robots × 60 s × 5 runs (the paper's protocol)" in md
    for task, row in teachers["tasks"].items():
        for lv, c in row["levels"].items():
            cells = _row(md, task, lv)
            assert cells[2] == _cell(c, teachers["runs"])
            assert cells[3] == _cell(scripted["tasks"][task]["levels"][lv], scripted["runs"])
    skills = json.loads((ROOT / "checkpoints/mid/skills.json").read_text())
    assert _row(md, "direction_coverage_deg")[1] == f"{skills['direction_coverage_deg']:.2f}"
    for name in BASELINES:
        if not (ROOT / f"checkpoints/baselines/{name}/eval.json").is_file():
            assert NOT_YET in _row(md, BASELINES[name])[2]


@pytest.mark.service
def test_quick_report_runs_and_quotes_its_jsons(tmp_path: Path) -> None:
    out = tmp_path / "results.md"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(
        [sys.executable, "-m", "services.cli", "report", "--quick", "--out", str(out)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    md = out.read_text()
    assert "QUICK REPORT" in md
    for s in SECTIONS:
        assert s in md, s
    figs = tmp_path / "results"
    pngs = ("fig2b_gait", "fig2d_shapes", "fig2e_osc", "fig3b_skills", "fig3c_gaits", "fig4c_tasks", "fig5bc_damage")
    for png in (f"{p}.png" for p in pngs):
        assert (figs / png).stat().st_size > 10_000, png
        assert f"](results/{png})" in md

    walk = json.loads((figs / "fig2c_walk.json").read_text())
    assert "protocol: 1 robot, flat ground, 4 s" in md
    for name, w in walk["walks"].items():
        assert _row(md, name)[2] == f"{w['forward_m']:.2f}"
    assert walk["walks"]["forward"]["forward_m"] > 0 > walk["walks"]["backward"]["forward_m"]

    shapes = {s["name"]: s for s in json.loads((figs / "fig2d_shapes.json").read_text())["shapes"]}
    for name, sh in shapes.items():
        assert _row(md, name)[4:6] == [f"{sh['torso_height_m']:.3f}", f"{sh['stance_width_m']:.3f}"]
        assert not sh["fell"], name
    # m_p changes the body as eq. (4) says: h raises the torso, w_y spreads the feet, g_c lifts them
    assert shapes["low"]["torso_height_m"] < shapes["default"]["torso_height_m"] < shapes["tall"]["torso_height_m"]
    assert shapes["narrow"]["stance_width_m"] < shapes["default"]["stance_width_m"] < shapes["wide"]["stance_width_m"]
    assert shapes["high step"]["foot_lift_m"] > shapes["default"]["foot_lift_m"]

    osc = json.loads((figs / "fig2e_osc.json").read_text())
    assert osc["trace_equals_runtime"]
    b, a = osc["measured"]["before"], osc["measured"]["after"]
    for k, leg in enumerate(osc["legs"]):
        cells = _row(md, leg)
        assert cells[3] == f"{b['r'][k]:.3f} ({b['r_eq1'][k]:.3f})"
        assert abs(b["alpha_hz"][k] - b["alpha_hz_eq1"]) < 0.01 and abs(a["alpha_hz"][k] - a["alpha_hz_eq1"]) < 0.01
        assert abs(b["theta_hz"][k] - b["theta_hz_eq1"][k]) < 0.01
    assert a["alpha_hz_eq1"] < 0.5 * b["alpha_hz_eq1"]  # ω_m fell: the tripod rhythm slowed

    skills = json.loads((figs / "skills" / "skills.json").read_text())
    assert "24 robots, 3 s, seed 0 (the paper: 1024 robots; 24 here)" in md
    assert _row(md, "norm_ratio_min")[1] == f"{skills['norm_ratio_min']:.2f}"

    gaits = json.loads((figs / "fig3c_gaits.json").read_text())
    assert [b["norm"] for b in gaits["by_norm"]] == [0.3333, 0.6667, 1.0]
    for b in gaits["by_norm"]:
        assert _row(md, f"{b['norm']:.2f}", f"{b['omega_m_rad_s']:.2f}")[2] == f"{b['step_hz']:.2f}"
    for s in gaits["skills"]:
        label = s["name"] + (" (shown)" if s["name"] in gaits["shown"] else "")
        assert _row(md, label)[4] == f"{s['step_hz']:.2f}"
    assert "**not measured yet**" in _row(md, "φ input: do the paper's (all of s^d) give more distinct gaits than "
                                               "today's xy-only φ?")[1]  # fmt: skip

    teachers = json.loads((figs / "tasks_teachers" / "tasks.json").read_text())
    assert "1 robot × 10 s × 1 run (reduced)" in md
    for task, row in teachers["tasks"].items():
        assert set(row["levels"]) == {"1", "5"}
        for lv, c in row["levels"].items():
            assert _row(md, task, lv)[2] == _cell(c, 1)
    for name in BASELINES:
        if not (ROOT / f"checkpoints/baselines/{name}").is_dir():
            assert NOT_YET in _row(md, BASELINES[name])[2]
    relearned = json.loads((ROOT / "checkpoints/broken_leg/eval.json").read_text())
    quick_5a = json.loads((figs / "broken_leg" / "eval.json").read_text())
    assert set(quick_5a["legs"]) == set(relearned["legs"]) == {"LF", "LM", "LH"}
    for leg, c in quick_5a["legs"].items():
        cells = _row(md, f"{leg} ({ {'F': 'front', 'M': 'middle', 'H': 'hind'}[leg[1]] })")
        assert (
            cells[1] == f"{c['teacher']['5']['success_mean']:.2f}"
            and cells[3] == f"{c['relearned']['5']['success_mean']:.2f}"
        )
    damage = json.loads((figs / "fig5bc_damage.json").read_text())
    assert list(damage["runs"]) == ["healthy", "LM broken", "LM broken, relearned"]
    assert damage["protocol"]["seconds"] == 3.0
    for name, run in damage["runs"].items():
        assert _row(md, name)[4:6] == [f"{run['forward_m']:.2f}", f"{run['step_hz']:.2f}"]
        assert run["forward_m"] > 0.05, name  # the teacher walks it towards the gap either way
    assert damage["runs"]["LM broken"]["broken_legs"] == ["LM"] and not damage["runs"]["healthy"]["broken_legs"]
    worlds = json.loads((figs / "worlds" / "worlds.json").read_text())
    assert "2 robots × 3 s × 1 run, a reduced protocol" in md
    for w, c in worlds["worlds"].items():
        label = w + (f" ({', '.join(c['broken_legs'])} broken)" if c["broken_legs"] else "")
        assert _row(md, label)[1:3] == [f"{c['success_mean']:.2f}", f"{c['progress_mean']:.2f}"]


def _tripod_contact(seconds: float, hz: float) -> np.ndarray:
    """An ideal tripod: {LF, LH, RM} down while sin(2π f t) <= 0, the other three the other half."""
    t = np.arange(round(seconds / CPG_DT_S)) * CPG_DT_S
    a = np.sin(2 * np.pi * hz * t + 0.1) <= 0.0
    return np.stack([a, ~a, a, ~a, a, ~a], axis=1)


@pytest.mark.maths
def test_gait_stats_of_an_ideal_tripod_and_of_a_wave() -> None:
    s = gait_stats(_tripod_contact(10.0, 2.0))
    assert s["tripod_fraction"] == 1.0
    assert s["feet_down_fraction"][3] == 1.0
    assert s["duty_factor"] == pytest.approx(0.5, abs=0.01)
    assert s["step_hz"] == pytest.approx(2.0, abs=0.11)
    # a wave gait: one leg swings at a time (duty 5/6), five feet down, never a tripod
    t = np.arange(round(6.0 / CPG_DT_S))
    period = round(1.0 / CPG_DT_S)
    swing = (t % period) * 6 // period  # the leg in swing
    wave = np.ones((len(t), 6), dtype=bool)
    wave[np.arange(len(t)), swing] = False
    w = gait_stats(wave)
    assert w["tripod_fraction"] == 0.0
    assert w["feet_down_fraction"][5] == 1.0
    assert w["duty_factor"] == pytest.approx(5 / 6, abs=0.01)
    assert w["step_hz"] == pytest.approx(1.0, abs=0.2)


@pytest.mark.maths
def test_figure_with_a_missing_checkpoint_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from services.cli import main

    assert main(["figure", "gaits", "--checkpoint", str(tmp_path / "nope.pt"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cns figure: error:") and "nope.pt" in err and "\n" not in err
    assert main(["report", "--quick", "--recorded-only"]) == 2
    assert "\n" not in capsys.readouterr().err.strip()
