"""The two-phase part of a step: drag, heat, radiation, collisions, burning and mass exchange between
the gas and the cloud parcels, exactly conservative by construction.

Everything a parcel exchanges with "the gas" is handed to its window's gas particles with the
interpolation weights omega_jb of :mod:`.cloud`, so each exchange is a pair exchange applied with
opposite signs:

    momentum:  particle j gets +I_j, gas b gets -omega_jb I_j
    heat:      particle j gets +Q_j, gas b gets -omega_jb Q_j
    mass:      particle j loses dm_j, gas b gains omega_jb dm_j with its momentum and energy

Kinetic energy dissipated by drag, -sum_jb I_jb (vbar_j - vbar_b), goes to the gas internal energy
(``drag_heating = "gas"``) or half to each phase (``"split"``), so total energy is conserved to
round-off (with no heat release). Mass exchange is an exact merge (mass, momentum, total energy).

Particle energy. A parcel carries a temperature T_j; the heat it exchanges over a step, q_j [J/kg], is
added to its specific energy and the new temperature is taken from the energy,
T_j' = T(e(T_j) + q_j) (``model.dust.laws.add_heat``: e(T) may be a constant c_d T or a tabulated
enthalpy with a melting plateau), and the run's total energy counts m_j (e(T_j) + v_j^2/2). The
linearised exchange rates use the heat capacity c = de/dT at the mid-point state.

Mass exchange, particle side (``model.burn.mass_exchange``): ``"merge"`` (conservative) leaves the
burning parcel's specific energy and velocity as they are (the burnt mass leaves with them);
``"printed"`` adds the particle-side terms of the paper's eqs. (5) and (7) as printed,
de_i/dt = -(J/rho^_i)(e_i - e_b), dv_i/dt = -(J/rho^_i)(v_i - v_b) with the gas values interpolated at
the parcel, over the step as the burnt fraction f = 1 - exp(-k dt): e_i' = e_i - f (e_i - u_b),
v_i' = v_i - f (v_i - v_b). Nothing balances them on the gas side (eqs. 4 and 6 are the merge), so
this form does not conserve energy or momentum; the run reports by how much.

Stiff coupling. Drag and convective heat use the analytic solution of the two-body relaxation over
the step (the kind of exponential update Phantom uses for dust, Price & Laibe 2015 style):

    d(dv)/dt = -lam dv + f,  lam = r_s (1 + eps),  eps = rho^_d / rho^_g
    int_0^dt dv = dt dv0 E(lam dt) + dt^2 f G(lam dt),  E(x) = (1 - e^-x)/x,  G(x) = (1 - E(x))/x
    I_j = m_j r_s int dv

with f the difference of the non-drag accelerations (gas pressure force, collisions); stable for any
r_s dt, exact for a constant-coefficient linear drag.

The physics is passed in: the gas-parcel laws are ``model.dust.laws`` and the burn model is
``model.burn`` (:mod:`diffsph.core.model`); this module imports no law.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from . import boundary as bnd
from .cloud import CloudGeom, gas_at
from .gas import scheme
from .kernels import get_kernel
from .materialise import materialised
from .numerics import safe_div
from .state import Dust, Gas, Memory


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


def collision_forces(d: Dust, cg: CloudGeom, slip, model):
    """Eq. (8) in volume form: F_ij = -(A_i dW(h_i) + A_k dW(h_k)), A = theta P_c V^2 (pairwise
    antisymmetric), P_c from the laws (``slip``: |v_g - v_d| at the parcels, for laws that use it);
    returns (F (M,), shares (2K, M)) for the compatible heating of the cloud."""
    dm = model.dust
    K, G, M = dm.K_d, dm.K_d + 1, d.x.shape[0]
    ker = get_kernel(model.gas.kernel)
    pad = lambda q, kind="s": bnd.pad(q, G, model.bc, kind, model.x_min, model.x_max)
    Pc = dm.laws.collision_pressure(cg.theta_d, dm.rho_mat, slip)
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


def relaxation_rates(d: Dust, ga, cg: CloudGeom, model):
    """Drag rate r_s [1/s], convective heat rate r_T [1/s], Reynolds number and diameter of each parcel,
    by the laws the model was given (``model.dust.laws.relaxation_rates``)."""
    return model.dust.laws.relaxation_rates(d.m, d.m0, d.v, d.T, ga, cg.rho_hat_d, model.dust, model.gas)


def burn_rate(d: Dust, ga, cg: CloudGeom, Re, params, model):
    """(specific burn rate k_j [1/s], updated ignition progress g) at the given state, by the burn model
    the model was given (``model.burn``: its ignition latch, then its specific rate)."""
    bs = model.burn
    g_new = bs.ignition(d.g, d.T, params.T_ign)
    k = bs.specific_rate(d.m, d.m0, model.dust.d0, model.dust.rho_mat, d.T, ga.T, Re, cg.theta_d, g_new, params)
    return k, g_new


def _parcel_exchange(gh: Gas, dh: Dust, d: Dust, g: Gas, cg: CloudGeom, rho, p, F, params, model, dt):
    """The per-parcel part of :func:`exchange_step`: ``(Idot, Qdot, a_d, Sc, burn)``.

    Idot [kg m/s^2] and Qdot [W] are the momentum and heat each parcel receives over the step (as
    rates: the analytic relaxation over dt, eqs. in the module docstring), a_d the non-drag parcel
    acceleration (collisions), Sc the collision work shares (or None) and burn ``(k, g_new)`` (or None).
    """
    dm, gm = model.dust, model.gas
    ga = gas_at(cg, rho, gh.v, gh.u, p, 1.0 - cg.theta_d_gas, model)
    r_s, r_T, Re, dia = relaxation_rates(dh, ga, cg, model)
    eps = cg.rho_hat_d / ga.rho_hat
    # non-drag accelerations: gas pair forces (interpolated) and collisions
    a_gas = F / g.m
    Sc = None
    if dm.laws.collision:
        Fc, Sc = collision_forces(dh, cg, jnp.abs(ga.v - dh.v), model)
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
    c_d = dm.laws.heat_capacity(dh.T)
    r_H = r_T
    if dm.laws.radiation:
        r_R = dm.laws.radiation_rate(ga.T, dh.T, dia, dm.rho_mat, c_d)
        r_H = r_T + r_R
    lamT = r_H * (1.0 + eps * c_d / cv)
    dT0 = it(g.u) / cv - d.T
    Qdot = d.m * c_d * r_H * dT0 * _E(lamT * dt)
    burn = burn_rate(dh, ga, cg, Re, params, model) if model.burn is not None else None
    return Idot, Qdot, a_d, Sc, burn, c_d


def exchange_step(state, gh: Gas, dh: Dust, geom, cg: CloudGeom, r, params, model, dt=None):
    """The two-phase part of :func:`diffsph.core.integrator.step` (see the module docstring): the new gas
    and cloud states, predictor memory and error flags of one step of ``dt`` (default ``model.dt``; a
    traced scalar in adaptive runs) from the mid-point state ``gh``, ``dh``, its cloud geometry ``cg`` and
    the gas pair rates ``r``."""
    dm, gm = model.dust, model.gas
    dt = model.dt if dt is None else dt
    g, d = state.gas, state.dust
    bc, x0, x1 = model.bc, model.x_min, model.x_max
    # everything on the parcels (interpolated gas state, relaxation and burn rates, the momentum and
    # heat each parcel exchanges) is one long chain whose outputs feed the scatters back to the gas and
    # the parcel updates: computed once, behind a fusion boundary (diffsph.core.materialise; in the JVP of a
    # coupled step XLA:CPU otherwise re-derived it inside several consumers)
    Idot, Qdot, a_d, Sc, burn, c_mid = materialised(
        lambda a: _parcel_exchange(*a, model, dt), (gh, dh, d, g, cg, r.rho, r.p, r.F, params), state.t)
    scatter = lambda q: jnp.zeros_like(g.x).at[cg.idx].add(cg.w * q[:, None])
    # velocities
    ag = r.F / g.m - scatter(Idot) / g.m
    ad = a_d + safe_div(Idot, d.m)  # burnt-out parcels (m = 0) keep their velocity
    vg_new = g.v + dt * ag
    vd_new = d.v + dt * ad
    vbar_g, vbar_d = 0.5 * (g.v + vg_new), 0.5 * (d.v + vd_new)
    # energy rates: gas pair work, drag dissipation of each pair, heat exchange
    heat_g = scheme.heating(r, vbar_g, gm, bc, x0, x1)
    heat_pairs = heat_g
    diss = -cg.w * Idot[:, None] * (vbar_d[:, None] - vbar_g[cg.idx])  # (M, W) >= 0 for opposing drag
    if dm.drag_heating == "gas":
        heat_g = heat_g + jnp.zeros_like(g.x).at[cg.idx].add(diss)
        heat_d = jnp.zeros_like(d.x)
    else:
        heat_g = heat_g + jnp.zeros_like(g.x).at[cg.idx].add(0.5 * diss)
        heat_d = 0.5 * jnp.sum(diss, axis=1)
    heat_g = heat_g - scatter(Qdot)
    heat_d = heat_d + Qdot
    if dm.laws.collision:
        heat_d = heat_d + _collision_heat(Sc, vbar_d, model)
    laws = dm.laws
    new_mem_rates = (ag, heat_g / g.m, ad, safe_div(heat_d, d.m * c_mid))
    # the Hancock predictor's source terms: what the exchange (not the pair forces) gave the gas
    src = (-scatter(Idot) / g.m, (heat_g - heat_pairs) / g.m) if gm.predictor == "hancock" else (None, None)
    heat_g, heat_d = dt * heat_g, dt * heat_d
    u_new = g.u + heat_g / g.m
    # m = 0: temperature frozen. T(e(T) + q) is a long element-wise chain (Newton on two Shomate
    # branches, diffsph.physics.thermo) with many consumers (the burn's enthalpy, the checks, the
    # parcel sort): computed once behind a fusion boundary instead of re-derived in each of them
    # (identical results; the coupled exp6 step ~6 % faster in an interleaved A/B, docs/fitting.md)
    T_new = materialised(lambda a: laws.add_heat(*a), (d.T, safe_div(heat_d, d.m)), state.t)
    xg_new, xf_new = scheme.move(g, r, vbar_g, model, dt)
    xd_new = d.x + dt * vbar_d
    if dm.laws.packing:
        # operator split after the explicit step: inelastic contacts conserve momentum and turn the
        # kinetic energy they remove into the parcels' heat (physics.packing)
        walls = (x0, x1) if bc == "wall" else (None, None)
        vd_c, q_c, xd_new, pack_ok = dm.laws.pack(d.x, d.v, vd_new, d.m, dm.rho_mat, dt, walls)
        T_new = laws.add_heat(T_new, safe_div(q_c, d.m))
        # the predictor memory sees the constrained rates (dt = 0, the start-up evaluation: no change)
        new_mem_rates = new_mem_rates[:2] + (ad + safe_div(vd_c - vd_new, dt), new_mem_rates[3])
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
        E_b = scatter(dmass * (laws.enthalpy(T_new) + 0.5 * vd_new**2 + dm.heat_release))
        m_g = g.m + M_b
        v_merge = (g.m * vg_new + P_b) / m_g
        u_new = (g.m * (u_new + 0.5 * vg_new**2) + E_b) / m_g - 0.5 * v_merge**2
        vg_new = v_merge
        m_d = d.m - dmass
        if model.burn.mass_exchange == "printed":
            # eqs. (5) and (7) as printed (module docstring): not balanced on the gas side
            it = lambda q: jnp.sum(cg.w * q[cg.idx], axis=1)  # noqa: E731
            f = -jnp.expm1(-k * dt)
            T_new = laws.add_heat(T_new, -f * (laws.enthalpy(T_new) - it(u_new)))
            vd_new = vd_new - f * (vd_new - it(vg_new))
    new_gas = Gas(xg_new, vg_new, u_new, m_g, xf_new)
    # pressureless parcels may cross (e.g. after a wall reflection): keep the cloud sorted along x
    # for its index stencil, carrying identities (pid) and predictor memory along
    perm = jnp.argsort(xd_new, stable=True)
    new_dust = jax.tree.map(lambda a: a[perm], Dust(xd_new, vd_new, T_new, m_d, d.m0, g_new, d.pid))
    vf = r.vface if gm.scheme == "gsph" else None
    ag_, dug_, ad_, dTd_ = new_mem_rates
    new_mem = Memory(ag_, dug_, ad_[perm], dTd_[perm], vf, None, *src)
    fin = jnp.isfinite(xd_new) & jnp.isfinite(vd_new) & jnp.isfinite(T_new) & jnp.isfinite(m_d)
    code = jnp.where(jnp.all(fin), 0, 1)
    # burnt-out parcels (m = 0) exchange nothing: their windows and stencils need not cover the kernel
    out = d.m <= 0
    code = code | jnp.where(jnp.all(cg.window_ok | out), 0, 32)
    code = code | jnp.where(jnp.all(cg.stencil_ok | out) | (not dm.laws.collision), 0, 4)
    code = code | jnp.where(jnp.all((m_d >= 0) & (T_new > 0)), 0, 64)
    if dm.laws.packing:
        code = code | jnp.where(pack_ok, 0, 256)
    return new_gas, new_dust, new_mem, code.astype(jnp.int32)
