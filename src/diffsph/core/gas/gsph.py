"""Riemann-solver SPH ("gsph") for the gas: Godunov SPH (Inutsuka 2002) on a nearest-neighbour
stencil with tracked cell faces and second-order (MUSCL) reconstruction of the pair states.

In GSPH the pair force is the interface pressure p*_ab of a Riemann problem between a and b,
weighted by kernel gradients. With a compact kernel whose support holds only the index neighbours
a-1 and a+1 (K = 1), the 1D weights reduce to one and each pair shares one face. Each particle
carries its right face X_{a+1/2} (``Gas.xf``), moved with the face's Riemann velocity, so the
particle volume is V_a = X_{a+1/2} - X_{a-1/2} and the position is the cell centre:

    m_a dv_a/dt = (theta p)*_{a-1/2} - (theta p)*_{a+1/2}
    dX_{a+1/2}/dt = v*_{a+1/2}
    m_a du_a/dt = sum_b F_ab (v*_ab - vbar_a)    (exactly conservative with the integrator)

Tracking faces matters: with faces at particle midpoints (Voronoi volumes of the positions), the
light particle at a strong contact slides through its cell and collapses onto its neighbour
(measured on ``strong``: ~110 steps), because the gap to an expanding heavy neighbour is split
half-half instead of by the flow.

Pair states: primitive (rho, v, p) reconstructed from the cell centre to the face with limited slopes
(``numerics.limiter``, :data:`LIMITERS`: van Leer 1979, the default; MC, monotonised central; minmod;
generalised minmod with theta = 1.5), first order where a reconstructed state would be unphysical.
With the Hancock predictor (``hancock`` = dt/2; ``numerics.predictor = "hancock"``) the rates are taken at
the step's start and each cell's face states are moved dt/2 along the Lagrangian primitive equations
with the cell's own slopes s_q (MUSCL-Hancock, e.g. Toro 2009 ch. 14, in the Lagrangian frame):

    rho_f -= dt/2 rho s_v,    v_f += dt/2 (-s_p / rho + a_src),    p_f += dt/2 (-gamma p s_v + (gamma-1) rho q_src)

where ``src`` = (a_src, q_src) are the last step's exchange acceleration [m/s^2] and heating [W/kg] of a
particle phase (zero without one). Stable to a measured Courant number past 1 (docs/design.md).
Interface solver: Dukowicz (1985) two-shock approximation, acoustic impedances corrected for shock
strength, Z = rho (c + Gamma max(0, -dv)), Gamma = (gamma+1)/2, iterated a fixed three times
(differentiable, no data-dependent loops):

    p* = (Z_R p_L + Z_L p_R + Z_L Z_R (v_L - v_R)) / (Z_L + Z_R)
    v* = (Z_L v_L + Z_R v_R + p_L - p_R) / (Z_L + Z_R)

p* is floored at zero (faces cannot pull: the vacuum limit of the two-rarefaction solution); volumes
and internal energies are checked every step, never clamped. Contacts are not diffused (no mass flux
between Lagrangian cells), so there is no pressure blip at the density ratio of 107 of the paper's
tubes, and no sonic-point problem (the Riemann problem is solved in the Lagrangian frame).
"""
from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax.numpy as jnp

from .. import boundary as bnd
from ..materialise import materialised


class GSPHRates(NamedTuple):
    F: jnp.ndarray  # (N,) net pair force [Pa]
    P: jnp.ndarray  # (N,) sum_b F_ab v*_ab [W/m^2]
    Q: jnp.ndarray  # (N,) zero (no artificial conduction)
    cfl_rate: jnp.ndarray  # (N,) Lagrangian signal speed / cell width [1/s]
    rho: jnp.ndarray
    p: jnp.ndarray
    c: jnp.ndarray
    divv: jnp.ndarray
    vface: jnp.ndarray  # (N,) Riemann velocity of each particle's right face


def faces_padded(xf, G, bc, x_min, x_max):
    """Faces of the padded lattice: (N + 2G + 1,) positions, face i bounds padded cells i-1 and i."""
    L = x_max - x_min
    N = xf.shape[0]
    if bc == "periodic":
        left = xf[N - 1 - G : N - 1] - L  # faces left of cell 0 (includes X_{-1/2} = xf[N-1] - L)
        inner = jnp.concatenate([left, xf[N - 1 :] - L, xf])
        right = xf[:G] + L
        return jnp.concatenate([inner, right])
    # wall: X_{-1/2} = x_min; mirror faces about each wall
    left = jnp.concatenate([2 * x_min - xf[:G][::-1], jnp.full((1,), x_min, xf.dtype)])
    inner = xf
    right = 2 * x_max - xf[N - 1 - G : N - 1][::-1]
    return jnp.concatenate([left, inner, right])


def centres_volumes(xf, G, bc, x_min, x_max):
    fp = faces_padded(xf, G, bc, x_min, x_max)
    return 0.5 * (fp[1:] + fp[:-1]), fp[1:] - fp[:-1], fp


def _vanleer(dl, dr):
    prod = dl * dr
    ok = prod > 0
    return jnp.where(ok, 2.0 * prod / jnp.where(ok, dl + dr, 1.0), 0.0)


def _gminmod(theta, dl, dr):
    """Generalised minmod: minmod(theta dl, (dl + dr)/2, theta dr); theta = 2 is MC (monotonised central)."""
    ok = dl * dr > 0
    s = jnp.minimum(jnp.minimum(theta * jnp.abs(dl), theta * jnp.abs(dr)), 0.5 * jnp.abs(dl + dr))
    return jnp.where(ok, jnp.sign(dl) * s, 0.0)


def _minmod(dl, dr):
    ok = dl * dr > 0
    return jnp.where(ok, jnp.sign(dl) * jnp.minimum(jnp.abs(dl), jnp.abs(dr)), 0.0)


LIMITERS = {"vanleer": _vanleer, "mc": partial(_gminmod, 2.0), "minmod": _minmod, "gminmod15": partial(_gminmod, 1.5)}


def interface_solver(rL, vL, pL, cL, rR, vR, pR, cR, gamma, iters=3):
    G = 0.5 * (gamma + 1.0)
    ZL, ZR = rL * cL, rR * cR
    for _ in range(iters):
        vs = (ZL * vL + ZR * vR + pL - pR) / (ZL + ZR)
        ZL = rL * (cL + G * jnp.maximum(vL - vs, 0.0))
        ZR = rR * (cR + G * jnp.maximum(vs - vR, 0.0))
    ps = (ZR * pL + ZL * pR + ZL * ZR * (vL - vR)) / (ZL + ZR)
    vs = (ZL * vL + ZR * vR + pL - pR) / (ZL + ZR)
    return jnp.maximum(ps, 0.0), vs, jnp.maximum(ZL / rL, ZR / rR)


def rates(xf, v, u, m, theta, gm, bc, x_min, x_max, second_order=True, probe=None, limiter="vanleer",
          hancock=None, src=None) -> GSPHRates:
    """Pair forces, work and face velocities (module docstring). ``probe``: a traced scalar that is the
    same for every member of a ``vmap`` batch over parameters (the integrator passes the time t); it
    keeps :func:`diffsph.core.materialise.materialised`'s predicate unbatched there (default: the left pair
    densities)."""
    G, N = gm.K + 1, v.shape[0]
    gamma = gm.gamma
    xc, Vp, fp = centres_volumes(xf, G, bc, x_min, x_max)  # padded centres/volumes (N+2G,)
    P = lambda q, kind="s": bnd.pad(q, G, bc, kind, x_min, x_max)
    mp, up, vp, thp = P(m), P(u), P(v, "v"), P(theta)
    sap = sup = None
    if src is not None:  # Hancock with a particle phase: the exchange's own rates move the face states too
        sap, sup = P(src[0], "v"), P(src[1])
    rp = mp / (Vp * thp)
    pp = (gamma - 1.0) * rp * up
    i0, i1 = G - 1, G + N

    def states(a):
        """MUSCL pair states at the N + 1 faces (between padded cells i, i+1, i = G-1 .. G+N-1; face
        i+1 in fp): (rho, v, p, c) left and right."""
        rp, vp, pp, xc, fp, hh, sap, sup = a
        d = xc[1:] - xc[:-1]

        def slopes(q):
            dq = (q[1:] - q[:-1]) / d
            s = LIMITERS[limiter](dq[:-1], dq[1:])
            z = jnp.zeros(1, q.dtype)
            return jnp.concatenate([z, s, z])

        if second_order:
            sr, sv, sp = slopes(rp), slopes(vp), slopes(pp)
        else:
            sr = sv = sp = jnp.zeros_like(rp)
        X = fp[i0 + 1 : i1 + 1]
        hL = X - xc[i0:i1]
        hR = xc[i0 + 1 : i1 + 1] - X
        r0L, r0R = rp[i0:i1], rp[i0 + 1 : i1 + 1]
        p0L, p0R = pp[i0:i1], pp[i0 + 1 : i1 + 1]
        rL, rR = r0L + sr[i0:i1] * hL, r0R - sr[i0 + 1 : i1 + 1] * hR
        pL, pR = p0L + sp[i0:i1] * hL, p0R - sp[i0 + 1 : i1 + 1] * hR
        vL, vR = vp[i0:i1] + sv[i0:i1] * hL, vp[i0 + 1 : i1 + 1] - sv[i0 + 1 : i1 + 1] * hR
        if hancock is not None:
            # MUSCL-Hancock: each cell's face states moved dt/2 along the Lagrangian primitive equations
            # with the cell's own slopes: Drho/Dt = -rho dv/dx, Dv/Dt = -(1/rho) dp/dx, Dp/Dt = -gamma p dv/dx
            dr = -hh * rp * sv
            dv = -hh * sp / rp
            dpp = -hh * gamma * pp * sv
            if sap is not None:
                dv = dv + hh * sap
                dpp = dpp + hh * (gamma - 1.0) * rp * sup
            rL, rR = rL + dr[i0:i1], rR + dr[i0 + 1 : i1 + 1]
            vL, vR = vL + dv[i0:i1], vR + dv[i0 + 1 : i1 + 1]
            pL, pR = pL + dpp[i0:i1], pR + dpp[i0 + 1 : i1 + 1]
        okr = (rL > 0) & (rR > 0) & (pL > 0) & (pR > 0)
        rL, rR = jnp.where(okr, rL, r0L), jnp.where(okr, rR, r0R)
        pL, pR = jnp.where(okr, pL, p0L), jnp.where(okr, pR, p0R)
        if hancock is not None:
            vL, vR = jnp.where(okr, vL, vp[i0:i1]), jnp.where(okr, vR, vp[i0 + 1 : i1 + 1])
        cL = jnp.sqrt(gamma * jnp.abs(pL / rL))
        cR = jnp.sqrt(gamma * jnp.abs(pR / rR))
        return rL, vL, pL, cL, rR, vR, pR, cR

    # two boundaries (diffsph.core.materialise): the pair states feed the solver's eight operands, and the
    # solver (one long element-wise chain) has five consumers (force, work, face velocity, divergence,
    # signal speed). Without them XLA:CPU computed the solver 4 times per step in the primal and 8
    # times (in ~6x larger bodies) in the JVP, and the slopes once per pair state; with one boundary
    # around both, the duplication moved inside it (one JVP of the coupled exp6 residual at dx = 8 mm,
    # single calls: 5.6 s with one boundary around both, 4.6 s with the solver's alone, 3.8 s with two)
    probe = rp[G] if probe is None else probe
    hh = jnp.zeros((), rp.dtype) if hancock is None else jnp.asarray(hancock, rp.dtype)
    pair = materialised(states, (rp, vp, pp, xc, fp, hh, sap, sup), probe)
    ps, vs, zs = materialised(lambda a: interface_solver(*a, gamma), pair, probe)
    th = 0.5 * (thp[i0:i1] + thp[i0 + 1 : i1 + 1])
    f = th * ps
    F = f[:-1] - f[1:]
    Pw = f[:-1] * vs[:-1] - f[1:] * vs[1:]
    V = Vp[G : G + N]
    rho, p = rp[G : G + N], pp[G : G + N]
    c = jnp.sqrt(gamma * (gamma - 1.0) * jnp.abs(u))
    cfl_rate = jnp.maximum(jnp.maximum(zs[:-1], zs[1:]), c) / V
    divv = (vs[1:] - vs[:-1]) / V
    return GSPHRates(F, Pw, jnp.zeros_like(u), cfl_rate, rho, p, c, divv, vs[1:])


def work(r: GSPHRates, vbar):
    """m du/dt = sum_b F_ab (v*_ab - vbar_a) = P_a - F_a vbar_a."""
    return r.P - r.F * vbar
