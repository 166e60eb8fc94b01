"""Burn models (paper eqs. 9, 11-14) with their ignition switch and latch, the intensity observable and Table 3 presets."""

from .presets import OH_UNIT_READINGS, PRESETS, T5_IDEAL, TABLE3, from_table3, preset
from .rates import (
    A_RE,
    BURN_MODELS,
    P5_EXP6,
    R_KMOL,
    R_MOL,
    RHO_AL,
    BurnParams,
    BurnSettings,
    burn_rate_profiles,
    ignition_switch,
    j_diff,
    j_kin,
    j_tot,
    number_density,
    particle_diameter,
    particle_mass_rate,
    reynolds_enhancement,
    sharp_switch,
    smooth_switch,
    specific_burn_rate,
    tau_kv,
    tau_oh,
    theta_prefactor,
    update_latch,
)

__all__ = [
    "A_RE", "BURN_MODELS", "P5_EXP6", "R_KMOL", "R_MOL", "RHO_AL",
    "BurnParams", "BurnSettings", "burn_rate_profiles", "j_diff", "j_kin", "j_tot",
    "number_density", "particle_diameter", "particle_mass_rate", "reynolds_enhancement",
    "specific_burn_rate", "tau_kv", "tau_oh", "theta_prefactor",
    "ignition_switch", "sharp_switch", "smooth_switch", "update_latch",
    "OH_UNIT_READINGS", "PRESETS", "T5_IDEAL", "TABLE3", "from_table3", "preset",
]
