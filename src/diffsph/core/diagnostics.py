"""What a run records: sensor pressures and scalar diagnostics (records), whole fields (snapshots).

Record (every ``n_sub`` steps):
- ``t`` [s]; ``p_sensors``, ``T_sensors`` (n_sensors,) [Pa], [K], linear interpolation between the particles that
  bracket each sensor (a sensor on a wall reads the wall-adjacent particle);
- ``mass``, ``energy``: totals per unit area (gas internal + kinetic, plus particle m e(T_d) + kinetic, with
  the particle material's specific energy e(T) of ``model.dust.laws.enthalpy``);
- ``max_Tg`` [K]; ``shock_x``: position of the steepest pressure jump [m]; ``contact_x``: the
  contact surface (Lagrangian: the last driver particle's cell face) [m];
- two-phase runs add ``max_Td``, ``max_dv`` (max |v_g - v_d| at a particle), ``max_dT``,
  ``max_a_drag`` (max drag acceleration of a parcel, r_s |v_g - v_d| [m/s^2]), ``max_a_coll`` (max |eq. 8
  acceleration| of a parcel [m/s^2]; 0 with ``collision`` off),
  ``dust_mass``, ``burn_rate`` (cloud's total burn rate, kg/(m^2 s)), ``burn_rate_rad`` (burn rate
  weighted by T_d^4, the radiation-weighted intensity);
- with ``Model.parcel_records`` (``run.parcel_records``): ``parcel_x`` [m], ``parcel_T`` [K] and, with a
  burn model, ``parcel_rate`` = k_j m_j [kg/(m^2 s)], each (M,) ordered by parcel identity ``pid``.
Snapshot: gas ``x, rho, v, p, T`` and, with a cloud, particle ``x, v, T, m, g``.
"""
from __future__ import annotations

import jax.numpy as jnp

from .cloud import cloud_geometry, gas_at
from .exchange import burn_rate, collision_forces, relaxation_rates
from .numerics import safe_div
from .gas import scheme


def gas_fields(state, model):
    g, gm = state.gas, model.gas
    geom = scheme.geometry(g.x, gm, model.bc, model.x_min, model.x_max, g.xf)
    if state.dust is None:
        theta, cg = jnp.ones_like(g.x), None
    else:
        cg = cloud_geometry(g, state.dust, geom, model)
        theta = 1.0 - cg.theta_d_gas
    rho_hat, rho, p, c, _ = scheme.primitives(g.m, g.u, geom.n, theta, gm.gamma)
    T = g.u / gm.cv
    return dict(rho=rho, p=p, T=T, c=c, theta=theta), geom, cg


def totals(state, model):
    g = state.gas
    mass = jnp.sum(g.m)
    energy = jnp.sum(g.m * (g.u + 0.5 * g.v**2))
    if state.dust is not None:
        d = state.dust
        mass = mass + jnp.sum(d.m)
        energy = energy + jnp.sum(d.m * (model.dust.laws.enthalpy(d.T) + 0.5 * d.v**2))
    return mass, energy


def probe(model, x, q):
    """Linear interpolation of the particle field ``q`` at the sensor positions."""
    if not model.sensors:
        return jnp.zeros((0,), x.dtype)
    return jnp.interp(jnp.asarray(model.sensors, x.dtype), x, q)


def _contact(g, model):
    """Contact-surface position: the right face (gsph) or position (av) of the last driver particle."""
    i = model.contact_index
    if i < 0:
        return jnp.asarray(jnp.nan, g.x.dtype)
    return g.xf[i] if g.xf is not None else g.x[i]


def record(state, params, model):
    f, geom, cg = gas_fields(state, model)
    g = state.gas
    mass, energy = totals(state, model)
    dpdx = (f["p"][1:] - f["p"][:-1]) / (g.x[1:] - g.x[:-1])
    # compressive side of a right-moving shock has dp/dx < 0 and of a left-moving one dp/dx > 0;
    # the steepest |dp/dx| marks the strongest shock (the contact carries no pressure jump)
    i = jnp.argmax(jnp.abs(dpdx))
    out = dict(
        t=state.t,
        p_sensors=probe(model, g.x, f["p"]),
        T_sensors=probe(model, g.x, f["T"]),
        mass=mass,
        energy=energy,
        max_Tg=jnp.max(f["T"]),
        shock_x=0.5 * (g.x[i] + g.x[i + 1]),
        contact_x=_contact(g, model),
        err_code=state.err.code,
    )
    if state.dust is not None:
        out.update(dust_diagnostics(state, f, geom, cg, params, model))
    return out


def snapshot(state, params, model):
    f, _, _ = gas_fields(state, model)
    g = state.gas
    out = dict(t=state.t, x=g.x, rho=f["rho"], v=g.v, p=f["p"], T=f["T"])
    if state.dust is not None:
        d = state.dust
        out.update(dust_x=d.x, dust_v=d.v, dust_T=d.T, dust_m=d.m, dust_g=d.g, dust_pid=d.pid)
    return out


def dust_diagnostics(state, f, geom, cg, params, model):
    """Record entries of a two-phase run (module docstring); the burn intensities are the burn model's
    own observables (``model.burn.observables``: one definition for runs, fits and exports)."""
    d = state.dust
    ga = gas_at(cg, f["rho"], state.gas.v, state.gas.u, f["p"], f["theta"], model)
    r_s, _, Re, _ = relaxation_rates(d, ga, cg, model)
    if model.dust.laws.collision:
        Fc, _ = collision_forces(d, cg, jnp.abs(ga.v - d.v), model)
        a_coll = jnp.max(jnp.abs(safe_div(Fc, d.m)))
    else:
        a_coll = jnp.zeros((), d.x.dtype)
    out = dict(
        max_Td=jnp.max(d.T),
        max_dv=jnp.max(jnp.abs(ga.v - d.v)),
        max_a_drag=jnp.max(r_s * jnp.abs(ga.v - d.v)),
        max_a_coll=a_coll,
        max_dT=jnp.max(jnp.abs(ga.T - d.T)),
        dust_mass=jnp.sum(d.m),
        burning_fraction=jnp.sum(d.m * d.g) / jnp.sum(d.m0),
    )
    by_pid = lambda q: jnp.zeros_like(q).at[d.pid].set(q)  # noqa: E731
    if model.parcel_records:
        out.update(parcel_x=by_pid(d.x), parcel_T=by_pid(d.T))
    if model.burn is not None:
        k, g_new = burn_rate(d, ga, cg, Re, params, model)
        out.update(model.burn.observables(k * d.m, d.T))
        if model.parcel_records:
            out["parcel_rate"] = by_pid(k * d.m)
    return out
