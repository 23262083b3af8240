"""In-process runs that make the paper's CPG and skill figures (``cns figure walk|shapes|osc|gaits|damage``), each
writing a PNG and a JSON of what it measured, so that ``cns report`` can quote the numbers without running anything.

- ``walk`` (Fig. 2b, 2c): the CPG alone (neutral μ, ω: the tripod from α, eq. (1)–(4)) walks forward with the default
  step length l and backward with −l; the gait diagram of the forward walk (measured contact and commanded stance).
- ``osc`` (Fig. 2e): one robot on flat ground, each leg with its own constant (μ_i, ω_i) ∈ [−1, 1]² (the paper's
  figure shows several values, ω_i = −1 among them), ‖z‖ = 1 until ``fall_start_s``, falling linearly to
  ``z_norm_low`` at ``fall_end_s`` and held there: ω_m = u(‖z‖) Ω falls, and α, θ and φ slow together. Measured
  rates are compared with eq. (1)'s: α̇ = ω_m / 2 (tripod locked, coupling 0), θ̇ = f(ω_i), r → f(μ_i); foot X and Z
  with eq. (4)'s stride l (r − 1) (amplitude-limited, docs/cpg.md) and −h + g_c, −h − g_p.
- ``shapes`` (Fig. 2d): the CPG alone walks forward with each of ``SHAPES`` (the default m_p and one Table 1 extreme
  at a time); measured from the bodies' poses over the last ``window_s``: torso height, the width between the left
  and right feet, each foot's lift and stride in the torso frame; a front view of each shape where GL renders.
- ``damage`` (Fig. 5b, 5c): one robot crossing the gap (level 3: the paper's difficulty 0.6, docs/broken_leg.md) with
  the shipped healthy gap teacher, healthy and with LM broken (no relearned policy is shipped: issue 16's bar is not
  met), in process as on the bus (``services.high.rollout``); the gait map and each foot's X in the torso frame over
  the first ``window_s``, step frequency and duty factor of the stepping legs until the goal.
- ``gaits`` (Fig. 3c): the shipped mid policy with the 24 skills of ``cns eval skills`` (‖z‖ = 1/3, 2/3, 1 ×
  β = 0°, 45°, ..., 315°; the unit skills are z1..z8) on the default morphology, ω_m = u(‖z‖) Ω; gait diagrams of
  z1, z3, z5, z7 (the paper's four) over the last ``plot_window_s``, and per unit skill over the last
  ``stats_window_s``: step frequency, duty factor, the fraction of ticks with k feet down, the fraction in an exact
  tripod; per ‖z‖ the means over the 8 directions (Fig. 3b's "the motion frequency … increases" with ‖z‖).

Choices where the paper is silent (docs/results.md says them): the (μ_i, ω_i) table, the ‖z‖ schedule, the windows.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from services.constants import CPG_DT_S, LEG_NAMES, MID_PERIOD_TICKS, N_LEGS, TRIPOD_A, TRIPOD_B

FIG_DIR = Path("docs") / "results"  # where the committed figures and their JSONs live


def _r4(x: float) -> float:
    return round(float(x), 4) + 0.0  # + 0.0: no "-0.0"


def _list4(x: np.ndarray) -> list[float]:
    return [_r4(v) for v in np.asarray(x).ravel()]


# -- Fig. 2b / 2c ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WalkFigureConfig:
    """The CPG-alone walks of Fig. 2b/2c."""

    seconds: float = 20.0
    """length of each walk [s]"""
    step_m: float = 0.06
    """step length l [m] of the forward walk; the backward walk uses −l"""
    z_norm: float = 0.5
    """‖z‖ on the lateral pathway (ω_m = u(‖z‖) Ω), as ``cns walk``"""
    seed: int = 0
    """seed of the initial-state noise"""
    gait_window_s: float = 4.0
    """time shown in the gait diagram (the end of the forward walk) [s]"""


def walk_figure(cfg: WalkFigureConfig, out_dir: Path) -> dict[str, Any]:
    """Run both walks; writes ``fig2c_walk.json`` and ``fig2b_gait.png``; returns the JSON dict."""
    from services.cpg.morphology import morphology_from_kwargs
    from services.figures.gait import gait_plot
    from services.runtime.walk import WalkConfig, walk

    out_dir.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {"protocol": asdict(cfg), "walks": {}}
    for name, step in (("forward", cfg.step_m), ("backward", -cfg.step_m)):
        wc = WalkConfig(
            seconds=cfg.seconds,
            morphology=morphology_from_kwargs(l=step),
            z_norm=cfg.z_norm,
            seed=cfg.seed,
            record=True,
        )
        metrics, rec, rt = walk(wc)
        rt.close()
        assert rec is not None  # record=True
        _, contact, phase = rec.arrays()
        n = min(len(contact), round(cfg.gait_window_s / CPG_DT_S))
        commanded = np.sin(phase[-n:]) <= 0.0  # eq. (4): stance when sin φ <= 0
        result["walks"][name] = {
            "step_m": step,
            "forward_m": metrics["forward_m"],
            "lateral_m": metrics["lateral_m"],
            "heading_change_deg": metrics["heading_change_deg"],
            "mean_speed_m_s": metrics["mean_speed_m_s"],
            "fell": metrics["fell"],
            "contact_agrees_with_command": _r4((contact[-n:] == commanded).mean()),
        }
        if name == "forward":
            title = (
                f"CPG alone, l = {step:+.2f} m, ‖z‖ = {cfg.z_norm:g}, last {cfg.gait_window_s:g} s of {cfg.seconds:g} s"
            )
            result["png"] = gait_plot(contact, phase, out_dir / "fig2b_gait.png", cfg.gait_window_s, title).name
    (out_dir / "fig2c_walk.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


# -- Fig. 2d -------------------------------------------------------------------------------------------
SHAPES: tuple[tuple[str, dict[str, float]], ...] = (
    ("default", {}),
    ("low", {"h": 0.02}),
    ("tall", {"h": 0.08}),
    ("narrow", {"wy": 1.1}),
    ("wide", {"wy": 1.5}),
    ("high step", {"gc": 0.08}),
)
"""Fig. 2d's shapes: the default m_p and one Table 1 extreme at a time of the parameters that change the posture
(h, w_y) and the swing (g_c); the paper's figure shows shapes, not values, so these are chosen"""


@dataclass(frozen=True)
class ShapesFigureConfig:
    """The Fig. 2d runs: the CPG alone walking forward with each of ``SHAPES``."""

    seconds: float = 6.0
    """length of each walk [s]"""
    window_s: float = 3.0
    """the shape is measured over the last this many seconds [s]"""
    z_norm: float = 0.5
    """‖z‖ on the lateral pathway (ω_m = u(‖z‖) Ω), as ``cns walk``"""
    seed: int = 0
    """seed of the initial-state noise"""
    render: bool = True
    """a front view of each shape (MuJoCo offscreen GL; where there is none the figure has the plots only)"""

    def __post_init__(self) -> None:
        if not 0.0 < self.window_s <= self.seconds:
            raise ValueError("window_s must be in (0, seconds]")


FRONT_CAMERA = {"distance_m": 0.55, "azimuth_deg": 180.0, "elevation_deg": -6.0}
"""Fig. 2d's view: from ahead of the robot (it walks along +x), slightly above the torso"""


def shapes_figure(cfg: ShapesFigureConfig, out_dir: Path) -> dict[str, Any]:
    """Walk each shape; measure it from the bodies' poses; writes ``fig2d_shapes.json`` and ``fig2d_shapes.png``."""
    from services.cpg.morphology import MORPH_NAMES, morphology_from_kwargs
    from services.figures.shapes import shapes_plot
    from services.robot.model import FeetInTorsoFrame
    from services.runtime.walk import WalkConfig, walk

    out_dir.mkdir(parents=True, exist_ok=True)
    n_window = round(cfg.window_s / CPG_DT_S)
    shapes: list[dict[str, Any]] = []
    feet_torso: list[np.ndarray] = []  # per shape (ticks, 6, 3): foot centres in the torso frame [m]
    images: list[np.ndarray | None] = []
    gl_error = ""
    for name, overrides in SHAPES:
        morph = morphology_from_kwargs(**overrides)
        metrics, rec, rt = walk(WalkConfig(seconds=cfg.seconds, morphology=morph, z_norm=cfg.z_norm, seed=cfg.seed,
                                           record=True))  # fmt: skip
        assert rec is not None  # record=True
        qpos = rec.arrays()[0][-n_window:]
        feet = FeetInTorsoFrame(rt.model)(qpos)
        left = [i for i, leg in enumerate(LEG_NAMES) if leg.startswith("L")]
        right = [i for i, leg in enumerate(LEG_NAMES) if leg.startswith("R")]
        shapes.append(
            {
                "name": name,
                "morphology": dict(zip(MORPH_NAMES, _list4(morph), strict=True)),
                "torso_height_m": _r4(qpos[:, 2].mean()),
                "stance_width_m": _r4(feet[:, left, 1].mean() - feet[:, right, 1].mean()),
                "foot_lift_m": _r4(float(np.mean(feet[:, :, 2].max(axis=0) - feet[:, :, 2].min(axis=0)))),
                "stride_m": _r4(float(np.mean(feet[:, :, 0].max(axis=0) - feet[:, :, 0].min(axis=0)))),
                "forward_m": metrics["forward_m"],
                "fell": metrics["fell"],
            }
        )
        feet_torso.append(feet)
        image = None
        if cfg.render and not gl_error:
            try:
                image = _front_view(rt.model, qpos[-1])
            except Exception as e:  # no offscreen GL here (ImportError, RuntimeError or mujoco.FatalError)
                gl_error = f"{type(e).__name__}: {(str(e).splitlines() or [''])[0]}"
        images.append(image)
        rt.close()
    result: dict[str, Any] = {
        "protocol": asdict(cfg),
        "legs": list(LEG_NAMES),
        "shapes": shapes,
        "rendered": all(im is not None for im in images),
    }
    if gl_error:
        result["render_error"] = gl_error
    title = (
        f"Fig. 2d: shapes from m_p, the CPG alone walking (‖z‖ = {cfg.z_norm:g}, last {cfg.window_s:g} s of "
        f"{cfg.seconds:g} s)"
    )
    result["png"] = shapes_plot(shapes, feet_torso, images, list(LEG_NAMES), out_dir / "fig2d_shapes.png", title).name
    (out_dir / "fig2d_shapes.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def _front_view(model: Any, qpos: np.ndarray, width: int = 320, height: int = 192) -> np.ndarray:
    """One RGB frame (H, W, 3) of the robot posed at ``qpos``, seen from ahead (``FRONT_CAMERA``)."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    g = model.vis.global_
    g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
    model.vis.quality.offsamples = 0  # software GL: no multisampling (services/tools/video.py)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth = FRONT_CAMERA["distance_m"], FRONT_CAMERA["azimuth_deg"]
    cam.elevation = FRONT_CAMERA["elevation_deg"]
    cam.lookat[:] = [qpos[0], qpos[1], 0.5 * qpos[2]]  # between the torso and the ground
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(data, cam)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        return renderer.render().copy()


# -- Fig. 5b / 5c -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DamageFigureConfig:
    """The Fig. 5b/5c runs: one robot crossing a gap with a teacher, healthy and with a leg broken."""

    teacher: str = "checkpoints/high/gap/policy.pt"
    """the healthy high policy (the shipped gap teacher): the healthy run and the broken run before relearning"""
    relearned: str = "checkpoints/broken_leg/gap-LM/policy.pt"
    """the policy relearned with ``leg`` broken (docs/broken_leg.md), a third run; empty or missing: none"""
    level: int = 3
    """gap level (3: the paper's difficulty 0.6 read linearly, docs/broken_leg.md)"""
    leg: str = "LM"
    """the broken leg (the paper's: the left middle one)"""
    seconds: float = 30.0
    """length of each run [s] (the paper: 30 s)"""
    seed: int = 0
    """seed of the initial-state noise"""
    task_seed: int = 0
    """seed of the course's targets"""
    window_s: float = 6.0
    """time shown in the gait maps and foot X (the start of the crossing) [s]"""

    def __post_init__(self) -> None:
        if not 0.0 < self.window_s <= self.seconds:
            raise ValueError("window_s must be in (0, seconds]")


class _FootTrace:
    """``rollout``'s ``on_block``: per tick, the stance flags (6,), the feet's x in the torso frame (6,) [m] (forward
    kinematics of the block's qpos) and the torso's xy [m], world."""

    def __init__(self) -> None:
        self.contact: list[np.ndarray] = []
        self.foot_x: list[np.ndarray] = []
        self.xy: list[np.ndarray] = []
        self.fell = False
        self._feet: Any = None

    def __call__(self, rt: Any, states: np.ndarray, sensordata: np.ndarray) -> None:
        from services.robot.model import FeetInTorsoFrame

        if self._feet is None:
            self._feet = FeetInTorsoFrame(rt.model)
        self.contact.append(rt.foot_contact(sensordata))
        self.fell = self.fell or bool(rt.fallen()[0])
        self.xy.append(rt.torso_xyz(states)[:, :2].copy())  # a view of the runtime's reused block buffer else
        self.foot_x.extend(self._feet(rt.qpos(states))[:, :, 0])


def _decide_with(policy: Any) -> Any:
    """``rollout``'s ``decide`` of a high policy: its action on the observation."""
    return lambda rt, scan, obs: policy(obs)


def damage_figure(cfg: DamageFigureConfig, out_dir: Path) -> dict[str, Any]:
    """Both runs (``services.high.rollout``); writes ``fig5bc_damage.json`` and ``fig5bc_damage.png``."""
    from services.constants import HIGH_PERIOD_TICKS
    from services.figures.damage import damage_plot
    from services.high.policy_io import HIGH_SPEC
    from services.high.rollout import rollout
    from services.learning.checkpoint import load_policy
    from services.sim.targets import reached_final
    from services.sim.tasks import build_task

    if cfg.leg not in LEG_NAMES:
        raise ValueError(f"unknown leg {cfg.leg!r}; choose one of {', '.join(LEG_NAMES)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    teacher = load_policy(cfg.teacher, HIGH_SPEC)
    policies = [("healthy", (), teacher), (f"{cfg.leg} broken", (cfg.leg,), teacher)]
    if cfg.relearned and Path(cfg.relearned).is_file():
        relearned = load_policy(cfg.relearned, HIGH_SPEC)
        if tuple(relearned.meta.get("teacher_config", {}).get("broken_legs") or ()) != (cfg.leg,):
            raise ValueError(f"{cfg.relearned} was not relearned with {cfg.leg} broken")
        policies.append((f"{cfg.leg} broken, relearned", (cfg.leg,), relearned))
    ticks = round(cfg.seconds / CPG_DT_S / HIGH_PERIOD_TICKS) * HIGH_PERIOD_TICKS
    targets = build_task("gap", cfg.level, cfg.task_seed).targets_m
    runs: dict[str, dict[str, Any]] = {}
    traces: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, broken, policy in policies:
        tr = _FootTrace()
        rollout("gap", cfg.level, cfg.task_seed, cfg.seed, ticks, _decide_with(policy), broken, tr)
        c, x, path = np.concatenate(tr.contact), np.stack(tr.foot_x), np.concatenate(tr.xy)
        done = reached_final(path, np.broadcast_to(targets, (len(path), 2, 2)))
        crossing = int(np.argmax(done)) + 1 if done.any() else len(c)  # the ticks up to the goal
        working = c[:crossing, [k for k, g in enumerate(LEG_NAMES) if g not in broken]]  # the legs that step
        touchdowns = (working[1:] & ~working[:-1]).sum(axis=0)
        runs[name] = {
            "broken_legs": list(broken),
            "reached_goal": bool(done.any()),
            "time_to_goal_s": _r4(crossing * CPG_DT_S) if done.any() else None,
            "forward_m": _r4(path[crossing - 1, 0] - path[0, 0]),
            "fell": tr.fell,
            "step_hz": _r4(float(touchdowns.mean()) / (crossing * CPG_DT_S)),  # touchdowns/s, mean over them
            "duty_factor": _r4(working.mean()),
            "duty_factor_legs": _list4(c[:crossing].mean(axis=0)),
        }
        n = round(cfg.window_s / CPG_DT_S)
        traces[name] = (c[:n], x[:n])
    result: dict[str, Any] = {"protocol": {**asdict(cfg), "ticks": ticks}, "legs": list(LEG_NAMES), "runs": runs}
    title = (
        f"Fig. 5b/5c: gap level {cfg.level}, the shipped healthy teacher, healthy vs {cfg.leg} broken"
        + (f", and the policy relearned with {cfg.leg} broken" if len(policies) > 2 else "")
        + f" (first {cfg.window_s:g} s of {cfg.seconds:g} s)"
    )
    result["png"] = damage_plot(traces, runs, list(LEG_NAMES), out_dir / "fig5bc_damage.png", title).name
    (out_dir / "fig5bc_damage.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


# -- Fig. 2e -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OscFigureConfig:
    """The Fig. 2e run: constant per-leg (μ_i, ω_i), ω_m falling over a window."""

    seconds: float = 30.0
    """length of the run [s]"""
    fall_start_s: float = 12.0
    """ω_m starts to fall [s] (the paper: 12 s)"""
    fall_end_s: float = 24.0
    """ω_m has fallen [s] (the paper: 24 s); held after"""
    z_norm_high: float = 1.0
    """‖z‖ before the fall"""
    z_norm_low: float = 0.0
    """‖z‖ after the fall (ω_m = u(0) Ω = 0.2 Ω)"""
    mu: tuple[float, ...] = (0.0, 0.6, -0.6, 1.0, -1.0, 0.2)
    """μ_i of LF, LM, LH, RF, RM, RH in [−1, 1]"""
    omega: tuple[float, ...] = (-1.0, -0.6, -0.2, 0.2, 0.6, 1.0)
    """ω_i of LF, LM, LH, RF, RM, RH in [−1, 1] (LF: ω = −1, θ frozen)"""
    seed: int = 0
    """seed of the initial-state noise"""
    settle_s: float = 2.0
    """time after the start and after the fall left out of the measured rates [s] (r converges, soft start)"""

    def __post_init__(self) -> None:
        if not 0.0 <= self.fall_start_s < self.fall_end_s <= self.seconds:
            raise ValueError("need 0 <= fall_start_s < fall_end_s <= seconds")
        if len(self.mu) != N_LEGS or len(self.omega) != N_LEGS:
            raise ValueError(f"mu and omega need {N_LEGS} values (one per leg)")
        if self.settle_s >= self.fall_start_s or self.fall_end_s + self.settle_s >= self.seconds:
            raise ValueError("settle_s leaves no time to measure before or after the fall")

    def z_norm_at(self, t_s: float) -> float:
        """‖z‖ at time t [s]: high, a linear fall over [fall_start_s, fall_end_s], low."""
        w = min(max((t_s - self.fall_start_s) / (self.fall_end_s - self.fall_start_s), 0.0), 1.0)
        return self.z_norm_high + w * (self.z_norm_low - self.z_norm_high)


def osc_figure(cfg: OscFigureConfig, out_dir: Path) -> dict[str, Any]:
    """Run Fig. 2e's protocol (module docstring); writes ``fig2e_osc.json`` and ``fig2e_osc.png``."""
    from services.cpg import oscillator as osc
    from services.cpg.pose import foot_positions_leg_frame, stride_amplitude
    from services.figures.oscillator import oscillator_plot
    from services.runtime.vec_runtime import RuntimeConfig, VecRuntime

    out_dir.mkdir(parents=True, exist_ok=True)
    mu, omega = np.asarray(cfg.mu, float), np.asarray(cfg.omega, float)
    block = MID_PERIOD_TICKS
    n_blocks = math.ceil(cfg.seconds / (block * CPG_DT_S))
    ticks = n_blocks * block
    t = np.arange(1, ticks + 1) * CPG_DT_S
    rec = {k: np.empty((ticks, N_LEGS)) for k in ("r", "alpha", "theta", "phi")}
    omega_m = np.empty(ticks)
    joints = np.empty((ticks, 18))
    with VecRuntime(RuntimeConfig(n_robots=1, seed=cfg.seed, z_norm=cfg.z_norm_high, nthread=1)) as rt:
        action = np.r_[mu, omega][None]
        drift = 0.0  # largest |traced - runtime| oscillator state at a block's end: 0 when the trace is the run's
        for b in range(n_blocks):  # ω_m held over a mid period, as the lateral pathway delivers it
            rt.set_lateral(None, cfg.z_norm_at(b * block * CPG_DT_S))
            state = rt.cpg.state.copy()
            for i in range(b * block, (b + 1) * block):  # the oscillator ticks the block is made of (Cpg.targets)
                state = osc.step(state, mu[None], omega[None], rt.cpg.omega_m, rt.cpg.variant)
                rec["r"][i], rec["alpha"][i], rec["theta"][i] = state.r[0], state.alpha[0], state.theta[0]
                rec["phi"][i] = osc.mixed_phase(state, rt.cpg.variant)[0]
            omega_m[b * block : (b + 1) * block] = rt.cpg.omega_m[0]
            _, _, targets = rt.step_mid(action)
            joints[b * block : (b + 1) * block] = targets[0]
            drift = max(drift, float(np.abs(state.as_array() - rt.cpg.state.as_array()).max()))
        fell = bool(rt.fallen()[0])
        morph = rt.cpg.morphology[0].copy()
        reach_m = rt.geometry.femur_reach_m
    feet = foot_positions_leg_frame(rec["r"], rec["phi"], morph[None], reach_m)  # eq. (4), (ticks, 6, 3)
    rec["x"], rec["z"] = feet[..., 0], feet[..., 2]
    windows: dict[str, tuple[float, float]] = {
        "before": (cfg.settle_s, cfg.fall_start_s),
        "after": (cfg.fall_end_s + cfg.settle_s, cfg.seconds),
    }
    measured: dict[str, Any] = {}
    for name, (a, b_s) in windows.items():
        m = (t > a) & (t <= b_s)
        i0, i1 = np.flatnonzero(m)[[0, -1]]
        dt = t[i1] - t[i0]
        om = float(omega_m[m].mean())
        r_end = rec["r"][i1]
        amp = stride_amplitude(np.full(N_LEGS, morph[0]), osc.f_mu(mu))
        measured[name] = {
            "window_s": [_r4(a), _r4(b_s)],
            "omega_m_rad_s": _r4(om),
            "alpha_hz": _list4((rec["alpha"][i1] - rec["alpha"][i0]) / (2 * math.pi * dt)),
            "alpha_hz_eq1": _r4(0.5 * om / (2 * math.pi)),
            "theta_hz": _list4((rec["theta"][i1] - rec["theta"][i0]) / (2 * math.pi * dt)),
            "theta_hz_eq1": _list4(osc.f_omega(omega[None], np.array([om]))[0] / (2 * math.pi)),
            "r": _list4(r_end),
            "r_eq1": _list4(osc.f_mu(mu)),
            "foot_x_amplitude_m": _list4(0.5 * (rec["x"][m].max(axis=0) - rec["x"][m].min(axis=0))),
            "foot_x_amplitude_m_eq4": _list4(np.abs(amp)),
            "foot_z_max_m": _list4(rec["z"][m].max(axis=0)),
            "foot_z_min_m": _list4(rec["z"][m].min(axis=0)),
        }
    result: dict[str, Any] = {
        "protocol": {**asdict(cfg), "morphology": _list4(morph)},
        "legs": list(LEG_NAMES),
        "z_eq4": {"swing_top_m": _r4(-morph[1] + morph[3]), "stance_bottom_m": _r4(-morph[1] - morph[2])},
        "measured": measured,
        "fell": fell,
        "trace_equals_runtime": drift == 0.0,
    }
    title = (
        f"Fig. 2e: one robot, ‖z‖ {cfg.z_norm_high:g} → {cfg.z_norm_low:g} over {cfg.fall_start_s:g}–"
        f"{cfg.fall_end_s:g} s (shaded), {cfg.seconds:g} s"
    )
    png = oscillator_plot(
        t, omega_m, rec["r"], rec["alpha"], rec["theta"], rec["x"], rec["z"], joints, mu, omega,
        out_dir / "fig2e_osc.png", title, (cfg.fall_start_s, cfg.fall_end_s),
        (_last_2s(windows["before"]), _last_2s(windows["after"])),
    )  # fmt: skip
    result["png"] = png.name
    (out_dir / "fig2e_osc.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def _last_2s(window: tuple[float, float]) -> tuple[float, float]:
    """The last 2 s of a measuring window (start, end) [s]: a zoom of Fig. 2e."""
    return (window[1] - min(2.0, window[1] - window[0]), window[1])


# -- Fig. 3c -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GaitsFigureConfig:
    """The Fig. 3c run of a mid policy: the 24 skills on the default morphology."""

    checkpoint: str = "checkpoints/mid/policy.pt"
    """mid policy checkpoint"""
    seconds: float = 30.0
    """episode length [s] (the paper's skill test: 30 s)"""
    stats_window_s: float = 20.0
    """the gait statistics are over the last this many seconds [s]"""
    plot_window_s: float = 5.0
    """time shown in the gait diagrams (the end of the episode) [s]"""
    seed: int = 0
    """seed of the initial-state noise"""

    def __post_init__(self) -> None:
        if not 0.0 < self.stats_window_s <= self.seconds or not 0.0 < self.plot_window_s <= self.seconds:
            raise ValueError("stats_window_s and plot_window_s must be in (0, seconds]")


SHOWN_SKILLS: tuple[int, ...] = (0, 2, 4, 6)  # z1, z3, z5, z7 of Fig. 3c: β = 0°, 90°, 180°, 270°


def gait_stats(contact: np.ndarray) -> dict[str, Any]:
    """Gait statistics of one robot's measured stance (ticks, 6) bool: ``step_hz`` (touchdowns per second, mean over
    legs), ``duty_factor`` (stance fraction, mean, and ``duty_factor_legs`` per leg), ``feet_down_fraction`` (k = 0..6:
    the fraction of ticks with k feet down) and ``tripod_fraction`` (ticks whose stance set is exactly one tripod of
    eq. (2))."""
    c = np.asarray(contact, dtype=bool)
    seconds = len(c) * CPG_DT_S
    touchdowns = (c[1:] & ~c[:-1]).sum(axis=0)
    down = c.sum(axis=1)
    tri_a = np.zeros(N_LEGS, bool)
    tri_a[list(TRIPOD_A)] = True
    tri_b = np.zeros(N_LEGS, bool)
    tri_b[list(TRIPOD_B)] = True
    tripod = (c == tri_a).all(axis=1) | (c == tri_b).all(axis=1)
    return {
        "step_hz": _r4(float(touchdowns.mean()) / seconds),
        "duty_factor": _r4(c.mean()),
        "duty_factor_legs": _list4(c.mean(axis=0)),
        "feet_down_fraction": _list4(np.bincount(down, minlength=N_LEGS + 1) / len(c)),
        "tripod_fraction": _r4(tripod.mean()),
    }


def gaits_figure(cfg: GaitsFigureConfig, out_dir: Path) -> dict[str, Any]:
    """Run Fig. 3c's protocol (module docstring); writes ``fig3c_gaits.json`` and ``fig3c_gaits.png``."""
    from services.cpg.morphology import MORPH_DEFAULT
    from services.cpg.oscillator import omega_max_from_z_norm
    from services.learning.checkpoint import load_policy
    from services.mid.eval import SKILL_DIRECTIONS_DEG, SKILL_NORMS, skill_table
    from services.mid.lsd import policy_observation
    from services.mid.policy_io import MID_SPEC
    from services.runtime.vec_runtime import RuntimeConfig, VecRuntime

    out_dir.mkdir(parents=True, exist_ok=True)
    policy = load_policy(cfg.checkpoint, MID_SPEC)
    z = skill_table()  # (24, 2): row 8 k + j has ‖z‖ = SKILL_NORMS[k], direction SKILL_DIRECTIONS_DEG[j]
    n = len(z)
    steps = round(cfg.seconds / (MID_PERIOD_TICKS * CPG_DT_S))
    with VecRuntime(RuntimeConfig(n_robots=n, seed=cfg.seed, nthread=2), morphology=MORPH_DEFAULT) as rt:
        rt.set_lateral(None, np.linalg.norm(z, axis=1))
        rt.reset()
        xy0 = rt.torso_xyz()[:, :2].copy()
        blocks = []
        fell = np.zeros(n, dtype=bool)
        for _ in range(steps):
            _, sensors, _ = rt.step_mid(policy(policy_observation(rt, z)))
            blocks.append(rt.foot_contact(sensors))  # (n, 12, 6)
            fell |= rt.fallen()
        disp = rt.torso_xyz()[:, :2] - xy0
    contact = np.concatenate(blocks, axis=1)  # (n, ticks, 6)
    n_stats = round(cfg.stats_window_s / CPG_DT_S)
    rows = []
    for i in range(n):
        rows.append(
            {
                "z": _list4(z[i]),
                "norm": _r4(SKILL_NORMS[i // 8]),
                "direction_deg": SKILL_DIRECTIONS_DEG[i % 8],
                "displacement_m": _r4(float(np.linalg.norm(disp[i]))),
                "heading_deg": round(math.degrees(math.atan2(disp[i, 1], disp[i, 0])), 2),
                "fell": bool(fell[i]),
                **gait_stats(contact[i, -n_stats:]),
            }
        )
    unit0 = 2 * len(SKILL_DIRECTIONS_DEG)  # the unit skills z1..z8 are rows 16..23
    skills = [{"name": f"z{j + 1}", **rows[unit0 + j]} for j in range(len(SKILL_DIRECTIONS_DEG))]
    by_norm = []
    for k, norm in enumerate(SKILL_NORMS):  # the paper: a longer z, a higher leg frequency and a longer path
        group = rows[8 * k : 8 * k + 8]
        by_norm.append(
            {
                "norm": _r4(norm),
                "omega_m_rad_s": _r4(float(omega_max_from_z_norm(norm))),
                "step_hz": _r4(float(np.mean([g["step_hz"] for g in group]))),
                "duty_factor": _r4(float(np.mean([g["duty_factor"] for g in group]))),
                "displacement_m": _r4(float(np.mean([g["displacement_m"] for g in group]))),
                "falls": sum(g["fell"] for g in group),
            }
        )
    result: dict[str, Any] = {
        "protocol": {**asdict(cfg), "morphology": _list4(MORPH_DEFAULT)},
        "legs": list(LEG_NAMES),
        "skills": skills,
        "by_norm": by_norm,
        "shown": [f"z{k + 1}" for k in SHOWN_SKILLS],
    }
    result["png"] = _plot_gaits(contact[unit0:], skills, cfg, out_dir / "fig3c_gaits.png").name
    (out_dir / "fig3c_gaits.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def _plot_gaits(contact: np.ndarray, skills: list[dict[str, Any]], cfg: GaitsFigureConfig, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from services.figures.gait import stance_bars

    n_plot = round(cfg.plot_window_s / CPG_DT_S)
    t0 = cfg.seconds - n_plot * CPG_DT_S
    fig, axes = plt.subplots(len(SHOWN_SKILLS), 1, figsize=(9, 1.9 * len(SHOWN_SKILLS)), sharex=True)
    for ax, k in zip(axes, SHOWN_SKILLS, strict=True):
        s = skills[k]
        fall = ", fell" if s["fell"] else ""
        title = (
            f"{s['name']}: ‖z‖ = 1, β = {s['direction_deg']:.0f}° — {s['step_hz']:.1f} steps/s, duty "
            f"{s['duty_factor']:.2f}, tripod {s['tripod_fraction']:.2f}{fall} (dark = stance)"
        )
        stance_bars(ax, contact[k, -n_plot:], title, t0)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Fig. 3c: gaits of four unit skills, default morphology ({Path(cfg.checkpoint).parent.name})")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


# -- command line ------------------------------------------------------------------------------------
def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Add ``cns figure walk|shapes|osc|gaits|damage``."""
    from services.clitools import positive_float

    p = subparsers.add_parser(
        "figure",
        help="the paper's CPG and skill figures from in-process runs "
        "(walk: Fig. 2b/2c, shapes: Fig. 2d, osc: Fig. 2e, gaits: Fig. 3c, damage: Fig. 5b/5c)",
        description="Run a figure's protocol in process and write its PNG and a JSON of what it measured "
        f"(default --out {FIG_DIR}, where docs/results.md finds them; `cns report` runs all five).",
    )
    ps = p.add_subparsers(dest="figure", metavar="WHICH")
    ps.required = True
    for name, help_ in (
        ("walk", "Fig. 2b/2c: the CPG alone walks forward (l) and backward (−l); gait diagram"),
        ("shapes", "Fig. 2d: the robot's shapes from m_p (height, width, swing), front views and feet"),
        ("osc", "Fig. 2e: r, α, θ, foot X/Z and joint targets with per-leg (μ, ω), ω_m falling over 12–24 s"),
        ("gaits", "Fig. 3c: gait maps and statistics of the unit skills of a mid policy"),
        (
            "damage",
            "Fig. 5b/5c: gait map and foot X crossing a gap: the healthy teacher healthy and with LM broken, "
            "and the policy relearned with LM broken (checkpoints/broken_leg/gap-LM)",
        ),
    ):
        q = ps.add_parser(name, help=help_, description=help_ + ".")
        q.add_argument("--out", type=Path, default=FIG_DIR, help=f"output folder (default {FIG_DIR})")
        q.add_argument(
            "--seconds", type=positive_float, help="run length [s] (walk 20, shapes 6, osc 30, gaits 30, damage 30)"
        )
        q.add_argument("--seed", type=int, default=0, help="seed of the initial-state noise")
        q.add_argument("--json", action="store_true", help="print the JSON instead of the PNG's path")
        if name == "gaits":
            q.add_argument("--checkpoint", default="checkpoints/mid/policy.pt", help="mid policy checkpoint")
        if name == "damage":
            q.add_argument("--checkpoint", default=DamageFigureConfig.teacher, help="the gap teacher checkpoint")
        q.set_defaults(func=_run_figure)


def _run_figure(args: argparse.Namespace) -> int:
    from services.clitools import CliError
    from services.learning.checkpoint import CheckpointError

    try:
        result = run_figure(args.figure, args.out, args.seconds, args.seed, getattr(args, "checkpoint", None))
    except (ValueError, CheckpointError, FileNotFoundError) as e:
        raise CliError(str(e)) from e
    print(json.dumps(result) if args.json else str(args.out / result["png"]))
    return 0


def run_figure(
    which: str, out_dir: Path, seconds: float | None = None, seed: int = 0, checkpoint: str | None = None
) -> dict[str, Any]:
    """One figure by name (walk, shapes, osc, gaits, damage) with its default protocol; ``seconds`` scales osc's 12–24 s
    window."""
    if which == "walk":
        wcfg = WalkFigureConfig(seed=seed) if seconds is None else WalkFigureConfig(seconds=seconds, seed=seed)
        return walk_figure(wcfg, out_dir)
    if which == "shapes":
        scfg = ShapesFigureConfig(seed=seed)
        if seconds is not None:
            scfg = ShapesFigureConfig(seconds=seconds, window_s=min(scfg.window_s, seconds / 2.0), seed=seed)
        return shapes_figure(scfg, out_dir)
    if which == "osc":
        return osc_figure(scaled_osc(seconds or 30.0, seed), out_dir)
    if which == "damage":
        d = DamageFigureConfig(seed=seed, teacher=checkpoint or DamageFigureConfig.teacher)
        if seconds is not None:
            d = DamageFigureConfig(teacher=d.teacher, seconds=seconds, window_s=min(d.window_s, seconds), seed=seed)
        return damage_figure(d, out_dir)
    if which == "gaits":
        g = GaitsFigureConfig(seed=seed, checkpoint=checkpoint or GaitsFigureConfig.checkpoint)
        if seconds is not None:
            g = GaitsFigureConfig(
                checkpoint=g.checkpoint,
                seconds=seconds,
                stats_window_s=min(g.stats_window_s, 2.0 * seconds / 3.0),
                plot_window_s=min(g.plot_window_s, seconds / 2.0),
                seed=seed,
            )
        return gaits_figure(g, out_dir)
    raise ValueError(f"unknown figure {which!r}; choose walk, shapes, osc, gaits or damage")


def scaled_osc(seconds: float, seed: int = 0) -> OscFigureConfig:
    """Fig. 2e's protocol stretched to ``seconds``: the fall over 40–80 % of the run (12–24 s of 30 s)."""
    k = seconds / 30.0
    return OscFigureConfig(
        seconds=seconds, fall_start_s=12.0 * k, fall_end_s=24.0 * k, settle_s=min(2.0, 2.0 * k), seed=seed
    )
