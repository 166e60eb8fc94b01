"""The gas scheme behind one interface: ``GasModel.scheme`` selects Riemann-solver SPH (``"gsph"``,
:mod:`.gsph`) or artificial-viscosity SPH (``"av"``, :mod:`.av`).

Everything the integrator and the two-phase exchange step need of the gas goes through these five
functions, so neither of them branches on the scheme:

- :func:`geometry`: padded positions, smoothing lengths, number density and stencil checks
  (gsph: cells from the tracked faces ``xf``: V_a = X_{a+1/2} - X_{a-1/2}, n_a = 1/V_a,
  h_a = eta V_a; pair forces act between index neighbours only, so there is no kernel truncation);
- :func:`half_state`: the predicted mid-point state (positions from the predicted faces for gsph);
- :func:`rates`: pair forces and what the energy update needs, at one state;
- :func:`heating`: the compatible heating m du/dt for a mid-point velocity ``vbar``;
- :func:`move`: the new positions (av: with ``vbar``; gsph: the faces with their Riemann velocity).
"""
from __future__ import annotations

import jax.numpy as jnp

from ..state import Gas, Memory
from . import av, gsph
from .av import GasGeom, primitives

__all__ = ["GasGeom", "primitives", "geometry", "half_state", "rates", "heating", "move", "PREDICTORS"]

#: how a gsph step predicts its mid-point pair states (``numerics.predictor``): with the last step's rates, or
#: MUSCL-Hancock (the face states moved dt/2 with their own slopes inside :func:`gsph.rates`)
PREDICTORS = ("lagged", "hancock")


def geometry(x, gm, bc, x_min, x_max, xf=None) -> GasGeom:
    """Padded positions, smoothing lengths, number density and stencil checks (module docstring)."""
    if gm.scheme == "gsph":
        G, N = gm.K + 1, x.shape[0]
        xcp, Vp, _ = gsph.centres_volumes(xf, G, bc, x_min, x_max)
        V = Vp[G : G + N]
        h = gm.eta * V
        return GasGeom(xcp, h, gm.eta * Vp, 1.0 / V, jnp.ones(N, bool), V > 0)
    return av.geometry(x, gm, bc, x_min, x_max)


def half_state(g: Gas, mem: Memory, model, half, coupling=False) -> Gas:
    """Predicted mid-point gas state (positions from faces for gsph), moved dt/2 with the last step's rates.
    With the Hancock predictor the pair rates start from ``g`` itself (their face states are moved inside
    gsph.rates); ``coupling=True`` asks for the predicted state all the same (the phases couple there)."""
    gm = model.gas
    if gm.scheme == "gsph" and gm.predictor == "hancock" and not coupling:
        return g  # the face states are moved to the mid-point inside gsph.rates
    if gm.scheme == "gsph":
        xf = g.xf + half * mem.vf
        xc, _, _ = gsph.centres_volumes(xf, gm.K + 1, model.bc, model.x_min, model.x_max)
        x = xc[gm.K + 1 : gm.K + 1 + g.x.shape[0]]
    else:
        xf, x = None, g.x + half * g.v
    return Gas(x, g.v + half * mem.ag, g.u + half * mem.dug, g.m, xf)


def rates(gh: Gas, theta, geom, model, probe=None, half=0.0, src=None):
    """Pair rates at the state ``gh`` with gas void fraction ``theta`` (``probe``: see gsph.rates; ``half``:
    dt/2, and ``src``: the last step's exchange sources (acceleration, du/dt), used by the Hancock
    predictor)."""
    gm = model.gas
    if gm.scheme == "gsph":
        return gsph.rates(gh.xf, gh.v, gh.u, gh.m, theta, gm, model.bc, model.x_min, model.x_max, gm.second_order,
                          probe, gm.limiter, half if gm.predictor == "hancock" else None, src)
    return av.rates(gh.x, gh.v, gh.u, gh.m, theta, geom, gm, model.bc, model.x_min, model.x_max)


def heating(r, vbar, gm, bc, x_min, x_max):
    """m du/dt from the pair forces (compatible with the momentum update), plus av's conduction."""
    if gm.scheme == "gsph":
        return gsph.work(r, vbar)
    return av.work(r.S, vbar, gm, bc, x_min, x_max) + r.Q


def move(g: Gas, r, vbar, model, dt):
    """New (x, xf): av particles move with vbar; gsph faces move with their Riemann velocity."""
    gm = model.gas
    if gm.scheme == "gsph":
        xf = g.xf + dt * r.vface
        xc, _, _ = gsph.centres_volumes(xf, gm.K + 1, model.bc, model.x_min, model.x_max)
        return xc[gm.K + 1 : gm.K + 1 + g.x.shape[0]], xf
    return g.x + dt * vbar, None
