"""One robot of the bus, in process: the rollout that the lockstep parity tests compare the five services with, and
the Fig. 5b/5c run (``cns figure damage``).

``rollout(task, level, task_seed, seed, ticks, decide)``: one ``VecRuntime`` on the sim's course
(``TaskScene.model``) with the sim's initial state (``seed``); ``decide(rt, scene, o)`` (o: the teacher's observation
from ``policy_io``'s builders) gives a^h every ``HIGH_PERIOD_TICKS``, the shipped mid policy gives μ, ω every
``MID_PERIOD_TICKS`` (row by row, as the services call them), and once the final target is reached the high level
sends ``REST_ACTION`` and the CPG rests, as the high service does. ``broken_legs``: as ``cns up --broken-leg``.
``on_block(rt, states, sensordata)``: called after every mid period with its per-tick physics states and sensor
data (robot 0's rows), for traces.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from services.high.baselines import PROPOSED_MID_CHECKPOINT
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime

Decide = Callable[[VecRuntime, Any, np.ndarray], np.ndarray]
"""(runtime, task scene, teacher observation (157,)) -> a^h"""
OnBlock = Callable[[VecRuntime, np.ndarray, np.ndarray], None]
"""(runtime, states (ticks, nstate), sensordata (ticks, nsensordata)) after each mid period"""


def rollout(
    task: str,
    level: int,
    task_seed: int,
    seed: int,
    ticks: int,
    decide: Decide,
    broken_legs: Sequence[str] = (),
    on_block: OnBlock | None = None,
    mid_checkpoint: str | Path = PROPOSED_MID_CHECKPOINT,
) -> np.ndarray:
    """Run the robot for ``ticks`` CPG ticks (module docstring); its torso position [m], world, at the end."""
    from services.constants import HIGH_PERIOD_TICKS, MID_PERIOD_TICKS
    from services.high.policy_io import REST_ACTION, decode_action, high_observation_vector, privileged_terrain_arrays
    from services.learning.checkpoint import load_policy
    from services.mid.lsd import policy_observation
    from services.mid.policy_io import MID_SPEC
    from services.robot.frames import yaw_from_quat
    from services.sim.scanner import HeightScanner
    from services.sim.targets import reached_final
    from services.sim.tasks import build_task

    scene = build_task(task, level, task_seed)
    model = scene.model()
    mid = load_policy(mid_checkpoint, MID_SPEC)
    scanner = HeightScanner(model)
    final = False
    with VecRuntime(RuntimeConfig(n_robots=1, seed=seed), model=model) as rt:
        for leg in broken_legs:
            rt.damage.set(leg)
        while rt.tick < ticks:
            if rt.tick % HIGH_PERIOD_TICKS == 0:
                h, d = privileged_terrain_arrays(
                    scanner, rt.torso_xyz(), yaw_from_quat(rt.torso_quat()), scene.targets_m[None]
                )
                o = high_observation_vector(rt.proprioception(), h, d)[0]
                a = REST_ACTION if final else decide(rt, scene, o)
                delta, z, z_norm = decode_action(np.asarray(a, dtype=float)[None])
                rt.set_lateral(delta, z_norm, rest=np.array([True]) if final else None)
            n = min(MID_PERIOD_TICKS, ticks - rt.tick)
            rt.cpg.set_action(np.asarray(mid(policy_observation(rt, z)[0]), dtype=float)[None])
            states, sensordata, _ = rt.step_ticks(n)
            if on_block is not None:
                on_block(rt, states[0], sensordata[0])
            xy = rt.torso_xyz(states)[0, :, :2]
            final = final or bool(reached_final(xy, np.broadcast_to(scene.targets_m, (n, 2, 2))).any())
        return rt.torso_xyz()[0].copy()
