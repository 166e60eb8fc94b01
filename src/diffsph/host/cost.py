"""What the particle phase costs (``diffsph run --cost``): a two-phase run beside a gas-only run of the
same config."""
from __future__ import annotations

import copy

import numpy as np

from .api import run

__all__ = ["cost_of_particle_phase"]


def cost_of_particle_phase(cfg, result=None) -> dict:
    """What the particle phase costs: the two-phase run (``result``, or run here) beside a gas-only run
    of the same config with ``cloud.enabled = false`` (same lattice, same steps: with adaptive steps the gas
    run replays the two-phase run's, so a ``result`` run without ``log_steps`` is run again with it).

    Returns wall and compile seconds, steps and microseconds per step (wall minus compile, over the
    steps) of both runs and their ratio. Opt-in (it costs a second run): ``diffsph run --cost``."""
    if not cfg["cloud"]["enabled"]:
        raise ValueError("cost_of_particle_phase: the config has no cloud (cloud.enabled = false)")
    adaptive = cfg["numerics"]["dt_mode"] == "adaptive" and cfg["numerics"]["vmax"] == 0
    if adaptive and (result is None or result.steps is None):
        result = run(cfg, check=False, log_steps=True)
    two = result if result is not None else run(cfg, check=False)
    gas_cfg = copy.deepcopy(cfg)
    gas_cfg["cloud"]["enabled"] = False
    gas_cfg["burn"]["model"] = "none"
    # adaptive steps: the gas alone replays the two-phase run's steps (same steps, same dt)
    one = run(gas_cfg, check=False, steps=two.steps if adaptive else None)

    def entry(r):
        s = r.summary
        steps = max(1, s["steps"])
        comp = s["compile_s"] if np.isfinite(s["compile_s"]) else 0.0
        return dict(wall_s=s["wall_s"], compile_s=s["compile_s"], steps=s["steps"], dt_s=s["dt_s"],
                    us_per_step=1e6 * max(0.0, s["wall_s"] - comp) / steps, finite=s["finite"])

    a, b = entry(two), entry(one)
    return dict(two_phase=a, gas_only=b, particles=two.summary["particles"],
                cloud_particles=two.summary["cloud_particles"],
                step_cost_ratio=a["us_per_step"] / b["us_per_step"] if b["us_per_step"] > 0 else None,
                wall_ratio=a["wall_s"] / b["wall_s"] if b["wall_s"] > 0 else None)
