"""What runs cost: the wall-time estimate printed before long work (:func:`estimate_run`, a measured
cost model), and what the particle phase costs (``diffsph run --cost``: a two-phase run beside a
gas-only run of the same config).

The cost model (``benchmarks/cost_model.py`` fits its coefficients on short runs and measures its
accuracy on longer ones; ``benchmarks/results/cost_model.json``)::

    wall = compile + steps * (a + b N_gas + c N_cloud + d N_cloud [burn model on])     [s, us]
    compile = e (gas only) | f (with a cloud) | g (with a cloud and a burn model)      [s]

It is known before anything is compiled (``steps`` and the particle counts come from the built
:class:`~diffsph.scenes.setup.Setup`), costs nothing, and is a property of the machine it was measured
on (2 CPU cores, float64): elsewhere it is a scale, and the progress bar's ETA (measured as the run
goes) is the better number after the first snapshot.
"""
from __future__ import annotations

import copy

import numpy as np

from ..scenes.setup import dt_mode
from .api import run

__all__ = ["COST_MODEL", "estimate_run", "estimate_steps", "cost_of_particle_phase"]

#: coefficients of the cost model (module docstring), fitted by benchmarks/cost_model.py on the
#: development machine (benchmarks/results/cost_model.json holds the rows and the accuracy; 2026-12-22,
#: 2 cores at load ~1.5: the check rows' estimate / measured 0.94 ... 3.8, median 1.8 -- an estimate from
#: above). The burning term is fitted at -0.55 us and held at 0: a burn model does not make a step
#: cheaper, the negative value is the scatter of the inert fit rows. The 2026-12-17 coefficients
#: (step 600 us, 20 us per parcel; measured at load 7-12) over-estimated the exp6 runs 10-25x.
#: A coupled fit's window runs (no sensors, no snapshots) cost about a fifth of what this says.
COST_MODEL = dict(step_us=370.0, gas_particle_step_us=0.001, cloud_particle_step_us=1.4,
                  burning_cloud_particle_step_us=0.0, compile_s=dict(gas=1.2, cloud=4.1, burn=4.2))


def estimate_steps(steps: int, particles: int, cloud_particles: int = 0, burn: bool = False,
                   compile: bool = True, coefficients: dict | None = None) -> dict:
    """The cost model for ``steps`` steps of ``particles`` gas and ``cloud_particles`` cloud particles:
    ``{wall_s, compile_s, per_step_us, method}`` (``compile=False``: code already compiled;
    ``coefficients``: default :data:`COST_MODEL`)."""
    c = coefficients or COST_MODEL
    per = (c["step_us"] + c["gas_particle_step_us"] * particles + c["cloud_particle_step_us"] * cloud_particles
           + (c["burning_cloud_particle_step_us"] * cloud_particles if burn else 0.0))
    comp = c["compile_s"]["burn" if burn else ("cloud" if cloud_particles else "gas")] if compile else 0.0
    return dict(wall_s=comp + steps * per * 1e-6, compile_s=comp, per_step_us=per, steps=int(steps),
                particles=int(particles), cloud_particles=int(cloud_particles),
                method="cost model, benchmarks/cost_model.py")


def estimate_run(setup, coefficients: dict | None = None) -> dict:
    """:func:`estimate_steps` for the run of a built scene (its steps, particle counts, burn model). Steps:
    ``setup.meta["steps_estimate"]`` (:func:`diffsph.scenes.setup.steps_estimate`: exact for a fixed step,
    an a-priori estimate from above for adaptive steps)."""
    m = setup.meta
    burn = getattr(setup.model, "burn", None) is not None
    return estimate_steps(m.get("steps_estimate", setup.model.n_steps), m["particles"], m.get("cloud_particles", 0),
                          burn, coefficients=coefficients)


def cost_of_particle_phase(cfg, result=None) -> dict:
    """What the particle phase costs: the two-phase run (``result``, or run here) beside a gas-only run
    of the same config with ``cloud.enabled = false`` (same lattice, same steps: with adaptive steps the gas
    run replays the two-phase run's, so a ``result`` run without ``log_steps`` is run again with it).

    Returns wall and compile seconds, steps and microseconds per step (wall minus compile, over the
    steps) of both runs and their ratio. Opt-in (it costs a second run): ``diffsph run --cost``."""
    if not cfg["cloud"]["enabled"]:
        raise ValueError("cost_of_particle_phase: the config has no cloud (cloud.enabled = false)")
    adaptive = dt_mode(cfg) == "adaptive"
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
