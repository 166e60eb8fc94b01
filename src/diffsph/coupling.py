"""Gas-particle coupling: windows, interpolation, and the exchange step (drag, heat, radiation,
collisions, burning and mass exchange), exactly conservative by construction.

Cross-phase neighbours. Gas particles stay sorted along x, so each cloud particle j gets a window
of ``W`` consecutive gas particles starting at ``searchsorted(x_g, x_j) - W/2`` (clipped to the
tube; periodic: wrapped, indices modulo N and positions shifted by the period). A window is too narrow when a gas particle just outside it still lies inside the kernel
support; that is flagged (error bit 32), never silently truncated.

Weights. omega_jb = V_b W(x_j - x_b, h_b) / sum_b' V_b' W(x_j - x_b', h_b') (a partition of unity
over the window). Gas properties at a particle are omega-weighted (Shepard) interpolations, and
everything a particle exchanges with "the gas" is handed to the window's gas particles with the
same weights, so each exchange is a pair exchange applied with opposite signs:

    momentum:  particle j gets +I_j, gas b gets -omega_jb I_j
    heat:      particle j gets +Q_j, gas b gets -omega_jb Q_j
    mass:      particle j loses dm_j, gas b gains omega_jb dm_j with its momentum and energy

Kinetic energy dissipated by drag, -sum_jb I_jb (vbar_j - vbar_b), goes to the gas internal energy
(``drag_heating = "gas"``) or half to each phase (``"split"``), so total energy is conserved to
round-off (with no heat release). Mass exchange is an exact merge (mass, momentum, total energy).

Stiff coupling. Drag and convective heat use the analytic solution of the two-body relaxation over
the step (the kind of exponential update Phantom uses for dust, Price & Laibe 2015 style):

    d(dv)/dt = -lam dv + f,  lam = r_s (1 + eps),  eps = rho^_d / rho^_g
    int_0^dt dv = dt dv0 E(lam dt) + dt^2 f G(lam dt),  E(x) = (1 - e^-x)/x,  G(x) = (1 - E(x))/x
    I_j = m_j r_s int dv

with f the difference of the non-drag accelerations (gas pressure force, collisions); stable for any
r_s dt, exact for a constant-coefficient linear drag.

Void fractions. theta_d at gas particle b: sum_j (m_j / rho_mat) W(x_b - x_j, h_b) (scattered
from the windows); at cloud particle j: rho^_d,j / rho_mat with rho^_d,j = sum_i m_i W(x_j - x_i, h_j)
over the cloud stencil (mirror ghosts at walls; h_j = eta_d (x_{j+1} - x_{j-1}) / 2, at a free cloud edge
eta_d (x_2 - x_0) / 2). The gas sees theta_g = 1 - theta_d (eq. 1).
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import boundary as bnd
from . import gas as gasmod
from .kernels import get_kernel
from .materialise import materialised
from .physics import drag as dragmod
from .physics import heat as heatmod
from .physics import radiation as radmod
from .physics import transport
from .physics.collision import CollisionParams, collision_pressure
from .physics.transport import safe_div
from .state import Dust, Gas, Memory


class CloudGeom(NamedTuple):
    idx: jnp.ndarray  # (M, W) gas indices of each window
    w: jnp.ndarray  # (M, W) omega weights (rows sum to 1 where the row has support)
    theta_d_gas: jnp.ndarray  # (N,) particle volume fraction at gas particles
    theta_d: jnp.ndarray  # (M,) particle volume fraction at cloud particles
    rho_hat_d: jnp.ndarray  # (M,) cloud bulk density [kg/m^3]
    h_d: jnp.ndarray  # (M,) cloud smoothing lengths
    window_ok: jnp.ndarray  # (M,) bool
    stencil_ok: jnp.ndarray  # (M,) bool (cloud-cloud stencil)


def _E(x):
    """(1 - e^-x)/x, 1 at x = 0 (safe for gradients)."""
    small = x < 1e-6
    xs = jnp.where(small, 1.0, x)
    return jnp.where(small, 1.0 - 0.5 * x, -jnp.expm1(-xs) / xs)


def _G(x):
    """(1 - E(x))/x, 1/2 at x = 0."""
    small = x < 1e-4
    xs = jnp.where(small, 1.0, x)
    return jnp.where(small, 0.5 - x / 6.0, (1.0 - _E(xs)) / xs)


def _cloud_self(d: Dust, dm, model):
    """Cloud-cloud number density and smoothing lengths on the index stencil (mirror ghosts)."""
    K, G, M = dm.K_d, dm.K_d + 1, d.x.shape[0]
    ker = get_kernel(model.gas.kernel)
    pad = lambda q, kind="s": bnd.pad(q, G, model.bc, kind, model.x_min, model.x_max)
    xp = pad(d.x, "x")
    gap_l, gap_r = d.x - bnd.shift(xp, -1, G, M), bnd.shift(xp, 1, G, M) - d.x
    # the ends of the cloud: a ghost (mirror about a wall, periodic image) farther than the next two
    # parcels means a free edge, not a wall the cloud touches; the end parcel then takes its inner
    # neighbour's far gap for the missing one, h = eta (x_2 - x_0) / 2 (else the end parcel of a cloud
    # 5.7 m from the left wall gets h ~ 7 m and a density 1000 times too low)
    first, last = jnp.arange(M) == 0, jnp.arange(M) == M - 1
    g2r = bnd.shift(xp, 2, G, M) - bnd.shift(xp, 1, G, M)  # x_{j+2} - x_{j+1}
    g2l = bnd.shift(xp, -1, G, M) - bnd.shift(xp, -2, G, M)  # x_{j-1} - x_{j-2}
    free_l = first & (gap_l > gap_r + g2r)
    free_r = last & (gap_r > gap_l + g2l)
    gap_l, gap_r = jnp.where(free_l, g2r, gap_l), jnp.where(free_r, g2l, gap_r)
    h = dm.eta_d * 0.5 * (gap_l + gap_r)
    hp = pad(h)
    mp = pad(d.m)
    rho_hat = d.m * ker.w(0.0, h)
    for k in bnd.offsets(K):
        rho_hat = rho_hat + bnd.shift(mp, k, G, M) * ker.w(d.x - bnd.shift(xp, k, G, M), h)
    far_r = bnd.shift(xp, K + 1, G, M) - d.x
    far_l = d.x - bnd.shift(xp, -K - 1, G, M)
    ok = (far_r >= ker.support * jnp.maximum(h, bnd.shift(hp, K + 1, G, M))) & (
        far_l >= ker.support * jnp.maximum(h, bnd.shift(hp, -K - 1, G, M)))
    return rho_hat, h, ok, xp, hp


def cloud_geometry(g: Gas, d: Dust, geom, model, probe=None) -> CloudGeom:
    """Cross-phase windows, interpolation weights and volume fractions (:class:`CloudGeom`).

    ``probe`` (the integrator passes the time t): compute it behind a
    :func:`~diffsph.materialise.materialised` boundary. The window weights ``w`` (M, W) and the
    kernel values behind ``theta_d_gas`` feed eight gathers of gas fields at the parcels and the
    exchange's scatters back to the gas; without the boundary XLA:CPU re-evaluated the kernel on the
    windows inside each of them (in the JVP of a coupled step ~10 copies, a quarter of the step's
    fused instructions).
    """
    return materialised(lambda a: _cloud_geometry(*a, model), (g, d, geom), probe)


def _cloud_geometry(g: Gas, d: Dust, geom, model) -> CloudGeom:
    dm = model.dust
    N, W = g.x.shape[0], dm.window
    ker = get_kernel(model.gas.kernel)
    if model.bc == "periodic":
        # windows wrap around the period: indices modulo N, image positions shifted by L
        L = model.x_max - model.x_min
        raw = (jnp.searchsorted(g.x, d.x) - W // 2)[:, None] + jnp.arange(-1, W + 1)[None, :]
        img = jnp.mod(raw, N)
        ximg = g.x[img] + L * jnp.floor_divide(raw, N).astype(g.x.dtype)
        idx, xb, hb = img[:, 1:-1], ximg[:, 1:-1], geom.h[img[:, 1:-1]]
        out_l = jnp.abs(d.x - ximg[:, 0]) >= ker.support * geom.h[img[:, 0]]
        out_r = jnp.abs(ximg[:, -1] - d.x) >= ker.support * geom.h[img[:, -1]]
    else:
        s = jnp.clip(jnp.searchsorted(g.x, d.x) - W // 2, 0, N - W)
        idx = s[:, None] + jnp.arange(W)[None, :]
        xb, hb = g.x[idx], geom.h[idx]
        # window check: neighbours just outside must be outside their support
        lo, hi = s - 1, s + W
        out_l = jnp.where(lo >= 0, jnp.abs(d.x - g.x[jnp.maximum(lo, 0)]) >= ker.support * geom.h[jnp.maximum(lo, 0)], True)
        out_r = jnp.where(hi < N, jnp.abs(g.x[jnp.minimum(hi, N - 1)] - d.x) >= ker.support * geom.h[jnp.minimum(hi, N - 1)], True)
    Vb = 1.0 / geom.n[idx]
    kw = ker.w(d.x[:, None] - xb, hb)  # (M, W); W is even in x, so one evaluation serves both uses
    k = Vb * kw
    norm = jnp.sum(k, axis=1, keepdims=True)
    w = jnp.where(norm > 0, k / jnp.where(norm > 0, norm, 1.0), 0.0)
    vol = d.m / dm.rho_mat
    theta_gas = jnp.zeros_like(g.x).at[idx].add(vol[:, None] * kw)
    rho_hat_d, h_d, ok_d, _, _ = _cloud_self(d, dm, model)
    return CloudGeom(idx, w, theta_gas, rho_hat_d / dm.rho_mat, rho_hat_d, h_d, out_l & out_r, ok_d)


class GasAt(NamedTuple):
    """Gas state interpolated at the cloud particles."""

    rho: jnp.ndarray  # material density
    rho_hat: jnp.ndarray  # bulk density theta_g rho
    v: jnp.ndarray
    T: jnp.ndarray
    p: jnp.ndarray
    theta: jnp.ndarray


def gas_at(cg: CloudGeom, rho, v, u, p, theta, model) -> GasAt:
    it = lambda q: jnp.sum(cg.w * q[cg.idx], axis=1)
    rho_j, th = it(rho), it(theta)
    return GasAt(rho_j, rho_j * th, it(v), it(u) / model.gas.cv, it(p), th)


def diameter(d: Dust, model):
    from .burn.rates import particle_diameter

    return particle_diameter(d.m, d.m0, model.dust.d0)


def relaxation_rates(d: Dust, ga: GasAt, cg: CloudGeom, model):
    """Drag rate r_s [1/s], convective heat rate r_T [1/s], Reynolds number and diameter."""
    dm = model.dust
    dia = diameter(d, model)
    mu = transport.viscosity(ga.T, dm.viscosity)
    Re = transport.reynolds(ga.rho, ga.theta, dia, jnp.abs(ga.v - d.v), mu)
    if dm.drag == "off":
        r_s = jnp.zeros_like(d.x)
    else:
        r_s = dragmod.drag_rate(dm.drag, Re, mu, dia, dm.rho_mat, cg.rho_hat_d, dragmod.DragParams(K=dm.drag_constant))
    if dm.heat == "off":
        r_T = jnp.zeros_like(d.x)
    else:
        cp = model.gas.gamma * model.gas.cv
        k = transport.k_from_prandtl(ga.T, mu, cp=cp, Pr=dm.prandtl)
        Nu = heatmod.nusselt(Re, dm.prandtl, dm.heat) if dm.heat != "constant" else None
        r_T = heatmod.thermal_rate(dm.heat, dia, dm.rho_mat, dm.c_d, k, Nu, cg.rho_hat_d)
    return r_s, r_T, Re, dia


def collision_forces(d: Dust, cg: CloudGeom, model):
    """Eq. (8) in volume form: F_ij = -(A_i dW(h_i) + A_k dW(h_k)), A = theta P_c V^2 (pairwise
    antisymmetric); returns (F (M,), shares (2K, M)) for the compatible heating of the cloud."""
    dm = model.dust
    K, G, M = dm.K_d, dm.K_d + 1, d.x.shape[0]
    ker = get_kernel(model.gas.kernel)
    pad = lambda q, kind="s": bnd.pad(q, G, model.bc, kind, model.x_min, model.x_max)
    params = CollisionParams(P_s=dm.collision_ps, a_c=dm.collision_a)
    Pc = collision_pressure(cg.theta_d, dm.collision_law, dm.rho_mat, params)
    V = safe_div(d.m, cg.rho_hat_d)  # 0 for a burnt-out parcel
    A = cg.theta_d * Pc * V * V
    xp, hp, Ap = pad(d.x, "x"), pad(cg.h_d), pad(A)
    F = jnp.zeros_like(d.x)
    shares = []
    for k in bnd.offsets(K):
        dx = d.x - bnd.shift(xp, k, G, M)
        Sa = -A * ker.dw(dx, cg.h_d)
        F = F + Sa - bnd.shift(Ap, k, G, M) * ker.dw(dx, bnd.shift(hp, k, G, M))
        shares.append(Sa)
    return F, jnp.stack(shares)


def _collision_heat(S, vbar, model):
    dm = model.dust
    K, G, M = dm.K_d, dm.K_d + 1, vbar.shape[0]
    vp = bnd.pad(vbar, G, model.bc, "v", model.x_min, model.x_max)
    out = jnp.zeros_like(vbar)
    for i, k in enumerate(bnd.offsets(K)):
        out = out - S[i] * (vbar - bnd.shift(vp, k, G, M))
    return out


def burn_rate(d: Dust, ga: GasAt, cg: CloudGeom, Re, params, model):
    """(specific burn rate k_j [1/s], updated ignition progress g) at the given state."""
    from .burn.ignition import update_latch
    from .burn.rates import specific_burn_rate

    bs = model.burn
    g_new = update_latch(d.g, d.T, params.T_ign, bs.width, bs.latch, bs.smooth)
    k = specific_burn_rate(d.m, d.m0, model.dust.d0, model.dust.rho_mat, d.T, ga.T, Re, cg.theta_d, g_new, params, bs)
    return k, g_new


def _parcel_exchange(gh: Gas, dh: Dust, d: Dust, g: Gas, cg: CloudGeom, rho, p, F, params, model):
    """The per-parcel part of :func:`exchange_step`: ``(Idot, Qdot, a_d, Sc, burn)``.

    Idot [kg m/s^2] and Qdot [W] are the momentum and heat each parcel receives over the step (as
    rates: the analytic relaxation over dt, eqs. in the module docstring), a_d the non-drag parcel
    acceleration (collisions), Sc the collision work shares (or None) and burn ``(k, g_new)`` (or None).
    """
    dm, gm, dt = model.dust, model.gas, model.dt
    ga = gas_at(cg, rho, gh.v, gh.u, p, 1.0 - cg.theta_d_gas, model)
    r_s, r_T, Re, dia = relaxation_rates(dh, ga, cg, model)
    eps = cg.rho_hat_d / ga.rho_hat
    # non-drag accelerations: gas pair forces (interpolated) and collisions
    a_gas = F / g.m
    Sc = None
    if dm.collision:
        Fc, Sc = collision_forces(dh, cg, model)
        a_d = safe_div(Fc, d.m)
    else:
        a_d = jnp.zeros_like(d.x)
    it = lambda q: jnp.sum(cg.w * q[cg.idx], axis=1)
    dv0 = it(g.v) - d.v
    f = it(a_gas) - a_d
    lam = r_s * (1.0 + eps)
    # rates (per unit time) so that dt = 0 (the first predictor evaluation) stays finite
    Idot = d.m * r_s * (dv0 * _E(lam * dt) + dt * f * _G(lam * dt))
    # heat: convection and radiation, both as one analytic relaxation. Radiation is exactly linear in
    # the temperature difference, eps sig (Tg^4 - Td^4) = eps sig (Tg + Td)(Tg^2 + Td^2)(Tg - Td), so
    # its rate r_R = 6 eps sig (Tg + Td)(Tg^2 + Td^2)/(rho_m c_d d) joins r_T; an explicit update would
    # be unstable for the tiny diameters of nearly burnt-out parcels (r_R ~ 1/d).
    cv = gm.cv
    r_H = r_T
    if dm.radiation:
        Tg_, Td_ = ga.T, dh.T
        r_R = safe_div(6.0 * dm.emissivity * radmod.STEFAN_BOLTZMANN * (Tg_ + Td_) * (Tg_ * Tg_ + Td_ * Td_),
                       dm.rho_mat * dm.c_d * dia)
        r_H = r_T + r_R
    lamT = r_H * (1.0 + eps * dm.c_d / cv)
    dT0 = it(g.u) / cv - d.T
    Qdot = d.m * dm.c_d * r_H * dT0 * _E(lamT * dt)
    burn = burn_rate(dh, ga, cg, Re, params, model) if model.burn is not None else None
    return Idot, Qdot, a_d, Sc, burn


def exchange_step(state, gh: Gas, dh: Dust, geom, cg: CloudGeom, r, v_new_gas, params, model):
    """The two-phase part of :func:`diffsph.integrator.step` (see the module docstring)."""
    dm, gm, dt = model.dust, model.gas, model.dt
    g, d = state.gas, state.dust
    bc, x0, x1 = model.bc, model.x_min, model.x_max
    # everything on the parcels (interpolated gas state, relaxation and burn rates, the momentum and
    # heat each parcel exchanges) is one long chain whose outputs feed the scatters back to the gas and
    # the parcel updates: computed once, behind a fusion boundary (diffsph.materialise; in the JVP of a
    # coupled step XLA:CPU otherwise re-derived it inside several consumers)
    Idot, Qdot, a_d, Sc, burn = materialised(
        lambda a: _parcel_exchange(*a, model), (gh, dh, d, g, cg, r.rho, r.p, r.F, params), state.t)
    scatter = lambda q: jnp.zeros_like(g.x).at[cg.idx].add(cg.w * q[:, None])
    # velocities
    ag = r.F / g.m - scatter(Idot) / g.m
    ad = a_d + safe_div(Idot, d.m)  # burnt-out parcels (m = 0) keep their velocity
    vg_new = g.v + dt * ag
    vd_new = d.v + dt * ad
    vbar_g, vbar_d = 0.5 * (g.v + vg_new), 0.5 * (d.v + vd_new)
    # energy rates: gas pair work, drag dissipation of each pair, heat exchange
    heat_g = gasmod.heating(r, vbar_g, gm, bc, x0, x1)
    diss = -cg.w * Idot[:, None] * (vbar_d[:, None] - vbar_g[cg.idx])  # (M, W) >= 0 for opposing drag
    if dm.drag_heating == "gas":
        heat_g = heat_g + jnp.zeros_like(g.x).at[cg.idx].add(diss)
        heat_d = jnp.zeros_like(d.x)
    else:
        heat_g = heat_g + jnp.zeros_like(g.x).at[cg.idx].add(0.5 * diss)
        heat_d = 0.5 * jnp.sum(diss, axis=1)
    heat_g = heat_g - scatter(Qdot)
    heat_d = heat_d + Qdot
    if dm.collision:
        heat_d = heat_d + _collision_heat(Sc, vbar_d, model)
    new_mem_rates = (ag, heat_g / g.m, ad, safe_div(heat_d, d.m * dm.c_d))
    heat_g, heat_d = dt * heat_g, dt * heat_d
    u_new = g.u + heat_g / g.m
    T_new = d.T + safe_div(heat_d, d.m * dm.c_d)  # m = 0: temperature frozen
    from .integrator import gas_move

    xg_new, xf_new = gas_move(g, r, vbar_g, model, dt)
    xd_new = d.x + dt * vbar_d
    if dm.packing:
        # operator split after the explicit step: inelastic contacts conserve momentum and turn the
        # kinetic energy they remove into the parcels' heat (physics.packing)
        from .physics.packing import pack

        walls = (x0, x1) if bc == "wall" else (None, None)
        vd_c, q_c, xd_new, pack_ok = pack(d.x, d.v, vd_new, d.m, dm.rho_mat, dm.packing_fraction, dt, *walls)
        T_new = T_new + safe_div(q_c, d.m * dm.c_d)
        # the predictor memory sees the constrained rates (dt = 0, the start-up evaluation: no change)
        if dt > 0:
            new_mem_rates = new_mem_rates[:2] + (ad + (vd_c - vd_new) / dt, new_mem_rates[3])
        vd_new = vd_c
    # elastic reflection of cloud particles at walls; periodic: wrap into [x_min, x_max)
    if bc == "periodic":
        xd_new = x0 + jnp.mod(xd_new - x0, x1 - x0)
    if bc == "wall":
        over, under = xd_new > x1, xd_new < x0
        xd_new = jnp.where(over, 2 * x1 - xd_new, jnp.where(under, 2 * x0 - xd_new, xd_new))
        vd_new = jnp.where(over | under, -vd_new, vd_new)
    m_g, m_d, g_new = g.m, d.m, d.g
    if model.burn is not None:
        k, g_new = burn
        dmass = d.m * -jnp.expm1(-k * dt)  # in [0, m]: no negative mass
        M_b = scatter(dmass)
        P_b = scatter(dmass * vd_new)
        E_b = scatter(dmass * (dm.c_d * T_new + 0.5 * vd_new**2 + dm.heat_release))
        m_g = g.m + M_b
        v_merge = (g.m * vg_new + P_b) / m_g
        u_new = (g.m * (u_new + 0.5 * vg_new**2) + E_b) / m_g - 0.5 * v_merge**2
        vg_new = v_merge
        m_d = d.m - dmass
    new_gas = Gas(xg_new, vg_new, u_new, m_g, xf_new)
    # pressureless parcels may cross (e.g. after a wall reflection): keep the cloud sorted along x
    # for its index stencil, carrying identities (pid) and predictor memory along
    perm = jnp.argsort(xd_new, stable=True)
    new_dust = jax.tree.map(lambda a: a[perm], Dust(xd_new, vd_new, T_new, m_d, d.m0, g_new, d.pid))
    vf = r.vface if gm.scheme == "gsph" else None
    ag_, dug_, ad_, dTd_ = new_mem_rates
    new_mem = Memory(ag_, dug_, ad_[perm], dTd_[perm], vf)
    fin = jnp.isfinite(xd_new) & jnp.isfinite(vd_new) & jnp.isfinite(T_new) & jnp.isfinite(m_d)
    code = jnp.where(jnp.all(fin), 0, 1)
    # burnt-out parcels (m = 0) exchange nothing: their windows and stencils need not cover the kernel
    out = d.m <= 0
    code = code | jnp.where(jnp.all(cg.window_ok | out), 0, 32)
    code = code | jnp.where(jnp.all(cg.stencil_ok | out) | (not dm.collision), 0, 4)
    code = code | jnp.where(jnp.all((m_d >= 0) & (T_new > 0)), 0, 64)
    if dm.packing:
        code = code | jnp.where(pack_ok, 0, 256)
    return new_gas, new_dust, new_mem, code.astype(jnp.int32)


# ---------------------------------------------------------------------------
# diagnostics and set-up
# ---------------------------------------------------------------------------
def dust_diagnostics(state, f, geom, cg, params, model):
    """Record entries of a two-phase run (see diagnostics.py)."""
    d = state.dust
    ga = gas_at(cg, f["rho"], state.gas.v, state.gas.u, f["p"], f["theta"], model)
    out = dict(
        max_Td=jnp.max(d.T),
        max_dv=jnp.max(jnp.abs(ga.v - d.v)),
        max_dT=jnp.max(jnp.abs(ga.T - d.T)),
        dust_mass=jnp.sum(d.m),
        burning_fraction=jnp.sum(d.m * d.g) / jnp.sum(d.m0),
    )
    if model.burn is not None:
        _, _, Re, _ = relaxation_rates(d, ga, cg, model)
        k, g_new = burn_rate(d, ga, cg, Re, params, model)
        rate = k * d.m
        # radiation-weighted intensity: burn rate weighted by (T_d / 1000 K)^4 (grey-body emission)
        out.update(burn_rate=jnp.sum(rate), burn_rate_rad=jnp.sum(rate * (d.T / 1000.0) ** 4))
    return out


def auto_window(x_gas: np.ndarray, eta: float, support: float, x0: float, x1: float) -> int:
    """Window width from the gas lattice under the cloud: the kernel reach (support * eta spacing)
    on both sides, doubled for the compression of a reflected shock (density x ~7)."""
    dx = np.diff(x_gas)
    sel = (x_gas[:-1] >= x0 - 0.05) & (x_gas[:-1] <= x1 + 0.05)
    spacing = dx[sel] if sel.any() else dx
    reach = support * eta * np.max(spacing) / np.min(spacing)
    return int(2 * np.ceil(reach) + 2) * 2


def init_cloud(cfg, x_gas, rho_gas, u_gas, model, dtype):
    """Place the cloud: M particles at cell centres of [x0, x1], m_j = theta_d rho_mat dx, at rest
    at the local gas temperature (or cloud.T0). Returns (dust, theta_g at the gas, model, params)."""
    import dataclasses

    from .burn.presets import preset
    from .burn.rates import BurnParams, BurnSettings
    from .state import Dust as DustState

    c, cp, n, b = cfg["cloud"], cfg["coupling"], cfg["numerics"], cfg["burn"]
    M = n["cloud_particles"]
    dx = (c["x1"] - c["x0"]) / M
    xd = c["x0"] + (np.arange(M) + 0.5) * dx
    md = np.full(M, c["theta_d"] * c["rho_material"] * dx)
    T_gas = np.interp(xd, x_gas, u_gas) / model.gas.cv
    Td = np.full(M, c["T0"]) if c["T0"] > 0 else T_gas
    ker = get_kernel(n["kernel"])
    W = n["window"] or auto_window(x_gas, model.gas.eta, ker.support, c["x0"], c["x1"])
    W = min(W, len(x_gas))
    dmod = dust_model(cfg, W)
    burn = None
    params = None
    if b["model"] != "none":
        names = {"kv": "diff_kv", "oh": "diff_oh", "kin": "kin", "tot": "tot"}
        burn = BurnSettings(model=names[b["model"]], theta_factor=b["theta_factor"], shrink=b["kv_diameter"] == "current",
                            oh_temperature=b["oh_temperature"], T_fixed=b["oh_T_fixed"], phi=b["phi"], latch=b["latch"],
                            smooth=b["ignition"] == "smooth", width=b["width"] if b["ignition"] == "smooth" else 0.0)
        if b["preset"]:
            params = preset(b["preset"])
        else:
            params = BurnParams(K=b["K"], c2=b["c2"], Ea2=b["Ea2"], T_ign=b["T_ign"], Ea1=b["Ea1"], Z_hyb=b["Z_hyb"])
        params = jax.tree.map(lambda a: jnp.asarray(a, dtype), params)
    model = dataclasses.replace(model, dust=dmod, burn=burn)
    cast = lambda a: jnp.asarray(a, dtype)
    dust = DustState(cast(xd), cast(np.full(M, c["u0"])), cast(Td), cast(md), cast(md), cast(np.zeros(M)),
                     jnp.arange(M, dtype=jnp.int32))
    # initial void fraction at the gas particles from the same kernel the run uses
    vol = md / c["rho_material"]
    V = np.concatenate([[x_gas[1] - x_gas[0]], 0.5 * (x_gas[2:] - x_gas[:-2]), [x_gas[-1] - x_gas[-2]]])
    h = model.gas.eta * V
    theta_d = np.zeros_like(x_gas)
    for j in range(M):
        sel = np.abs(x_gas - xd[j]) < ker.support * h
        theta_d[sel] += vol[j] * np.asarray(ker.w(x_gas[sel] - xd[j], h[sel]))
    if np.any(theta_d >= 1):
        from .errors import ConfigError

        raise ConfigError("cloud.theta_d is so large that the gas void fraction reaches zero")
    return dust, 1.0 - theta_d, model, params


def dust_model(cfg, window):
    from .model import DustModel

    c, cp, n, b = cfg["cloud"], cfg["coupling"], cfg["numerics"], cfg["burn"]
    return DustModel(
        d0=c["diameter"], rho_mat=c["rho_material"], c_d=c["c_d"], window=window, K_d=n["cloud_stencil"],
        eta_d=n["cloud_eta"], drag=cp["drag"], drag_constant=cp["drag_constant"], heat=cp["heat"],
        viscosity=cp["viscosity"], prandtl=cp["prandtl"], radiation=cp["radiation"], emissivity=cp["emissivity"],
        collision=cp["collision"], collision_law=cp["collision_law"], collision_ps=cp["collision_ps"],
        collision_a=cp["collision_a"], drag_heating=cp["drag_heating"], heat_release=b["heat_release"],
        packing=cp["packing"], packing_fraction=cp["packing_fraction"])


def run_summary(res) -> dict:
    """Two-phase entries of the run summary."""
    rec = res.records
    out = {"cloud_particles": int(res.setup.state.dust.x.shape[0])}
    if "max_dv" in rec:
        out["max_relative_velocity_m_s"] = float(np.max(rec["max_dv"]))
        out["max_particle_temperature_K"] = float(np.max(rec["max_Td"]))
    if "burn_rate" in rec:
        m0 = float(rec["dust_mass"][0])
        out["burnt_mass_fraction"] = 1.0 - float(rec["dust_mass"][-1]) / m0
    if res.setup.model.burn is None and res.cfg["scene"]["kind"] == "tube":
        from .ignition_estimate import summary_entry

        entry = summary_entry(rec, res.cfg)
        if entry is not None:
            out["ignition_estimate"] = entry
    if res.cfg["scene"]["kind"] in ("dustywave", "dustyshock"):
        from .scenes_dusty import dusty_summary

        out.update(dusty_summary(res))
    return out


def cost_of_particle_phase(cfg, result=None) -> dict:
    """What the particle phase costs: the two-phase run (``result``, or run here) beside a gas-only run
    of the same config with ``cloud.enabled = false`` (same lattice, same time step, same steps).

    Returns wall and compile seconds, steps and microseconds per step (wall minus compile, over the
    steps) of both runs and their ratio. Opt-in (it costs a second run): ``diffsph run --cost``."""
    import copy

    from .api import run

    if not cfg["cloud"]["enabled"]:
        raise ValueError("cost_of_particle_phase: the config has no cloud (cloud.enabled = false)")
    two = result if result is not None else run(cfg, check=False)
    gas_cfg = copy.deepcopy(cfg)
    gas_cfg["cloud"]["enabled"] = False
    gas_cfg["burn"]["model"] = "none"
    one = run(gas_cfg, check=False)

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

