"""The bus checks of the CPG's messages that need the CPG: the size and Table 1 ranges of m_p and the
range of ω_m (Ω of eq. (3)). Receivers pass them to ``Node.input(topic, rules=...)``: the cpg for the
lateral command it obeys, the mid and high levels for the CpgState they read."""

from __future__ import annotations

from services.bus.validate import Rule, Rules
from services.cpg.morphology import MORPH_MAX, MORPH_MIN, N_MORPH
from services.cpg.oscillator import OMEGA_MAX_RAD_S

#: δm_p of eq. (5) in [-1, 1]^5 and ‖z‖ in [0, 1] (the high level's lateral command).
LATERAL_COMMAND_RULES = Rules({"delta_m_p": Rule(N_MORPH, -1.0, 1.0), "z_norm": Rule(None, 0.0, 1.0)})
#: m_p inside Table 1 and ω_m in [0, Ω].
CPG_STATE_RULES = Rules(
    {
        "morphology": Rule(N_MORPH, tuple(MORPH_MIN), tuple(MORPH_MAX)),
        "omega_m": Rule(None, 0.0, OMEGA_MAX_RAD_S + 1e-9),
    }
)
