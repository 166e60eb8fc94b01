"""The two-phase entries of a run summary (host side): cloud counts, the largest slip and particle
temperature, the burnt mass, the ignition estimate of an inert tube run and the analytic scenes'
errors."""
from __future__ import annotations

import numpy as np

from .dusty import dusty_summary
from .ignition import summary_entry

__all__ = ["run_summary"]


def run_summary(res) -> dict:
    """Two-phase entries of the run summary of ``res`` (a :class:`~diffsph.host.api.RunResult`)."""
    rec = res.records
    out = {"cloud_particles": int(res.setup.state.dust.x.shape[0])}
    if "max_dv" in rec:
        out["max_relative_velocity_m_s"] = float(np.max(rec["max_dv"]))
        out["max_particle_temperature_K"] = float(np.max(rec["max_Td"]))
    if "max_a_drag" in rec:
        # eq. (8): the paper says the largest collision acceleration is "of the same order of magnitude as
        # the maximum particle-to-gas acceleration term"; both maxima over the records, and their ratio
        a_drag = float(np.max(rec["max_a_drag"]))
        out["max_drag_acceleration_m_s2"] = a_drag
        if res.setup.model.dust.laws.collision:
            a_coll = float(np.max(rec["max_a_coll"]))
            out["max_collision_acceleration_m_s2"] = a_coll
            out["collision_to_drag_acceleration"] = a_coll / a_drag if a_drag > 0 else None
        else:
            out["max_collision_acceleration_m_s2"] = None
            out["collision_to_drag_acceleration"] = None
    if "burn_rate" in rec:
        m0 = float(rec["dust_mass"][0])
        out["burnt_mass_fraction"] = 1.0 - float(rec["dust_mass"][-1]) / m0
    if res.setup.model.burn is None and res.cfg["scene"]["kind"] == "tube":
        entry = summary_entry(rec, res.cfg)
        if entry is not None:
            out["ignition_estimate"] = entry
    if res.cfg["scene"]["kind"] in ("dustywave", "dustyshock"):
        out.update(dusty_summary(res))
    return out
