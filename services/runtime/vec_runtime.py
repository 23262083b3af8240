"""Vectorised in-process runtime: N hexapods at 200 Hz with the CPG in the loop.

Layout (measured, docs/runtime.md): the CPG is open loop, so for each mid-level period the
12 ticks of joint targets of all N robots are computed ahead in numpy (``Cpg.targets``) and the
physics of the block runs in C through ``mujoco.rollout`` over a persistent thread pool. One
Python round trip per 12 ticks for all robots; no Python loop over robots or legs.

Interfaces
- ``step_mid(action)``: mid-level action a = [μ, ω] ∈ [-1, 1]^(N, 12), held for 12 ticks (16.67 Hz);
- ``set_lateral(delta_morph, z_norm)``: the lateral pathway (δm_p, ‖z‖) from the high level;
- ``proprioception()`` / ``skill_state()``: s and s^d of ``observations``.

Sensor timing: MuJoCo evaluates sensors inside ``mj_step`` before integrating, so after a block the
sensor readings (s, foot contacts) are those of the last physics step, one tick (5 ms) older than
the torso state in s^d. The bus sim publishes ``MjData.sensordata`` after ``mj_step`` and so has the
same latency; after a reset both are evaluated at the reset state.

Deterministic for a seed: the seed draws the initial phase and joint noise; physics and CPG
have no other randomness, and rollout threads never share a trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np

from services.constants import CPG_DT_S, MID_PERIOD_TICKS, N_JOINTS, N_LEGS
from services.cpg.cpg import PHASE_NOISE_RAD, Cpg, draw_initial
from services.cpg.oscillator import CpgVariant
from services.robot.initial import JOINT_NOISE_RAD, reset_to_home
from services.robot.model import FOOT_CONTACT_SLOTS, FULL_PHYSICS, leg_geometry, load_model, model_index, sensor_layout
from services.runtime import observations as obs
from services.runtime.falls import FallDetector
from services.sim.contacts import contact_forces_world
from services.sim.damage import LegDamage


@dataclass(frozen=True)
class RuntimeConfig:
    """Settings of the in-process runtime."""

    n_robots: int = 1
    """number of robots stepped together"""
    seed: int = 0
    """seed of the initial-state noise"""
    scene: str = "flat"
    """scene name of services.robot.model.SCENES"""
    variant: CpgVariant = CpgVariant.PAPER
    """CPG variant (paper, no_alpha, frozen_alpha, cpg_rl), for the baselines of Fig. 4c"""
    z_norm: float = 0.5
    """initial ‖z‖ on the lateral pathway, sets ω_m = u(‖z‖) Ω"""
    phase_noise_rad: float = PHASE_NOISE_RAD
    """uniform noise on the initial oscillator phases [rad]"""
    joint_noise_rad: float = JOINT_NOISE_RAD
    """uniform noise on the initial joint angles [rad]"""
    nthread: int = 2
    """physics threads of mujoco.rollout"""


class VecRuntime:
    """N hexapods in one process; see the module docstring."""

    def __init__(
        self,
        cfg: RuntimeConfig = RuntimeConfig(),
        morphology: np.ndarray | None = None,
        model: mujoco.MjModel | None = None,
    ) -> None:
        """``model``: a compiled scene that includes the hexapod (a task course of services.sim.tasks,
        its ``home`` keyframe at the start) instead of the named ``cfg.scene``."""
        if cfg.n_robots < 1:
            raise ValueError(f"n_robots must be >= 1, got {cfg.n_robots}")
        self.cfg = cfg
        self.n = cfg.n_robots
        self.model = load_model(cfg.scene) if model is None else model
        self.index = model_index(self.model)
        self.sensors = sensor_layout(self.model)
        self.geometry = leg_geometry(self.model)
        self.nthread = max(1, min(cfg.nthread, self.n))
        self._datas = [mujoco.MjData(self.model) for _ in range(self.nthread)]
        self._reset_data = mujoco.MjData(self.model)
        self._rollout = mujoco.rollout.Rollout(nthread=self.nthread)
        self.nstate = mujoco.mj_stateSize(self.model, FULL_PHYSICS)
        self._qpos = slice(1, 1 + self.model.nq)  # FULLPHYSICS = [time, qpos, qvel, ...]
        self._qvel = slice(1 + self.model.nq, 1 + self.model.nq + self.model.nv)
        home = mujoco.MjData(self.model)
        reset_to_home(self.model, home)
        self._home_state = np.empty(self.nstate)
        mujoco.mj_getState(self.model, home, self._home_state, FULL_PHYSICS)
        self._home_ctrl = home.ctrl.copy()
        self.cpg = Cpg(self.n, self.geometry, cfg.variant, morphology, cfg.z_norm)
        self.damage = LegDamage(self.n)  # Fig. 5: broken legs (none by default)
        self.falls = FallDetector(self.n)
        self.rng = np.random.default_rng(cfg.seed)
        self.state = np.empty((self.n, self.nstate))
        self.sensordata = np.empty((self.n, self.model.nsensordata))
        self.ctrl = np.empty((self.n, N_JOINTS))
        self.tick = 0
        self.last_phase = np.zeros((self.n, 0, N_LEGS))  # mixed phases φ of the last block
        self._block_state = np.empty((self.n, MID_PERIOD_TICKS, self.nstate))
        self._block_sensor = np.empty((self.n, MID_PERIOD_TICKS, self.model.nsensordata))
        self.reset()

    # -- episode control ----------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None = None) -> None:
        """Put all robots (or those in ``mask``) at the home keyframe with seeded noise; the servos
        hold the reset pose until the first block."""
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        k = int(mask.sum())
        if k == 0:
            return
        joint_noise, osc_state = draw_initial(
            self.rng, k, self.cfg.variant, self.cfg.joint_noise_rad, self.cfg.phase_noise_rad
        )
        st = np.tile(self._home_state, (k, 1))
        st[:, self._qpos.start + self.index.joint_qpos] += joint_noise
        self.state[mask] = st
        for name in ("r", "v", "theta", "alpha"):
            getattr(self.cpg.state, name)[mask] = getattr(osc_state, name)
        self.cpg.ticks_since_start[mask] = 0
        self.cpg.rest[mask] = False  # walking, not at rest
        self.cpg.rest_ticks[mask] = 0
        self.falls.reset(mask)
        self.cpg.set_neutral_action(mask)
        self.ctrl[mask] = st[:, self._qpos.start + self.index.joint_qpos]
        # sensors of the reset state: one forward pass per reset robot (not in the hot path), on an
        # MjData of its own with the robot's ctrl set (FULLPHYSICS does not carry ctrl, and the
        # accelerometer depends on the actuator forces)
        d = self._reset_data
        for i in np.flatnonzero(mask):
            mujoco.mj_setState(self.model, d, self.state[i], FULL_PHYSICS)
            d.ctrl[:] = self.ctrl[i]
            mujoco.mj_forward(self.model, d)
            self.sensordata[i] = d.sensordata
        if mask.all():
            self.tick = 0

    # -- inputs ---------------------------------------------------------------------------------
    def set_lateral(
        self,
        delta_morph: np.ndarray | None = None,
        z_norm: np.ndarray | float | None = None,
        rest: np.ndarray | bool | None = None,
    ) -> None:
        """The lateral pathway: δm_p by eq. (5), ‖z‖ -> ω_m, and the rest command (None: kept)."""
        self.cpg.set_lateral(delta_morph, z_norm)
        if rest is not None:
            self.cpg.set_rest(rest)

    # -- stepping -------------------------------------------------------------------------------
    def step_ticks(self, n_ticks: int, active: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every robot ``n_ticks`` CPG ticks with the current inputs held.

        Returns the per-tick physics states (N, n_ticks, nstate), sensor data
        (N, n_ticks, nsensordata) and joint targets (N, n_ticks, 18) of the block. ``active`` (N,) bool: only
        these robots are simulated; the others stay frozen (their block repeats their state and sensors, their
        oscillators run on), which saves the physics of robots whose episode has ended. Each active robot's
        result is the same as with every robot stepped (the rollout steps robots independently).
        """
        targets, self.last_phase = self.cpg.targets(n_ticks)
        targets = self.damage.targets(targets)
        if n_ticks == MID_PERIOD_TICKS:
            st, sd = self._block_state, self._block_sensor
        else:
            st = np.empty((self.n, n_ticks, self.nstate))
            sd = np.empty((self.n, n_ticks, self.model.nsensordata))
        if active is None or bool(np.all(active)):
            self._rollout.rollout(self.model, self._datas, self.state, targets, state=st, sensordata=sd)
        else:
            on = np.asarray(active, dtype=bool)
            if on.shape != (self.n,):
                raise ValueError(f"active must have shape ({self.n},), got {on.shape}")
            if on.any():
                st_on = np.empty((int(on.sum()), n_ticks, self.nstate))
                sd_on = np.empty((int(on.sum()), n_ticks, self.model.nsensordata))
                self._rollout.rollout(
                    self.model, self._datas, self.state[on], targets[on], state=st_on, sensordata=sd_on
                )
                st[on], sd[on] = st_on, sd_on
            st[~on] = self.state[~on, None]
            sd[~on] = self.sensordata[~on, None]
            targets[~on] = self.ctrl[~on, None]  # what the frozen robots' actuators hold
        self.state[:] = st[:, -1]
        self.sensordata[:] = sd[:, -1]
        self.ctrl[:] = targets[:, -1]
        self.tick += n_ticks
        self.falls.update(self.time_s, obs.up_z(self.torso_quat()), self.torso_xyz()[:, 2])
        return st, sd, targets

    def step_mid(
        self, action: np.ndarray | None, active: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One mid-level period: a = [μ, ω] (N, 12) held for 12 ticks (None: neutral); ``active``: ``step_ticks``."""
        if action is None:
            self.cpg.set_neutral_action()
        else:
            self.cpg.set_action(action)
        return self.step_ticks(MID_PERIOD_TICKS, active)

    # -- readings -----------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return self.tick * CPG_DT_S

    def qpos(self, states: np.ndarray | None = None) -> np.ndarray:
        """qpos of the current state (N, nq) or of block states (..., nstate)."""
        return (self.state if states is None else states)[..., self._qpos]

    def qvel(self, states: np.ndarray | None = None) -> np.ndarray:
        return (self.state if states is None else states)[..., self._qvel]

    def torso_xyz(self, states: np.ndarray | None = None) -> np.ndarray:
        """Torso position [m], world; of the current state or of block states (..., nstate)."""
        s = self.state if states is None else states
        return s[..., self._qpos.start + self.index.root_qpos.start : self._qpos.start + self.index.root_qpos.start + 3]

    def torso_quat(self, states: np.ndarray | None = None) -> np.ndarray:
        s = self.state if states is None else states
        a = self._qpos.start + self.index.root_qpos.start + 3
        return s[..., a : a + 4]

    def foot_forces(self, sensordata: np.ndarray | None = None) -> np.ndarray:
        """Ground reaction force on each foot [N], world frame, (..., 6, 3); zero when not touching."""
        sd = self.sensordata if sensordata is None else sensordata
        c = sd[..., self.sensors.foot_contact].reshape(*sd.shape[:-1], N_LEGS, 4)
        return -c[..., 1:4]  # the sensor reports the foot's force on the world

    def foot_contact_forces(self, sensordata: np.ndarray | None = None) -> np.ndarray:
        """Force of each of the strongest ``FOOT_CONTACT_SLOTS`` contacts of each foot [N], world frame,
        (..., 6, slots, 3); zero for a slot without a contact (``contacts.contact_forces_world``)."""
        sd = self.sensordata if sensordata is None else sensordata
        c = sd[..., self.sensors.foot_contacts].reshape(*sd.shape[:-1], N_LEGS, FOOT_CONTACT_SLOTS, 10)
        return contact_forces_world(c)

    def foot_contact(self, sensordata: np.ndarray | None = None) -> np.ndarray:
        """Stance flags (..., 6): the foot touches something."""
        sd = self.sensordata if sensordata is None else sensordata
        return sd[..., self.sensors.foot_contact].reshape(*sd.shape[:-1], N_LEGS, 4)[..., 0] > 0.5

    def fallen(self) -> np.ndarray:
        """(N,) fallen at the end of the last block (services.runtime.falls: tilted over 60°, or
        lying on its belly for 0.5 s)."""
        return self.falls.fallen.copy()

    def proprioception(self) -> np.ndarray:
        sd = self.sensordata
        return obs.proprioception(
            self.damage.feedback(sd[:, self.sensors.joint_pos]),
            sd[:, self.sensors.quat],
            sd[:, self.sensors.gyro],
            sd[:, self.sensors.accel],
            self.cpg,
        )

    def skill_state(self) -> np.ndarray:
        qv = self.qvel()
        return obs.skill_state(
            self.torso_xyz(),
            self.torso_quat(),
            qv[:, self.index.root_qvel][:, :3],
            qv[:, self.index.root_qvel][:, 3:],
            self.cpg,
        )

    def close(self) -> None:
        self._rollout.close()

    def __enter__(self) -> VecRuntime:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
