"""Gymnasium environments over the in-process runtime: the mid level's skill task (Methods §3.3).

``HexapodSkillEnv`` is one robot; ``HexapodSkillVectorEnv`` steps N robots in one ``VecRuntime``
(one ``mujoco.rollout`` call per step for all of them). Both are registered as
``"cns/HexapodSkill-v0"`` when this module is imported::

    env = gymnasium.make("cns/HexapodSkill-v0")
    envs = gymnasium.make_vec("cns/HexapodSkill-v0", num_envs=64, vectorization_mode="vector_entry_point")

One step = one mid-level period: the action is held for 12 CPG ticks (0.06 s, 16.67 Hz).

Action a, Box(-1, 1, (12,), float32), clipped by the CPG; legs in the order LF, LM, LH, RF, RM, RH:

| index | name       | unit | meaning                                         |
|-------|------------|------|-------------------------------------------------|
| 0:6   | mu_1..6    | -    | amplitude command μ, f(μ) ∈ [1, 4]              |
| 6:12  | omega_1..6 | -    | phase-rate command ω, f(ω) ∈ [0, ω_m] rad/s     |

Observation, Box float32 (36,) = [s, z]; values are clipped to the bounds:

| index | name       | size | unit  | bounds           | meaning                                  |
|-------|------------|------|-------|------------------|------------------------------------------|
| 0:18  | joint_pos  | 18   | rad   | ±π               | encoders, actuator order                 |
| 18:22 | imu_quat   | 4    | -     | ±1               | torso orientation w, x, y, z             |
| 22:25 | imu_gyro   | 3    | rad/s | ±50              | torso frame (random actions: < 11)       |
| 25:28 | imu_accel  | 3    | m/s^2 | ±500             | torso frame (random actions: < 110)      |
| 28:33 | morphology | 5    | m, -  | Table 1          | l, h, g_p, g_c [m], w_y [-]              |
| 33    | omega_m    | 1    | rad/s | [0.2 Ω, Ω]       | u(‖z‖) Ω, Ω = 8π rad/s                   |
| 34:36 | z          | 2    | -     | unit disk        | command direction, world xy              |

z is drawn per episode by eq. (10) (``skills.sample_z``): R ~ U(0, 1), β ~ U(0, 2π), z = √R (cos β, sin β);
``reset(options={"z": [zx, zy]})`` fixes it. The lateral pathway gets ‖z‖ (ω_m = u(‖z‖) Ω).

Reward per step: r = (xy_{t+1} - xy_t) · z - w_z v_z^2, the torso's world-xy displacement [m]
during the step projected on z (not normalised: ‖z‖ scales it, as it scales ω_m), and eq. (7)'s
vertical-velocity penalty with w_z = 0.1 (``skills.W_VZ``), v_z [m/s] the torso's world vertical velocity at the end
of the step (s^d index 8).

Termination: the robot fell (``VecRuntime.fallen``: tilt over 60° or torso below 2 cm).
Truncation: ``max_episode_steps`` steps (default 500 = 30 s). With ``gymnasium.make`` a
``max_episode_steps=K`` argument goes to Gymnasium's ``TimeLimit`` on top of the env's own limit,
so episodes last min(K, 500) steps; build the class directly for longer ones.

info: ``skill_state`` s^d (60,) float64 (``observations.SD_LAYOUT``), ``z`` (2,), ``fell`` (bool).
The vector env returns them batched with Gymnasium's ``_key`` masks and autoresets with
``AutoresetMode.NEXT_STEP``: a robot that ended at step t is reset by step t + 1, whose action it
ignores, returning its first observation with reward 0, terminated and truncated False.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from services.constants import MID_HZ
from services.cpg.cpg import N_ACTION
from services.cpg.morphology import MORPH_DEFAULT, MORPH_MAX, MORPH_MIN, N_MORPH, sample_morphology
from services.cpg.oscillator import CpgVariant
from services.mid.skills import OBS_HIGH, OBS_LOW, W_VZ, Z_DIM, sample_z
from services.robot.model import FULL_PHYSICS
from services.runtime.observations import PROPRIO_DIM, SD
from services.runtime.vec_runtime import RuntimeConfig, VecRuntime

ENV_ID = "cns/HexapodSkill-v0"
OBS_DIM = PROPRIO_DIM + Z_DIM  # 36
RENDER_HEIGHT_PX, RENDER_WIDTH_PX = 240, 320
_VZ_INDEX = SD["lin_vel"].start + 2  # s^d index of the torso's world vertical velocity
OBS_LOW32, OBS_HIGH32 = OBS_LOW.astype(np.float32), OBS_HIGH.astype(np.float32)


def _check_z(z: Any, n: int) -> np.ndarray:
    """A command from ``options["z"]``: (2,) or (n, 2) inside the unit disk -> (n, 2)."""
    arr = np.asarray(z, dtype=float)
    if arr.shape not in ((Z_DIM,), (n, Z_DIM)):
        raise ValueError(f'options["z"] must have shape (2,) or ({n}, 2), got {arr.shape}')
    arr = np.broadcast_to(arr, (n, Z_DIM)).copy()
    if not np.all(np.isfinite(arr)) or np.any(np.linalg.norm(arr, axis=1) > 1.0 + 1e-9):
        raise ValueError(f'options["z"] must lie in the unit disk, got {z!r}')
    return arr


def _check_morphology(morphology: Any, n: int) -> tuple[np.ndarray, bool]:
    """Constructor ``morphology`` -> (initial m_p (n, 5), sample per reset)."""
    if morphology is None:
        return np.tile(MORPH_DEFAULT, (n, 1)), False
    if isinstance(morphology, str):
        if morphology != "random":
            raise ValueError(f'morphology must be None, "random" or an array of 5 values, got {morphology!r}')
        return np.tile(MORPH_DEFAULT, (n, 1)), True
    m = np.asarray(morphology, dtype=float)
    if m.shape not in ((N_MORPH,), (n, N_MORPH)):
        raise ValueError(f"morphology must have shape (5,) or ({n}, 5), got {m.shape}")
    if np.any(m < MORPH_MIN) or np.any(m > MORPH_MAX):
        raise ValueError(f"morphology {m} is outside Table 1 [{MORPH_MIN}, {MORPH_MAX}]")
    return np.broadcast_to(m, (n, N_MORPH)).copy(), False


class _SkillBatch:
    """The task over N robots of one VecRuntime: commands, episode counters, observations, reward."""

    def __init__(self, n: int, morphology: Any, max_episode_steps: int, variant: str, nthread: int) -> None:
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        m0, self.random_morphology = _check_morphology(morphology, n)
        self.n = n
        self.max_episode_steps = int(max_episode_steps)
        self.rt = VecRuntime(RuntimeConfig(n_robots=n, variant=CpgVariant(variant), nthread=nthread), morphology=m0)
        self.z = np.zeros((n, Z_DIM))
        self.steps = np.zeros(n, dtype=np.int64)
        self.closed = False

    def reset(self, mask: np.ndarray, rng: np.random.Generator, z: np.ndarray | None, reseed: bool) -> None:
        """Start new episodes for the robots in ``mask``; z (k, 2) or None to draw by eq. (10)."""
        k = int(mask.sum())
        if self.random_morphology:
            self.rt.cpg.morphology[mask] = sample_morphology(rng, k)
        self.z[mask] = sample_z(rng, k) if z is None else z
        if reseed:  # the runtime's initial-state noise follows the env's seed
            self.rt.rng = np.random.default_rng(int(rng.integers(2**63 - 1)))
        self.rt.set_lateral(None, np.linalg.norm(self.z, axis=1))
        self.rt.reset(mask)
        self.steps[mask] = 0

    def observation(self) -> np.ndarray:
        """[s, z] (N, 36) float32, clipped to the observation bounds."""
        obs = np.concatenate([self.rt.proprioception(), self.z], axis=1)
        return np.clip(obs, OBS_LOW, OBS_HIGH).astype(np.float32)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One mid-level step of all robots; returns reward (N,), fell (N,), truncated (N,)."""
        a = np.asarray(action, dtype=float).reshape(self.n, N_ACTION)
        xy0_m = self.rt.torso_xyz()[:, :2].copy()
        self.rt.step_mid(a)
        self.steps += 1
        dxy_m = self.rt.torso_xyz()[:, :2] - xy0_m
        vz_m_s = self.rt.skill_state()[:, _VZ_INDEX]
        reward = np.einsum("ij,ij->i", dxy_m, self.z) - W_VZ * vz_m_s**2
        return reward, self.rt.fallen(), self.steps >= self.max_episode_steps

    def close(self) -> None:
        if not self.closed:
            self.rt.close()
            self.closed = True


class _FrameRenderer:
    """Offscreen frames of one robot with a free camera following its torso (MUJOCO_GL picks the backend)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.renderer = mujoco.Renderer(model, RENDER_HEIGHT_PX, RENDER_WIDTH_PX)
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.distance, self.cam.azimuth, self.cam.elevation = 0.9, -135.0, -25.0

    def frame(self, state: np.ndarray) -> np.ndarray:
        """RGB image (240, 320, 3) uint8 of a FULLPHYSICS state."""
        mujoco.mj_setState(self.model, self.data, state, FULL_PHYSICS)
        mujoco.mj_forward(self.model, self.data)
        self.cam.lookat[:] = [self.data.qpos[0], self.data.qpos[1], 0.05]
        self.renderer.update_scene(self.data, self.cam)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def _single_spaces() -> tuple[spaces.Box, spaces.Box]:
    obs_space = spaces.Box(OBS_LOW32, OBS_HIGH32, dtype=np.float32)
    act_space = spaces.Box(-1.0, 1.0, shape=(N_ACTION,), dtype=np.float32)
    return obs_space, act_space


class HexapodSkillEnv(gymnasium.Env):
    """One hexapod following a command z with the mid-level action [μ, ω]; see the module docstring."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": MID_HZ}  # noqa: RUF012  as gymnasium.Env

    def __init__(
        self,
        morphology: np.ndarray | str | None = None,
        max_episode_steps: int = 500,
        variant: str = "paper",
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.observation_space, self.action_space = _single_spaces()
        self._batch = _SkillBatch(1, morphology, max_episode_steps, variant, nthread=1)
        self._all = np.ones(1, dtype=bool)
        self._renderer: _FrameRenderer | None = None

    @property
    def runtime(self) -> VecRuntime:
        """The underlying one-robot runtime (read-only use)."""
        return self._batch.rt

    def _info(self, fell: bool) -> dict[str, Any]:
        return {"skill_state": self._batch.rt.skill_state()[0].copy(), "z": self._batch.z[0].copy(), "fell": fell}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        z = None if options is None or options.get("z") is None else _check_z(options["z"], 1)
        self._batch.reset(self._all, self.np_random, z, reseed=True)
        return self._batch.observation()[0], self._info(False)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        reward, fell, truncated = self._batch.step(action)
        terminated = bool(fell[0])
        return self._batch.observation()[0], float(reward[0]), terminated, bool(truncated[0]), self._info(terminated)

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = _FrameRenderer(self._batch.rt.model)
        return self._renderer.frame(self._batch.rt.state[0])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._batch.close()


class HexapodSkillVectorEnv(VectorEnv):
    """N hexapods in one VecRuntime, batched spaces, NEXT_STEP autoreset; see the module docstring."""

    metadata: dict[str, Any] = {  # noqa: RUF012  declared as in gymnasium's VectorEnv
        "render_modes": ["rgb_array"],
        "render_fps": MID_HZ,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        morphology: np.ndarray | str | None = None,
        max_episode_steps: int = 500,
        variant: str = "paper",
        render_mode: str | None = None,
        nthread: int = 2,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.single_observation_space, self.single_action_space = _single_spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._batch = _SkillBatch(self.num_envs, morphology, max_episode_steps, variant, nthread)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)  # ended on the last step: reset on this one
        self._renderer: _FrameRenderer | None = None

    @property
    def runtime(self) -> VecRuntime:
        """The underlying N-robot runtime (read-only use)."""
        return self._batch.rt

    @property
    def episode_steps(self) -> np.ndarray:
        """Steps taken in each robot's current episode (N,)."""
        return self._batch.steps.copy()

    def _info(self, fell: np.ndarray) -> dict[str, Any]:
        every = np.ones(self.num_envs, dtype=bool)
        return {
            "skill_state": self._batch.rt.skill_state(),
            "_skill_state": every,
            "z": self._batch.z.copy(),
            "_z": every.copy(),
            "fell": fell.copy(),
            "_fell": every.copy(),
        }

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all robots, or those of ``options["reset_mask"]`` (bool (N,)); ``options["z"]``: (2,) or (N, 2)."""
        if isinstance(seed, list | tuple):  # one seed per env, as SyncVectorEnv takes: folded into one stream
            super().reset(seed=None)
            self.np_random = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(s) for s in seed])))
        else:
            super().reset(seed=seed)
        options = options or {}
        mask = np.ones(self.num_envs, dtype=bool)
        if options.get("reset_mask") is not None:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f'options["reset_mask"] must be a bool array ({self.num_envs},) with a True value')
        z = None if options.get("z") is None else _check_z(options["z"], self.num_envs)[mask]
        self._batch.reset(mask, self.np_random, z, reseed=seed is not None or bool(mask.all()))
        self._autoreset[mask] = False
        return self._batch.observation(), self._info(np.zeros(self.num_envs, dtype=bool))

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, N_ACTION):
            raise ValueError(f"actions must have shape ({self.num_envs}, {N_ACTION}), got {actions.shape}")
        pending = self._autoreset.copy()
        # all robots go through the one rollout; those pending a reset are overwritten right after
        reward, fell, truncated = self._batch.step(actions)
        terminated = fell.copy()
        if pending.any():
            self._batch.reset(pending, self.np_random, None, reseed=False)
            reward[pending] = 0.0
            terminated[pending] = False
            truncated[pending] = False
        self._autoreset = terminated | truncated
        return self._batch.observation(), reward, terminated, truncated, self._info(terminated)

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One RGB frame (240, 320, 3) per robot, each with its own camera."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = _FrameRenderer(self._batch.rt.model)
        return tuple(self._renderer.frame(self._batch.rt.state[i]) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._batch.close()


def _register() -> None:
    """Register ``ENV_ID`` once (importing this module twice, or reloading it, is harmless)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="services.mid.gym_env:HexapodSkillEnv",
            vector_entry_point="services.mid.gym_env:HexapodSkillVectorEnv",
        )


_register()

__all__ = ["ENV_ID", "OBS_DIM", "HexapodSkillEnv", "HexapodSkillVectorEnv"]
