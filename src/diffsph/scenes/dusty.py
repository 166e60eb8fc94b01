"""Analytic two-phase scenes: DUSTYWAVE and DUSTYSHOCK (``scene.kind``), built from a validated config.

Both scenes fill the whole domain with gas and cloud on *aligned lattices* (``cloud.enabled = false``
gives the gas alone): one cloud parcel per
initial gas cell, at the cell centre (``numerics.cloud_particles``, ``cloud.x0/x1`` and
``cloud.theta_d`` are not used; resolution is ``numerics.particles`` or ``numerics.dx``). The
ambient gas is the ``[right]`` state; the dust bulk density is ``wave.eps`` times the gas density.
The particle volume is ``wave.eps * rho / cloud.rho_material`` (the analytic scenes set a huge
material density so the particles take no volume, as the analytic solutions assume).

dustywave (periodic domain, ``domain.left = right = "periodic"``, length a multiple of
``wave.wavelength``): uniform gas (rho, p) and dust at rest plus the right-going perturbation of
:func:`diffsph.exact.dustywave.dustywave`, i.e. drho_g = A rho sin kx, drho_d = A eps rho sin kx,
v_g = v_d = A c_s sin kx with the *adiabatic* sound speed c_s = sqrt(gamma p / rho) and an
isentropic gas perturbation (p ~ rho^gamma). The linear adiabatic problem without entropy
perturbation is the isothermal one with c_s replaced (see the exact module). Cell averages are
used for the gas and dust masses and velocities (second-order initial data).

dustyshock (walls): the gas and dust move at u_in towards the closed right wall at ``x_max``; the
wall stops them and a dusty shock runs upstream, relaxing towards the steady two-fluid structure of
:func:`diffsph.exact.dustyshock.dustyshock_wall` (constant drag, isothermal gas: use
``gas.gamma`` close to 1, e.g. 1.0001). ``right.u > 0`` sets u_in; ``right.u = 0`` derives it from
the shock-frame upstream Mach number ``wave.mach`` = v0 / c_iso (c_iso = sqrt(p / rho)):
u_in = v0 - c_iso^2 / ((1 + eps) v0). Any drag/heat law may be used (``dustyshock_relaxed``: air
and 2 um aluminium, whose relaxed state near the wall is the mixture jump of
:mod:`diffsph.exact.mixture`). The left wall releases a rarefaction that travels right at
u_in + c; the domain must be long enough that it does not reach the shock.

The run summary of these scenes carries their errors against the analytic solutions
(:func:`diffsph.host.dusty.dusty_summary`).
"""
from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from ..base.errors import ConfigError
from ..core.cloud import cloud_geometry
from ..core.gas import scheme
from ..core.kernels import get_kernel
from ..core.model import Model
from ..core.state import Dust
from ..exact.dustyshock import dustyshock_lab
from ..exact.mixture import relaxed_shock_from_piston
from ..exact.riemann import star_state
from . import lattice
from .cloud import dust_model
from .setup import Setup, assemble, gas_model, gas_state, time_grid

KINDS = ("dustywave", "dustyshock")


def build_dusty(cfg) -> Setup:
    kind = cfg["scene"]["kind"]
    if kind == "dustywave":
        return build_dustywave(cfg)
    if kind == "dustyshock":
        return build_dustyshock(cfg)
    raise ConfigError(f"scene.kind = {kind!r} is not a two-phase analytic scene ({', '.join(KINDS)})")


# ---------------------------------------------------------------------------------------- pieces
def _cell_faces(xf, x_min):
    return np.concatenate([[x_min], xf[:-1]]), xf


def _cell_mean_sin(k, a, b):
    """Mean of sin(k x) over each cell [a, b]."""
    return (np.cos(k * a) - np.cos(k * b)) / (k * (b - a))


def _dtype(cfg):
    return jnp.float64 if cfg["numerics"]["dtype"] == "float64" else jnp.float32


def _window(cfg, x, xf):
    """Gas particles per cloud window: every gas particle whose kernel reaches a cloud particle must be
    in its window; on the initial lattice that is ``c`` index neighbours per side (the widest reach in
    cells), plus 4 per side for the compression to come (the run flags a window that became too narrow)."""
    n, d = cfg["numerics"], cfg["domain"]
    if n["window"]:
        W = n["window"]
    else:
        ker = get_kernel(n["kernel"])
        V = np.diff(np.concatenate([[xf[-1] - (d["x_max"] - d["x_min"])] if d["left"] == "periodic"
                                    else [d["x_min"]], xf]))
        reach = ker.support * n["eta"] * V
        i = np.arange(len(x))
        c = max(int(np.max(np.searchsorted(x, x + reach, "right") - 1 - i)),
                int(np.max(i - np.searchsorted(x, x - reach, "left"))))
        W = 2 * (c + 2) + 8
    limit = len(x) - 2 if d["left"] == "periodic" else len(x)
    if W > limit:
        if n["window"]:
            raise ConfigError(f"numerics.window = {W} needs more than {limit} gas particles")
        W = limit
    return W


def _model(cfg, x, xf, dt_max, bc):
    d, n = cfg["domain"], cfg["numerics"]
    gm = gas_model(cfg, x, bc)
    dt, n_sub, n_rec, n_snap = time_grid(cfg, dt_max)
    return Model(gas=gm, bc=bc, x_min=d["x_min"], x_max=d["x_max"], dt=dt, n_sub=n_sub, n_rec=n_rec,
                 n_snap=n_snap, cfl_limit=n["cfl_limit"], sensors=tuple(cfg["sensors"]["positions"]),
                 dust=dust_model(cfg, _window(cfg, x, xf)), burn=None, remat=n["checkpoint"], contact_index=-1,
                 parcel_records=cfg["run"]["parcel_records"])


def _finish(cfg, model, x, xf, rho, vel, u, xd, vd, md, Td, **meta):
    """Gas masses from the summation with the void fraction the run itself computes at t = 0."""
    d = cfg["domain"]
    dtype = _dtype(cfg)
    gm, bc = model.gas, model.bc
    if not cfg["cloud"]["enabled"]:
        # the gas alone (e.g. the reference run of coupling.cost_of_particle_phase)


        g = gas_state(x, xf, rho, vel, u, np.ones_like(x), gm, bc, d["x_min"], d["x_max"], dtype)
        return assemble(cfg, g, None, None, dataclasses.replace(model, dust=None), **meta)
    cast = lambda a: jnp.asarray(a, dtype)
    M = len(xd)
    dust = Dust(cast(xd), cast(vd), cast(Td), cast(md), cast(md), cast(np.zeros(M)), jnp.arange(M, dtype=jnp.int32))
    g = gas_state(x, xf, rho, vel, u, np.ones_like(x), gm, bc, d["x_min"], d["x_max"], dtype)
    geom = scheme.geometry(g.x, gm, bc, d["x_min"], d["x_max"], g.xf)
    theta = 1.0 - np.asarray(cloud_geometry(g, dust, geom, model).theta_d_gas)
    if np.any(theta <= 0):
        raise ConfigError("the particle volume fills the gas: raise cloud.rho_material or lower wave.eps")
    g = gas_state(x, xf, rho, vel, u, theta, gm, bc, d["x_min"], d["x_max"], dtype)
    return assemble(cfg, g, dust, None, model, **meta)


def _check_common(cfg):
    if cfg["wave"]["eps"] <= 0:
        raise ConfigError(f"{cfg['scene']['kind']}: wave.eps must be > 0 (a dust-to-gas ratio)")
    if cfg["burn"]["model"] != "none":
        raise ConfigError(f"{cfg['scene']['kind']}: burning is not part of the analytic scenes (burn.model = 'none')")
    if cfg["cloud"]["thermo"] != "constant":
        raise ConfigError(f"{cfg['scene']['kind']}: the analytic solutions assume a constant particle heat capacity "
                          "(cloud.thermo = 'constant', cloud.c_d)")


# ---------------------------------------------------------------------------------------- dustywave
def wave_parameters(cfg) -> dict:
    """Background state and analytic parameters of a dustywave config."""
    g, R, w, c = cfg["gas"], cfg["right"], cfg["wave"], cfg["coupling"]
    rho0, p0 = R["rho"], R["p"]
    return dict(rho_g0=rho0, p0=p0, rho_d0=w["eps"] * rho0, cs=math.sqrt(g["gamma"] * p0 / rho0),
                K=c["drag_constant"], L=w["wavelength"], A=w["amplitude"], gamma=g["gamma"])


def build_dustywave(cfg) -> Setup:
    d, n = cfg["domain"], cfg["numerics"]
    _check_common(cfg)
    if d["left"] != "periodic":
        raise ConfigError("dustywave: the domain must be periodic (domain.left = domain.right = 'periodic')")
    if cfg["coupling"]["drag"] != "constant":
        raise ConfigError("dustywave: the analytic solution needs coupling.drag = 'constant'")
    if cfg["coupling"]["heat"] != "off" or cfg["coupling"]["radiation"] or cfg["coupling"]["collision"]:
        raise ConfigError("dustywave: set coupling.heat = 'off', radiation = false, collision = false")
    P = wave_parameters(cfg)
    Ld = d["x_max"] - d["x_min"]
    nw = Ld / P["L"]
    if abs(nw - round(nw)) > 1e-9 * max(1.0, nw) or round(nw) < 1:
        raise ConfigError(f"dustywave: the domain length {Ld} is not a multiple of wave.wavelength {P['L']}")
    if abs(cfg["right"]["u"]) > 0:
        raise ConfigError("dustywave: the background gas is at rest (right.u = 0)")
    x, xf = lattice.cells(cfg)
    xf[-1] = d["x_max"]
    a, b = _cell_faces(xf, d["x_min"])
    k = 2.0 * np.pi / P["L"]
    s = _cell_mean_sin(k, a - d["x_min"], b - d["x_min"])
    A, gamma, cs = P["A"], P["gamma"], P["cs"]
    rho = P["rho_g0"] * (1.0 + A * s)
    vel = A * cs * s
    u = P["p0"] / ((gamma - 1.0) * P["rho_g0"]) * (rho / P["rho_g0"]) ** (gamma - 1.0)
    V = b - a
    md = P["rho_d0"] * (1.0 + A * s) * V
    Td = u / (cfg["gas"]["R"] / (gamma - 1.0))
    dx = float(np.min(V))
    dt_max = n["cfl"] * dx / (cs * (1.0 + 4.0 * A)) / (1.0 if n["scheme"] == "gsph" else 1.0 / n["eta"])
    model = _model(cfg, x, xf, dt_max, "periodic")
    return _finish(cfg, model, x, xf, rho, vel, u, x.copy(), vel.copy(), md, Td, vmax_estimate=cs)


# ---------------------------------------------------------------------------------------- dustyshock
def shock_parameters(cfg) -> dict:
    """Inflow state, u_in, and the analytic shock-frame numbers of a dustyshock config."""
    g, R, w, c = cfg["gas"], cfg["right"], cfg["wave"], cfg["coupling"]
    rho0, p0 = R["rho"], R["p"]
    eps = w["eps"]
    c_iso = math.sqrt(p0 / rho0)
    ct2 = c_iso**2 / (1.0 + eps)
    if R["u"] > 0:
        u_in = R["u"]
        v0 = 0.5 * (u_in + math.sqrt(u_in * u_in + 4.0 * ct2))
    else:
        v0 = w["mach"] * c_iso
        u_in = v0 - ct2 / v0
    return dict(rho_g0=rho0, p0=p0, rho_d0=eps * rho0, eps=eps, c_iso=c_iso, cs=math.sqrt(g["gamma"] * p0 / rho0),
                u_in=u_in, v0=v0, v_final=ct2 / v0, K=c["drag_constant"], T0=p0 / (rho0 * g["R"]),
                x_wall=cfg["domain"]["x_max"])


def _signal_regions(cfg, P, dx):
    """(cell width, Lagrangian signal speed) of the cells the shock makes: the frozen gas jump (the
    steady profile's J jump, or the gas-only wall shock of a uniform inflow) and the relaxed mixture."""
    gamma = cfg["gas"]["gamma"]
    G = 0.5 * (gamma + 1.0)
    regions = []
    if cfg["domain"]["x_membrane"] < cfg["domain"]["x_max"]:
        ratio = (P["v0"] / P["c_iso"]) ** 2 if P["v0"] > P["c_iso"] else 1.0
        regions.append((dx / ratio, P["cs"] + G * max(0.0, P["v0"] - P["c_iso"] ** 2 / P["v0"])))
    else:
        st = (P["rho_g0"], P["u_in"], P["p0"])
        w = star_state(st, (st[0], -st[1], st[2]), gamma)
        c_star = math.sqrt(gamma * w.p_star / w.rho_star_left)
        regions.append((dx * P["rho_g0"] / w.rho_star_left, max(c_star, P["cs"] + G * P["u_in"])))
    ratio = P["v0"] / P["v_final"]  # the isothermal relaxed limit
    c_rel = P["cs"]
    if cfg["coupling"]["drag"] != "constant":
        j = relaxed_shock_from_piston(P["p0"], P["T0"], P["u_in"], eta=P["eps"], gamma=gamma, R=cfg["gas"]["R"],
                                      c_d=cfg["cloud"]["c_d"])
        ratio = j.rho_g2 / P["rho_g0"]
        c_rel = math.sqrt(gamma * cfg["gas"]["R"] * j.T2)  # the gas's own (frozen) sound speed
    regions.append((dx / ratio, c_rel))
    return regions


def build_dustyshock(cfg) -> Setup:
    d, n = cfg["domain"], cfg["numerics"]
    _check_common(cfg)
    if d["left"] != "wall":
        raise ConfigError("dustyshock: the domain must have walls (the right wall drives the shock)")
    P = shock_parameters(cfg)
    if P["v0"] <= P["c_iso"] / math.sqrt(1.0 + P["eps"]):
        raise ConfigError("dustyshock: the inflow is too slow for a shock (wave.mach <= 1/sqrt(1 + eps))")
    gamma = cfg["gas"]["gamma"]
    dx = lattice.base_spacing(cfg)
    if d["x_membrane"] >= d["x_max"]:
        # uniform inflow: the shock forms at the wall
        x, xf = lattice.cells(cfg)
        a, b = _cell_faces(xf, d["x_min"])
        rho, vel = np.full_like(x, P["rho_g0"]), np.full_like(x, P["u_in"])
        xd, vd, md = x.copy(), vel.copy(), P["rho_d0"] * (b - a)
    else:
        if cfg["coupling"]["drag"] != "constant":
            raise ConfigError("dustyshock: a start from the steady profile (domain.x_membrane < x_max) needs "
                              "coupling.drag = 'constant'; set domain.x_membrane = domain.x_max for a uniform inflow")
        if not d["x_min"] < d["x_membrane"]:
            raise ConfigError("dustyshock: domain.x_membrane (the initial shock position) lies outside the tube")
        x, xf, rho, vel, xd, vd, md = _profile_lattice(cfg, P, dx)
    u = np.full_like(x, P["p0"] / ((gamma - 1.0) * P["rho_g0"]))
    Td = np.full_like(xd, cfg["cloud"]["T0"] if cfg["cloud"]["T0"] > 0 else P["T0"])
    V = np.diff(np.concatenate([[d["x_min"]], xf]))
    # Lagrangian signal speed per cell width: the initial cells, and the cells the shock compresses
    regions = [(float(np.min(V)), P["cs"])] + _signal_regions(cfg, P, dx)
    dt_max = n["cfl"] * min(w / c for w, c in regions) / 1.2
    if n["scheme"] == "av":
        dt_max *= n["eta"]
    model = _model(cfg, x, xf, dt_max, "wall")
    return _finish(cfg, model, x, xf, rho, vel, u, xd, vd, md, Td, vmax_estimate=P["u_in"] + P["cs"])


def steady_profile(cfg, x, t):
    """The exact steady dusty shock in the lab frame at time t, shock at x_membrane - v_f t
    (:func:`diffsph.exact.dustyshock.dustyshock_lab`)."""
    P = shock_parameters(cfg)
    return dustyshock_lab(np.asarray(x, float), t, cs=P["c_iso"], rho_g0=P["rho_g0"], rho_d0=P["rho_d0"], v0=P["v0"],
                          K=P["K"], shock_velocity=-P["v_final"], x_shock0=cfg["domain"]["x_membrane"])


def _equal_mass_cells(x_grid, rho_grid, m_target, x_min):
    """Faces of equal-mass cells of the density sampled on x_grid (trapezoid cumulative mass)."""
    M = np.concatenate([[0.0], np.cumsum(0.5 * (rho_grid[1:] + rho_grid[:-1]) * np.diff(x_grid))])
    N = max(2, int(round(M[-1] / m_target)))
    faces = np.interp(np.arange(1, N + 1) * (M[-1] / N), M, x_grid)
    faces[-1] = x_grid[-1]
    return faces, M[-1] / N


def _profile_lattice(cfg, P, dx):
    """Equal-mass gas cells and dust parcels on the exact steady profile (upstream spacing dx); cell
    velocities are momentum averages: in the shock frame rho v = j, so v = U_s + j V / m."""
    d = cfg["domain"]
    xs, xw = d["x_membrane"], d["x_max"]
    # gas: uniform upstream cells with a face exactly on the jump, equal-mass cells behind it
    n_up = max(2, int(round((xs - d["x_min"]) / dx)))
    f_up = d["x_min"] + (np.arange(1, n_up + 1)) * ((xs - d["x_min"]) / n_up)
    f_up[-1] = xs
    n_dn = max(2, int(math.ceil((xw - xs) / dx)) * 40)
    dn = np.linspace(xs, xw, n_dn)
    ex_dn = steady_profile(cfg, dn, 0.0)
    f_dn, _ = _equal_mass_cells(dn, ex_dn.rho_g, P["rho_g0"] * dx, xs)
    xf = np.concatenate([f_up, f_dn])
    Mg = np.concatenate([[0.0], np.cumsum(0.5 * (ex_dn.rho_g[1:] + ex_dn.rho_g[:-1]) * np.diff(dn))])
    m_g = np.concatenate([np.full(n_up, P["rho_g0"] * (xs - d["x_min"]) / n_up),
                          np.diff(np.interp(np.concatenate([[xs], f_dn]), dn, Mg))])
    grid = np.concatenate([np.linspace(d["x_min"], xs, max(2, n_up * 40)), dn[1:]])
    ex = steady_profile(cfg, grid, 0.0)
    a, b = _cell_faces(xf, d["x_min"])
    U = -P["v_final"]
    jg, jd = P["rho_g0"] * P["v0"], P["rho_d0"] * P["v0"]
    x = 0.5 * (a + b)
    rho = m_g / (b - a)
    vel = U + jg * (b - a) / m_g
    # dust: the profile is continuous; parcels at the mass centres of equal-mass intervals
    rho_d = ex.rho_d
    fd, m_d = _equal_mass_cells(grid, rho_d, P["rho_d0"] * dx, d["x_min"])
    ad, bd = _cell_faces(fd, d["x_min"])
    Mx = np.concatenate([[0.0], np.cumsum(0.5 * (rho_d[1:] * grid[1:] + rho_d[:-1] * grid[:-1]) * np.diff(grid))])
    Mc = np.concatenate([[0.0], np.cumsum(0.5 * (rho_d[1:] + rho_d[:-1]) * np.diff(grid))])
    first = np.interp(np.concatenate([[0.0], np.arange(1, len(fd) + 1) * m_d]), Mc, Mx)
    xd = np.diff(first) / m_d
    vd = U + jd * (bd - ad) / m_d
    return x, xf, rho, vel, xd, vd, np.full_like(xd, m_d)
