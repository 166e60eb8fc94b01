"""Shock tubes and Riemann problems (``scene.kind = "tube" | "riemann"``): the gas lattice, the two
states, the optional particle cloud (:mod:`.cloud`) and the time grid.

The fixed time step (``numerics.dt_mode = "fixed"``, the default) is dt = cfl * min_region(h_region / v_sig_region), with
each region's spacing and signal speed taken from the exact Riemann solution (and, for tubes, the
reflected-shock state 5); the run measures its own Courant number every step and fails if it exceeds
``cfl_limit``. The adaptive step (``dt_mode = "adaptive"``) takes dt from the flow instead (:mod:`diffsph.core.integrator`).
"""
from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ..exact.riemann import star_state
from ..exact.shocktube import ideal_shock_tube
from . import lattice
from .cloud import init_cloud
from .setup import Setup, assemble, gas_model, gas_state, step_rule, steps_estimate, time_grid
from ..core.model import Model


def _states(cfg):
    L, R = cfg["left"], cfg["right"]
    return (L["rho"], L["u"], L["p"]), (R["rho"], R["u"], R["p"])


def signal_bound(cfg, dx_left: float, dx_right: float) -> tuple[float, float]:
    """(min over regions of h/v_sig) / eta, i.e. the spacing-per-speed that limits dt, and v_max."""
    gamma = cfg["gas"]["gamma"]
    left, right = _states(cfg)
    c = lambda rho, p: math.sqrt(gamma * p / rho)
    regions = [(dx_left, abs(left[1]) + c(left[0], left[2])), (dx_right, abs(right[1]) + c(right[0], right[2]))]
    st = star_state(left, right, gamma)
    if not st.vacuum:
        if st.rho_star_left > 0:
            regions.append((dx_left * left[0] / st.rho_star_left, abs(st.u_star) + c(st.rho_star_left, st.p_star)))
        if st.rho_star_right > 0:
            regions.append((dx_right * right[0] / st.rho_star_right, abs(st.u_star) + c(st.rho_star_right, st.p_star)))
    # a wall meets each side's gas as a mirror Riemann problem (gas running into a wall makes a shock)
    if cfg["domain"]["left"] == "wall" and left[1] < 0:
        w = star_state((left[0], -left[1], left[2]), left, gamma)
        regions.append((dx_left * left[0] / w.rho_star_right, c(w.rho_star_right, w.p_star)))
    if cfg["domain"]["right"] == "wall" and right[1] > 0:
        w = star_state(right, (right[0], -right[1], right[2]), gamma)
        regions.append((dx_right * right[0] / w.rho_star_left, c(w.rho_star_left, w.p_star)))
    if cfg["scene"]["kind"] == "tube" and left[2] > right[2]:
        s = ideal_shock_tube(left[2], left[0], right[2], right[0], gamma, cfg["gas"]["R"])
        regions.append((dx_right * right[0] / s.rho5, math.sqrt(gamma * s.p5 / s.rho5)))
        regions.append((dx_right * right[0] / s.rho2, s.W))
    # the reflected shock meeting the contact produces states beyond these: keep a margin of 1.5
    worst = min(dx / v for dx, v in regions) / 1.5
    return worst, max(v for _, v in regions)


def build_tube(cfg) -> Setup:
    d, n = cfg["domain"], cfg["numerics"]
    bc = d["left"]
    gamma = cfg["gas"]["gamma"]
    x, xf = lattice.cells(cfg)
    if bc == "periodic":
        xf[-1] = d["x_max"]
    gm = gas_model(cfg, x, bc)
    left, right = _states(cfg)
    isleft = x < d["x_membrane"]
    rho = np.where(isleft, left[0], right[0])
    vel = np.where(isleft, left[1], right[1])
    p = np.where(isleft, left[2], right[2])
    u = p / ((gamma - 1.0) * rho)
    dtype = jnp.float64 if n["dtype"] == "float64" else jnp.float32
    dxl = float(np.min(np.diff(x[isleft]))) if isleft.sum() > 1 else float(np.min(np.diff(x)))
    dxr = float(np.min(np.diff(x[~isleft]))) if (~isleft).sum() > 1 else float(np.min(np.diff(x)))
    worst, vmax = signal_bound(cfg, dxl, dxr)
    if n["vmax"] > 0:
        worst = min(dxl, dxr) / n["vmax"]
    # av: v_sig / h with h = eta * spacing; gsph: Lagrangian signal speed / spacing
    dt_max = n["cfl"] * worst * (n["eta"] if n["scheme"] == "av" else 1.0)
    dt, n_sub, n_rec, n_snap = time_grid(cfg, dt_max)
    model = Model(gas=gm, bc=bc, x_min=d["x_min"], x_max=d["x_max"], dt=dt, n_sub=n_sub, n_rec=n_rec,
                  n_snap=n_snap, cfl_limit=n["cfl_limit"], sensors=tuple(cfg["sensors"]["positions"]),
                  remat=n["checkpoint"], contact_index=int(np.sum(x < d["x_membrane"])) - 1,
                  parcel_records=cfg["run"]["parcel_records"], **step_rule(cfg))
    theta = np.ones_like(x)
    dust, params = None, None
    if cfg["cloud"]["enabled"]:
        dust, theta, model, params = init_cloud(cfg, x, rho, u, model, dtype)
    g = gas_state(x, xf, rho, vel, u, theta, gm, bc, d["x_min"], d["x_max"], dtype)
    return assemble(cfg, g, dust, params, model, contact_index=int(np.sum(isleft)) - 1, vmax_estimate=vmax,
                    steps_estimate=steps_estimate(cfg, dt_max, model))
