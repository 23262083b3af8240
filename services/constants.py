"""Constants shared by every level: leg order, joint layout and the control rates.

Leg order everywhere in cns (design brief §1): LF, LM, LH, RF, RM, RH. With this order rows
1, 3, 5 of Ψ in eq. (2) are the tripod {LF, LH, RM}.
"""

from __future__ import annotations

LEG_NAMES: tuple[str, ...] = ("LF", "LM", "LH", "RF", "RM", "RH")
N_LEGS = 6
JOINTS_PER_LEG: tuple[str, ...] = ("coxa", "femur", "tibia")
N_JOINTS = N_LEGS * len(JOINTS_PER_LEG)  # 18 servos
JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEG_NAMES for j in JOINTS_PER_LEG)
#: +1 for left legs (their outward direction is +y of the torso), -1 for right legs.
LEG_SIDE: tuple[int, ...] = (1, 1, 1, -1, -1, -1)
#: The two tripods of eq. (2): legs within a group share α, the groups are π apart.
TRIPOD_A: tuple[int, ...] = (0, 2, 4)  # LF, LH, RM
TRIPOD_B: tuple[int, ...] = (1, 3, 5)  # LM, RF, RH

CPG_DT_S = 0.005  # [s] integration step of eq. (3), Methods §3.1
CPG_HZ = 200.0  # [Hz] = 1 / CPG_DT_S
MID_PERIOD_TICKS = 12  # mid level acts every 12 CPG ticks: 200 / 12 = 16.67 Hz (Methods §3.3)
HIGH_PERIOD_TICKS = 120  # high level acts every 10 mid steps: 1.67 Hz (Methods §3.4)
MID_HZ = CPG_HZ / MID_PERIOD_TICKS
HIGH_HZ = CPG_HZ / HIGH_PERIOD_TICKS

#: How ``cns up`` tells the sim its world (``services.sim.tasks.scene_from_env`` and the sim's broken legs): the
#: recorder keeps these variables in its ``WORLD_METADATA`` record, so ``cns render`` rebuilds the same scene.
WORLD_ENV: tuple[str, ...] = (
    "CNS_ENV",
    "CNS_TASK",
    "CNS_TASK_LEVEL",
    "CNS_TASK_SEED",
    "CNS_TERRAIN",
    "CNS_TERRAIN_SCALE_XY",
    "CNS_TERRAIN_SCALE_Z",
    "CNS_COURSE",
    "CNS_BROKEN_LEGS",
)
WORLD_METADATA = "cns.world"  # name of the MCAP metadata record holding them
