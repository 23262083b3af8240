"""``cns bench physics``: steps/s of the in-process runtime (CPG in the loop) against the
``mujoco.rollout`` ceiling of the same model, same threads, same machine, same run.

A "step" is one robot advanced by one 5 ms physics step (= one CPG tick).
- runtime: ``VecRuntime.step_mid`` with the CPG computing every tick's joint targets;
- rollout: ``mujoco.rollout`` of the same robots with constant controls in long open-loop
  trajectories (no Python in the loop at all): the ceiling;
- mjdata_loop (``--layouts``): the obvious alternative layout, one MjData per robot stepped by
  ``mj_step`` from a Python loop with the CPG in between, for the layout choice in docs/runtime.md.
"""

from __future__ import annotations

import platform
import time

import mujoco
import mujoco.rollout
import numpy as np

from services.constants import MID_PERIOD_TICKS
from services.robot.model import FULL_PHYSICS
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime


def _runtime_steps_s(n: int, seconds: float, nthread: int) -> float:
    with VecRuntime(RuntimeConfig(n_robots=n, nthread=nthread)) as rt:
        rt.step_mid(None)  # warm-up
        blocks, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            rt.step_mid(None)
            blocks += 1
        wall = time.perf_counter() - t0
    return n * blocks * MID_PERIOD_TICKS / wall


def _rollout_steps_s(n: int, seconds: float, nthread: int, nstep: int = 600) -> float:
    with VecRuntime(RuntimeConfig(n_robots=n, nthread=nthread)) as rt:
        model, state0 = rt.model, rt.state.copy()
        ctrl = np.broadcast_to(rt.ctrl[:, None, :], (n, nstep, model.nu)).copy()
    threads = max(1, min(nthread, n))
    datas = [mujoco.MjData(model) for _ in range(threads)]
    st = np.empty((n, nstep, mujoco.mj_stateSize(model, FULL_PHYSICS)))
    sd = np.empty((n, nstep, model.nsensordata))
    with mujoco.rollout.Rollout(nthread=threads) as ro:
        ro.rollout(model, datas, state0, ctrl, state=st, sensordata=sd)  # warm-up
        runs, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            ro.rollout(model, datas, state0, ctrl, state=st, sensordata=sd)
            runs += 1
        wall = time.perf_counter() - t0
    return n * runs * nstep / wall


def _mjdata_loop_steps_s(n: int, seconds: float) -> float:
    with VecRuntime(RuntimeConfig(n_robots=n, nthread=1)) as rt:
        model = rt.model
        datas = [mujoco.MjData(model) for _ in range(n)]
        for d, s in zip(datas, rt.state, strict=True):
            mujoco.mj_setState(model, d, s, FULL_PHYSICS)
        ticks, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            q = rt.cpg.step()
            for i, d in enumerate(datas):
                d.ctrl[:] = q[i]
                mujoco.mj_step(model, d)
            ticks += 1
        wall = time.perf_counter() - t0
    return n * ticks / wall


def bench_physics(
    seconds: float = 3.0, nthread: int = 2, layouts: bool = False, sizes: tuple[int, ...] = (1, 64)
) -> dict:
    out: dict = {"runtime_steps_s": {}, "rollout_steps_s": {}}
    for n in sizes:
        out["runtime_steps_s"][str(n)] = round(_runtime_steps_s(n, seconds, nthread))
        out["rollout_steps_s"][str(n)] = round(_rollout_steps_s(n, seconds, nthread))
    for n in sizes:
        out[f"ratio_{n}"] = round(out["runtime_steps_s"][str(n)] / out["rollout_steps_s"][str(n)], 3)
    if layouts:
        out["mjdata_loop_steps_s"] = {str(n): round(_mjdata_loop_steps_s(n, seconds)) for n in sizes}
    out["nthread"] = nthread
    out["seconds_per_measurement"] = seconds
    out["machine"] = {"cpu": platform.processor() or platform.machine(), "mujoco": mujoco.__version__}
    return out
